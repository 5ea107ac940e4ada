"""Consensus gains and certificates for switching topologies (arbitrary switching among graphs).

Noise-free, the protocol under graph ``G_sigma(k)`` is
``x(k+1) = (I (x) A - L_sigma(k) (x) BK) x(k)``.  Per-graph stability
(``rho(A - lambda BK) < 1`` at every graph's eigenvalues) is not enough under
switching; dpdesign claims consensus for *every* switching signal only with one of
two proofs, both checked from their matrices:

* **All graphs undirected: a common certificate over the union of their spectra.**
  Let ``Pi = I - 11'/N`` (the same for every undirected graph) and the disagreement
  ``delta = (Pi (x) I) x``.  Since ``L_l 1 = 0`` and ``1' L_l = 0``, ``L_l Pi = Pi L_l = L_l``,
  so ``delta(k+1) = (I (x) A - L_l (x) BK) delta(k)`` whichever graph l is active.  Take
  ``L_l = U diag(lambda_i) U'`` with U orthogonal, first column ``1/sqrt N``; in the
  coordinates ``z = (U' (x) I) delta`` the step is block diagonal,
  ``z_i -> (A - lambda_i BK) z_i``, and ``z_1 = 0`` (delta is orthogonal to ``1 (x) R^n``).
  ``V(delta) = delta' (I (x) P) delta = sum_i z_i' P z_i`` because
  ``(U (x) I)' (I (x) P) (U (x) I) = I (x) P``: V does not depend on which graph's basis
  is used.  If ``(A - lambda BK)' P (A - lambda BK) <= rho_c^2 P`` at every lambda of
  ``[min_l lambda_2(l), max_l lambda_N(l)]`` (checked at the two ends: the inequality
  is convex in lambda), then ``V(delta(k+1)) <= rho_c^2 V(delta(k))`` at every step,
  under any signal.
* **Some graph directed: a network-level common quadratic Lyapunov function.**
  With ``Q = [I_(N-1), -1]`` and ``e = (Q (x) I) x`` (``e_i = x_i - x_N``), ``Q L_l = Lbar_l Q``
  for the reduced Laplacian ``Lbar_l = Q L_l [I; 0]`` (because ``L_l 1 = 0``), so
  ``e(k+1) = M_l e(k)`` with ``M_l = I (x) A - Lbar_l (x) BK``, and consensus is
  ``e -> 0``.  A ``P_net > 0`` with ``M_l' P_net M_l <= rho^2 P_net`` for every l proves
  ``e' P_net e`` shrinks by ``rho^2`` per step under any signal.  Candidates are
  ``I (x) P``, each graph's own Stein matrix, structured ``S (x) P`` (S a common
  Lyapunov matrix of the ``I - tau Lbar_l``, a proof by itself for the Riccati gain)
  and the Stein LMI :func:`~dpdesign.synthesis.lmi.stein_program` of order
  ``(N-1) n`` (small networks); each is accepted only after its check (a Cholesky
  factorisation and the generalised eigenvalues, with a rounding margin).  When no
  quadratic function contracts in one step, products of k steps may still contract
  in one of these norms: ``||Pi||_P <= rho^k`` for every product of k factors makes
  the norm ``|||e||| = max_(j < k) max_Pi rho^-j ||Pi e||_P`` contract by rho per step
  (a joint-spectral-radius upper bound).

A lower bound of the worst-case rate (the joint spectral radius of the ``M_l``) comes
from periodic signals: ``rho(M_(l_p) ... M_(l_1))^(1/p)``; it shows how loose the
certificate is, and a value >= 1 proves that some signal defeats consensus.

References
----------
Jungers, *The Joint Spectral Radius*, Springer 2009 (periodic lower bounds, common
quadratic Lyapunov functions).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import partial

import numpy as np
import scipy.linalg as sla

from dpdesign.core.errors import DpdesignInputError, NotConsensusableError, SolverFailedError, explain
from dpdesign.core.linalg import ALMOST_ONE, spectral_radius
from dpdesign.model.switching import SwitchingNetwork, as_switching_network
from dpdesign.synthesis.certificates import (
    angle_degrees, best_design, certificate_points, consensus_radius, interval_certificate, lyapunov_radius, spectrum,
)
from dpdesign.synthesis.consensus import ConsensusGain
from dpdesign.synthesis.coupling import no_coupling, points_threshold, riccati_search
from dpdesign.synthesis.lmi import MARGIN_TOL, stein_program
from dpdesign.synthesis.lmi_gain import lmi_search
from dpdesign.synthesis.riccati import critical_gamma, riccati_interval

__all__ = ["SwitchingConsensus", "switching_consensus_gain", "switching_consensus_certificate", "reduced_laplacian",
           "NETWORK_LMI_LIMIT", "PERIODIC_LIMIT"]

#: Largest (N - 1) n for which the network-level Lyapunov LMI is solved (Clarabel's PSD
#: cone of order 2 (N - 1) n has a dense scaling of order ((N - 1) n)^4).
NETWORK_LMI_LIMIT = 40
#: Up to this (N - 1) n the LMI also runs to tighten a structured certificate that is looser
#: than LMI_LOOSENESS times the periodic lower bound.
NETWORK_LMI_TIGHTEN = 24
LMI_LOOSENESS = 1.01
#: Largest (N - 1) n for which network matrices are formed and checked densely.
NETWORK_CHECK_LIMIT = 600
#: At most this many periodic products enter the lower bound (all signals of length p for p = 1, 2, ...).
PERIODIC_LIMIT = 512
#: The network certificate's generalised eigenvalue must stay this far below 1, per unit of
#: ``(N - 1) n * eps * cond(P)``, to absorb the rounding of its computation.
_CHECK_SLACK = 100.0


@dataclass(frozen=True, eq=False)
class SwitchingConsensus:
    """A consensus certificate under arbitrary switching among a set of graphs.

    Attributes
    ----------
    proven : consensus holds for every switching signal (noise-free disagreement
        ``-> 0``), by the proof in ``proof``.  False means not proven (never that
        consensus fails, unless ``periodic_lower_bound >= 1``).
    radius : per-step contraction of the common Lyapunov function,
        ``V(k+1) <= radius^2 V(k)`` under any signal (< 1 when proven; nan without a
        certificate); an upper bound of the worst-case rate (the joint spectral radius).
    per_graph_radius : ``rho(A - lambda BK)`` over each graph's eigenvalues (a sample of
        its interval or region when the spectrum is unknown): the rate if that graph
        were active forever.
    worst_graph_radius : the largest of ``per_graph_radius``.
    periodic_lower_bound : ``max rho(M_(l_p) ... M_(l_1))^(1/p)`` over the periodic
        signals tried: a lower bound of the worst-case rate (the joint spectral radius),
        so ``periodic_lower_bound <= radius``; nan when not computed (large networks).
    periodic_witness : the periodic signal (graph indices) attaining it.
    method : "common-lyapunov" (undirected set), "network-lyapunov" (some graph
        directed: a common quadratic Lyapunov function), "network-products" (some graph
        directed: every product of k steps contracts in a quadratic norm, which makes a
        non-quadratic norm contract by ``radius`` per step) or "none".
    proof : one sentence: what was proven and how, or why nothing was.
    lyapunov : the certificate's matrix: P (n x n, ``V = delta' (I (x) P) delta``) for
        "common-lyapunov", ``P_net`` ((N-1) n square, ``V = e' P_net e``) for
        "network-lyapunov", or None.
    """

    proven: bool
    radius: float
    per_graph_radius: tuple[float, ...]
    worst_graph_radius: float
    periodic_lower_bound: float
    periodic_witness: tuple[int, ...]
    method: str
    proof: str
    lyapunov: np.ndarray | None


def reduced_laplacian(laplacian: np.ndarray) -> np.ndarray:
    """``Lbar = Q L [I; 0]`` with ``Q = [I_(N-1), -1]``: ``Q L = Lbar Q`` whenever ``L 1 = 0``.

    Parameters
    ----------
    laplacian : (N, N) Laplacian (rows summing to 0).

    Returns
    -------
    (N-1, N-1) array whose eigenvalues are the nonzero eigenvalues of L (with multiplicity).

    Examples
    --------
    >>> L = np.array([[1.0, -1.0, 0.0], [0.0, 1.0, -1.0], [-1.0, 0.0, 1.0]])
    >>> Lbar = reduced_laplacian(L)
    >>> Q = np.hstack([np.eye(2), -np.ones((2, 1))])
    >>> bool(np.allclose(Q @ L, Lbar @ Q))
    True
    """
    L = np.asarray(laplacian, dtype=float)
    return L[:-1, :-1] - L[-1:, :-1]


def _network_matrices(A: np.ndarray, B: np.ndarray, K: np.ndarray, switching: SwitchingNetwork) -> list[np.ndarray]:
    """``M_l = I (x) A - Lbar_l (x) BK``: the disagreement step under graph l (e_i = x_i - x_N)."""
    BK = B @ K
    m = switching.N - 1
    return [np.kron(np.eye(m), A) - np.kron(reduced_laplacian(g.laplacian.toarray()), BK) for g in switching.graphs]


def _check_network(P: np.ndarray, mats: list[np.ndarray]) -> tuple[float, float]:
    """``(rho, slack)``: the smallest rho with ``M' P M <= rho^2 P`` for every M, and the rounding slack required.

    P must pass a Cholesky factorisation; rho is from the symmetric-definite eigenproblem.
    """
    P = (P + P.T) / 2
    try:
        np.linalg.cholesky(P)
    except np.linalg.LinAlgError:
        return float("inf"), 0.0
    ev = np.linalg.eigvalsh(P)
    cond = float(ev[-1] / ev[0])
    worst = 0.0
    for M in mats:
        G = M.T @ P @ M
        worst = max(worst, float(sla.eigvalsh((G + G.T) / 2, P, subset_by_index=[P.shape[0] - 1, P.shape[0] - 1])[0]))
    slack = _CHECK_SLACK * P.shape[0] * np.finfo(float).eps * cond
    return float(np.sqrt(max(worst, 0.0))), float(slack)


def _stein_candidates(mats: list[np.ndarray]) -> list[np.ndarray]:
    """Each graph's own Lyapunov matrix ``M_l' P M_l - P = -I`` (exists iff rho(M_l) < 1), and their mean.

    For a single graph this is a proof whenever the graph is stable; for several it is a
    cheap candidate (checked like the others).
    """
    out = []
    for M in mats:
        if spectral_radius(M) >= 1:
            continue
        try:
            P = sla.solve_discrete_lyapunov(M.T, np.eye(M.shape[0]))
        except (np.linalg.LinAlgError, ValueError):
            continue
        if np.all(np.isfinite(P)):
            out.append((P + P.T) / 2 / float(np.max(np.abs(P))))
    if len(out) > 1:
        out.append(sum(out) / len(out))
    return out


def _best_checked(candidates: list[np.ndarray], mats: list[np.ndarray]) -> tuple[float, np.ndarray] | None:
    """The candidate with the smallest checked radius among those that prove contraction (rho^2 < 1 - slack)."""
    best = None
    for P in candidates:
        rho, slack = _check_network(P, mats)
        if rho**2 < 1 - slack and (best is None or rho < best[0]):
            best = (rho, P)
    return best


def _lmi_candidate(mats: list[np.ndarray], lower: float = 0.0) -> np.ndarray | None:
    """The common Lyapunov matrix of the M_l from the Stein LMI, bisected on its radius (None when infeasible at ALMOST_ONE).

    ``lower`` is a radius no common quadratic Lyapunov function can beat (the periodic
    lower bound of the joint spectral radius); each feasible solve lowers the bracket to
    its own matrix's checked radius.
    """
    program = stein_program(tuple(mats))
    try:
        if program.margin(ALMOST_ONE, what="network Lyapunov LMI") <= MARGIN_TOL:
            return None
        best = program.solution["P"]
        hi = min(ALMOST_ONE, _check_network(best, mats)[0])
        lo = min(max(lower, 0.0), hi)
        for _ in range(12):  # a coarse radius: the check reports the exact one of the matrix kept
            if hi - lo < 5e-3:
                break
            mid = (lo + hi) / 2
            if program.margin(mid, what="network Lyapunov LMI") > MARGIN_TOL:
                P = program.solution["P"]
                rho = _check_network(P, mats)[0]
                if rho < _check_network(best, mats)[0]:
                    best = P
                hi = min(mid, rho)
            else:
                lo = mid
        return (best + best.T) / 2
    except (SolverFailedError, np.linalg.LinAlgError, ValueError):
        return None


def _kron_candidates(switching: SwitchingNetwork, P: np.ndarray | None, taus: tuple[float, ...],
                     rates: tuple[float, ...] = (ALMOST_ONE,)) -> list[np.ndarray]:
    """Structured candidates ``S (x) P``: S a common Lyapunov matrix of the ``I - tau Lbar_l`` (order N - 1).

    For the Riccati gain ``K = s F`` with ``tau = s`` this is a proof by itself:
    ``M_l' (S (x) P) M_l <= S (x) (P - I) + [(I - s Lbar_l)' S (I - s Lbar_l) - (1 - gamma) S] (x) F'(I + B'PB)F``,
    so ``(I - s Lbar_l)' S (I - s Lbar_l) <= (1 - gamma) S`` for every l gives
    ``M_l' (S (x) P) M_l <= S (x) (P - I) <= (1 - 1/lambda_max(P)) S (x) P`` (the Riccati
    design passes ``rates = (sqrt(1 - gamma), ...)``); for other gains it is only a
    candidate.  Every candidate is checked from its matrices like any other.
    """
    if P is None:
        return []
    bars = [reduced_laplacian(g.laplacian.toarray()) for g in switching.graphs]
    m = bars[0].shape[0]
    if m > NETWORK_LMI_LIMIT:
        return []
    out = []
    for tau in taus:
        program = stein_program(tuple(np.eye(m) - tau * Lb for Lb in bars))
        for rate in rates:
            try:
                if program.margin(rate, what="reduced-Laplacian Lyapunov LMI") > MARGIN_TOL:
                    S = program.solution["P"]
                    out.append(np.kron((S + S.T) / 2, P))
                    break
            except (SolverFailedError, np.linalg.LinAlgError, ValueError):
                continue
    return out


def _product_certificate(mats: list[np.ndarray], candidates: list[np.ndarray],
                         max_length: int = 8) -> tuple[float, np.ndarray, int] | None:
    """``(rho, P, k)`` with ``||Pi||_P <= rho^k < 1`` for every product Pi of k of the M_l, or None.

    A joint-spectral-radius upper bound: the norm ``|||e||| = max_(j < k) max_Pi rho^-j ||Pi e||_P``
    (Pi over products of j factors, j = 0 the identity) satisfies
    ``|||M_l e||| = rho max_(1 <= j <= k) max_Pi rho^-j ||Pi e||_P <= rho max(|||e|||, ||e||_P) = rho |||e|||``,
    so it is a Lyapunov function contracting by rho per step under every signal.  The P
    of each candidate is tried with products of 2 .. ``max_length`` factors, within the
    periodic budget; norms come from the singular values of ``C' Pi C^-T`` (``P = C C'``)
    and carry the rounding slack of :func:`_check_network`.
    """
    s, m = len(mats), mats[0].shape[0]
    budget = max(s, min(PERIODIC_LIMIT, int(2e7 / m**3)))
    best = None
    for P in candidates:
        P = (P + P.T) / 2
        try:
            C = np.linalg.cholesky(P)
        except np.linalg.LinAlgError:
            continue
        ev = np.linalg.eigvalsh(P)
        slack = _CHECK_SLACK * m * np.finfo(float).eps * float(ev[-1] / ev[0])
        Cinv_T = np.linalg.inv(C).T
        scaled = [C.T @ M @ Cinv_T for M in mats]  # ||M||_P = ||C' M C^-T||_2
        layer = scaled
        for k in range(2, max_length + 1):
            if len(layer) * s > budget:
                break
            layer = [M @ Pk for Pk in layer for M in scaled]
            norms = np.linalg.norm(np.stack(layer), ord=2, axis=(1, 2))
            rho = float(np.max(norms)) ** (1.0 / k)
            if rho**2 < 1 - slack:
                if best is None or rho < best[0]:
                    best = (rho, P, k)
                break
    return best


def _periodic_bound(mats: list[np.ndarray]) -> tuple[float, tuple[int, ...]]:
    """``max rho(M_(l_p) ... M_(l_1))^(1/p)`` over all signals of length p = 1, 2, ... (at most PERIODIC_LIMIT products)."""
    s = len(mats)
    # Each product costs an eigenvalue solve of order m: keep the total near 2e7 m^-3 solves' worth.
    budget = max(s, min(PERIODIC_LIMIT, int(2e7 / mats[0].shape[0] ** 3)))
    best, witness = 0.0, (0,)
    layer = {(l,): M for l, M in enumerate(mats)}
    used, p = 0, 1
    while layer:
        keys = list(layer)
        rhos = spectral_radius(np.stack([layer[k] for k in keys])) ** (1.0 / p)
        k = int(np.argmax(rhos))
        if rhos[k] > best:
            best, witness = float(rhos[k]), keys[k]
        used += len(keys)
        if used + len(keys) * s > budget or s == 1:
            break
        layer = {key + (l,): mats[l] @ layer[key] for key in keys for l in range(s)}
        p += 1
    return best, witness


def _per_graph(A: np.ndarray, B: np.ndarray, K: np.ndarray, switching: SwitchingNetwork) -> tuple[float, ...]:
    return tuple(consensus_radius(A, B, K, spectrum(g)) for g in switching.graphs)


def _union_ends(switching: SwitchingNetwork) -> np.ndarray:
    """Every graph's certificate points (lambda_2, lambda_N, or region vertices with Im >= 0)."""
    pts = np.concatenate([np.asarray(certificate_points(g), dtype=complex) for g in switching.graphs])
    return pts.real.copy() if not switching.directed else pts


