"""Consensus gains K: the Riccati design of the paper's remark, and an LMI design.

Consensus holds iff ``rho(A - lambda B K) < 1`` at every nonzero Laplacian eigenvalue
(Theorem 1 (consensus, full order) and Theorem 2 (mean-square rate, full order) for
undirected graphs).  For a directed graph with a directed spanning tree, L is similar
to a block-triangular (Jordan) form ``T^-1 L T = diag(0, J)``, so
``I (x) A - L (x) BK`` is similar to a block-triangular matrix whose diagonal blocks
are the ``A - lambda BK``: the same condition holds with complex lambda.

Both designs come with a certificate: a real Lyapunov matrix P and a radius
``rho_c`` with ``(A - lambda B K)^* P (A - lambda B K) <= rho_c^2 P`` at ``lambda_2``
and ``lambda_N`` (undirected), or at the vertices of the network's region (directed:
a convex polygon proven to hold every nonzero eigenvalue).  The map
``lambda -> ||P^1/2 (A - lambda BK) P^-1/2||`` is convex, so the bound holds on the
whole interval or polygon, which is what lets large graphs use only their extreme
eigenvalues or region.  A given K on a graph whose whole spectrum is not proven
(large graphs, every directed graph) gets such a certificate too (a Stein-equation
P, else a common-Lyapunov LMI), or is marked as not proven.

References
----------
Zong et al., the mean-square rate theorem and the remark after it; Hengster-Movric,
You, Lewis, Xie, Automatica 2013.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import scipy.linalg as sla

from dpdesign.core.errors import (
    DpdesignInputError, InfeasibleDesignError, NotConsensusableError, SolverFailedError, explain,
)
from dpdesign.core.linalg import ALMOST_ONE, spectral_radius
from dpdesign.model.network.graph import Network, as_network
from dpdesign.synthesis.lmi import MARGIN_TOL, consensus_program, lyapunov_program
from dpdesign.synthesis.riccati import critical_gamma, mare_gain, riccati_interval, solve_mare

__all__ = ["ConsensusGain", "consensus_gain", "lmi_consensus_gain", "privacy_aware_consensus_gain", "consensus_radius", "lyapunov_radius",
           "riccati_threshold", "given_consensus_gain", "INTERVAL_GRID", "LMI_RADIUS_TOL"]

#: Points on [lambda_2, lambda_N] at which the radius is sampled when the full spectrum is unknown.
INTERVAL_GRID = 64
#: The consensus LMI's bisection on its radius stops at this width.  The gain kept is the
#: feasible one with the smallest radius over the spectrum, computed from its eigenvalues.
LMI_RADIUS_TOL = 3e-3
#: Relative asymmetry tolerated in a user's Lyapunov matrix.
SYMMETRY_RTOL = 1e-9


@dataclass(frozen=True, eq=False)
class ConsensusGain:
    """A consensus gain and its certificate.

    Attributes
    ----------
    K : (r, n) gain.
    method : "riccati", "lmi", "lmi-privacy", "given", ... (how K was found).
    radius : ``rho(I (x) A - Lambda (x) BK)`` over the known spectrum (Theorem 2
        (mean-square rate, full order)), complex eigenvalues for directed graphs; a
        sample on INTERVAL_GRID points of [lambda_2, lambda_N] (or of the region's
        boundary and interior for a directed graph) when the whole spectrum is unknown.
    lyapunov : real P > 0 of the certificate, or None when K has none.
    certified_radius : ``rho_c`` of the certificate on [lambda_2, lambda_N] or on the
        directed graph's region (< 1 certifies; nan without one).  It bounds
        ``rho(A - lambda BK)`` on the whole interval or polygon.
    proven : consensus (``rho(A - lambda BK) < 1`` at every nonzero Laplacian
        eigenvalue) is proven: ``radius < 1`` over the whole exactly computed spectrum
        (``spectrum_exact``: small undirected graphs), or ``certified_radius < 1`` on
        the interval or region.  False means only a sample (or a computed, unproven
        directed spectrum) says so.
    gamma, s, s_interval : the Riccati parameters (None for other methods).
    infeasible_below : for LMI gains, a radius at which the LMI was proven infeasible
        (every program with more constraints is infeasible there too); 0 otherwise.
    switching : for :func:`~dpdesign.synthesis.switched.switching_consensus_gain`, the
        :class:`~dpdesign.synthesis.switched.SwitchingConsensus` certificate under
        arbitrary switching (then ``proven`` means consensus under every signal); None otherwise.
    """

    K: np.ndarray
    method: str
    radius: float
    lyapunov: np.ndarray | None
    certified_radius: float
    proven: bool = False
    gamma: float | None = None
    s: float | None = None
    s_interval: tuple[float, float] | None = None
    infeasible_below: float = 0.0
    switching: Any = None


def _region_sample(region: np.ndarray, count: int = INTERVAL_GRID) -> np.ndarray:
    """Points of a convex polygon with ``Im >= 0``: its vertices, its boundary and two inner rings.

    A sample only (``rho(A - lambda BK)`` is not convex in lambda): the proof comes from
    the Lyapunov certificate at the vertices.
    """
    verts = np.asarray(region, dtype=complex)
    per_edge = max(2, count // (2 * max(len(verts), 1)))
    t = np.linspace(0.0, 1.0, per_edge, endpoint=False)
    edges = verts[:, None] + t[None, :] * (np.roll(verts, -1)[:, None] - verts[:, None])
    boundary = edges.ravel()
    centre = verts.mean()
    rings = [centre + scale * (boundary - centre) for scale in (0.5, 0.0)]
    pts = np.concatenate([boundary, *rings])
    return np.unique(np.round(pts[pts.imag >= -1e-15].real + 1j * np.abs(pts[pts.imag >= -1e-15].imag), 14))


def _spectrum(network: Network) -> np.ndarray:
    """The nonzero eigenvalues (complex for digraphs), else a sample of the interval or region."""
    if network.eigenvalues is not None:
        return network.consensus_eigenvalues
    if network.directed:
        return _region_sample(network.region)
    return np.linspace(network.lambda_2, network.lambda_N, INTERVAL_GRID)


def _ends(network: Network) -> tuple[complex, ...]:
    """Where certificates are checked: lambda_2 and lambda_N, or a directed graph's region vertices with Im >= 0."""
    if network.directed:
        return tuple(complex(z) for z in network.region_vertices)
    return (network.lambda_2, network.lambda_N)


