"""Designs under initial-state neighbouring: their claim, their conditions and their gains.

``neighbouring="initial_state"`` protects each agent's initial state within l1 distance m
(:class:`~dpdesign.privacy.neighbouring.InitialState`), priced exactly by
:mod:`dpdesign.privacy.initial_state` (the worst of the 2n vertices ``+-m e_j``).  The paper has
no formula for this relation, so the claim is the sound one and ``epsilon_i_paper`` is nan.

:func:`build_initial_state_design` freezes a Design from gains and a schedule (what
:func:`dpdesign.analyze` and the budget solve return); :func:`design_initial_state` chooses the
gains for :func:`dpdesign.design_gains`: the gain pairs the privacy-aware search proposes
(fastest first) and the Riccati/LMI pair with the placed observer are each priced under
initial-state neighbouring, and the fastest certified design wins.

References
----------
Zong et al., Theorems 1 (consensus, full order), 2 (mean-square rate, full order), 4 (private consensus, full order) and
5 (design for a privacy budget, full order), with the initial-state accountant in place of the output one.
"""

from __future__ import annotations

import numpy as np

from dpdesign.budget.initial_state import initial_state_accuracy_schedule, initial_state_loss, initial_state_schedule
from dpdesign.core.citations import for_observer
from dpdesign.core.errors import DpdesignError, DpdesignInputError, InfeasibleDesignError, explain
from dpdesign.core.validation import readonly
from dpdesign.design.build import runs_condition
from dpdesign.design.candidates import default_max_rate
from dpdesign.design.conditions import _region_name as region_name
from dpdesign.design.conditions import fixed_rate_parts
from dpdesign.design.parts import Accounting, GainPair, NoiseSchedule, Provenance, design_fields
from dpdesign.design.request import DesignRequest
from dpdesign.design.result import EPS_SLACK, Condition, Design, condition
from dpdesign.design.search import privacy_aware_search
from dpdesign.model.agreement import average_amplitude, deviation, unit_deviation
from dpdesign.model.protocol import protocol_pair
from dpdesign.model.switching import SwitchingNetwork
from dpdesign.privacy.initial_state import initial_state_dynamics
from dpdesign.privacy.mechanism import LAPLACE, Gaussian, Mechanism
from dpdesign.privacy.neighbouring import Neighbouring, schedule_start
from dpdesign.synthesis.consensus import consensus_gain, given_consensus_gain
from dpdesign.synthesis.observer import observer_gain

__all__ = ["INITIAL_STATE_CANDIDATES", "analyze_initial_state", "build_initial_state_design", "design_gains_initial_state",
           "design_initial_state", "initial_state_conditions", "most_accurate_initial_state"]

#: Gain pairs of the auto search (fastest first) priced under initial-state neighbouring.
INITIAL_STATE_CANDIDATES = 6


def initial_state_conditions(network, cons, obs, radius: np.ndarray, g: np.ndarray, c: np.ndarray, eps: np.ndarray,
                             eps_star: float | None) -> tuple[Condition, ...]:
    """The named certificates of an initial-state design, from the gains to the claim (first failure first)."""
    full = obs.observer == "full"
    cite = lambda kind, number: for_observer(kind, number, obs.observer)  # noqa: E731 - a one-line citer
    rule = "dpdesign initial-state accountant (exact at the 2n vertices +-m e_j)"
    conds = [
        condition("observer: rho(A - LC)" if full else "observer: rho(A11 - Lbar A21)", obs.radius, 1.0, cite("Theorem", 1)),
        condition("consensus: rho(I (x) A - Lambda (x) BK)", cons.radius, 1.0, cite("Theorem", 1)),
    ]
    where = region_name(network)
    if cons.lyapunov is not None:
        conds.append(condition(f"consensus certificate: Lyapunov radius on {where}", cons.certified_radius, 1.0,
                               "Lyapunov (convex in lambda)"))
    elif not network.spectrum_exact:
        conds.append(condition(f"consensus certificate on {where}: none (not proven)", float("inf"), 1.0,
                               "Lyapunov (convex in lambda)"))
    conds += [
        condition("noise decays: max g_i", float(np.max(g)), 1.0, cite("Corollary", 1)),
        condition("initial-state accountant domain: max_i (rho(Phi_i) - g_i)",
                  float(np.max(radius - g)), 0.0, rule),
        condition("noise amplitudes finite: max_i c_i", float(np.max(c)) if np.all(np.isfinite(c)) else float("inf"), float("inf"),
                  "noise schedule b_i(k) = c_i g_i^k"),
        condition("claimed epsilon finite: max_i epsilon_i (initial state)",
                  float("nan") if np.any(np.isnan(eps)) else float(np.max(eps)), float("inf"), rule),
    ]
    if eps_star is not None:
        conds.append(condition("privacy: epsilon (initial state) <= eps_star", float(np.max(eps)), eps_star * (1 + EPS_SLACK), rule,
                               strict=False))
    return tuple(conds)


