"""The assembly of a :class:`~dpdesign.design.result.Design` from gains and a noise schedule, and its refusal.

A Design is built once from its inputs (the accounting, the conditions and the rate parts are
computed here and frozen); :func:`certified_or_refused` is the one exit of ``design_gains``.

References
----------
Zong et al., Theorems 1 (consensus, full order), 2 (mean-square rate, full order), 4 (private consensus, full order).
"""

from __future__ import annotations

import numpy as np

from dpdesign.budget.fixed import paper_design_epsilon, tight_design_epsilon
from dpdesign.budget.gaussian import gaussian_design_epsilon, gaussian_design_mu
from dpdesign.core.errors import InfeasibleDesignError, UnsoundClaimError, explain
from dpdesign.core.validation import readonly
from dpdesign.design.composition import composed_epsilon_i
from dpdesign.design.conditions import (
    fixed_conditions,
    fixed_rate_parts,
    switching_conditions,
    switching_rate_parts,
)
from dpdesign.design.result import EPS_SLACK, Design, condition
from dpdesign.privacy.dynamics import gain_privacy
from dpdesign.privacy.neighbouring import Neighbouring

__all__ = ["build_design", "build_switching_design", "certified_or_refused", "refusal", "refusal_error", "runs_condition"]


def build_design(system, network, cons, obs, g, c, m, alpha, observer, accountant, method, eps_star, max_onset, notes=(), *,
                 noise: str = "laplace", delta: float | None = None, runs: int = 1, schedule: str = "private_start") -> Design:
    """A frozen Design under output neighbouring.

    ``schedule`` ("private_start" or "paper") only drops noise on steps no pair moves (the
    full-order observer's k = 0, where ``beta(0) = 0``), so the output accountant's epsilon
    is the same for both (:func:`dpdesign.privacy.neighbouring.first_private_step`).
    """
    priv = gain_privacy(system, network, cons.K, obs)
    neighbouring = Neighbouring(m=m, alpha=alpha, max_onset=max_onset)
    g, c = readonly(g), readonly(c)
    mu = None
    if noise == "gaussian":
        mu = readonly(gaussian_design_mu(priv, c, g, neighbouring))
        eps_sound = gaussian_design_epsilon(mu, delta)
        eps_paper = np.full(g.shape, np.nan)
        notes = (*notes, ("Gaussian noise: epsilon_i is the Gaussian mechanism's at delta with sensitivity mu_i (privacy.gaussian); "
                          "the paper's formulas are for Laplace noise; verify searches pairs by mu and audits the Gaussian "
                          "likelihood ratio"))
    else:
        eps_sound = tight_design_epsilon(priv, c, g, neighbouring)
        eps_paper = np.full(g.shape, np.nan) if max_onset else paper_design_epsilon(priv, observer, c, g, m, alpha)
    eps = eps_sound if accountant != "paper" else eps_paper
    conds = fixed_conditions(network, cons, obs, priv, g, c, eps_sound, eps_paper, accountant, eps_star if runs == 1 else None, alpha)
    if eps_star is not None and runs > 1:
        conds = (*conds, runs_condition(noise, eps, mu, delta, runs, eps_star, accountant))
    parts = fixed_rate_parts(cons, obs, g)
    coords = obs.coordinates
    return Design(system, network, readonly(cons.K), readonly(obs.L), None if coords is None else readonly(coords.T), g, c, m, alpha,
                  observer, accountant, method, eps_star, readonly(eps), readonly(eps_sound), readonly(eps_paper), max(parts.values()),
                  parts, conds, cons, obs, max_onset, tuple(notes), noise=noise, delta=delta, mu_i=mu, runs=runs, schedule=schedule)


def runs_condition(noise: str, eps: np.ndarray, mu: np.ndarray | None, delta: float | None, runs: int, eps_star: float,
                   accountant: str):
    """The budget over ``runs`` runs on the same data (:func:`dpdesign.compose`)."""
    total = composed_epsilon_i(noise, eps, mu, delta, runs)
    value = float("nan") if np.any(np.isnan(total)) else float(np.max(total))
    rule = "Gaussian composition: sensitivity mu sqrt(R)" if noise == "gaussian" else "basic composition: R epsilon"
    return condition(f"privacy over {runs} runs: epsilon ({accountant}) <= eps_star", value, eps_star * (1 + EPS_SLACK), rule,
                     strict=False)