def _proven(network: Network, radius: float, certified_radius: float) -> bool:
    """Exact radius over a proven (exactly computed) spectrum, or a Lyapunov certificate on the interval or region.

    A directed graph's eigenvalues are computed, not proven (``spectrum_exact`` is
    False), so only its certificate proves consensus.
    """
    exact = network.eigenvalues is not None and network.spectrum_exact and radius < 1
    return bool(exact or (np.isfinite(certified_radius) and certified_radius < 1))


def _as_points(lambdas) -> np.ndarray:
    """Real array for real points (the undirected path, unchanged), complex otherwise."""
    pts = np.asarray(lambdas).ravel()
    if np.iscomplexobj(pts) and np.all(pts.imag == 0):
        return pts.real.astype(float)
    return pts if np.iscomplexobj(pts) else pts.astype(float)


def consensus_radius(A: np.ndarray, B: np.ndarray, K: np.ndarray, lambdas: np.ndarray) -> float:
    """``max_lambda rho(A - lambda B K)``, i.e. ``rho(I (x) A - Lambda (x) BK)`` for Lambda = diag(lambdas).

    Parameters
    ----------
    A, B, K : the pair and the gain.
    lambdas : real or complex Laplacian eigenvalues (complex for directed graphs, whose
        Laplacian is similar to a block-triangular Jordan form, so the closed loop's
        spectrum is the union of those of ``A - lambda BK``).

    Returns
    -------
    float
        The largest spectral radius.

    Examples
    --------
    >>> A, B, K = np.array([[1.1]]), np.array([[1.0]]), np.array([[0.5]])
    >>> round(consensus_radius(A, B, K, np.array([1.0 + 1.0j, 2.0])), 6)  # |1.1 - 0.5 - 0.5j|
    0.781025
    """
    BK = B @ K
    stack = A[None] - _as_points(lambdas)[:, None, None] * BK[None]
    return float(np.max(spectral_radius(stack)))