def build_initial_state_design(system, network, cons, obs, g, c, m, alpha, method, eps_star, notes=(), *,
                               mechanism: Mechanism = LAPLACE, runs: int = 1, schedule: str = "private_start") -> Design:
    """A frozen Design under initial-state neighbouring (``epsilon_i`` of one run; ``runs`` composes as for the output relation)."""
    dyn, idx = initial_state_dynamics(system, network, cons.K, obs)
    start = schedule_start(schedule, obs.observer)
    g, c = readonly(np.asarray(g, dtype=float)), readonly(np.asarray(c, dtype=float))
    loss = initial_state_loss(dyn, idx, c, g, m, start=start, mechanism=mechanism)
    mu = readonly(loss) if isinstance(mechanism, Gaussian) else None
    if mu is not None:
        notes = (*notes, "Gaussian noise: epsilon_i is the Gaussian mechanism's at delta with the initial-state sensitivity mu_i")
    eps = readonly(np.asarray(mechanism.epsilon(loss), dtype=float))
    radius = dyn.radius[idx]
    conds = initial_state_conditions(network, cons, obs, radius, g, c, eps, eps_star if runs == 1 else None)
    if eps_star is not None and runs > 1:
        conds = (*conds, runs_condition(mechanism, eps, mu, runs, eps_star, "sound"))
    nan = readonly(np.full(g.shape, np.nan))
    notes = (*notes, "initial-state neighbouring: the paper's formulas price output sequences, so 'eps paper' is n/a")
    fields = design_fields(gains=GainPair(cons, obs), schedule=NoiseSchedule(g, c, mechanism, runs, schedule),
                           accounting=Accounting(epsilon_i=eps, epsilon_i_tight=eps, epsilon_i_paper=nan, mu_i=mu),
                           provenance=Provenance("sound", method, eps_star, tuple(notes)), m=m, alpha=alpha, max_onset=None,
                           rate_parts=fixed_rate_parts(cons, obs, g), neighbouring="initial_state")
    return Design(system=system, network=network, conditions=conds, **fields)


def _schedule_for(system, network, cons, obs, c_arr, eps_star, m, mechanism: Mechanism, runs, schedule):
    """g and c for one gain pair: the initial-state budget solve (Laplace: eps_star / runs per run; Gaussian: mu*)."""
    dyn, idx = initial_state_dynamics(system, network, cons.K, obs)
    start = schedule_start(schedule, obs.observer)
    floor = np.full(network.N, max(cons.radius, obs.radius))
    target = mechanism.loss_target(eps_star, runs)
    if isinstance(mechanism, Gaussian):
        budget_of = lambda mu: float(mechanism.compose(np.array([mu]), runs)[0])  # noqa: E731
        return initial_state_schedule(dyn, idx, c_arr, target, m, floor, start=start, mechanism=mechanism, budget_of=budget_of)
    return initial_state_schedule(dyn, idx, c_arr, target, m, floor, start=start)