def _union_spectrum(switching: SwitchingNetwork) -> np.ndarray:
    pts = np.concatenate([np.asarray(spectrum(g), dtype=complex) for g in switching.graphs])
    return pts.real.copy() if not switching.directed else pts


def _finite(name: str, value) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise DpdesignInputError(explain(name, "a numeric matrix", type(value).__name__, f"Pass {name} as a 2-D array of numbers.")) from None
    if arr.ndim == 0 or not np.all(np.isfinite(arr)):
        raise DpdesignInputError(explain(name, "a finite 2-D matrix", "NaN, inf or a scalar", f"Pass {name} as a finite 2-D array."))
    return np.atleast_2d(arr)


def switching_consensus_certificate(A: np.ndarray, B: np.ndarray, K: np.ndarray, switching,
                                    lyapunov: np.ndarray | None = None) -> SwitchingConsensus:
    """Certify (or refuse) consensus of a given K under arbitrary switching among the graphs.

    Parameters
    ----------
    A, B : (n, n), (n, r) the pair K acts on; K : (r, n) gain.
    switching : a :class:`~dpdesign.model.switching.SwitchingNetwork` (or what
        :func:`~dpdesign.model.switching.as_switching_network` accepts).
    lyapunov : optional n x n P > 0 to try first: the common certificate for an
        undirected set, the factor of ``I (x) P`` / ``S (x) P`` candidates otherwise.

    Returns
    -------
    SwitchingConsensus
        ``proven`` with its proof, or the reason nothing was proven; the per-graph radii
        and the periodic lower bound either way.

    Raises
    ------
    DpdesignInputError
        Shapes that do not match, or a ``lyapunov`` that is not n x n.

    Examples
    --------
    >>> import networkx as nx
    >>> sw = as_switching_network([nx.path_graph(4), nx.cycle_graph(4)])
    >>> cert = switching_consensus_certificate(np.array([[1.0]]), np.array([[1.0]]), np.array([[0.4]]), sw)
    >>> cert.proven, cert.method, round(cert.radius, 6)   # |1 - 0.4 lambda| on [0.586, 4]
    (True, 'common-lyapunov', 0.765685)
    """
    switching = as_switching_network(switching)
    A, B, K = (_finite(name, M) for name, M in (("A", A), ("B", B), ("K", K)))
    n = A.shape[0]
    if A.ndim != 2 or A.shape != (n, n) or B.ndim != 2 or B.shape[0] != n or K.ndim != 2 or K.shape != (B.shape[1], n):
        raise DpdesignInputError(explain("(A, B, K)", "A n x n, B n x r, K r x n", f"shapes {A.shape}, {B.shape}, {K.shape}",
                                         "Pass the consensus pair and a gain of matching sizes."))
    P0 = None
    if lyapunov is not None:
        P0 = _finite("lyapunov", lyapunov)
        if P0.shape != (n, n):
            raise DpdesignInputError(explain("lyapunov", f"an {n} x {n} matrix", f"shape {P0.shape}", "Pass the n x n P of the consensus certificate."))
        P0 = (P0 + P0.T) / 2
    per = _per_graph(A, B, K, switching)
    m = (switching.N - 1) * n
    mats = _network_matrices(A, B, K, switching) if m <= NETWORK_CHECK_LIMIT else None
    exact = all(g.spectrum_exact for g in switching.graphs)  # a digraph's computed eigenvalues are not lower bounds
    if mats is not None:
        low, witness = _periodic_bound(mats)
    elif exact:  # one-graph signals: the per-graph radii over exact eigenvalues are lower bounds
        low, witness = max(per), (int(np.argmax(per)),)
    else:
        low, witness = float("nan"), ()
    base = dict(per_graph_radius=per, worst_graph_radius=float(max(per)), periodic_lower_bound=float(low),
                periodic_witness=tuple(int(i) for i in witness))
    if switching.directed:
        return _directed_certificate(A, switching, P0, mats, base)
    return _undirected_certificate(A, B, K, switching, P0, base)