def lyapunov_radius(A: np.ndarray, B: np.ndarray, K: np.ndarray, P: np.ndarray, ends: tuple[complex, ...]) -> float:
    """Smallest ``rho_c`` with ``(A - lambda BK)^* P (A - lambda BK) <= rho_c^2 P`` at the given lambdas (P > 0 real symmetric).

    Complex lambdas (directed graphs) use the Hermitian form.  The map
    ``lambda -> ||P^1/2 (A - lambda BK) P^-1/2||_2`` is convex (a norm of an affine
    function), so the value at a polygon's vertices bounds it on the whole polygon,
    and with it ``rho(A - lambda BK)`` at every eigenvalue inside.

    Parameters
    ----------
    A, B, K : the pair and the gain.
    P : (n, n) real symmetric positive definite.
    ends : the points (real or complex), e.g. lambda_2 and lambda_N or region vertices.

    Returns
    -------
    float
        ``max_lambda sqrt(lambda_max((A - lambda BK)^* P (A - lambda BK), P))``.

    Examples
    --------
    >>> A, B, K = np.array([[1.1]]), np.array([[1.0]]), np.array([[0.5]])
    >>> round(lyapunov_radius(A, B, K, np.eye(1), (1.0 + 1.0j, 2.0)), 6)  # max(|0.6 - 0.5j|, |0.1|)
    0.781025
    """
    worst = 0.0
    for lam in _as_points(ends):
        Acl = A - lam * B @ K
        M = Acl.conj().T @ P @ Acl
        worst = max(worst, float(np.max(sla.eigvalsh((M + M.conj().T) / 2, P))))
    return float(np.sqrt(max(worst, 0.0)))


def _points_threshold(points: np.ndarray) -> tuple[float, float, np.ndarray]:
    """``max_(s > 0) min_l (2 s Re l - s^2 |l|^2)``, its maximiser s* and the binding points.

    ``s l`` lies in the disc ``|1 - sigma| <= sqrt(1 - gamma)`` iff
    ``phi_l(s) = 2 s Re l - s^2 |l|^2 >= gamma``, so this is the largest gamma for which
    one coupling serves every point.  Each ``phi_l`` is a concave parabola, so their
    minimum is concave and piecewise quadratic: its maximum sits at the apex
    ``s = Re l / |l|^2`` of one piece (value ``cos^2(arg l)``) or where two pieces cross
    (``s = 2 (Re a - Re b) / (|a|^2 - |b|^2)``); all candidates are evaluated.  Points are
    scaled by their largest modulus first (the threshold is scale-free; s scales back).
    """
    pts = np.asarray(points, dtype=complex).ravel()
    scale = float(np.max(np.abs(pts)))
    u = pts / scale
    re, mod2 = u.real, np.abs(u) ** 2
    cand = [re / mod2]
    da, db = np.subtract.outer(re, re), np.subtract.outer(mod2, mod2)
    with np.errstate(divide="ignore", invalid="ignore"):
        cross = 2 * da / db
    cand.append(cross[np.isfinite(cross)])
    s_all = np.concatenate(cand)
    s_all = s_all[s_all > 0]
    if s_all.size == 0:
        return -np.inf, float("nan"), np.ones(pts.size, bool)
    phi = 2 * s_all[:, None] * re[None] - s_all[:, None] ** 2 * mod2[None]
    worst = phi.min(axis=1)
    k = int(np.argmax(worst))
    binding = phi[k] <= worst[k] + 1e-9 * max(1.0, abs(worst[k]))
    return float(worst[k]), float(s_all[k] / scale), binding


def riccati_threshold(network: Network | np.ndarray) -> float:
    """The largest gamma for which one coupling s puts ``s lambda`` in the Riccati disc at every point.

    Undirected graphs: ``4 lambda_2 lambda_N / (lambda_2 + lambda_N)^2``, computed from
    the ratio ``q = lambda_2 / lambda_N`` as ``4 q / (1 + q)^2``, which is scale-free:
    graph weights of 1e200 do not overflow.  Directed graphs (or an array of region
    vertices): ``max_s min_l (2 s Re l - s^2 |l|^2)`` over the region's vertices (see
    :func:`riccati_interval`), at most ``min_l cos^2(arg l)``.  The Riccati design needs
    ``gamma*`` below it.

    Parameters
    ----------
    network : a Network, or an array of real or complex points (e.g. the union of a
        switching set's regions).

    Returns
    -------
    float
        The threshold; ``-inf`` when some point has ``Re <= 0``.

    Examples
    --------
    >>> round(riccati_threshold(np.array([1.0, 3.0])), 6)  # 4 * 3 / 16
    0.75
    """
    if isinstance(network, Network):
        if not network.directed:
            q = network.lambda_2 / network.lambda_N
            return 4 * q / (1 + q) ** 2
        network = network.region_vertices
    return _points_threshold(np.asarray(network))[0]


def _deg(z: complex) -> float:
    return float(np.degrees(abs(np.angle(z))))


