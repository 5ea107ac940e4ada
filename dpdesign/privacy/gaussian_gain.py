"""A Gaussian bound that does not degrade as ``r = alpha / g -> 1``: an l2-gain (storage-function) certificate.

The vertex bound of :mod:`dpdesign.privacy.gaussian` closes its recursion with
``mu* <= (W_J + tail) / (1 - r^J)``: every later block of J inputs is added in norm, as if
it aligned with all the earlier ones, and the factor ``1 / (1 - r^J)`` grows without limit
as the secret fades slowly (r near 1).  This module bounds the same mu by energy instead.

**The scaled response as a linear system.**  Notation of :mod:`dpdesign.privacy.gaussian`
(m = c = 1, ``dy(s) = alpha^s v(s)``, ``||v(s)||_1 <= 1``), and ``u(k) = g^-k dy(k) = r^k
v(k)``.  The difference dynamics ``x(k+1) = F x(k) + G dy(k) + E dy(k+1)`` in the state
``xi(k) = g^-k (x(k) - E dy(k))`` read

    ``xi(k+1) = As xi(k) + Bs u(k)``,   ``z(k) = Cs xi(k) + Ds u(k)``,

``As = F / g``, ``Bs = (G + F E) / g``, ``Cs = [I; 0]``, ``Ds = [E; I]`` (the second block
row, the released output, only for the reduced observer), and ``mu^2 = sum_k ||z(k)||_2^2``.
An all-interior pair starts at ``xi(0) = 0``; a pair whose first output is the one at step 0
(the estimate starts equal, ``x(0) = 0``) starts at ``xi(0) = -E u(0)``.

**The dissipation lemma.**  If ``P >= 0`` and ``gamma > 0`` satisfy the bounded-real matrix
inequality

    ``M(P, gamma) = [[As'P As - P + Cs'Cs, As'P Bs + Cs'Ds], [Bs'P As + Ds'Cs, Bs'P Bs + Ds'Ds - gamma^2 I]] <= 0``,

then along every input ``V(xi) = xi' P xi`` obeys ``V(xi(k+1)) - V(xi(k)) + ||z(k)||^2 <=
gamma^2 ||u(k)||^2`` (the quadratic form of M at ``[xi(k); u(k)]``), so for every t and N

    ``sum_{t <= k < N} ||z(k)||^2 <= V(xi(t)) + gamma^2 sum_{t <= k < N} ||u(k)||^2``   (V >= 0 dropped at N).

gamma is then at least the H-infinity norm of the map u -> z (the l2 gain), and for every
gamma above that norm the bounded-real Riccati equation has a stabilising solution P with
``M <= 0`` (discrete bounded-real lemma).  :func:`l2_certificate` computes P from that
Riccati equation (with ``Cs'Cs + epsilon I`` for a strict margin) and **verifies** ``M <= 0``
and ``P >= 0`` itself, with a rounding margin; a gamma whose check fails is not used.

**Proposition (soundness).**  With a certificate (P, gamma), ``P = Lp Lp'``, and any J >= 0,
let ``Omega_J`` be the largest, over vertex sequences ``v(s) = +-e_j`` (s < J), of
``sqrt(sum_{k<J} ||z(k)||^2 + ||Lp' xi(J)||^2)`` for the response of the head (the first J
inputs, the rest zero), and ``Omega_J^first`` the same from ``xi(0) = -E u(0)``.  Then every
all-interior pair has

    ``mu^2 <= Omega_J^2 + gamma^2 r^(2J) / (1 - r^2)``,

and every adjacent pair the same with ``Omega_J^first`` (for J = 0: ``Omega_0^first`` is
``max_j ||Lp' E e_j||``, the storage of the initial state).

*Proof.*  Split the sum at J.  The steps k < J and the state ``xi(J)`` depend on the head
inputs only (``z(k)`` reads ``u(0..k)``).  By the lemma from t = J, ``sum_{k >= J} ||z(k)||^2
<= V(xi(J)) + gamma^2 sum_{k >= J} ||u(k)||^2``, and ``||u(k)||_2 <= ||u(k)||_1 <= r^k`` gives
``sum_{k >= J} ||u(k)||^2 <= r^(2J) / (1 - r^2)``.  The rest, ``sum_{k<J} ||z(k)||^2 +
V(xi(J))``, is a convex quadratic form of the head inputs on a product of l1 balls, so it is
largest at a vertex sequence, where it is at most ``Omega_J^2``.  QED.

**The l1 ball.**  ``gamma^2 I`` may be replaced by any supply matrix ``S >= 0`` with
``M_S(P) <= 0`` (S in place of ``gamma^2 I``): the lemma then reads ``... + sum u(k)' S
u(k)``, and ``u' S u``, convex, is largest on the ball ``||u||_1 <= rho`` at a vertex, where
it is ``rho^2 S_jj``; so ``gamma^2`` in the proposition becomes ``max_j S_jj``, never more
than ``lambda_max(S)``.  For the verified P the least S is the Schur complement ``S* = Z0 -
Y' X^-1 Y`` of ``M_0(P) = [[X, Y], [Y', Z0]]`` (``X < 0``); :func:`_supply_weight` raises it
by a hair, checks ``S >= 0`` and ``M_S(P) <= 0`` again, and uses its largest diagonal entry
(else ``gamma^2``).  With two or more outputs this is what the l2 gain misses: its worst
input mixes the outputs, which the l1 ball does not allow at full strength.

**Proposition (blocks).**  With a certificate P as above, J >= 0, N >= 1, and a verified
block supply ``S >= 0`` with ``M_S(P) <= 0`` for the system lifted to N steps
(:mod:`dpdesign.privacy.gaussian_block`), let ``sigma_N`` bound the largest ``w' D S D w``
over vertex blocks w of N steps, ``D = diag(r^i)`` (i < N, each repeated q times).  Then
every all-interior pair has

    ``mu^2 <= Omega_J^2 + r^(2J) sigma_N / (1 - r^(2N))``,

and every adjacent pair the same with ``Omega_J^first``.

*Proof.*  Split the sum at J as before, and the steps from J on into blocks ``b = 0, 1, ...``
of N steps starting at ``t_b = J + b N``.  The lifted system is N steps of the scaled
response, so the lemma applied to it block by block gives ``sum_{t_b <= k < t_(b+1)}
||z(k)||^2 <= V(xi(t_b)) - V(xi(t_(b+1))) + U_b' S U_b``; summed over the first B blocks the
storage telescopes to ``V(xi(J)) - V(xi(t_B)) <= V(xi(J))``, and the partial sums of the
nonnegative ``||z(k)||^2`` are bounded, so the limit B -> inf holds too.  In block b,
``u(t_b + i) = r^(t_b + i) v(t_b + i)``, so ``U_b' S U_b = r^(2 t_b) w_b' D S D w_b`` with
``w_b`` the block of v's on a product of l1 balls, where the convex ``w' D S D w`` is at most
its largest value at a vertex block, ``sigma_N``; and ``sum_b r^(2 t_b) = r^(2J) / (1 -
r^(2N))``.  The head ``sum_{k<J} ||z(k)||^2 + V(xi(J))`` is at most ``Omega_J^2`` as before.
QED.

The single-step tail is the case N = 1 (``sigma_1 = max_j S_jj``), and N steps of the
single-step supply are one feasible block supply, so the least block supply (the Schur
complement of the lifted matrix) never gives more than ``weight sum_{i<N} r^(2i)`` per block
(up to the hair it is raised by): the block tail refines the single-step one.  It keeps what
the single-step tail loses: inside a block the inputs are vertex sequences, which cannot
concentrate their energy at one frequency as the l2 gain's worst input does.  Blocks of 8
to 48 steps (divided by q) are tried, longer ones until a search runs out of nodes; each
certificate's tail is the least of its single-step and block tails.

Nothing is added in norm: the head and the rest meet in one sum of squares, and the only
loss is the l2 gain's (the worst input of the rest is at most as strong as a pure frequency)
and ``||.||_2 <= ||.||_1`` on the inputs.  At J = 0 the bound is ``||T||_Hinf m sqrt(sum_s
r^(2s)) / c`` plus the step-0 storage of the reduced observer.

How tight (``benchmarks/bench_gaussian_tightness.py``, against a best-response adversary over
thousands of steps, :mod:`dpdesign.analysis.pairs.gaussian_ascent`, and every periodic vertex
pattern): on the benchmark class the least of this and the vertex bound is within 0.5% of a
real pair at ``alpha / g <= 0.9`` and within 4% (median 0.3%) at 0.95 to 0.99; with the
single-step tail alone it was down to 0.89 of it at 0.98 and 0.86 at 0.99 (the vertex bound
alone: 0.24).  What remains is the block's boundary (the lifted supply lets each block start
from its worst state) and, where a search runs out of nodes, its open bound.

``Omega_J`` is found by the branch and bound of :mod:`dpdesign.privacy.gaussian` on the Gram
matrix of the head responses ``a_{s,j}`` (``z(0..J-1)`` and ``Lp' xi(J)`` of ``v(s) = e_j``).
Its free-steps bound ``rest[k]`` (the largest norm of k free inputs, delayed by ``d + 1`` and
scaled by ``r^(d+1)``) is the k-step problem of its own, ``Omega_k`` on k steps with the
storage at k (time invariance), and never more than ``gamma sqrt((1 - r^(2k)) / (1 - r^2))``
(the lemma from a zero state).  ``Omega_k`` on k steps bounds the k inputs measured over
J > k steps because the free steps between k and J cost at most ``V(xi(k)) - V(xi(J))``
(the lemma with u = 0), which is also why ``Omega_k <= Omega_a + r^a Omega_(k-a)``.

References
----------
K. Zhou, J. C. Doyle and K. Glover, *Robust and Optimal Control*, Prentice Hall 1996, ch. 21 (the discrete bounded-real lemma).
Zong et al., proofs of Theorems 3 (differential privacy, full order) and 8 (differential privacy, reduced order).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from dpdesign.privacy.gaussian_block import block_energy, least_supply, lifted_system
from dpdesign.privacy.gram_search import branch_and_bound

__all__ = ["GainBound", "L2Certificate", "block_supply", "gain_bound", "l2_certificate", "scaled_system"]

#: Frequencies of the grid that estimates the H-infinity norm (the estimate is only a starting point).
_GRID = 1024
#: Factors above the grid's peak tried for gamma, in order, until _KEEP are certified (the smallest gamma nearly
#: always gives the least bound: within 0.1% on the benchmark's cases; a larger one only if the smaller fail).
_FACTORS = (1.0 + 1e-4, 1.0 + 1e-3, 1.01, 1.05, 1.2, 1.5, 2.0, 4.0, 16.0)
_KEEP = 2
#: Mixing of the supply along the worst input's sign pattern tried with two or more outputs, and bisection steps on t.
_RHOS = (0.3, 0.6, 0.85)
_BISECT = 10
#: Margins tau W added to the Riccati solution (relative to ||P|| / ||W||), smallest first, and the check's rounding margin.
_TAUS = (1e-9, 1e-7, 1e-5, 1e-3, 1e-1)
_EPS_CHECK = 1e-11
#: Strict margins epsilon of the Riccati equation (relative to ||Cs||^2 + ||Ds||^2), smallest first.  Its matrix
#: inequality then holds with about ``-epsilon / (1 + ||K||^2)`` (K the Riccati feedback), which must clear the check's
#: margin (``_EPS_CHECK`` times ``||As||^2 ||P|| ||Bs||^2``): with large ||As||, ||Bs|| the smallest epsilon does not,
#: and every certificate near the peak gain failed (a bound 9x above the worst pair at r = 0.998).
_EPS_RICCATI = (1e-7, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1)
#: Head steps searched exactly, at most, and the node budget of one search.
_J_MAX = 16
_NODES = 40_000
#: Block lengths of the tail (for one output; divided by the outputs' count), the node budget of one block search
#: (longer blocks are not tried once a search runs out of nodes), and the tail share below which blocks are skipped.
_BLOCKS = (8, 12, 16, 24, 32, 48)
_BLOCK_NODES = 30_000
_BLOCK_SHARE = 1e-4


def scaled_system(F: np.ndarray, G: np.ndarray, E: np.ndarray, g: float, released: bool) -> tuple[np.ndarray, ...]:
    """(As, Bs, Cs, Ds) of the scaled response (module docstring) of one degree at decay g."""
    n, q = G.shape
    As, Bs = F / g, (G + F @ E) / g
    Cs, Ds = np.eye(n), E.copy()
    if released:
        Cs = np.vstack([Cs, np.zeros((q, n))])
        Ds = np.vstack([Ds, np.eye(q)])
    return As, Bs, Cs, Ds


@dataclass(frozen=True)
class L2Certificate:
    """A verified storage function: ``M(P, gamma) <= 0`` and ``P = Lp Lp' >= 0`` (module lemma).

    ``weight`` (at most ``gamma^2``) is the largest diagonal entry of a verified supply matrix
    ``S >= 0`` with ``M_S(P) <= 0`` (``S`` in place of ``gamma^2 I``, module note on the l1
    ball); the bounds multiply the inputs' energy by it.
    """

    gamma: float
    Lp: np.ndarray
    weight: float

    @property
    def P(self) -> np.ndarray:
        return self.Lp @ self.Lp.T


def _peak_gain(As, Bs, Cs, Ds) -> float:
    """The largest singular value of ``Cs (zI - As)^-1 Bs + Ds`` on a grid of the unit circle (a lower bound on the l2 gain)."""
    w = np.linspace(0.0, np.pi, _GRID)
    n = As.shape[0]
    z = np.exp(1j * w)[:, None, None]
    resolvent = np.linalg.solve(z * np.eye(n)[None] - As[None], np.broadcast_to(Bs, (w.size,) + Bs.shape).astype(complex))
    T = Cs[None] @ resolvent + Ds[None]
    return float(np.max(np.linalg.svd(T, compute_uv=False)))


def _dissipation_matrix(As, Bs, Cs, Ds, P, supply) -> np.ndarray:
    """``M_S(P)``: the bounded-real matrix with the supply ``S`` (a q x q matrix, or gamma for ``gamma^2 I``)."""
    q = Bs.shape[1]
    S = np.asarray(supply, dtype=float)
    S = S**2 * np.eye(q) if S.ndim == 0 else S
    top = np.hstack([As.T @ P @ As - P + Cs.T @ Cs, As.T @ P @ Bs + Cs.T @ Ds])
    bottom = np.hstack([Bs.T @ P @ As + Ds.T @ Cs, Bs.T @ P @ Bs + Ds.T @ Ds - S])
    M = np.vstack([top, bottom])
    return (M + M.T) / 2.0


def _margin(As, Bs, Cs, Ds, P, gamma) -> float:
    """The rounding margin of the check: ``_EPS_CHECK`` times the size of the terms of ``M(P, gamma)``."""
    size = (np.linalg.norm(As, 2) + 1.0) ** 2 * np.linalg.norm(P, 2) * (1.0 + np.linalg.norm(Bs, 2)) ** 2
    size += (np.linalg.norm(Cs, 2) + np.linalg.norm(Ds, 2)) ** 2 + gamma**2
    return _EPS_CHECK * float(size)


def _holds(As, Bs, Cs, Ds, P, supply, gamma) -> bool:
    """Whether ``M_S(P) <= 0`` holds with a rounding margin."""
    M = _dissipation_matrix(As, Bs, Cs, Ds, P, supply)
    return bool(np.max(np.linalg.eigvalsh(M)) <= -_margin(As, Bs, Cs, Ds, P, gamma))


def _supply_weight(As, Bs, Cs, Ds, P, gamma) -> float:
    """The largest diagonal entry of the least supply S for P (its Schur complement, raised by a hair), if verified; else gamma^2."""
    n = As.shape[0]
    M0 = _dissipation_matrix(As, Bs, Cs, Ds, P, np.zeros((Bs.shape[1],) * 2))
    X, Y, Z0 = M0[:n, :n], M0[:n, n:], M0[n:, n:]
    if not np.max(np.linalg.eigvalsh(X)) < 0.0:
        return gamma**2
    S = Z0 - Y.T @ np.linalg.solve(X, Y)
    S = (S + S.T) / 2.0
    S += 1e-7 * max(float(np.max(np.diag(S))), 1e-300) * np.eye(S.shape[0])
    if np.min(np.linalg.eigvalsh(S)) < 0.0 or not _holds(As, Bs, Cs, Ds, P, S, gamma):
        return gamma**2
    return float(min(gamma**2, np.max(np.diag(S))))


def _verified(As, Bs, Cs, Ds, P, gamma) -> L2Certificate | None:
    """The certificate of (P, gamma) if ``M(P, gamma) <= 0`` holds with a rounding margin, else None."""
    w, V = np.linalg.eigh((P + P.T) / 2.0)
    if not np.all(np.isfinite(w)):
        return None
    Lp = V * np.sqrt(np.maximum(w, 0.0))
    Pc = Lp @ Lp.T  # the P that is used: PSD by construction
    if not _holds(As, Bs, Cs, Ds, Pc, gamma, gamma):
        return None
    return L2Certificate(float(gamma), Lp, _supply_weight(As, Bs, Cs, Ds, Pc, gamma))


def l2_certificate(As, Bs, Cs, Ds) -> list[L2Certificate]:
    """Verified certificates (P, gamma) of the scaled response, gamma from just above the grid's peak gain upwards.

    A small gamma has a large storage P and a large gamma a small one: the bound uses the
    best of them.  P is the bounded-real Riccati solution with ``Cs'Cs + epsilon I`` (a strict
    margin: the least epsilon of ``_EPS_RICCATI`` whose solution passes the check), or, where
    the solver's rounding defeats every margin, the solution plus ``tau W``,
    ``W = As' W As + I`` (a Stein equation, As stable), which adds ``-tau I`` to the top-left
    block of M, at the smallest tau that passes the check.  Every candidate is verified;
    empty if none passes (the bound is then not used).
    """
    peak = _peak_gain(As, Bs, Cs, Ds)
    if not (np.isfinite(peak) and peak > 0.0):
        return []
    q = Bs.shape[1]
    W = scipy.linalg.solve_discrete_lyapunov(As.T, np.eye(As.shape[0]))
    unit = (np.linalg.norm(Cs, 2) ** 2 + np.linalg.norm(Ds, 2) ** 2) * np.eye(As.shape[0])
    margins = [eps * unit for eps in _EPS_RICCATI]
    out = []
    for factor in _FACTORS:
        gamma = peak * factor
        cert = next((c for c in (_verified(As, Bs, Cs, Ds, P, gamma) for P in _strict_solutions(As, Bs, Cs, Ds, gamma, margins))
                     if c is not None), None)
        if cert is None:
            plain = _riccati(As, Bs, Cs, Ds, gamma, 0.0)
            base = plain if plain is not None else np.zeros_like(As)
            scale = max(np.linalg.norm(base, 2), 1.0) / np.linalg.norm(W, 2)
            cert = next((c for c in (_verified(As, Bs, Cs, Ds, base + tau * scale * W, gamma) for tau in _TAUS)
                         if c is not None), None)
        if cert is not None:
            out.append(cert)
            if len(out) == _KEEP:
                break
    if q > 1 and out:
        mixed = _mixed_supply(As, Bs, Cs, Ds, margins, out[0].gamma)
        if mixed is not None:
            out.append(mixed)
    return out


def _strict_solutions(As, Bs, Cs, Ds, supply, margins) -> Iterator[np.ndarray]:
    """The Riccati solutions at ``supply`` (gamma or a matrix) with ``Cs'Cs + epsilon I``, each strict margin in turn (lazily)."""
    for extra in margins:
        P = _riccati(As, Bs, Cs, Ds, supply, extra)
        if P is not None:
            yield P


