"""The choice among the gain pairs of the privacy-aware search: fastest certified, Gaussian-priced, most accurate.

References
----------
Zong et al., Theorems 5 (design for a privacy budget, full order), 10 (design for a privacy budget, reduced order).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from dpdesign.budget.offset_schedule import accuracy_schedule
from dpdesign.budget.gaussian import gaussian_schedule
from dpdesign.core.errors import DpdesignError, InfeasibleDesignError, explain
from dpdesign.design.build import build_design, refusal
from dpdesign.design.parts import GainPair, Provenance
from dpdesign.design.request import DesignRequest
from dpdesign.design.result import Design
from dpdesign.design.search import JointSearch
from dpdesign.model.agreement import average_amplitude, deviation
from dpdesign.model.protocol import protocol_pair
from dpdesign.privacy.dynamics import gain_privacy
from dpdesign.privacy.neighbouring import schedule_start

__all__ = ["ACCURACY_CANDIDATES", "ACCURACY_SLOWDOWN", "GAUSSIAN_CANDIDATES", "certified_candidate", "default_max_rate",
           "gaussian_candidate", "most_accurate"]

#: Gain pairs of the auto search (fastest first) priced under Gaussian noise.
GAUSSIAN_CANDIDATES = 4

#: Why a search at the given c compares a Laplace epsilon with a sensitivity mu* (said beside that search's label).
_MU_BOUND = ("; an epsilon beside a sensitivity because, at the same noise scale, a pair's Laplace epsilon "
             "sum_k ||beta(k)||_1 / sigma(k) bounds its Gaussian sensitivity mu = (sum_k ||beta(k)||_2^2 / sigma(k)^2)^(1/2), "
             "so pairs within it have mu <= mu*, the largest sensitivity whose Gaussian mechanism meets (eps_star, delta)")


def gaussian_candidate(request: DesignRequest, searches: list[tuple[str, JointSearch]], notes: list[str]) -> Design:
    """``noise="gaussian"`` with ``method="auto"``: the fastest certified design among the searches' fastest gain pairs.

    ``searches`` are (what the search priced, the search); the gain searches price Laplace
    noise, so the design's notes say so and name the pair that won under Gaussian noise.
    """
    system, network, mechanism = request.system, request.network, request.mechanism
    search = searches[-1][1]
    notes = [*notes, *(f"{label} (Laplace accountant; its pairs are then priced under Gaussian noise){_MU_BOUND * ('mu*' in label)}:"
                       f"\n{s.summary()}" for label, s in searches)]
    best, first, reasons = None, None, []
    pairs = [cd for _, s in searches for cd in s.candidates[:GAUSSIAN_CANDIDATES]]
    for cand in pairs:
        priv = gain_privacy(system, network, cand.consensus.K, cand.observer)
        try:
            g, c = gaussian_schedule(priv, request.c, request.eps_star, mechanism.delta, request.relation, cand.floor, runs=request.runs)
        except DpdesignError as exc:
            reasons.append(exc)
            continue
        design = build_design(system, network, gains=GainPair(cand.consensus, cand.observer),
                              schedule=request.noise_schedule(g, c), neighbouring=request.relation,
                              provenance=Provenance("sound", "auto", request.eps_star, tuple(notes)))
        first = first or design
        if design.certified and (best is None or design.rate < best.rate):
            best = design
    if best is not None:
        chosen = (f"Gaussian pricing: the {len(pairs)} fastest pairs of the searches above priced under Gaussian noise; chosen: "
                  f"K {best.consensus.method}, L {(np.asarray(best.L).ravel().round(4) + 0.0).tolist()}, rate {best.rate:.4f} "
                  f"(max g_i {float(np.max(best.g)):.4f})")
        return replace(best, notes=(*best.notes, chosen))
    if first is not None:
        raise refusal(first)
    raise InfeasibleDesignError(explain("design", f"one of the {len(pairs) or 'searched'} fastest gain pairs whose Gaussian noise "
                                        "meets (eps_star, delta)", "none", _least_fix(reasons) if reasons else search.summary()))


def _least_fix(reasons: list[DpdesignError]) -> str:
    """The refusal, whole, of the pair that would need the least eps_star (the fastest pair's when none names one).

    Every pair's refusal names its own least c, largest m and least eps_star; the pair needing
    the least eps_star is the one a user should raise the budget for.  (The search's pairs depend
    on eps_star, so a search at a larger budget may find a pair that needs even less.)
    """
    budgets = [getattr(exc, "least_eps_star", None) for exc in reasons]
    known = [k for k, b in enumerate(budgets) if b is not None and np.isfinite(b)]
    k = min(known, key=lambda j: budgets[j], default=0)
    if k == 0:
        return f"For the fastest pair: {reasons[0]}"
    fastest = f" (The fastest pair needs eps_star above {budgets[0]:.4g}.)" if 0 in known else ""
    return f"For pair {k + 1} of {len(reasons)} (fastest first), which needs the least eps_star: {reasons[k]}{fastest}"


#: Gain pairs of the auto search (fastest first) that objective="accuracy" compares by their deviation.
ACCURACY_CANDIDATES = 6


#: Default rate ceiling of objective="accuracy": at most this many times the rate objective's
#: convergence time ``1 / (1 - rho)``, i.e. ``max_rate = 1 - (1 - rho) / ACCURACY_SLOWDOWN``.
ACCURACY_SLOWDOWN = 10.0


def default_max_rate(rate: float) -> float:
    """The default ``max_rate`` of objective="accuracy" from the rate objective's certified rate."""
    return float(1.0 - (1.0 - rate) / ACCURACY_SLOWDOWN)


def most_accurate(request: DesignRequest, search: JointSearch, best: Design, max_rate: float) -> Design:
    """``objective="accuracy"`` with ``method="auto"``: among the search's fastest gain pairs, each on
    its own accuracy schedule, the certified design whose noise moves the agreement least (the noise
    counted from the schedule's first noisy step)."""
    system, network, runs = request.system, request.network, request.runs
    start = schedule_start(request.schedule, request.observer)
    pairs = [(best.consensus, best.observer_gain)] + [(cd.consensus, cd.observer) for cd in search.candidates[1:]]
    chosen, least = None, np.inf
    for cons, obs in pairs[:ACCURACY_CANDIDATES]:
        priv = gain_privacy(system, network, cons.K, obs)
        floor = np.full(network.N, max(cons.radius, obs.radius))
        try:
            g, c = accuracy_schedule(priv, request.observer, request.eps_star / runs, request.relation, floor, system=system,
                                     coords=obs.coordinates,
                                     K=cons.K, network=network, max_rate=max_rate, start=start)
        except DpdesignError:
            continue
        design = build_design(system, network, gains=GainPair(cons, obs), schedule=request.noise_schedule(g, c),
                              neighbouring=request.relation, provenance=Provenance(request.accountant, "auto", request.eps_star, best.notes))
        A, B, back = protocol_pair(system, obs.coordinates)
        _, dev = deviation(A, B @ design.K, average_amplitude(network, design.c), design.g, back=back, start=start)
        if design.certified and dev < least:
            chosen, least = design, dev
    if chosen is None:
        raise InfeasibleDesignError(explain("objective", "an accuracy schedule for one of the search's gain pairs",
                                            "none certified", "Use objective='rate', or pass c."))
    return chosen


def certified_candidate(request: DesignRequest, search: JointSearch, notes: list[str]) -> Design:
    """Re-certify the search's candidates from scratch, best rate first; the first that holds, or a refusal."""
    notes = [*notes, search.summary()]
    first = None
    for cand in search.candidates:
        design = build_design(request.system, request.network, gains=GainPair(cand.consensus, cand.observer),
                              schedule=request.noise_schedule(cand.g, cand.c), neighbouring=request.relation,
                              provenance=Provenance(request.accountant, "auto", request.eps_star, tuple(notes)))
        if design.certified:
            return design
        first = first or design
    if first is None:
        raise InfeasibleDesignError(explain("design", "at least one (K, L) pair from the search", "none", search.summary()))
    raise refusal(first)