def _no_coupling(crit: float, points: np.ndarray, what: str) -> NotConsensusableError:
    """Why no coupling s fits the (complex) points, with the numbers and what would fix it."""
    top, s_star, binding = _points_threshold(points)
    pts = np.asarray(points, dtype=complex)
    cos2 = (pts.real / np.abs(pts)) ** 2 * np.sign(pts.real)
    widest = int(np.argmin(cos2))
    bound_angle = float(np.degrees(np.arccos(np.sqrt(crit)))) if crit <= 1 else 0.0
    named = ", ".join(f"{complex(z):.4g}" for z in np.unique(pts[binding])[:4])
    if np.all(pts.imag == 0) and np.all(pts.real > 0):
        lo, hi = float(pts.real.min()), float(pts.real.max())
        return NotConsensusableError(
            explain("(A, B, graph)", f"gamma* < 4 l2 lN/(l2 + lN)^2 = {top:.6g} over the {what} for the Riccati design",
                    f"gamma* = {crit:.6g} (smallest lambda_2 = {lo:.4g}, largest lambda_N = {hi:.4g}, ratio {hi / lo:.4g})",
                    "Use method='lmi' (or 'auto'), or better-connected graphs (larger min lambda_2 / max lambda_N), "
                    "or a pair (A, B) with a smaller gamma*.")
        )
    if cos2[widest] <= crit:
        found = (f"gamma* = {crit:.6g}: the {what}'s widest angle |arg lambda| = {_deg(pts[widest]):.3g} deg "
                 f"(at lambda = {complex(pts[widest]):.4g}) needs gamma* < cos^2 = {max(cos2[widest], 0.0):.4g}")
    else:
        found = (f"gamma* = {crit:.6g}: every angle fits (cos^2(arg lambda) >= {cos2[widest]:.4g}) but the moduli spread: "
                 f"one s serves every vertex of the {what} only for gamma < {top:.4g} (binding at lambda = {named})")
    return NotConsensusableError(
        explain("(A, B, graph)", f"gamma* < {max(top, 0.0):.6g}, the largest gamma for which one coupling s puts s lambda "
                f"in the disc |1 - sigma| <= sqrt(1 - gamma) at every vertex of the {what}", found,
                f"Use method='lmi' (or 'auto'), or a graph whose nonzero Laplacian eigenvalues lie in the sector "
                f"|arg lambda| < acos(sqrt(gamma*)) = {bound_angle:.3g} deg with closer moduli, or a pair (A, B) "
                f"with a smaller gamma* (fewer or slower unstable modes, more inputs).")
    )


def _riccati_core(A: np.ndarray, B: np.ndarray, crit: float, lambdas: np.ndarray, top: float,
                  interval_of) -> tuple[float, float, float, tuple[float, float], np.ndarray, np.ndarray] | None:
    """Search gamma on ``(gamma*, top]`` and s on its interval; the smallest radius over ``lambdas``.

    Returns ``(radius, gamma, s, interval, P, F)``, or None when no gamma of the grid has an interval.
    """
    best = None
    for gamma in crit + (top - crit) * np.linspace(0.05, 1.0, 12):
        interval = interval_of(gamma)
        if interval is None:
            continue
        try:
            P = solve_mare(A, B, min(gamma, 1.0))
        except (InfeasibleDesignError, SolverFailedError):
            # gamma* was estimated numerically, and just above it P_gamma is huge (it overflows when the
            # spectrum's spread leaves gamma* < gamma <= top only a sliver): skip a gamma the equation refuses
            continue
        F = mare_gain(A, B, P)
        s_grid = np.linspace(*interval, 25)
        # Every (s, lambda) of this gamma in one batched eigenvalue call (it was 25 calls).
        BK = B[None] @ (s_grid[:, None, None] * F[None])
        radii = np.max(spectral_radius(A[None, None] - lambdas[None, :, None, None] * BK[:, None]), axis=1)
        k = int(np.argmin(radii))
        if best is None or radii[k] < best[0]:
            best = (float(radii[k]), gamma, float(s_grid[k]), interval, P, F)
    return best