def _undirected_certificate(A: np.ndarray, B: np.ndarray, K: np.ndarray, switching: SwitchingNetwork, P0: np.ndarray | None,
                            base: dict) -> SwitchingConsensus:
    """The common certificate over ``[min lambda_2, max lambda_N]`` (the proof in the module docstring)."""
    ends = (min(g.lambda_2 for g in switching.graphs), max(g.lambda_N for g in switching.graphs))
    found = []
    if P0 is not None and np.all(np.linalg.eigvalsh(P0) > 0):
        found.append((lyapunov_radius(A, B, K, P0, ends), P0))
    if not found or not found[0][0] < 1:
        P, cert = interval_certificate(A, B, K, ends)
        if P is not None:
            found.append((cert, P))
    # rounding in the generalised eigenvalues of the radius: demand a margin below 1, as the directed check does
    good = [(c, P) for c, P in found if np.isfinite(c) and c < ALMOST_ONE]
    if not good:
        return SwitchingConsensus(False, float("nan"), method="none", lyapunov=None, **base,
                                  proof=(f"not proven: no P with (A - lambda BK)' P (A - lambda BK) < P on "
                                         f"[{ends[0]:.4g}, {ends[1]:.4g}] (the union of the graphs' spectra) was found"
                                         + ("" if base["worst_graph_radius"] < 1 else
                                            f"; a graph is unstable on its own (radius {base['worst_graph_radius']:.4g})")))
    cert, P = min(good, key=lambda item: item[0])
    proof = (f"V(delta) = delta'(I (x) P) delta on the disagreement delta = (Pi (x) I) x decreases by rho_c^2 = {cert**2:.6g} "
             f"per step whichever graph is active: every graph's orthonormal eigenbasis block-diagonalises the step and "
             f"leaves I (x) P invariant, and (A - lambda BK)' P (A - lambda BK) <= rho_c^2 P on [{ends[0]:.6g}, {ends[1]:.6g}], "
             f"the hull of all {switching.count} graphs' spectra (checked at its ends; convex in lambda)")
    return SwitchingConsensus(True, float(cert), method="common-lyapunov", proof=proof, lyapunov=P, **base)