def design_initial_state(system, network, pairs, c_arr, eps_star, m, alpha, method, notes=(), *,
                         mechanism: Mechanism = LAPLACE, runs: int = 1, schedule: str = "private_start") -> Design:
    """The fastest certified design among gain pairs ``[(label, ConsensusGain, ObserverGain), ...]`` under initial-state neighbouring.

    Raises
    ------
    InfeasibleDesignError
        No pair gives a certified design; the refusal of the first pair (its numbers and fix) is named.
    """
    best, reasons = None, []
    for label, cons, obs in pairs:
        if cons.radius >= 1 or obs.radius >= 1:
            continue
        try:
            g, c = _schedule_for(system, network, cons=cons, obs=obs, c_arr=c_arr, eps_star=eps_star, m=m, mechanism=mechanism,
                                 runs=runs, schedule=schedule)
        except DpdesignError as exc:
            reasons.append(f"{label}: {exc}")
            continue
        design = build_initial_state_design(system, network, cons=cons, obs=obs, g=g, c=c, m=m, alpha=alpha, method=method,
                                            eps_star=eps_star,
                                            notes=(*notes, f"initial-state pricing of {len(pairs)} gain pair(s); kept: {label}"),
                                            mechanism=mechanism, runs=runs, schedule=schedule)
        if design.certified and (best is None or design.rate < best.rate):
            best = design
        elif not design.certified:
            reasons.append(f"{label}: failing {', '.join(design.failing)}")
    if best is None:
        why = reasons[0] if reasons else "no stable gain pair"
        raise InfeasibleDesignError(explain("design", "a gain pair whose noise meets eps_star for every initial-state pair",
                                            f"none of {len(pairs)} pair(s); the first: {why[:400]}",
                                            "Raise c or eps_star, lower m, or pass other gains K, L."))
    return best


def _no_switching(network) -> None:
    if isinstance(network, SwitchingNetwork):
        raise DpdesignInputError(explain("neighbouring", "'output' on switching graphs", "'initial_state'",
                                         "The initial-state accountant is for one fixed graph; pass one graph, or neighbouring='output'."))


def analyze_initial_state(request: DesignRequest) -> Design:
    """:func:`dpdesign.analyze` under initial-state neighbouring (fixed graphs)."""
    network = request.network
    _no_switching(network)
    obs = observer_gain(request.system, observer=request.observer, L=request.gains.L, T=request.T)
    Ac, Bc = request.consensus_pair
    cons = given_consensus_gain(Ac, Bc, request.gains.K, network, request.gains.lyapunov)
    return build_initial_state_design(request.system, network, cons=cons, obs=obs, g=request.g, c=request.c, m=request.m,
                                      alpha=request.alpha, method="given", eps_star=request.eps_star,
                                      mechanism=request.mechanism, runs=request.runs, schedule=request.schedule)