def _riccati(A: np.ndarray, B: np.ndarray, network: Network) -> ConsensusGain:
    """The Riccati consensus gain ``K = s F`` (Remark 10 (the Riccati consensus gain), extended to digraphs).

    With ``P = P_gamma`` the modified Riccati solution and ``F = (I + B'PB)^-1 B'PA``,
    for every complex sigma with ``|1 - sigma| <= sqrt(1 - gamma)``:
    ``B'PA = (I + B'PB) F`` gives
    ``(A - sigma BF)^* P (A - sigma BF) = A'PA - (2 Re sigma - |sigma|^2) F'(I + B'PB)F - |sigma|^2 F'F``
    ``<= A'PA - gamma F'(I + B'PB)F = P - I < P``, because
    ``2 Re sigma - |sigma|^2 = 1 - |1 - sigma|^2 >= gamma``.  So ``s lambda`` in that disc
    for every vertex of the region (the disc is convex, so then for the whole polygon,
    hence every eigenvalue) makes ``A - lambda B K`` contract in the P-norm; for
    undirected graphs the s interval is the remark's.  The certificate is checked from
    the matrices afterwards (``certified_radius``).

    Raises
    ------
    NotConsensusableError
        No coupling fits: ``gamma*`` is at or above :func:`riccati_threshold` (the
        message names the binding angle or vertices and what would fix it).
    """
    crit = critical_gamma(A, B)
    top = riccati_threshold(network)
    lambdas = _spectrum(network)
    if not network.directed:
        if crit >= top:
            raise NotConsensusableError(
                explain("(A, B, graph)", f"gamma* < 4 l2 lN/(l2 + lN)^2 = {top:.6g} for the Riccati design",
                        f"gamma* = {crit:.6g} (lambda_2 = {network.lambda_2:.4g}, lambda_N = {network.lambda_N:.4g})",
                        "Use method='lmi' (or 'auto'), or a better-connected graph (larger lambda_2/lambda_N).")
            )
        best = _riccati_core(A, B, crit, lambdas, top, lambda g: riccati_interval(g, network.lambda_2, network.lambda_N))
        if best is None:
            raise NotConsensusableError(
                explain("(A, B, graph)", f"a modified Riccati solution for some gamma in (gamma*, {top:.6g}]",
                        f"none of 12 values solved (gamma* = {crit:.6g} estimated numerically)",
                        "Use method='lmi' (or 'auto'), or rescale B (nearly dependent input columns)."))
    else:
        verts = np.asarray(network.region_vertices, dtype=complex)
        if crit >= top:
            raise _no_coupling(crit, verts, "region")
        best = _riccati_core(A, B, crit, lambdas, top, lambda g: riccati_interval(g, verts))
        if best is None:
            raise _no_coupling(crit, verts, "region")
    rad, gamma, s, interval, P, F = best
    K = s * F
    cert = lyapunov_radius(A, B, K, P, _ends(network))
    return ConsensusGain(K, "riccati", rad, P, cert, _proven(network, rad, cert), gamma, s, interval)


def _family_radius(families: tuple[tuple[np.ndarray, np.ndarray], ...], B: np.ndarray, K: np.ndarray, P: np.ndarray) -> float:
    """Smallest rho at which (P, K) satisfies every family of the consensus program."""
    return max(lyapunov_radius(F0, B, K, P, tuple(mus)) for F0, mus in families)


def _lmi_infeasible(A: np.ndarray, network: Network) -> NotConsensusableError:
    if not network.directed:
        return NotConsensusableError(
            explain("(A, B, graph)", "a common Lyapunov matrix for A - lambda B K at lambda_2 and lambda_N",
                    f"an infeasible LMI (lambda_2 = {network.lambda_2:.4g}, lambda_N = {network.lambda_N:.4g}, "
                    f"max |eig A| = {spectral_radius(A):.4g})",
                    "Unstable modes of A shrink the set of graphs a single K can serve: "
                    "use a graph with lambda_N/lambda_2 closer to 1, or more inputs.")
        )
    verts = np.asarray(network.region_vertices, dtype=complex)
    widest = verts[int(np.argmax(np.abs(np.angle(verts))))]
    return NotConsensusableError(
        explain("(A, B, graph)", "a common Lyapunov matrix for A - lambda B K at the vertices of the directed graph's eigenvalue region",
                f"an infeasible LMI ({len(verts)} vertices with Im >= 0, min Re = {network.lambda_2:.4g}, "
                f"max |lambda| = {network.lambda_N:.4g}, widest |arg lambda| = {_deg(widest):.3g} deg; "
                f"max |eig A| = {spectral_radius(A):.4g})",
                "Unstable modes of A shrink the set of eigenvalues a single K can serve: use a graph whose "
                "eigenvalues lie in a narrower sector around the positive real axis with closer moduli "
                "(e.g. more reciprocal edges), or more inputs.")
    )