def _directed_certificate(A: np.ndarray, switching: SwitchingNetwork, P0: np.ndarray | None, mats: list[np.ndarray] | None,
                          base: dict) -> SwitchingConsensus:
    """A network-level common quadratic Lyapunov function of the reduced disagreement dynamics, checked."""
    n = A.shape[0]
    m = (switching.N - 1) * n
    if mats is None:
        return SwitchingConsensus(False, float("nan"), method="none", lyapunov=None, **base,
                                  proof=(f"not proven: some graph is directed, and per-eigenvalue stability does not survive "
                                         f"switching; the network-level certificate needs (N-1) n = {m} <= "
                                         f"{NETWORK_CHECK_LIMIT} to be formed and checked"))
    if base["worst_graph_radius"] >= 1:
        return SwitchingConsensus(False, float("nan"), method="none", lyapunov=None, **base,
                                  proof=f"not proven: a graph is unstable on its own (radius {base['worst_graph_radius']:.4g})")
    candidates = [np.kron(np.eye(switching.N - 1), np.eye(n) if P0 is None else P0), *_stein_candidates(mats)]
    if P0 is not None:
        candidates += _kron_candidates(switching, P0, _taus(switching))
    low = base["periodic_lower_bound"]
    best = _best_checked(candidates, mats)
    # The Stein LMI costs seconds to minutes from (N-1) n ~ 25 on: run it when the structured
    # candidates prove nothing, or when the network is small and they are loose.
    loose = best is None or not np.isfinite(low) or best[0] > LMI_LOOSENESS * low
    if m <= NETWORK_LMI_LIMIT and (best is None or (m <= NETWORK_LMI_TIGHTEN and loose)):
        lmi = _lmi_candidate(mats, low if np.isfinite(low) else 0.0)
        if lmi is not None:
            candidates.append(lmi)
            best = _best_checked(candidates, mats)
    if best is None and not low >= 1:  # a periodic witness >= 1 rules out every certificate
        products = _product_certificate(mats, candidates)
        if products is not None:
            rho, P, k = products
            proof = (f"every product of {k} steps has ||M_(l_k) ... M_(l_1)||_P <= rho^{k} with rho = {rho:.6g} in the norm "
                     f"||e||_P = sqrt(e' P_net e) of the reduced disagreement e = (Q (x) I) x, so the norm "
                     f"|||e||| = max over products Pi of j < {k} steps of rho^-j ||Pi e||_P contracts by rho at every step "
                     f"under every graph (|||M_l e||| <= rho max(|||e|||, rho^-{k} ||Pi_{k} e||_P) <= rho |||e|||); "
                     f"checked from a Cholesky factor of P_net and singular values of all {len(mats)}^{k} products")
            return SwitchingConsensus(True, float(rho), method="network-products", proof=proof, lyapunov=P, **base)
    if best is None:
        why = (f"a periodic signal ({', '.join(map(str, base['periodic_witness']))}) has rho^(1/p) = {low:.4g} >= 1: "
               f"switching defeats consensus although every graph is stable on its own"
               if np.isfinite(low) and low >= 1 else
               (f"no common quadratic Lyapunov function of the (N-1) n = {m} disagreement dynamics was found, "
                f"nor a norm in which every product of a few steps contracts ({len(candidates)} candidates checked{'' if m <= NETWORK_LMI_LIMIT else f'; the network LMI needs (N-1) n <= {NETWORK_LMI_LIMIT}'})"))
        return SwitchingConsensus(False, float("nan"), method="none", lyapunov=None, **base, proof="not proven: " + why)
    rho, P = best
    proof = (f"V(e) = e' P_net e on the reduced disagreement e = (Q (x) I) x (e_i = x_i - x_N) decreases by rho^2 = {rho**2:.6g} "
             f"per step under every graph: M_l' P_net M_l <= rho^2 P_net for M_l = I (x) A - Lbar_l (x) BK, l = 1..{switching.count}, "
             f"checked by a Cholesky factorisation of P_net and its generalised eigenvalues")
    return SwitchingConsensus(True, float(rho), method="network-lyapunov", proof=proof, lyapunov=P, **base)


