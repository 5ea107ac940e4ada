"""Budget solver under Gaussian noise: the decay g_i (and amplitude c_i) that meets (eps_star, delta).

The Gaussian mechanism's epsilon at a fixed delta increases with its sensitivity mu
(:mod:`dpdesign.privacy.gaussian`), so a budget (eps_star, delta) over R runs on the same
data is the bound ``mu_i sqrt(R) <= mu_star`` with ``mu_star`` the largest sensitivity
whose mechanism is (eps_star, delta)-DP (R Gaussian mechanisms of sensitivity mu compose
to one of sensitivity ``mu sqrt(R)``).  ``mu_i = m U_i(g_i) / c_i`` with a unit
sensitivity ``U_i`` that decreases in g on ``(max(rho(M_i), alpha), 1)``: the least c_i
for a given g_i is explicit and g_i is a 1-D root, the same solve as the Laplace budget
(:func:`dpdesign.budget.decay.least_decay`) with mu in place of epsilon.  Its bracket uses
the l1 triangle bound, which bounds mu too (``||z||_2 <= ||z||_1``).

On switching graphs (:func:`gaussian_switching_schedule`) the unit sensitivity is the
switching Gaussian accountant's (:mod:`dpdesign.privacy.gaussian_switching`, every switching
signal), per class of agents with the same degree set; its "triangle" bound (one input
searched) is never below its vertex bound and brackets the root.

References
----------
Zong et al., Theorems 5 (design for a privacy budget, full order) and 10 (design for a privacy budget, reduced order), with the Laplace accountant replaced by the Gaussian one.
"""

from __future__ import annotations

import numpy as np

from dpdesign.budget.decay import G_MARGIN, least_decay
from dpdesign.budget.switching import signal_decay
from dpdesign.core.linalg import ALMOST_ONE
from dpdesign.core.validation import per_agent
from dpdesign.privacy.dynamics import GainPrivacy
from dpdesign.privacy.gaussian import (
    gaussian_epsilon,
    gaussian_mu,
    gaussian_sensitivity,
)
from dpdesign.privacy.gaussian_switching import class_mu, gaussian_switching_mu
from dpdesign.privacy.neighbouring import ExponentialSchedule, Neighbouring
from dpdesign.privacy.sound import tight_epsilon
from dpdesign.privacy.switching_rates import SwitchingPrivacy

__all__ = ["gaussian_design_epsilon", "gaussian_design_mu", "gaussian_schedule", "gaussian_switching_schedule", "gaussian_target"]


def gaussian_target(eps_star: float, delta: float, runs: int = 1) -> float:
    """The largest per-run sensitivity mu whose ``runs``-fold composition is (eps_star, delta)-DP."""
    return gaussian_mu(eps_star, delta) / np.sqrt(runs)


def gaussian_design_mu(priv: GainPrivacy, c: np.ndarray, g: np.ndarray, neighbouring: Neighbouring) -> np.ndarray:
    """Sound sensitivity mu_i of every agent (inf where g_i is outside the accountant's domain)."""
    rho = priv.norms.radius()[priv.idx]
    ok = (g > rho) & (g > neighbouring.alpha) & (g < 1)
    out = np.full(g.shape, np.inf)
    if np.any(ok):
        out[ok] = gaussian_sensitivity(priv.norms, priv.idx[ok], g[ok], neighbouring) / c[ok]
    return out


def gaussian_design_epsilon(mu: np.ndarray, delta: float, runs: int = 1) -> np.ndarray:
    """Per agent, the epsilon at delta of ``runs`` runs with sensitivity mu_i each (``mu_i sqrt(runs)``)."""
    return np.asarray(gaussian_epsilon(delta, np.asarray(mu, dtype=float) * np.sqrt(runs)), dtype=float).reshape(np.shape(mu))