def _lmi_search(A: np.ndarray, B: np.ndarray, ends: np.ndarray, lambdas: np.ndarray, extra: tuple, infeasible,
                *, lower: float = 0.0, upper: float | None = None) -> tuple[np.ndarray, np.ndarray, float]:
    """Bisection on the LMI radius at the certificate points ``ends``; returns ``(K, P, infeasible_below)``.

    Each feasible solve also lowers the bracket to its own (Q, W)'s radius.  ``lower``
    is a radius at or below the optimum (a program with fewer constraints gave it);
    ``upper`` one at which the program is known to be feasible (another gain's Lyapunov
    certificate).  The bisection runs to the end even when the LMI radius exceeds a
    caller's target: the spectral radius of K is often far below its Lyapunov radius
    (0.69 against 0.80 on one benchmark system).  ``infeasible()`` builds the error
    raised when no radius below 1 is feasible.
    """
    families = ((A, ends), *extra)
    program = consensus_program(A, B, ends, extra)

    def scored(solution: dict) -> tuple[float, np.ndarray, np.ndarray]:
        K, P = _gain_of(solution)
        return consensus_radius(A, B, K, lambdas), K, P

    best = None
    if upper is not None and upper < 1.0 - 1e-6:
        hi = float(upper) + 1e-9
    else:
        hi = 1.0 - 1e-6
        if program.margin(hi, what="consensus LMI") <= MARGIN_TOL:
            raise infeasible()
        best = scored(program.solution)
        hi = min(hi, _family_radius(families, B, best[1], best[2]))
    lo = min(max(lower, 0.0), hi)
    # Every feasible solve gives a certified K; keep the one with the smallest radius over the
    # spectrum, which need not be the last (the Lyapunov radius is only an upper bound).
    for _ in range(40):
        if hi - lo <= LMI_RADIUS_TOL:
            break
        mid = (lo + hi) / 2
        if program.margin(mid, what="consensus LMI") > MARGIN_TOL:
            got = scored(program.solution)
            best = got if best is None else min(best, got, key=lambda item: item[0])
            # (Q, W) is feasible down to its own radius: a jump, not a halving.
            hi = min(mid, _family_radius(families, B, got[1], got[2]))
        else:
            lo = mid
    if best is None:  # every midpoint was infeasible: solve where feasibility is known
        if program.margin(hi, what="consensus LMI") <= MARGIN_TOL:
            # The certificate did not fit the program's variable bounds: search from scratch.
            return _lmi_search(A, B, ends, lambdas, extra, infeasible, lower=lower)
        best = scored(program.solution)
    return best[1], best[2], lo


def _lmi(A: np.ndarray, B: np.ndarray, network: Network, extra: tuple = (), method: str = "lmi", *,
         lower: float = 0.0, upper: float | None = None) -> ConsensusGain:
    """The LMI gain at the network's certificate points (lambda_2 and lambda_N, or the region's vertices)."""
    K, P, lo = _lmi_search(A, B, np.array(_ends(network)), _spectrum(network), extra, lambda: _lmi_infeasible(A, network),
                           lower=lower, upper=upper)
    return replace(_consensus_of(A, B, network, K, P, method), infeasible_below=lo)


def lmi_consensus_gain(A: np.ndarray, B: np.ndarray, network: Network, *, upper: float | None = None) -> ConsensusGain:
    """The LMI consensus gain (method ``"lmi"``): smallest common-Lyapunov radius at the certificate points.

    The points are lambda_2 and lambda_N, or a directed graph's region vertices with
    ``Im >= 0`` (complex: see :func:`~dpdesign.synthesis.lmi.consensus_program`).

    Parameters
    ----------
    A, B : the consensus pair; network : the graph.
    upper : a radius at which a common Lyapunov matrix is known to exist, e.g. the Riccati
        gain's ``certified_radius`` (it is feasible for this program); starts the bisection there.

    Returns
    -------
    ConsensusGain
        Method "lmi", with its Lyapunov certificate.

    Examples
    --------
    >>> import networkx as nx
    >>> from dpdesign.model.network import as_network
    >>> net = as_network(nx.DiGraph([(0, 1), (1, 2), (2, 0), (0, 2)]))
    >>> gain = lmi_consensus_gain(np.array([[1.1]]), np.array([[1.0]]), net)
    >>> gain.proven, bool(gain.certified_radius < 1)
    (True, True)

    Raises
    ------
    NotConsensusableError
        No common Lyapunov matrix with radius < 1.
    SolverFailedError
        Clarabel failed.
    """
    return _lmi(A, B, network, upper=upper)


def _consensus_of(A: np.ndarray, B: np.ndarray, network: Network, K: np.ndarray, P: np.ndarray, method: str) -> ConsensusGain:
    rad = consensus_radius(A, B, K, _spectrum(network))
    cert = lyapunov_radius(A, B, K, P, _ends(network))
    return ConsensusGain(K, method, rad, P, cert, _proven(network, rad, cert))


