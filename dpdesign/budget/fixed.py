"""Budget solver: the noise decay g_i (and amplitude c_i) that meets eps_star.

Like ``dp_accounting``'s ``calibrate_dp_mechanism`` this is a bracketed root search:
for the sound accountant ``epsilon_i(g) = m F_i(g) / c_i`` is decreasing in g on
``(max(rho(M_i), alpha), 1)``, so g_i is a 1-D root and the least c_i for a given g_i
is explicit.  The paper's recipe solves the quadratics in the proofs of Theorem 5 (design for a privacy budget, full order) and Theorem 10 (design for a privacy budget, reduced order).

References
----------
Zong et al., Theorems 5 (design for a privacy budget, full order), 10 (design for a privacy budget, reduced order) and Corollaries 5 (closed-form epsilon, full order), 10 (closed-form epsilon, reduced order).
"""

from __future__ import annotations


import numpy as np

from dpdesign.core.errors import BudgetInfeasibleError, explain
from dpdesign.core.linalg import ALMOST_ONE
from dpdesign.privacy.sound import tight_epsilon
from dpdesign.privacy.adjacency import Adjacency, ExponentialSchedule
from dpdesign.privacy.dynamics import GainPrivacy
from dpdesign.privacy.impulse import ImpulseNorms
from dpdesign.privacy.paper import epsilon_cdpp, epsilon_cdppp
from dpdesign.privacy.sound import check_bound
from dpdesign.privacy.switching import SwitchingPrivacy, switching_decay, switching_epsilon

__all__ = [
    "tight_decay", "tight_amplitude", "paper_decay_full", "paper_decay_reduced", "G_MARGIN",
    "paper_design_epsilon", "tight_design_epsilon", "noise_schedule",
    "switching_amplitude", "switching_noise_schedule",
]

#: g is kept this far above the singular point max(rho(M_i), alpha) when c is chosen.
G_MARGIN = 1e-3


def _agents_text(agents: np.ndarray, values: np.ndarray, fmt: str = ".4g", limit: int = 6) -> str:
    parts = [f"agent {int(i)}: {values[k]:{fmt}}" for k, i in enumerate(agents[:limit])]
    return ", ".join(parts) + (f" (and {agents.size - limit} more)" if agents.size > limit else "")


def _infeasible(agents: np.ndarray, c: np.ndarray, eps_at_one: np.ndarray, eps_star: float, m: float, accountant: str) -> BudgetInfeasibleError:
    c_min = c * eps_at_one / eps_star
    m_max = m * eps_star / eps_at_one
    return BudgetInfeasibleError(
        explain("eps_star", f"a budget reachable with noise decay g_i < 1 ({accountant} accountant)",
                f"even g_i -> 1 gives epsilon_i above {eps_star:g} for {agents.size} agent(s)",
                f"Raise c above: {_agents_text(agents, c_min)}; or lower m below {np.min(m_max):.4g}; "
                f"or raise eps_star above {np.max(eps_at_one):.4g}.")
    )