def _mixed_supply(As, Bs, Cs, Ds, margins, gamma: float) -> L2Certificate | None:
    """A supply ``S = t (I + rho (s s' - I))`` (diagonal t, more supply along the worst input's sign pattern s), verified.

    s is the sign pattern of the worst input direction at the grid's peak; for each rho the
    least t whose Riccati solution passes the check is bisected (``t = gamma^2 / (1 - rho)``
    makes ``S >= gamma^2 I``, feasible).  Returns the certificate of least t, or None.
    """
    q = Bs.shape[1]
    w = np.linspace(0.0, np.pi, _GRID)
    n = As.shape[0]
    T = Cs[None] @ np.linalg.solve(np.exp(1j * w)[:, None, None] * np.eye(n)[None] - As[None],
                                   np.broadcast_to(Bs, (w.size,) + Bs.shape).astype(complex)) + Ds[None]
    top = int(np.argmax(np.linalg.svd(T, compute_uv=False)[:, 0]))
    v = np.linalg.svd(T[top])[2][0].conj()
    sign = np.where(np.real(v * np.conj(v[int(np.argmax(np.abs(v)))])) >= 0, 1.0, -1.0)
    pattern = np.outer(sign, sign) - np.eye(q)
    best = None
    for rho in _RHOS:
        lo, hi = gamma**2 / (1.0 + rho * (q - 1)), gamma**2 / (1.0 - rho) * (1.0 + 1e-6)
        found = None
        for _ in range(_BISECT):
            t = 0.5 * (lo + hi) if found is not None or _ > 0 else hi
            S = t * (np.eye(q) + rho * pattern)
            cert = next((c for c in (_verified_supply(As, Bs, Cs, Ds, P, S) for P in _strict_solutions(As, Bs, Cs, Ds, S, margins))
                         if c is not None), None)
            if cert is not None:
                found, hi = cert, t
            else:
                lo = t
        if found is not None and (best is None or found.weight < best.weight):
            best = found
    return best