def _gain_of(solution: dict) -> tuple[np.ndarray, np.ndarray]:
    """K = W Q^-1 and P = Q^-1 from a consensus-program solution."""
    Q, W = solution.get("Q"), solution.get("W")
    if Q is None or W is None:
        raise SolverFailedError(explain("consensus LMI", "a solution", "no variable values", "Rescale A and B."))
    Q = (Q + Q.T) / 2
    try:
        K = np.linalg.solve(Q.T, W.T).T
        P = np.linalg.inv(Q)
    except np.linalg.LinAlgError:
        raise SolverFailedError(explain("consensus LMI", "a nonsingular Q", "a singular Q", "Rescale A and B.")) from None
    return K, (P + P.T) / 2


def privacy_aware_consensus_gain(A: np.ndarray, B: np.ndarray, network: Network, observer_error: np.ndarray, *,
                                 lower: float = 0.0) -> ConsensusGain:
    """LMI consensus gain that also keeps ``observer_error - d BK`` stable at every degree d.

    ``observer_error`` is ``A - LC`` of a fixed observer gain; the extra family makes the
    estimate-difference dynamics of the privacy theorem stable, which a consensus-only K
    often does not (method ``"lmi-privacy"``).

    The degree family is real for directed graphs too (in-degrees), next to the
    complex region vertices of the consensus family.

    Parameters
    ----------
    A, B : the consensus pair; network : the graph.
    observer_error : (n, n) ``A - LC``.
    lower : a radius below this program's optimum, e.g. the consensus-only LMI gain's
        ``infeasible_below`` (this program has more constraints).

    Returns
    -------
    ConsensusGain
        Method "lmi-privacy"; ``rho(observer_error - d BK) <= certified_radius`` for
        every d in [d_min, d_max] with the same P.

    Raises
    ------
    NotConsensusableError
        No common Lyapunov matrix with radius < 1.
    SolverFailedError
        Clarabel failed.
    """
    degrees = network.distinct_degrees
    extra = ((observer_error, np.array([degrees.min(), degrees.max()])),)
    return _lmi(A, B, network, extra, method="lmi-privacy", lower=lower)


def consensus_gain(A: np.ndarray, B: np.ndarray, network: Network, *, method: str = "auto") -> ConsensusGain:
    """Design K so that ``rho(I (x) A - Lambda (x) BK) < 1`` (Theorem 1 (consensus, full order)).

    Undirected and directed graphs alike: for a directed graph both designs are
    certified on its region (complex vertices), which holds every eigenvalue.

    Parameters
    ----------
    A, B : the consensus pair; network : the graph (a Network, or what
        :func:`~dpdesign.as_network` accepts).
    method : "riccati", "lmi" or "auto"
        "auto" tries the Riccati design and falls back on the LMI when the Riccati
        interval is empty; it returns the smaller radius when both succeed.

    Returns
    -------
    ConsensusGain
        The gain with its certificate.

    Raises
    ------
    NotConsensusableError
        Neither design applies (the messages say why, with the numbers).
    DpdesignInputError, GraphError
        Unknown method, or an invalid graph.

    Examples
    --------
    >>> import networkx as nx
    >>> from dpdesign.model.network import as_network
    >>> net = as_network(nx.DiGraph([(0, 1), (1, 2), (2, 3), (3, 0), (0, 2)]))
    >>> gain = consensus_gain(np.array([[1.2, 0.0], [0.0, 0.5]]), np.eye(2), net, method="riccati")
    >>> gain.proven, bool(np.all(np.abs(1 - gain.s * net.region) <= np.sqrt(1 - gain.gamma) + 1e-12))
    (True, True)
    """
    network = as_network(network)
    if method not in ("riccati", "lmi", "auto"):
        raise DpdesignInputError(explain("method", "'riccati', 'lmi' or 'auto'", repr(method), "Pick one of them."))
    if method == "riccati":
        return _riccati(A, B, network)
    if method == "lmi":
        return lmi_consensus_gain(A, B, network)
    candidates, errors = [], []
    for design in (_riccati, _lmi):
        try:
            candidates.append(design(A, B, network))
        except (NotConsensusableError, SolverFailedError) as exc:
            errors.append(str(exc))
    if not candidates:
        raise NotConsensusableError(" | ".join(errors))
    return min(candidates, key=lambda g: g.radius)