def design_gains_initial_state(request: DesignRequest) -> Design:
    """:func:`dpdesign.design_gains` under initial-state neighbouring: the candidate gain pairs, priced by the initial-state accountant.

    Pairs: ``method="auto"``: the privacy-aware search's fastest pairs (it ranks by the output
    relation; only its gains are used) and the Riccati and LMI consensus gains with the
    placed (or given) observer; ``"riccati"``/``"lmi"``: that gain with the placed observer.
    Given K and/or L are kept.  ``objective="accuracy"`` (c None): each pair on the point of its
    initial-state budget curve that moves the agreement least below ``max_rate`` (default: the rate
    objective's rate slowed ``ACCURACY_SLOWDOWN`` times), :func:`most_accurate_initial_state`.
    """
    system, network, observer, method, T = request.system, request.network, request.observer, request.method, request.T
    eps_star, m, alpha, runs, schedule = request.eps_star, request.m, request.alpha, request.runs, request.schedule
    K, L, poles, c_arr = request.gains.K, request.gains.L, request.gains.poles, request.c
    _no_switching(network)
    if method == "paper":
        raise DpdesignInputError(explain("method", "'auto', 'riccati' or 'lmi' with neighbouring='initial_state'", "'paper'",
                                         "The paper's recipe prices output sequences; use method='auto'."))
    Ac, Bc = request.consensus_pair
    obs = observer_gain(system, observer=observer, poles=poles, T=T, L=L)
    pairs, failures = [], []
    if K is not None:
        pairs.append(("K given", given_consensus_gain(Ac, Bc, K, network), obs))
    else:
        for name in (("riccati", "lmi") if method == "auto" else (method,)):
            try:
                pairs.append((f"K {name}, L placed", consensus_gain(Ac, Bc, network, method=name), obs))
            except DpdesignError as exc:  # kept: the refusal below names it when no pair is left
                failures.append(exc)
    notes = []
    if method == "auto":
        try:
            search = privacy_aware_search(system, network, observer=observer, T=T, eps_star=eps_star / runs, c=None,
                                          neighbouring=Neighbouring(m=m, alpha=alpha), accountant="sound",
                                          consensus_pair=(Ac, Bc), K=pairs[0][1] if K is not None else None, L=L, poles=poles)
            pairs += [(f"search pair {k + 1}: {cd.label}", cd.consensus, cd.observer)
                      for k, cd in enumerate(search.candidates[:INITIAL_STATE_CANDIDATES])]
        except DpdesignError as exc:
            notes.append(f"the privacy-aware search proposed no pair ({str(exc).split('. ')[0][:160]})")
    if not pairs:
        if failures:
            raise failures[0]
        raise InfeasibleDesignError(explain("K", "a consensus gain for the graph", "no candidate from the search",
                                            "Pass K, or use a better-connected graph."))
    fastest = design_initial_state(system, network, pairs, c_arr, eps_star, m, alpha, method, notes,
                                   mechanism=request.mechanism, runs=runs, schedule=schedule)
    if request.objective != "accuracy" or c_arr is not None:  # with c given both objectives coincide
        return fastest
    ceiling = default_max_rate(fastest.rate) if request.max_rate is None else request.max_rate
    return most_accurate_initial_state(system, network, pairs=pairs, eps_run=eps_star / runs, m=m, alpha=alpha,
                                       observer=observer, method=method, fastest=fastest, max_rate=ceiling, runs=runs,
                                       schedule=schedule)


def most_accurate_initial_state(system, network, pairs, eps_run: float, m, alpha, observer, method, fastest: Design,
                                max_rate: float, *, runs: int, schedule: str) -> Design:
    """``objective="accuracy"``: each gain pair on its own initial-state accuracy schedule with ``g_i <= max_rate``; the
    certified one whose noise moves the agreement least (the rate objective's design is a candidate when its g_i are
    below the ceiling, so the result is then never worse than it)."""
    start = schedule_start(schedule, observer)
    # max_rate caps the noise decays g_i (as for the output relation); the rate design competes only below it
    chosen, least = (fastest, _deviation(fastest, start)) if np.max(fastest.g) <= max_rate else (None, np.inf)
    for label, cons, obs in pairs:
        dyn, idx = initial_state_dynamics(system, network, cons.K, obs)
        A, B, back = protocol_pair(system, obs.coordinates)
        _, phi = unit_deviation(A, B @ cons.K, back=back, start=start)
        floor = np.full(network.N, max(cons.radius, obs.radius))
        g, c = initial_state_accuracy_schedule(dyn, idx, eps_run, m, floor, phi, start=start, max_rate=max_rate)
        design = build_initial_state_design(system, network, cons=cons, obs=obs, g=g, c=c, m=m, alpha=alpha, method=method,
                                            eps_star=eps_run * runs,
                                            notes=(f"accuracy objective (initial state): kept {label}, max_rate {max_rate:.4g}",),
                                            runs=runs, schedule=schedule)
        dev = _deviation(design, start)
        if design.certified and dev < least:
            chosen, least = design, dev
    if chosen is None:
        raise InfeasibleDesignError(explain("max_rate", "a ceiling on g_i that leaves some gain pair a certified schedule",
                                            f"{max_rate:g}", "Raise max_rate, or use objective='rate'."))
    return chosen


def _deviation(design: Design, start: int) -> float:
    A, B, back = protocol_pair(design.system, design.coordinates)
    return deviation(A, B @ design.K, average_amplitude(design.network, design.c), design.g, back=back, start=start)[1]