def tight_decay(norms: ImpulseNorms, idx: np.ndarray, c: np.ndarray, eps_star: float, adjacency: Adjacency, floor: np.ndarray,
                *, xtol: float = 4e-16, bound: str = "vertex") -> np.ndarray:
    """Smallest ``g_i >= max(floor_i, max(rho(M_i), alpha) + G_MARGIN)`` with sound ``epsilon_i(g_i) <= eps_star``.

    Bisection on each distinct (degree, c_i) pair, vectorised, to machine precision,
    so ``epsilon_i`` is within 1e-9 of eps_star unless g_i sits at that lower limit.
    ``xtol`` is the relative width at which the search stops; the returned g always meets
    the budget, a larger xtol only makes it up to that much slower (searches use 1e-7).

    With ``bound="vertex"`` the triangle root is found first (the vertex bound is never
    above the triangle bound, so it meets the budget); the vertex root lies between the
    lower limit and it and is found per (degree, c_i) by the Illinois method on
    ``log epsilon(g)``, starting from that bracket; agents whose lower limit already
    meets the budget cost one evaluation, or none when the triangle bound meets it.

    Raises
    ------
    BudgetInfeasibleError
        Naming the agents and the least c_i (largest m) that would be feasible.
    """
    check_bound(bound)
    idx = np.asarray(idx)
    keys, inverse = np.unique(np.column_stack([idx, c]), axis=0, return_inverse=True)
    inverse = inverse.ravel()
    k_idx, k_c = keys[:, 0].astype(int), keys[:, 1]
    lower = np.maximum(norms.radius()[k_idx], adjacency.alpha)

    def eps(g: np.ndarray) -> np.ndarray:
        return tight_epsilon(norms, k_idx, ExponentialSchedule(k_c, g), adjacency, bound="triangle")

    reachable = lower < ALMOST_ONE
    at_one = np.full(k_idx.size, np.inf)
    if np.any(reachable):
        at_one[reachable] = eps(np.full(int(reachable.sum()), ALMOST_ONE)) if np.all(reachable) else \
            tight_epsilon(norms, k_idx[reachable], ExponentialSchedule(k_c[reachable], np.full(int(reachable.sum()), ALMOST_ONE)),
                          adjacency, bound="triangle")
    tri_one = at_one.copy()
    # The vertex bound is never above the triangle bound: evaluate it only where the triangle bound fails.
    retry = reachable & (at_one > eps_star)
    if bound == "vertex" and np.any(retry):
        at_one[retry] = tight_epsilon(norms, k_idx[retry], ExponentialSchedule(k_c[retry], np.full(int(retry.sum()), ALMOST_ONE)),
                                      adjacency, bound="vertex")
    bad = ~reachable | (at_one > eps_star)
    if np.any(bad):
        agents = np.flatnonzero(bad[inverse])
        raise _infeasible(agents, c[agents], at_one[inverse][agents], eps_star, adjacency.m, "tight")
    # The loss series needs a horizon ~ 1/log(g/rho(M)): never search below the agents'
    # floor (the gains' own rate) nor within G_MARGIN of the singular point.
    k_floor = np.full(k_idx.size, ALMOST_ONE)
    np.minimum.at(k_floor, inverse, np.asarray(floor, dtype=float))
    k_floor = np.minimum(np.maximum(k_floor, lower + G_MARGIN), ALMOST_ONE)
    done = eps(k_floor) <= eps_star
    lo, hi = k_floor.copy(), np.where(done, k_floor, ALMOST_ONE)
    active = ~done & (tri_one <= eps_star)  # the vertex-only-feasible keys keep hi = ALMOST_ONE
    for _ in range(200):
        if not np.any(active & (hi - lo > xtol * hi)):
            break
        mid = 0.5 * (lo + hi)
        ok = eps(mid) <= eps_star
        hi = np.where(active & ok, mid, hi)
        lo = np.where(active & ~ok, mid, lo)
    if bound == "vertex":
        for j in np.unique(k_idx[~done]):
            rows = np.flatnonzero((k_idx == j) & ~done)
            hi[rows] = _vertex_roots(norms, int(j), k_c[rows] * eps_star, k_floor[rows], hi[rows], adjacency, xtol)
    return np.maximum(hi[inverse], floor)