def refusal(design: Design) -> InfeasibleDesignError:
    """Why a built design is not returned, with its numbers and what to do.

    The refused Design rides along as ``error.design`` so that it can be inspected
    (never used by mistake: it is only reachable by catching the error).
    """
    error = refusal_error(design)
    error.design = design
    return error


def refusal_error(design: Design) -> InfeasibleDesignError:
    failing = [c for c in design.conditions if c.required and not c.holds]
    if any(c.name.startswith("no adjacent pair") for c in failing) and np.all(np.isfinite(design.epsilon_i)):
        i = int(np.argmax(design.epsilon_i_tight / design.epsilon_i))
        return UnsoundClaimError(
            explain("accountant", "a claim no adjacent pair can beat (sound epsilon_i <= claimed epsilon_i)",
                    f"agent {i}: the {design.accountant} accountant claims {design.epsilon_i[i]:.6g}, the sound accountant gives "
                    f"{design.epsilon_i_tight[i]:.6g}",
                    "Use accountant='tight' (sound); analyze(..., accountant='paper') still shows the paper's formula for comparison.")
        )
    # Conditions are ordered from the gains to the claim: the first failure is the cause, the rest follow from it.
    first = failing[0]
    text = f"{first.name} = {first.value:.6g} (bound {first.bound:.6g}, {first.theorem})"
    if len(failing) > 1:
        text += f", and as a consequence {len(failing) - 1} more: " + "; ".join(c.name.split(":")[0] for c in failing[1:])
    if first.name.startswith("paper:"):
        fix = ("The paper's corollary needs l_i < g_i < 1 (v_i for the reduced observer), which these gains cannot meet; "
               "use accountant='tight' (sound, defined whenever rho(M_i) < g_i) or method='auto'.")
    else:
        fix = "Use method='auto' with accountant='tight', raise c or eps_star, or pass other gains."
    return InfeasibleDesignError(explain("design", "every required condition to hold with finite epsilon_i, c_i and g_i", text, fix))


def certified_or_refused(design: Design) -> Design:
    """The one exit of design_gains: a certified design, or the refusal that says why."""
    if not design.certified:
        raise refusal(design)
    return design


def build_switching_design(system, network, cons, cert, obs, priv, g, c, eps, m, alpha, method, eps_star, max_onset, notes=(), *,
                           noise: str = "laplace", delta: float | None = None, mu: np.ndarray | None = None,
                           runs: int = 1, schedule: str = "private_start") -> Design:
    """A switching Design: ``eps`` is the sound epsilon_i of one run for every signal (Gaussian: at delta, from ``mu``)."""
    g, c, eps = readonly(g), readonly(c), readonly(eps)
    conds = switching_conditions(cert, obs, priv, g, c, eps, eps_star if runs == 1 else None, alpha)
    if eps_star is not None and runs > 1:
        conds = (*conds, runs_condition(noise, eps, mu, delta, runs, eps_star, "tight"))
    if noise == "gaussian":
        notes = (*notes, ("Gaussian noise on switching graphs: epsilon_i is the Gaussian mechanism's at delta with the sensitivity "
                          "mu_i for every switching signal (privacy.gaussian_switching); verify searches pairs by mu and audits "
                          "the Gaussian likelihood ratio"))
    parts = switching_rate_parts(cert, obs, g)
    coords = obs.coordinates
    nan = readonly(np.full(g.shape, np.nan))
    return Design(system, network, readonly(cons.K), readonly(obs.L), None if coords is None else readonly(coords.T), g, c, m, alpha,
                  obs.observer, "tight", method, eps_star, eps, eps, nan, max(parts.values()), parts, conds, cons, obs, max_onset,
                  tuple(notes), priv, noise=noise, delta=delta, mu_i=None if mu is None else readonly(mu), runs=runs,
                  schedule=schedule)