def _taus(switching: SwitchingNetwork) -> tuple[float, ...]:
    """Couplings tried for ``S (x) P`` candidates: around the inverse of the union's typical modulus."""
    pts = _union_ends(switching)
    mid = float(np.mean(np.abs(pts)))
    return (1.0 / mid, 0.5 / mid)


def switching_consensus_gain(A: np.ndarray, B: np.ndarray, switching, *, method: str = "auto") -> ConsensusGain:
    """A consensus gain for arbitrary switching among the graphs, with its switching certificate.

    One Lyapunov matrix serves ``A - lambda BK`` over the union of all graphs' spectra
    (one LMI with every graph's certificate points, or one Riccati coupling s for the
    union); then :func:`switching_consensus_certificate` decides ``proven``: for an
    undirected set the common certificate is the proof (see the module docstring); when
    some graph is directed a network-level Lyapunov function must be found too.

    Parameters
    ----------
    A, B : the consensus pair.
    switching : a SwitchingNetwork (or a list of graphs).
    method : "riccati", "lmi" or "auto" (both; the proven one with the smaller
        certified radius, then the smaller worst per-graph radius).

    Returns
    -------
    ConsensusGain
        ``radius`` the worst per-graph radius, ``certified_radius`` the switching
        certificate's per-step contraction (nan when not proven), ``proven`` consensus
        under every switching signal, ``switching`` the full certificate, ``lyapunov``
        the common n x n P over the union.

    Raises
    ------
    NotConsensusableError
        No gain serves the union of the spectra (the message says why).
    DpdesignInputError
        Unknown method.

    Examples
    --------
    >>> import networkx as nx
    >>> sw = as_switching_network([nx.path_graph(5), nx.star_graph(4)])
    >>> gain = switching_consensus_gain(np.array([[1.1]]), np.array([[1.0]]), sw)
    >>> gain.proven, gain.switching.method
    (True, 'common-lyapunov')
    """
    switching = as_switching_network(switching)
    A, B = _finite("A", A), _finite("B", B)
    if method not in ("riccati", "lmi", "auto"):
        raise DpdesignInputError(explain("method", "'riccati', 'lmi' or 'auto'", repr(method), "Pick one of them."))
    designs = {"riccati": (_switching_riccati,), "lmi": (_switching_lmi,), "auto": (_switching_riccati, _switching_lmi)}[method]

    def key(g: ConsensusGain) -> tuple:
        return (not g.proven, g.certified_radius if g.proven else np.inf, g.radius)

    return best_design([partial(design, A, B, switching) for design in designs], key=key)