def _verified_supply(As, Bs, Cs, Ds, P, S) -> L2Certificate | None:
    """The certificate of (P, S) if ``S >= 0`` and ``M_S(P) <= 0`` hold with a rounding margin (weight: max diag S)."""
    w, V = np.linalg.eigh((P + P.T) / 2.0)
    if not (np.all(np.isfinite(w)) and np.min(np.linalg.eigvalsh(S)) >= 0.0):
        return None
    Lp = V * np.sqrt(np.maximum(w, 0.0))
    gamma = float(np.sqrt(np.max(np.linalg.eigvalsh(S))))
    if not _holds(As, Bs, Cs, Ds, Lp @ Lp.T, S, gamma):
        return None
    return L2Certificate(gamma, Lp, float(np.max(np.diag(S))))


def _riccati(As, Bs, Cs, Ds, gamma, extra) -> np.ndarray | None:
    """The bounded-real Riccati solution at gamma (or a supply matrix) with ``Cs'Cs + extra``, or None where the solver fails."""
    q = Bs.shape[1]
    S = np.asarray(gamma, dtype=float)
    S = S**2 * np.eye(q) if S.ndim == 0 else S
    try:
        with np.errstate(all="ignore"):
            P = scipy.linalg.solve_discrete_are(As, Bs, Cs.T @ Cs + extra, Ds.T @ Ds - S, s=Cs.T @ Ds)
    except (np.linalg.LinAlgError, ValueError):
        return None
    return P if np.all(np.isfinite(P)) else None