def _vertex_roots(norms: ImpulseNorms, j: int, targets: np.ndarray, lows: np.ndarray, highs: np.ndarray, adjacency: Adjacency,
                  xtol: float) -> np.ndarray:
    """Per target, the least g in [low, high] with the vertex loss U(g) (c = 1) at most the target.

    ``U(high) <= target`` is known (the triangle bound meets it).  Every evaluation of U
    for degree j is kept, so each target starts from the tightest bracket the earlier ones
    left; within it the Illinois method on ``log U - log target`` stops when ``U(hi)`` is
    within max(1e-10, xtol) of the target (relative) or the bracket is below xtol.  hi always meets
    the target.
    """
    seen: dict[float, float] = {}

    def U(g: float) -> float:
        if g not in seen:
            seen[g] = float(tight_epsilon(norms, np.array([j]), ExponentialSchedule(np.ones(1), np.array([g])), adjacency, bound="vertex")[0])
        return seen[g]

    out = np.empty(targets.size)
    for k in np.argsort(-targets):  # largest target first: its root is lowest, its bracket the widest
        target, low = float(targets[k]), float(lows[k])
        if U(low) <= target:
            out[k] = low
            continue
        above = [g for g, u in seen.items() if u > target and g >= low]
        below = [g for g, u in seen.items() if u <= target and g <= highs[k]] + [float(highs[k])]
        lo, hi = max(above), min(below)
        out[k] = _illinois(lambda g: float(np.log(U(g) / target)), lo, hi, xtol)
    return out


def _illinois(phi, lo: float, hi: float, xtol: float) -> float:
    """Root bracket search for a decreasing phi with phi(lo) > 0 >= phi(hi); returns a hi with phi(hi) <= 0."""
    f_lo, f_hi = phi(lo), phi(hi)
    # epsilon(hi) within max(1e-10, xtol) of the target: searches (xtol 1e-7) stop earlier than the final schedule.
    f_tol = max(1e-10, xtol)
    if f_hi > 0:  # cannot happen for a sound cap by the triangle bound; keep the budget met regardless
        return hi
    side = 0
    for _ in range(100):
        if f_hi >= -f_tol or hi - lo <= xtol * hi:
            break
        mid = hi - f_hi * (hi - lo) / (f_hi - f_lo) if np.isfinite(f_lo) and f_lo > f_hi else 0.5 * (lo + hi)
        # Keep the step inside the bracket and off its ends, so the bracket always shrinks.
        width = hi - lo
        mid = float(np.clip(mid, lo + 1e-3 * width, hi - 1e-3 * width))
        f_mid = phi(mid)
        if f_mid <= 0:
            hi, f_hi = mid, f_mid
            if side == -1:
                f_lo *= 0.5
            side = -1
        else:
            lo, f_lo = mid, f_mid
            if side == 1:
                f_hi *= 0.5
            side = 1
    return hi


def tight_amplitude(norms: ImpulseNorms, idx: np.ndarray, g: np.ndarray, eps_star: float, adjacency: Adjacency,
                    *, bound: str = "vertex") -> np.ndarray:
    """Least ``c_i`` with sound ``epsilon_i <= eps_star`` at the given decays ``g_i`` (explicit: epsilon is 1/c)."""
    unit = tight_epsilon(norms, idx, ExponentialSchedule(np.ones_like(g), g), adjacency, bound=bound)
    return unit / eps_star


def paper_decay_full(l: np.ndarray, L_norm: float, c: np.ndarray, eps_star: float, m: float, alpha: float) -> np.ndarray:
    """Root of Theorem 5 (design for a privacy budget, full order)'s quadratic ``eps c g^2 - [eps c (alpha + l) + m||L||] g + eps c alpha l`` in (max(l, alpha), 1).

    Exists iff ``m ||L||_1 < eps_star c_i (1 - alpha)(1 - l_i)`` (eq. (21)) and ``l_i < 1``.
    """
    a = eps_star * c
    b = eps_star * c * (alpha + l) + m * L_norm
    disc = np.maximum(b * b - 4 * a * (eps_star * c * alpha * l), 0.0)
    root = (b + np.sqrt(disc)) / (2 * a)
    ok = (m * L_norm < eps_star * c * (1 - alpha) * (1 - l)) & (l < 1)
    if not np.all(ok):
        agents = np.flatnonzero(~ok)
        need = m * L_norm / (eps_star * (1 - alpha) * np.maximum(1 - l[agents], 1e-300))
        raise BudgetInfeasibleError(
            explain("eps_star", "m ||L||_1 < eps_star c_i (1 - alpha)(1 - l_i) (Theorem 5 (design for a privacy budget, full order), eq. (21))",
                    f"violated for {agents.size} agent(s)",
                    (f"Raise c above: {_agents_text(agents, need)}, or use accountant='tight'." if np.all(l[agents] < 1) else
                     f"l_i = ||A - LC - d_i BK||_1 >= 1 for agents {agents[l[agents] >= 1][:6].tolist()} "
                     f"(max {np.max(l[agents]):.4g}): no c works under the paper's accountant; use accountant='tight'."))
        )
    return root