def gaussian_schedule(priv: GainPrivacy, c, eps_star: float, delta: float, neighbouring: Neighbouring, floor: np.ndarray,
                      *, runs: int = 1, xtol: float = 4e-16) -> tuple[np.ndarray, np.ndarray]:
    """g_i (and c_i when c is None) meeting (eps_star, delta) over ``runs`` runs under Gaussian noise.

    With c given: the least ``g_i >= floor_i`` with ``mu_i sqrt(runs) <= mu_star``.  With c
    None: g_i at the fastest rate the gains allow and the least c_i there
    (``c_i = m U_i(g_i) sqrt(runs) / mu_star``).

    Raises
    ------
    BudgetInfeasibleError
        Even ``g -> 1`` misses the budget (the message is in terms of mu, the sensitivity).
    """
    target = gaussian_target(eps_star, delta, runs)
    idx = priv.idx
    lower = np.maximum(priv.norms.radius()[idx], neighbouring.alpha)
    if c is None:
        g = np.minimum(np.maximum(floor, lower + G_MARGIN), ALMOST_ONE)
        return g, gaussian_sensitivity(priv.norms, idx, g, neighbouring) / target
    c = np.asarray(c, dtype=float)
    keys, inverse = np.unique(np.column_stack([idx, c]), axis=0, return_inverse=True)
    k_idx, k_c = keys[:, 0].astype(int), keys[:, 1]

    def unit(rows: np.ndarray, g: np.ndarray, which: str) -> np.ndarray:
        if which == "triangle":  # the l1 triangle bound also bounds mu
            return tight_epsilon(priv.norms, k_idx[rows], ExponentialSchedule(np.ones(rows.size), g), neighbouring, bound="triangle")
        return gaussian_sensitivity(priv.norms, k_idx[rows], g, neighbouring)

    key_lower = np.maximum(priv.norms.radius()[k_idx], neighbouring.alpha)
    g = least_decay(unit, k_idx, k_c, key_lower, inverse.ravel(), floor, target, neighbouring.m, bound="vertex", xtol=xtol,
                    setting=f"(Gaussian accountant: the budget is the sensitivity mu <= {target:.6g} per run)",
                    budget_of=lambda mu: float(gaussian_epsilon(delta, mu * np.sqrt(runs))))
    return g, c


def gaussian_switching_schedule(priv: SwitchingPrivacy, c, eps_star: float, delta: float, neighbouring: Neighbouring,
                                floor: np.ndarray, *, runs: int = 1, xtol: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """g_i (and c_i when c is None) meeting (eps_star, delta) over ``runs`` runs for every switching signal.

    With c given: the least ``g_i >= floor_i`` with ``mu_i sqrt(runs) <= mu_star``
    (:func:`~dpdesign.budget.decay.least_decay` on the switching Gaussian unit sensitivity, one
    root per (class, c_i)).  With c None: g_i at the fastest rate the gains allow
    (``max(floor_i, max(rate_domain_i, alpha) + G_MARGIN)``) and the least c_i there.

    Raises
    ------
    BudgetInfeasibleError
        Even ``g -> 1`` misses the budget (in terms of mu), or some class's dynamics do not
        contract under every signal.
    """
    target = gaussian_target(eps_star, delta, runs)
    floor = np.broadcast_to(np.asarray(floor, dtype=float), (priv.N,))
    if c is None:
        g = np.minimum(np.maximum(floor, np.maximum(priv.rate_domain, neighbouring.alpha) + G_MARGIN), ALMOST_ONE)
        return g, gaussian_switching_mu(priv, np.ones(priv.N), g, neighbouring) / target
    c = per_agent("c", c, priv.N)
    g = signal_decay(priv, c, target, neighbouring, floor, class_mu, bound="vertex", xtol=xtol,
                     setting=f"for every switching signal (Gaussian accountant: the budget is the sensitivity mu <= {target:.6g} per run)",
                     budget_of=lambda mu: float(gaussian_epsilon(delta, mu * np.sqrt(runs))))
    return g, c
