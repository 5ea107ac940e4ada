"""The assembly of a :class:`~dpdesign.design.result.Design` from gains and a noise schedule, and its refusal.

A Design is built once from its inputs (the accounting, the conditions and the rate parts are
computed here and frozen); :func:`certified_or_refused` is the one exit of ``design_gains``.

References
----------
Zong et al., Theorems 1 (consensus, full order), 2 (mean-square rate, full order), 4 (private consensus, full order).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from dpdesign.budget.fixed import paper_design_epsilon, tight_design_epsilon
from dpdesign.budget.gaussian import gaussian_design_mu
from dpdesign.core.errors import InfeasibleDesignError, UnsoundClaimError, explain
from dpdesign.core.validation import readonly
from dpdesign.design.composition import composed_epsilon_i
from dpdesign.design.conditions import (
    fixed_conditions,
    fixed_rate_parts,
    switching_conditions,
    switching_rate_parts,
)
from dpdesign.design.parts import Accounting, GainPair, NoiseSchedule, Provenance, design_fields
from dpdesign.design.result import EPS_SLACK, Design, condition
from dpdesign.model.network.graph import Network
from dpdesign.model.switching import SwitchingNetwork
from dpdesign.model.system import System
from dpdesign.privacy.dynamics import gain_privacy
from dpdesign.privacy.switching_rates import SwitchingPrivacy
from dpdesign.synthesis.switched import SwitchingConsensus
from dpdesign.privacy.mechanism import Gaussian, Mechanism
from dpdesign.privacy.neighbouring import Neighbouring

__all__ = ["build_design", "build_switching_design", "certified_or_refused", "refusal", "refusal_error", "runs_condition"]


def build_design(system: System, network: Network, *, gains: GainPair, schedule: NoiseSchedule, neighbouring: Neighbouring,
                 provenance: Provenance) -> Design:
    """A fixed-graph Design: the gains and schedule priced by the sound (and the paper's) accountant, and certified."""
    cons, obs = gains.consensus, gains.observer
    priv = gain_privacy(system, network, cons.K, obs)
    g, c = readonly(schedule.g), readonly(schedule.c)
    schedule = replace(schedule, g=g, c=c)
    mechanism, runs, accountant, eps_star = schedule.mechanism, schedule.runs, provenance.accountant, provenance.eps_star
    mu = None
    notes = provenance.notes
    if isinstance(mechanism, Gaussian):
        mu = readonly(gaussian_design_mu(priv, c, g, neighbouring))
        eps_sound = mechanism.epsilon(mu)
        eps_paper = np.full(g.shape, np.nan)
        notes = (*notes, ("Gaussian noise: epsilon_i is the Gaussian mechanism's at delta with sensitivity mu_i (privacy.gaussian); "
                          "the paper's formulas are for Laplace noise; verify searches pairs by mu and audits the Gaussian "
                          "likelihood ratio"))
    else:
        eps_sound = tight_design_epsilon(priv, c, g, neighbouring)
        eps_paper = (np.full(g.shape, np.nan) if neighbouring.max_onset else
                     paper_design_epsilon(priv, obs.observer, c, g, neighbouring.m, neighbouring.alpha))
    eps = eps_sound if accountant != "paper" else eps_paper
    conds = fixed_conditions(network=network, cons=cons, obs=obs, priv=priv, g=g, c=c, eps_sound=eps_sound, eps_paper=eps_paper,
                             accountant=accountant, eps_star=eps_star if runs == 1 else None, alpha=neighbouring.alpha)
    if eps_star is not None and runs > 1:
        conds = (*conds, runs_condition(mechanism, eps, mu, runs, eps_star, accountant))
    accounting = Accounting(epsilon_i=readonly(eps), epsilon_i_tight=readonly(eps_sound), epsilon_i_paper=readonly(eps_paper), mu_i=mu)
    fields = design_fields(gains=gains, schedule=schedule, accounting=accounting, provenance=replace(provenance, notes=tuple(notes)),
                           m=neighbouring.m, alpha=neighbouring.alpha, max_onset=neighbouring.max_onset, rate_parts=fixed_rate_parts(cons, obs, g))
    return Design(system=system, network=network, conditions=conds, **fields)


def runs_condition(mechanism: Mechanism, eps: np.ndarray, mu: np.ndarray | None, runs: int, eps_star: float, accountant: str):
    """The budget over ``runs`` runs on the same data (:func:`dpdesign.compose`)."""
    total = composed_epsilon_i(mechanism, eps, mu, runs)
    value = float("nan") if np.any(np.isnan(total)) else float(np.max(total))
    rule = "Gaussian composition: sensitivity mu sqrt(R)" if isinstance(mechanism, Gaussian) else "basic composition: R epsilon"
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
                    "Use accountant='sound'; analyze(..., accountant='paper') still shows the paper's formula for comparison.")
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


def build_switching_design(system: System, network: SwitchingNetwork, *, gains: GainPair, certificate: SwitchingConsensus,
                           privacy: SwitchingPrivacy, schedule: NoiseSchedule, loss: np.ndarray, neighbouring: Neighbouring,
                           provenance: Provenance) -> Design:
    """A switching Design: ``loss`` is the sound loss of one run for every signal (epsilon_i, or a Gaussian design's mu_i).

    The accountant is the switching one, sound for every signal, so the design's accountant is "sound".
    """
    obs, mechanism, runs, eps_star = gains.observer, schedule.mechanism, schedule.runs, provenance.eps_star
    gaussian = isinstance(mechanism, Gaussian)
    mu = readonly(loss) if gaussian else None
    g, c, eps = readonly(schedule.g), readonly(schedule.c), readonly(mechanism.epsilon(loss))
    conds = switching_conditions(certificate, obs, privacy, g, c, eps, eps_star if runs == 1 else None, neighbouring.alpha)
    if eps_star is not None and runs > 1:
        conds = (*conds, runs_condition(mechanism, eps, mu, runs, eps_star, "sound"))
    notes = provenance.notes
    if gaussian:
        notes = (*notes, ("Gaussian noise on switching graphs: epsilon_i is the Gaussian mechanism's at delta with the sensitivity "
                          "mu_i for every switching signal (privacy.gaussian_switching); verify searches pairs by mu and audits "
                          "the Gaussian likelihood ratio"))
    nan = readonly(np.full(g.shape, np.nan))
    accounting = Accounting(epsilon_i=eps, epsilon_i_tight=eps, epsilon_i_paper=nan, mu_i=mu, switching_privacy=privacy)
    fields = design_fields(gains=gains, schedule=replace(schedule, g=g, c=c), accounting=accounting,
                           provenance=replace(provenance, accountant="sound", notes=tuple(notes)), m=neighbouring.m,
                           alpha=neighbouring.alpha, max_onset=neighbouring.max_onset, rate_parts=switching_rate_parts(certificate, obs, g))
    return Design(system=system, network=network, conditions=conds, **fields)