def paper_decay_reduced(v: np.ndarray, w: np.ndarray, c: np.ndarray, eps_star: float, m: float, alpha: float) -> np.ndarray:
    """Root of Theorem 10 (design for a privacy budget, reduced order)'s quadratic in (max(v_i, alpha), 1).

    ``(eps c - m) g^2 - [eps c (alpha + v) + m (w - v)] g + eps c alpha v = 0``; it exists
    when ``m (w + 1 - v) < eps_star c (1 - alpha)(1 - v)``.  Example 2 has alpha > v_i, so
    the root is taken above both.
    """
    a = eps_star * c - m
    b = -(eps_star * c * (alpha + v) + m * (w - v))
    c0 = eps_star * c * alpha * v
    ok = (m * (w + 1 - v) < eps_star * c * (1 - alpha) * (1 - v)) & (v < 1)
    if not np.all(ok):
        agents = np.flatnonzero(~ok)
        need = m * (w[agents] + 1 - v[agents]) / (eps_star * (1 - alpha) * np.maximum(1 - v[agents], 1e-300))
        raise BudgetInfeasibleError(
            explain("eps_star", "m (w_i + 1 - v_i) < eps_star c_i (1 - alpha)(1 - v_i) (Theorem 10 (design for a privacy budget, reduced order))",
                    f"violated for {agents.size} agent(s)", f"Raise c above: {_agents_text(agents, need)}, or use accountant='tight'.")
        )
    roots = np.empty_like(v)
    floor = np.maximum(v, alpha)
    for i in range(v.size):
        cand = np.roots([a[i], b[i], c0[i]]) if abs(a[i]) > 1e-300 else np.array([-c0[i] / b[i]])
        cand = np.real(cand[np.abs(np.imag(cand)) < 1e-12])
        cand = cand[(cand > floor[i]) & (cand < 1)]
        roots[i] = np.min(cand) if cand.size else np.nan
    if np.any(~np.isfinite(roots)):
        agents = np.flatnonzero(~np.isfinite(roots))
        raise BudgetInfeasibleError(
            explain("eps_star", "a root of the Theorem 10 (design for a privacy budget, reduced order) quadratic in (max(v_i, alpha), 1)", f"none for agents {agents[:6].tolist()}",
                    "Raise c or eps_star, or use accountant='tight'.")
        )
    return roots


# --------------------------------------------------------------------------- a design's accounting inputs

# GainPrivacy and gain_privacy live in dpdesign.privacy.dynamics (they are accounting
# inputs); they stay importable from here.


def paper_design_epsilon(priv: GainPrivacy, observer: str, c: np.ndarray, g: np.ndarray, m: float, alpha: float) -> np.ndarray:
    """The paper's closed form per agent (nan where its corollary's hypotheses fail)."""
    l = priv.paper_l[priv.idx]
    ok = (l < g) & (alpha < g)
    out = np.full(g.shape, np.nan)
    if not np.any(ok):
        return out
    if observer == "full":
        out[ok] = epsilon_cdpp(l[ok], priv.L_norm, m, c[ok], g[ok], alpha)
    else:
        out[ok] = epsilon_cdppp(l[ok], priv.paper_w[priv.idx][ok], m, c[ok], g[ok], alpha)
    return out


