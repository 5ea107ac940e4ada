"""Budget solver under initial-state neighbouring: the decay g_i (and amplitude c_i) that meets eps_star.

The initial-state loss is ``m U_i(g) / c_i`` again, with the unit loss ``U_i`` of
:func:`dpdesign.privacy.initial_state.initial_state_unit` (epsilon for Laplace noise, the
sensitivity mu for Gaussian noise), decreasing in g on ``(rho(Phi_i), 1)``: each term
``||w(k)||/g^k`` decreases in g.  So, as for the output relation, the least c_i for a
given g_i is explicit and the least g_i for a given c_i is one bracketed root per (degree,
c_i), :func:`dpdesign.budget.decay.least_decay` (the unit loss is exact, so its "triangle"
and "vertex" bounds are the same function).

References
----------
Zong et al., Theorems 5 (design for a privacy budget, full order) and 10 (design for a privacy budget, reduced order),
with the initial-state accountant in place of the output one.
"""

from __future__ import annotations

import numpy as np
import scipy.optimize

from dpdesign.budget.decay import G_MARGIN, least_decay
from dpdesign.core.linalg import ALMOST_ONE
from dpdesign.privacy.initial_state import InitialStateDynamics, initial_state_unit
from dpdesign.privacy.mechanism import LAPLACE, Mechanism

__all__ = ["initial_state_accuracy_schedule", "initial_state_loss", "initial_state_schedule"]


def _norm(mechanism: Mechanism) -> str:
    """The norm the mechanism's accountant sums the broadcast shift in (Laplace l1, Gaussian l2)."""
    return f"l{mechanism.norm}"


def initial_state_loss(dyn: InitialStateDynamics, idx: np.ndarray, c: np.ndarray, g: np.ndarray, m: float, *, start: int,
                       mechanism: Mechanism = LAPLACE) -> np.ndarray:
    """Per agent, the sound (and exact to 1e-12) epsilon_i (Laplace) or mu_i (Gaussian) of the schedule ``c_i g_i^k``, k >= start.

    ``inf`` where ``g_i`` is outside ``(rho(Phi_i), 1)``.
    """
    g = np.asarray(g, dtype=float)
    c = np.asarray(c, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return m * initial_state_unit(dyn, idx, g, start=start, norm=_norm(mechanism)) / c


def initial_state_schedule(dyn: InitialStateDynamics, idx: np.ndarray, c, target: float, m: float, floor: np.ndarray, *,
                           start: int, mechanism: Mechanism = LAPLACE, xtol: float = 4e-16,
                           budget_of=None) -> tuple[np.ndarray, np.ndarray]:
    """g_i (and c_i when c is None) with initial-state loss at most ``target`` (epsilon, or mu for Gaussian noise).

    With c None: g_i at the fastest rate the gains allow, ``max(floor_i, rho(Phi_i) + G_MARGIN)``,
    and the least c_i there.  With c given: the least such ``g_i >= floor_i`` meeting the target.

    Raises
    ------
    BudgetInfeasibleError
        Even ``g -> 1`` misses the target, or the difference system does not contract.
    """
    idx = np.asarray(idx)
    norm = _norm(mechanism)
    lower_agent = dyn.radius[idx]
    if c is None:
        g = np.minimum(np.maximum(floor, lower_agent + G_MARGIN), ALMOST_ONE)
        return g, m * initial_state_unit(dyn, idx, g, start=start, norm=norm) / target
    c = np.asarray(c, dtype=float)
    keys, inverse = np.unique(np.column_stack([idx, c]), axis=0, return_inverse=True)
    k_idx, k_c = keys[:, 0].astype(int), keys[:, 1]

    def unit(rows: np.ndarray, g: np.ndarray, which: str) -> np.ndarray:
        # exact: the same value for either bound name
        return m * initial_state_unit(dyn, k_idx[rows], g, start=start, norm=norm)

    g = least_decay(unit, k_idx, k_c, dyn.radius[k_idx], inverse.ravel(), floor, target, m, bound="triangle", xtol=xtol,
                    setting="(initial-state accountant)", budget_of=budget_of)
    return g, c


def initial_state_accuracy_schedule(dyn: InitialStateDynamics, idx: np.ndarray, eps_star: float, m: float, floor: np.ndarray,
                                    phi, *, start: int, max_rate: float | None = None,
                                    grid: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """The point of the initial-state budget curve ``c_i = m U_i(g_i) / eps_star`` that moves the agreement least.

    As for the output relation (:func:`dpdesign.budget.offset_schedule.accuracy_schedule`), the deviation
    is ``sum_j (r_j d_j)^2 c_j^2 phi(g_j)`` with ``phi`` the unit response of
    :func:`dpdesign.model.agreement.unit_deviation` (counting the noise from ``start``), so each degree
    class minimises ``U(g)^2 phi(g)`` on ``[rho(Phi) + G_MARGIN, max_rate]`` (noise that decays faster than
    the gains' own rate ``floor`` costs no speed): a grid, then a bounded Brent search around its best
    point; the rate objective's g (``max(floor, rho(Phi) + G_MARGIN)``) is always a candidate.

    Returns
    -------
    g, c : (N,) arrays; every agent meets eps_star with equality.
    """
    idx = np.asarray(idx)
    floor = np.asarray(floor, dtype=float)
    classes = np.unique(idx)
    # the search runs down to the accountant's limit rho(Phi) + G_MARGIN: noise decaying faster than the gains' own rate
    # does not slow the protocol, and a secret that leaves in a few steps (deadbeat gains) is cheapest with g -> 0
    lower = np.minimum(dyn.radius[classes] + G_MARGIN, ALMOST_ONE)
    rate_g = np.minimum(np.maximum(lower, [float(np.max(floor[idx == k])) for k in classes]), ALMOST_ONE)
    hi = ALMOST_ONE if max_rate is None else min(float(max_rate), ALMOST_ONE)
    g_class = np.minimum(rate_g, hi)

    def cost(k: int, g: float) -> float:
        u = float(initial_state_unit(dyn, [k], [g], start=start)[0])
        with np.errstate(over="ignore", invalid="ignore"):
            return u * u * float(phi(np.array([g]))[0]) if np.isfinite(u) else np.inf

    for a, k in enumerate(classes):
        if hi <= lower[a]:
            continue
        best_g = float(g_class[a])
        best = cost(int(k), best_g)  # the rate objective's g is a candidate
        points = np.linspace(lower[a], hi, grid)
        values = np.array([cost(int(k), float(x)) for x in points])
        j = int(np.argmin(values))
        if values[j] < best:
            best_g, best = float(points[j]), float(values[j])
        left, right = points[max(j - 1, 0)], points[min(j + 1, grid - 1)]
        if right > left and np.isfinite(values[j]):
            res = scipy.optimize.minimize_scalar(lambda x: cost(int(k), float(x)), bounds=(left, right), method="bounded",
                                                 options={"xatol": 1e-6 * right})
            if np.isfinite(res.fun) and res.fun < best:
                best_g = float(res.x)
        g_class[a] = best_g
    g = g_class[np.searchsorted(classes, idx)]
    return g, m * initial_state_unit(dyn, idx, g, start=start) / eps_star