def _finish(A, B, switching, K, P, method, **riccati) -> ConsensusGain:
    cert = switching_consensus_certificate(A, B, K, switching, lyapunov=P)
    if switching.directed and not cert.proven and "s" in riccati:
        cert = _riccati_network(A, B, K, switching, P, riccati, cert)
    rad = cert.worst_graph_radius
    return ConsensusGain(K, method, rad, P, cert.radius if cert.proven else float("nan"), cert.proven,
                         riccati.get("gamma"), riccati.get("s"), riccati.get("s_interval"), switching=cert)


def _riccati_network(A, B, K, switching, P, riccati, cert) -> SwitchingConsensus:
    """Try ``S (x) P`` with S from ``(I - s Lbar_l)' S (I - s Lbar_l) <= (1 - gamma) S`` (see :func:`_kron_candidates`)."""
    mats = _network_matrices(A, B, K, switching) if (switching.N - 1) * A.shape[0] <= NETWORK_CHECK_LIMIT else None
    if mats is None:
        return cert
    best = None
    rates = (float(np.sqrt(max(1.0 - riccati["gamma"], 0.0))), ALMOST_ONE)
    for Pn in _kron_candidates(switching, P, (riccati["s"],), rates):
        rho, slack = _check_network(Pn, mats)
        if rho**2 < 1 - slack and (best is None or rho < best[0]):
            best = (rho, Pn)
    if best is None:
        return cert
    rho, Pn = best
    proof = (f"V(e) = e'(S (x) P) e on the reduced disagreement e = (Q (x) I) x decreases by rho^2 = {rho**2:.6g} per step "
             f"under every graph (S a common Lyapunov matrix of the I - s Lbar_l, P the Riccati solution; checked from the matrices)")
    return replace(cert, proven=True, radius=float(rho), method="network-lyapunov", proof=proof, lyapunov=Pn)