def tight_design_epsilon(priv: GainPrivacy, c: np.ndarray, g: np.ndarray, adjacency: Adjacency, *, bound: str = "vertex") -> np.ndarray:
    """Sound epsilon_i of every agent (inf where g_i is outside the accountant's domain)."""
    check_bound(bound)
    rho = priv.norms.radius()[priv.idx]
    ok = (g > rho) & (g > adjacency.alpha) & (g < 1)
    out = np.full(g.shape, np.inf)
    if np.any(ok):
        sub = tight_epsilon(priv.norms, priv.idx[ok], ExponentialSchedule(c[ok], g[ok]), adjacency, bound=bound)
        out[ok] = sub
    return out


def noise_schedule(priv: GainPrivacy, observer: str, accountant: str, c, eps_star: float, adjacency: Adjacency, floor: np.ndarray,
                   *, xtol: float = 4e-16, bound: str = "vertex"):
    """g_i (and c_i when c is None) for the budget under the chosen accountant.

    With c given: the smallest g_i >= floor_i meeting eps_star (Theorems 5 (design for a privacy budget, full order) /
    10 (design for a privacy budget, reduced order) for the paper's accountant).  With c None: g_i at the fastest rate the gains
    allow and the least c_i there.  ``bound`` selects the sound accountant's bound
    (:data:`dpdesign.privacy.BOUNDS`); the paper's accountant ignores it.
    """
    check_bound(bound)
    N = priv.idx.size
    m, alpha = adjacency.m, adjacency.alpha
    if c is None:
        lower = np.maximum(priv.norms.radius()[priv.idx], alpha)
        if accountant == "paper":
            lower = np.maximum(lower, priv.paper_l[priv.idx])
        g = np.maximum(floor, lower + G_MARGIN)
        g = np.minimum(g, ALMOST_ONE)
        if accountant == "tight":
            c = tight_amplitude(priv.norms, priv.idx, g, eps_star, adjacency, bound=bound)
        else:
            c = paper_design_epsilon(priv, observer, np.ones(N), g, m, alpha) / eps_star
        return g, c
    if accountant == "tight":
        return tight_decay(priv.norms, priv.idx, c, eps_star, adjacency, floor, xtol=xtol, bound=bound), c
    l = priv.paper_l[priv.idx]
    if observer == "full":
        g = paper_decay_full(l, priv.L_norm, c, eps_star, m, alpha)
    else:
        g = paper_decay_reduced(l, priv.paper_w[priv.idx], c, eps_star, m, alpha)
    return g, c


# --------------------------------------------------------------------------- switching graphs


def switching_amplitude(priv: SwitchingPrivacy, g: np.ndarray, eps_star: float, adjacency: Adjacency, *,
                        bound: str = "vertex") -> np.ndarray:
    """Least ``c_i`` with the switching epsilon (every signal) at most eps_star at the decays ``g_i`` (epsilon is 1/c)."""
    return switching_epsilon(priv, np.ones(priv.N), g, adjacency, bound=bound) / eps_star


def switching_noise_schedule(priv: SwitchingPrivacy, c, eps_star: float, adjacency: Adjacency, floor: np.ndarray,
                             *, bound: str = "vertex", xtol: float = 1e-6):
    """g_i (and c_i when c is None) meeting eps_star for every switching signal (the sound accountant only).

    With c given: the smallest g_i >= floor_i that meets it (:func:`switching_decay`).  With c
    None: g_i at the fastest rate the gains allow (``max(floor_i, max(rate_lyapunov_i, alpha) + G_MARGIN)``)
    and the least c_i there.

    Raises
    ------
    BudgetInfeasibleError
        From :func:`switching_decay`, naming the agents and the c_i, m or eps_star that would do.
    """
    check_bound(bound)
    if c is None:
        g = np.minimum(np.maximum(np.asarray(floor, dtype=float), np.maximum(priv.rate_domain, adjacency.alpha) + G_MARGIN), ALMOST_ONE)
        return g, switching_amplitude(priv, g, eps_star, adjacency, bound=bound)
    return switching_decay(priv, c, eps_star, adjacency, floor, bound=bound, xtol=xtol), np.asarray(c, dtype=float)