@dataclass(frozen=True)
class GainBound:
    """The l2-gain bound of one (degree, g) at c = 1 (times m): ``value`` (any pair), ``interior`` (all-interior pairs)."""

    value: float
    interior: float
    gamma: float
    J: int
    exact: bool


def _head_vectors(As, Bs, Cs, Ds, Lp, E, J: int, r: float, first: bool) -> np.ndarray:
    """(J q, J p + n) responses ``a_{s,j}``: ``z(0..J-1)`` and ``Lp' xi(J)`` of ``v(s) = e_j`` (``u(s) = r^s e_j``)."""
    n, q = Bs.shape
    p = Cs.shape[0]
    out = np.zeros((J, q, J * p + Lp.shape[1]))
    for s in range(J):
        xi = np.zeros((n, q))
        if s == 0 and first:
            xi = -E.copy()
        u = np.eye(q)
        for k in range(J):
            zk = Cs @ xi + (Ds @ u if k == s else 0.0)
            out[s, :, k * p : (k + 1) * p] = zk.T * r**s
            xi = As @ xi + (Bs @ u if k == s else 0.0)
        out[s, :, J * p :] = (Lp.T @ xi).T * r**s
    return out.reshape(J * q, -1)


def _omega(cert: L2Certificate, system, E, J: int, r: float, first: bool, rest: np.ndarray) -> tuple[float, bool]:
    """``Omega_J`` (or ``Omega_J^first``) by branch and bound; ``rest[k]`` bounds k free inputs (module docstring)."""
    q = system[1].shape[1]
    if J == 0:
        if not first:
            return 0.0, True
        return float(np.max(np.linalg.norm(cert.Lp.T @ E, axis=0))), True
    vecs = _head_vectors(*system, cert.Lp, E, J, r, first)
    upper, _, _, _, exact = branch_and_bound(vecs @ vecs.T, J, q, rest, r, budget=_NODES)
    return float(upper), exact