def _switching_riccati(A: np.ndarray, B: np.ndarray, switching: SwitchingNetwork) -> ConsensusGain:
    """One coupling s for the union of the graphs' certificate points (the Riccati proof holds pointwise)."""
    crit = critical_gamma(A, B)
    points = _union_ends(switching)
    top = points_threshold(points)[0]
    if crit >= top:
        raise no_coupling(crit, points, "union of the graphs' regions")
    best = riccati_search(A, B, crit, _union_spectrum(switching), top, lambda g: riccati_interval(g, points))
    if best is None:
        raise no_coupling(crit, points, "union of the graphs' regions")
    rad, gamma, s, interval, P, F = best
    return _finish(A, B, switching, s * F, P, "riccati", gamma=gamma, s=s, s_interval=interval)


def _switching_lmi(A: np.ndarray, B: np.ndarray, switching: SwitchingNetwork) -> ConsensusGain:
    """One common-Lyapunov LMI with every graph's certificate points."""
    points = _union_ends(switching)

    def infeasible() -> NotConsensusableError:
        widest = points[int(np.argmax(np.abs(np.angle(points))))]
        return NotConsensusableError(explain(
            "(A, B, switching)", "a common Lyapunov matrix for A - lambda B K at every graph's certificate points",
            f"an infeasible LMI ({len(points)} points, min Re = {points.real.min():.4g}, max |lambda| = {np.abs(points).max():.4g}, "
            f"widest |arg lambda| = {angle_degrees(widest):.3g} deg; max |eig A| = {spectral_radius(A):.4g})",
            "The union of the spectra is too wide for one K: drop the graph with the smallest lambda_2 (or the widest "
            "angle), add edges to it, or use more inputs."))

    K, P, _ = lmi_search(A, B, points, _union_spectrum(switching), (), infeasible)
    return _finish(A, B, switching, K, P, "lmi")
