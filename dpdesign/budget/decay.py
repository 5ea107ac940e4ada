"""The least noise decay that meets a budget: the solve the fixed and the switching budgets share.

For the sound accountants epsilon is ``U(g) / c`` with a unit loss U (c = 1) that decreases
in g on the accountant's domain, so for a given amplitude the least decay meeting eps_star
is one bracketed root per (unit loss, c) pair, a "key".  :func:`least_decay` finds it for
every key at once: the keys are checked at ``g -> 1`` (refused, naming what would reach the
budget, when even that misses it), the triangle bound's root is found first (it is never
below the vertex bound, so its root meets the budget and brackets the vertex root), and
the vertex root is then found per unit loss by the Illinois method on ``log U(g) - log
target``, every evaluation kept so that each target starts from the tightest bracket.  The
unit loss is the fixed accountant (:func:`dpdesign.budget.fixed.tight_decay`) or the
switching one (:func:`dpdesign.budget.switching.switching_decay`).

References
----------
Zong et al., Theorems 5 (design for a privacy budget, full order) and 10 (design for a privacy budget, reduced order).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from dpdesign.core.errors import BudgetInfeasibleError, explain
from dpdesign.core.linalg import ALMOST_ONE
from dpdesign.core.roots import bracketed_root

__all__ = ["G_MARGIN", "UnitLoss", "agents_text", "least_decay", "not_contracting", "unreachable_budget"]

#: g is kept this far above the singular point max(rho(M_i), alpha) (or the switching rate) when it is chosen.
G_MARGIN = 1e-3
#: Most bisection steps of the triangle root (the bracket reaches machine precision in about 55).
_TRIANGLE_STEPS = 200

#: ``unit(rows, g, bound)``: the unit loss (c = 1) of the keys ``rows`` at the decays ``g`` under ``bound``.
UnitLoss = Callable[[np.ndarray, np.ndarray, str], np.ndarray]


def agents_text(agents: np.ndarray, values: np.ndarray, fmt: str = ".4g", limit: int = 6) -> str:
    parts = [f"agent {int(i)}: {values[k]:{fmt}}" for k, i in enumerate(agents[:limit])]
    return ", ".join(parts) + (f" (and {agents.size - limit} more)" if agents.size > limit else "")


def not_contracting(agents: np.ndarray, lower: np.ndarray, setting: str) -> BudgetInfeasibleError:
    """The refusal when some agents' loss is infinite at every ``g < 1``: no amplitude, envelope or budget helps.

    ``lower`` is each named agent's singular point ``max(rho(M_i), alpha)`` (at least 1, or a
    loss that diverges all the same).
    """
    return BudgetInfeasibleError(
        explain("eps_star", f"a budget reachable with noise decay g_i < 1 {setting}",
                f"no finite epsilon_i at any g_i < 1 for {agents.size} agent(s): the estimate-difference dynamics "
                f"do not contract (max(rho(M_i), alpha): {agents_text(agents, lower)})",
                "No c, m or eps_star helps: choose gains K, L whose difference dynamics are stable (rho(M_i) < 1), "
                "e.g. method='auto'.")
    )


def unreachable_budget(agents: np.ndarray, c: np.ndarray, eps_at_one: np.ndarray, eps_star: float, m: float,
                       setting: str, budget_of: Callable[[float], float] | None = None) -> BudgetInfeasibleError:
    """The refusal when even ``g -> 1`` misses eps_star: the least c_i, the largest m and the least eps_star that would do.

    ``eps_at_one`` is each named agent's loss at ``g -> 1`` with its amplitude ``c`` (epsilon,
    or with ``budget_of`` the Gaussian sensitivity mu, ``eps_star`` then being its target and
    ``budget_of(mu)`` the eps_star that mu meets); both scale as m / c, so the least c and the
    largest m follow; ``setting`` says under what the budget is reached ("(tight accountant)",
    "for every switching signal").
    """
    worst = float(np.max(eps_at_one))
    what = "epsilon_i" if budget_of is None else "the sensitivity mu_i"
    least_budget = worst if budget_of is None else budget_of(worst)
    error = BudgetInfeasibleError(
        explain("eps_star", f"a budget reachable with noise decay g_i < 1 {setting}",
                f"even g_i -> 1 gives {what} above {eps_star:g} for {agents.size} agent(s) (least {float(np.min(eps_at_one)):.4g})",
                f"Raise c above: {agents_text(agents, c * eps_at_one / eps_star)}; "
                f"or lower m below {m * eps_star / worst:.4g}; "
                f"or raise eps_star above {least_budget:.4g}.")
    )
    error.least_eps_star = float(least_budget)
    return error


def least_decay(unit: UnitLoss, groups: np.ndarray, c: np.ndarray, lower: np.ndarray, inverse: np.ndarray, floor: np.ndarray,
                eps_star: float, m: float, *, bound: str, xtol: float, setting: str,
                refuse: Callable[[np.ndarray], Exception] | None = None,
                budget_of: Callable[[float], float] | None = None) -> np.ndarray:
    """Per agent, the least ``g_i >= max(floor_i, lower + G_MARGIN)`` with ``unit(g_i) / c <= eps_star``.

    Parameters
    ----------
    unit : the unit loss of the keys (:data:`UnitLoss`), decreasing in g above ``lower``.
    groups : (K,) keys with the same label share the unit loss (they differ in c only).
    c : (K,) the keys' amplitudes.
    lower : (K,) the singular point of each key's accountant (``max(rho(M_i), alpha)``).
    inverse : (N,) each agent's key.
    floor : (N,) least decays allowed (the gains' own rate).
    eps_star, m : the budget and the envelope amplitude (named in a refusal).
    bound : "vertex" or "triangle".
    xtol : relative width at which a bracket stops; the returned g always meets the budget.
    setting : for the refusal (:func:`unreachable_budget`).
    refuse : called with the keys whose loss is infinite even at ``g -> 1``; its exception
        is raised instead of the generic refusal.
    budget_of : when the unit loss is not epsilon itself (the Gaussian accountant's sensitivity
        mu), the least eps_star a value of it meets; a refusal names that eps_star.

    Returns
    -------
    ndarray (N,)

    Raises
    ------
    BudgetInfeasibleError
        Even ``g -> 1`` misses eps_star (or what ``refuse`` returns).
    """
    K = c.size
    keys = np.arange(K)
    reachable = lower < ALMOST_ONE
    one = np.full(K, ALMOST_ONE)
    tri_one = np.full(K, np.inf)
    if np.any(reachable):
        tri_one[reachable] = unit(keys[reachable], one[reachable], "triangle") / c[reachable]
    at_one = tri_one.copy()
    # The vertex bound is never above the triangle bound: evaluate it only where the triangle bound fails.
    retry = reachable & (at_one > eps_star)
    if bound == "vertex" and np.any(retry):
        at_one[retry] = unit(keys[retry], one[retry], "vertex") / c[retry]
    if refuse is not None and np.any(~np.isfinite(at_one)):
        raise refuse(np.flatnonzero(~np.isfinite(at_one)))
    stuck = ~reachable | ~np.isfinite(at_one)
    if np.any(stuck[inverse]):
        agents = np.flatnonzero(stuck[inverse])
        raise not_contracting(agents, lower[inverse][agents], setting)
    bad = at_one > eps_star
    if np.any(bad):
        agents = np.flatnonzero(bad[inverse])
        raise unreachable_budget(agents, c[inverse][agents], at_one[inverse][agents], eps_star, m, setting, budget_of)
    # The loss series needs a horizon ~ 1/log(g/rho(M)): never search below the agents'
    # floor (the gains' own rate) nor within G_MARGIN of the singular point.
    low = np.full(K, ALMOST_ONE)
    np.minimum.at(low, inverse, np.asarray(floor, dtype=float))
    low = np.minimum(np.maximum(low, lower + G_MARGIN), ALMOST_ONE)
    done = unit(keys, low, "triangle") / c <= eps_star
    hi = np.where(done, low, ALMOST_ONE)
    active = np.flatnonzero(~done & (tri_one <= eps_star))  # the vertex-only-feasible keys keep hi = ALMOST_ONE
    if active.size:
        hi[active] = bracketed_root(lambda g, rows: unit(active[rows], g, "triangle") / c[active[rows]] - eps_star,
                                    low[active], hi[active], xtol=xtol, method="bisect", steps=_TRIANGLE_STEPS)
    if bound == "vertex":
        for label in np.unique(groups[~done]):
            rows = np.flatnonzero((groups == label) & ~done)
            first = rows[:1]
            hi[rows] = _unit_roots(lambda g: float(unit(first, np.array([g]), "vertex")[0]), c[rows] * eps_star, low[rows],
                                   hi[rows], xtol)
    return np.maximum(hi[inverse], floor)


def _unit_roots(U: Callable[[float], float], targets: np.ndarray, lows: np.ndarray, highs: np.ndarray, xtol: float) -> np.ndarray:
    """Per target, the least g in [low, high] with the vertex loss U(g) (c = 1) at most the target.

    ``U(high) <= target`` is known (the triangle bound meets it, or the check at g -> 1).
    Every evaluation of U is kept, so each target starts from the tightest bracket the
    earlier ones left; within it the Illinois method on ``log U - log target`` stops when
    ``U(hi)`` is within max(1e-10, xtol) of the target (relative: searches with xtol 1e-7
    stop earlier than the final schedule) or the bracket is below xtol.  hi always meets
    the target.
    """
    seen: dict[float, float] = {}

    def value(g: float) -> float:
        if g not in seen:
            seen[g] = U(g)
        return seen[g]

    out = np.empty(targets.size)
    for k in np.argsort(-targets):  # largest target first: its root is lowest, its bracket the widest
        target, low = float(targets[k]), float(lows[k])
        if value(low) <= target:
            out[k] = low
            continue
        above = [g for g, u in seen.items() if u > target and g >= low]
        below = [g for g, u in seen.items() if u <= target and g <= highs[k]] + [float(highs[k])]
        out[k] = bracketed_root(lambda g: float(np.log(value(g) / target)), max(above), min(below), xtol=xtol,
                                ftol=max(1e-10, xtol))
    return out