def _doll_sizes(J: int) -> list[int]:
    return sorted({1, 2, max(1, J // 4), max(1, J // 2), J} - {0})


def block_supply(system: tuple[np.ndarray, ...], P: np.ndarray, N: int) -> np.ndarray | None:
    """A verified block supply of P for N steps: ``S >= 0`` with ``M_S(P) <= 0`` for the lifted system (or None).

    The least supply (:func:`~dpdesign.privacy.gaussian_block.least_supply`) of ``M_0(P) +
    2 m I``, m the check's rounding margin (so that ``M_S(P) <= -2 m I`` before rounding:
    the Schur complement of ``M_0(P)`` itself makes M singular, which no check can tell
    from indefinite), raised by a hair, then checked as every certificate is (:func:`_holds`).
    """
    lifted = lifted_system(*system, N)
    n, q = system[1].shape
    M0 = _dissipation_matrix(*lifted, P, np.zeros((N * q, N * q)))
    S0 = least_supply(M0, n)
    if S0 is None:
        return None
    guess = 2.0 * np.sqrt(max(float(np.max(np.linalg.eigvalsh(S0))), 0.0)) + 1.0  # a gamma above the final one
    S = least_supply(M0 + 2.0 * _margin(*lifted, P, guess) * np.eye(M0.shape[0]), n)
    if S is None:
        return None
    S = S + 1e-9 * max(float(np.max(np.diag(S))), 1e-300) * np.eye(N * q)
    top = float(np.max(np.linalg.eigvalsh(S)))
    if np.min(np.linalg.eigvalsh(S)) < 0.0 or not _holds(*lifted, P, S, np.sqrt(top)):
        return None
    return S


def _tail(cert: L2Certificate, system: tuple[np.ndarray, ...], r: float, J: int, head: float, *, blocks: bool) -> float:
    """The least tail ``sum_{k >= J} ||z(k)||^2`` bound of the certificate: single-step, or blocks (module propositions)."""
    q = system[1].shape[1]
    best = cert.weight * r ** (2 * J) / (1.0 - r * r)
    if not blocks or best <= _BLOCK_SHARE * head * head:
        return best  # asked so, or the tail hardly counts: no block search
    for N in sorted({max(2, b // q) for b in _BLOCKS}):
        S = block_supply(system, cert.P, N)
        if S is None:
            continue
        sigma, exact = block_energy(S, N, q, r, budget=_BLOCK_NODES)  # an upper bound either way
        best = min(best, r ** (2 * J) * sigma / (1.0 - r ** (2 * N)))
        if not exact:
            break  # a longer block would run out of nodes too, with a looser open bound
    return best


def _interior_omegas(cert: L2Certificate, system, E, J: int, r: float) -> tuple[np.ndarray, bool]:
    """``Omega_0..Omega_J`` of all-interior heads, each on its own k steps (searched at a few sizes, the rest by the split)."""
    geo = np.sqrt(cert.weight * (1.0 - r ** (2.0 * np.arange(J + 1))) / (1.0 - r * r))
    W = geo.copy()
    W[0] = 0.0
    exact = True
    sizes = _doll_sizes(J)
    for k in range(1, J + 1):
        W[k] = min(W[k], min((W[a] + r**a * W[k - a] for a in sizes if a < k), default=np.inf))
        if k in sizes:
            up, ok = _omega(cert, system, E, k, r, False, W)
            W[k], exact = min(W[k], up), exact and ok
    return W, exact


def gain_bound(F: np.ndarray, G: np.ndarray, E: np.ndarray, released: bool, g: float, alpha: float, *,
               steps: int | None = None, blocks: bool = True) -> GainBound | None:
    """The l2-gain bound (module propositions) on mu of one degree at decay g, m = c = 1, or None if no certificate passes.

    ``steps``: head steps J searched exactly (default: from r, at most 16).  ``blocks``: also
    try the block tails (False: the single-step tail only, the earlier bound, for comparison).
    """
    r = alpha / g
    system = scaled_system(F, G, E, g, released)
    certs = l2_certificate(*system)
    if not certs:
        return None
    q = G.shape[1]
    J = steps if steps is not None else int(min(_J_MAX, max(1, np.ceil(np.log(1e-3) / np.log(r)) // max(1, q))))
    best_int, best_first, best_gamma, exact_all = np.inf, np.inf, np.nan, True
    for cert in certs:
        W, exact = _interior_omegas(cert, system, E, J, r)
        tail = _tail(cert, system, r, J, float(W[J]), blocks=blocks)
        interior = float(np.sqrt(W[J] ** 2 + tail))
        if released and np.any(E):
            up, ok = _omega(cert, system, E, J, r, True, W)
            first, exact = float(np.sqrt(up**2 + tail)), exact and ok
        else:
            first = interior  # x(0) = 0 is xi(0) = 0 when E = 0
        if first < best_first:
            best_gamma = cert.gamma
        best_int, best_first, exact_all = min(best_int, interior), min(best_first, first), exact_all and exact
    return GainBound(best_first, best_int, best_gamma, J, exact_all)


# --------------------------------------------------------------------------- switching: a common storage function


def _least_gamma(systems, P: np.ndarray) -> float:
    """The least gamma with ``M_d(P, gamma) <= 0`` for every degree d (inf if a top-left block is not negative definite).

    With ``M_d = [[X, Y], [Y', Z0 - gamma^2 I]]`` and ``X < 0``, ``M_d <= 0`` iff ``gamma^2 >=
    lambda_max(Z0 - Y' X^-1 Y)`` (Schur complement).  Only a candidate: the result is verified.
    """
    worst = 0.0
    for As, Bs, Cs, Ds in systems:
        M = _dissipation_matrix(As, Bs, Cs, Ds, P, 0.0)
        n = As.shape[0]
        X, Y, Z0 = M[:n, :n], M[:n, n:], M[n:, n:]
        if np.max(np.linalg.eigvalsh(X)) >= 0.0:
            return np.inf
        worst = max(worst, float(np.max(np.linalg.eigvalsh(Z0 - Y.T @ np.linalg.solve(X, Y)))))
    return float(np.sqrt(max(worst, 0.0)))


def common_certificate(systems, lyapunov: np.ndarray | None) -> L2Certificate | None:
    """A storage function common to every degree's scaled system, verified for each (or None).

    Candidates: each degree's bounded-real Riccati solution at just above its own peak gain,
    plus ``tau`` times a common Lyapunov matrix of the degrees' ``As`` (strictness for all of
    them); gamma is the least that the Schur complement allows, raised by a hair, and every
    degree's ``M_d(P, gamma) <= 0`` is checked as in :func:`l2_certificate`.
    """
    bases = []
    for As, Bs, Cs, Ds in systems:
        peak = _peak_gain(As, Bs, Cs, Ds)
        for factor in (1.0 + 1e-3, 1.05):
            P = _riccati(As, Bs, Cs, Ds, peak * factor, 0.0)
            if P is not None:
                bases.append(P)
    extra = lyapunov if lyapunov is not None else np.eye(systems[0][0].shape[0])
    best = None
    for base in bases:
        scale = max(np.linalg.norm(base, 2), 1.0) / np.linalg.norm(extra, 2)
        for tau in _TAUS:
            P = base + tau * scale * extra
            gamma = _least_gamma(systems, P)
            if not np.isfinite(gamma):
                continue
            gamma *= 1.0 + 1e-6
            certs = [_verified(*sysd, P, gamma) for sysd in systems]
            if all(c is not None for c in certs) and (best is None or gamma < best.gamma):
                best = L2Certificate(certs[0].gamma, certs[0].Lp, certs[0].gamma**2)  # one supply gamma^2 I for every d
            break
    return best


def _enumerated_head(systems, E: np.ndarray, Lp: np.ndarray, J: int, r: float, first: bool) -> float:
    """``Omega_J`` over every degree sequence and vertex sequence of J steps, by enumeration (``(D 2q)^J`` heads)."""
    n, q = systems[0][1].shape
    units = np.concatenate([np.eye(q), -np.eye(q)])
    xi = np.zeros((1, n))
    lam = np.zeros(1)
    for s in range(J):
        u = units * r**s  # (2q, q)
        if s == 0 and first:
            start = -u @ E.T  # xi(0) = -E u(0)
        else:
            start = np.repeat(xi, 2 * q, axis=0)
            u = np.tile(u, (xi.shape[0], 1))
        lam_s = np.repeat(lam, 2 * q) if not (s == 0 and first) else np.zeros(2 * q)
        nxt, lam_next = [], []
        for As, Bs, Cs, Ds in systems:
            z = start @ Cs.T + u @ Ds.T
            nxt.append(start @ As.T + u @ Bs.T)
            lam_next.append(lam_s + np.einsum("bi,bi->b", z, z))
        xi, lam = np.concatenate(nxt), np.concatenate(lam_next)
    if J == 0:
        store = (-np.concatenate([np.eye(q), -np.eye(q)]) @ E.T) if first else xi
        return float(np.sqrt(np.max(np.einsum("bi,bi->b", store @ Lp, store @ Lp))))
    return float(np.sqrt(np.max(lam + np.einsum("bi,bi->b", xi @ Lp, xi @ Lp))))


def switching_gain_bound(F: np.ndarray, G: np.ndarray, E: np.ndarray, released: bool, g: float, alpha: float, *,
                         lyapunov: np.ndarray | None = None, most_heads: int = 1 << 14) -> GainBound | None:
    """The l2-gain bound under arbitrary switching among the degrees (F, G stacked on axis 0, E common).

    The module's proposition holds along every signal with a storage function common to
    every degree (the lemma is applied step by step, whatever degree acts), and ``Omega_J``
    maximised over degree sequences too; J is the most steps whose ``(D 2q)^J`` heads
    number at most ``most_heads`` (enumerated).
    """
    r = alpha / g
    systems = [scaled_system(F[d], G[d], E, g, released) for d in range(F.shape[0])]
    cert = common_certificate(systems, lyapunov)
    if cert is None:
        return None
    q = G.shape[2]
    J = int(np.floor(np.log(most_heads) / np.log(F.shape[0] * 2 * q)))
    tail = cert.gamma**2 * r ** (2 * J) / (1.0 - r * r)  # the common certificate's weight is gamma^2 (one S for all d)
    interior = float(np.sqrt(_enumerated_head(systems, E, cert.Lp, J, r, False) ** 2 + tail))
    first = interior
    if released and np.any(E):
        first = float(np.sqrt(_enumerated_head(systems, E, cert.Lp, J, r, True) ** 2 + tail))
    return GainBound(first, interior, cert.gamma, J, True)