def _checked_lyapunov(lyapunov: np.ndarray) -> np.ndarray:
    """A user's P must be symmetric (relative 1e-9) and positive definite; symmetrised on the way in."""
    P = np.asarray(lyapunov, dtype=float)
    scale = float(np.max(np.abs(P))) if P.size else 0.0
    asym = float(np.max(np.abs(P - P.T))) if P.size else 0.0
    if not np.all(np.isfinite(P)) or asym > SYMMETRY_RTOL * scale:
        raise DpdesignInputError(
            explain("lyapunov", f"a symmetric matrix (|P - P'| <= {SYMMETRY_RTOL:g} max|P|)",
                    f"max |P - P'| = {asym:.3g} with max |P| = {scale:.3g}", "Pass (P + P') / 2, or the P of your certificate.")
        )
    P = (P + P.T) / 2
    low = float(np.min(np.linalg.eigvalsh(P))) if P.size else 0.0
    if not low > 0:
        raise DpdesignInputError(
            explain("lyapunov", "a positive definite matrix", f"smallest eigenvalue {low:.3g}",
                    "A Lyapunov certificate needs P > 0; omit lyapunov= to let dpdesign look for one.")
        )
    return P


def _interval_certificate(A: np.ndarray, B: np.ndarray, K: np.ndarray, ends: tuple[complex, ...]) -> tuple[np.ndarray | None, float]:
    """A P with ``rho_c < 1`` on the interval or polygon spanned by ``ends`` for a given K, or (None, nan).

    Stein-equation matrices at the ends and at their mean first (no solver; a complex
    point's Hermitian solution contributes its real part, the average of the solutions
    at the point and its conjugate, as a candidate); then a common-Lyapunov LMI at the
    ends, sound on the whole convex hull since the inequality is convex in lambda.
    Every candidate is checked from its matrices; one with ``rho_c >= 1`` proves
    nothing and is dropped.
    """
    found: list[tuple[float, np.ndarray]] = []
    pts = _as_points(ends)
    centre = pts.mean().real if np.iscomplexobj(pts) else 0.5 * (pts[0] + pts[-1])
    candidates = (pts[0], centre, pts[-1]) if not np.iscomplexobj(pts) else (centre, *pts)
    for lam in candidates:
        Acl = A - lam * B @ K
        if spectral_radius(Acl) >= 1:
            return None, float("nan")  # unstable at lam: nothing can certify the interval or polygon
        try:
            P = sla.solve_discrete_lyapunov(Acl.conj().T, np.eye(A.shape[0]))
            P = np.real(P + P.conj().T) / 2
            found.append((lyapunov_radius(A, B, K, P, ends), P))
        except (np.linalg.LinAlgError, ValueError):
            continue
    if not any(cert < 1 for cert, _ in found):
        program = lyapunov_program(tuple(A - lam * B @ K for lam in ends))
        try:
            if program.margin(ALMOST_ONE, what="consensus certificate LMI") > MARGIN_TOL:
                P = program.solution["P"]
                P = (P + P.T) / 2
                found.append((lyapunov_radius(A, B, K, P, ends), P))
        except (SolverFailedError, np.linalg.LinAlgError, ValueError):
            pass
    good = [(cert, P) for cert, P in found if np.isfinite(cert) and cert < 1]
    if not good:
        return None, float("nan")
    cert, P = min(good, key=lambda item: item[0])
    return P, float(cert)


def given_consensus_gain(A: np.ndarray, B: np.ndarray, K: np.ndarray, network: Network,
                         lyapunov: np.ndarray | None = None) -> ConsensusGain:
    """Wrap a user's K with its spectral radius and certificate.

    Parameters
    ----------
    A, B : the pair K acts on; K : (r, n) gain.
    network : the graph.
    lyapunov : the user's P to check on [lambda_2, lambda_N] (or a directed graph's
        region), or None.  Without one, and when the whole spectrum is not proven
        (large graphs, directed graphs), a certificate is searched for; ``proven`` says
        whether one was found.

    Returns
    -------
    ConsensusGain
        Method "given".

    Raises
    ------
    DpdesignInputError
        ``lyapunov`` not symmetric (relative 1e-9) or not positive definite.
    """
    network = as_network(network)
    rad = consensus_radius(A, B, K, _spectrum(network))
    ends = _ends(network)
    if lyapunov is not None:
        P = _checked_lyapunov(lyapunov)
        cert = lyapunov_radius(A, B, K, P, ends)
        return ConsensusGain(K, "given", rad, P, cert, _proven(network, rad, cert))
    if (network.eigenvalues is not None and network.spectrum_exact) or rad >= 1:
        return ConsensusGain(K, "given", rad, None, float("nan"), _proven(network, rad, float("nan")))
    P, cert = _interval_certificate(A, B, K, ends)
    return ConsensusGain(K, "given", rad, P, cert, _proven(network, rad, cert))
