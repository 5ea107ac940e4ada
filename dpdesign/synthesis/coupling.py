"""One coupling s for a set of eigenvalues: when the Riccati gain ``K = s F`` can serve a graph, and its search.

With ``P = P_gamma`` the modified Riccati solution and ``F = (I + B'PB)^-1 B'PA``,
``A - sigma BF`` contracts in the P-norm for every complex sigma with
``|1 - sigma| <= sqrt(1 - gamma)`` (Remark 10 (the Riccati consensus gain)).  So one s
serves a graph iff ``s lambda`` lies in that disc at every certificate point, which
bounds gamma from above (:func:`points_threshold`); the search runs over gamma in
``(gamma*, threshold]`` and s over its interval.

References
----------
Zong et al., the mean-square rate theorem and the remark after it.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from dpdesign.core.errors import InfeasibleDesignError, NotConsensusableError, SolverFailedError, explain
from dpdesign.core.linalg import spectral_radius
from dpdesign.model.network.graph import Network
from dpdesign.synthesis.certificates import angle_degrees
from dpdesign.synthesis.riccati import mare_gain, solve_mare

__all__ = ["points_threshold", "riccati_threshold", "no_coupling", "riccati_search"]


def points_threshold(points: np.ndarray) -> tuple[float, float, np.ndarray]:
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
    :func:`~dpdesign.synthesis.riccati.riccati_interval`), at most ``min_l cos^2(arg l)``.  The Riccati design needs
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
    return points_threshold(np.asarray(network))[0]


def no_coupling(crit: float, points: np.ndarray, what: str) -> NotConsensusableError:
    """Why no coupling s fits the (complex) points, with the numbers and what would fix it.

    Parameters
    ----------
    crit : ``gamma*`` of the pair; points : the certificate points; what : what they
        are, for the message (e.g. "region").

    Returns
    -------
    NotConsensusableError
        To raise: it names the binding angle or vertices.
    """
    top, _, binding = points_threshold(points)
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
        found = (f"gamma* = {crit:.6g}: the {what}'s widest angle |arg lambda| = {angle_degrees(pts[widest]):.3g} deg "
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


def riccati_search(A: np.ndarray, B: np.ndarray, crit: float, lambdas: np.ndarray, top: float,
                   interval_of: Callable[[float], tuple[float, float] | None],
                   ) -> tuple[float, float, float, tuple[float, float], np.ndarray, np.ndarray] | None:
    """Search gamma on ``(gamma*, top]`` and s on its interval; the smallest radius over ``lambdas``.

    Parameters
    ----------
    A, B : the consensus pair; crit : its ``gamma*``; top : the :func:`points_threshold` of the
        certificate points; lambdas : where the radius is measured (the spectrum or its sample).
    interval_of : gamma -> the s interval putting every certificate point in the disc, or None.

    Returns
    -------
    tuple or None
        ``(radius, gamma, s, interval, P, F)`` with ``K = s F``, or None when no gamma of
        the grid has an interval and a Riccati solution.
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
