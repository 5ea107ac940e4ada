"""The user's entry points: :func:`design_gains`, :func:`analyze` and the frozen :class:`Design`.

Data flows one way: model -> synthesis -> accounting -> budget -> Design.  A Design
holds its inputs, gains, noise schedule, per-agent epsilon, rate, and the named
conditions that certify it; nothing in it is recomputed later.

References
----------
Zong et al., Theorems 1 (consensus, full order), 2 (mean-square rate, full order), 4 (private consensus, full order), 5 (design for a privacy budget, full order), 10 (design for a privacy budget, reduced order) and Corollaries 5 (closed-form epsilon, full order), 10 (closed-form epsilon, reduced order).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from dpdesign.budget.accuracy import accuracy_schedule
from dpdesign.budget.fixed import noise_schedule
from dpdesign.budget.gaussian import gaussian_schedule, gaussian_target
from dpdesign.core.errors import (
    DpdesignError,
    DpdesignInputError,
    InfeasibleDesignError,
    explain,
)
from dpdesign.core.validation import (
    as_matrix,
    choice,
    open_unit_interval,
    per_agent,
    positive_finite,
)
from dpdesign.design.accuracy import Accuracy, design_accuracy
from dpdesign.design.arguments import (
    ACCOUNTANTS,
    METHODS,
    NOISES,
    OBSERVERS,
    RECORD_METHODS,
    check_objective,
    consensus_pair,
    gain_shapes,
    require_transform,
    split_model,
    switching_options,
    switching_runs,
    validate_common,
    validate_noise,
    validate_relation,
)
from dpdesign.design.build import (
    build_design,
    build_switching_design,
    certified_or_refused,
    refusal,
)
from dpdesign.design.initial_state import analyze_initial_state, design_gains_initial_state, scheduled
from dpdesign.design.candidates import (
    ACCURACY_CANDIDATES,
    ACCURACY_SLOWDOWN,
    GAUSSIAN_CANDIDATES,
    certified_candidate,
    default_max_rate,
    gaussian_candidate,
    most_accurate,
)
from dpdesign.design.result import Design, check_design
from dpdesign.design.search import privacy_aware_search
from dpdesign.design.switching import (
    SwitchingNoise,
    analyze_switching,
    design_switching,
)
from dpdesign.design.switching import priced as switching_priced
from dpdesign.model.switching import SwitchingNetwork
from dpdesign.privacy.dynamics import gain_privacy
from dpdesign.privacy.neighbouring import Neighbouring, schedule_start
from dpdesign.synthesis.consensus import consensus_gain, given_consensus_gain
from dpdesign.synthesis.observer import observer_gain

__all__ = ["ACCOUNTANTS", "ACCURACY_CANDIDATES", "ACCURACY_SLOWDOWN", "GAUSSIAN_CANDIDATES", "METHODS", "NOISES", "OBSERVERS",
           "RECORD_METHODS", "accuracy", "analyze", "default_max_rate", "design_gains"]


def analyze(A, B=None, C=None, graph=None, *, K, L, g, c, m: float = 1.0, alpha: float = 0.5, observer: str = "full",
            accountant: str | None = "tight", T=None, eps_star: float | None = None, max_onset: int | None = None,
            lyapunov=None, noise: str = "laplace", delta: float | None = None, runs: int = 1, neighbouring: str = "output",
            schedule: str = "private_start") -> Design:
    """Epsilon, rate and conditions of gains and noise the user already has.

    Unlike :func:`design_gains`, ``analyze`` describes any design, certified or not:
    ``certified`` is False when a required condition fails (``Design.failing`` names
    them), and a divergent epsilon is ``inf``, never NaN.

    Parameters
    ----------
    A, B, C : array_like or control.StateSpace
        System matrices, or a discrete-time StateSpace as ``A`` (then ``analyze(sys, graph, ...)``).
    graph : networkx.Graph, networkx.DiGraph, array_like, list of graphs or SwitchingNetwork
        One graph (row i of an adjacency lists whom agent i hears: edge ``j -> i``), or the
        graphs of a switching topology (certified for every switching signal).
    K, L : array_like
        Consensus and observer gains (Lbar for ``observer="reduced"``, with K on xbar = T x).
    g, c : float or array_like
        Noise decay and amplitude, scalars or one per agent.
    m, alpha : float
        Neighbouring envelope ``||dy(k)||_1 <= m alpha^k``.
    observer : {"full", "reduced"}
    accountant : {"tight", "paper"} or None
        "tight" (sound, default) or "paper" (Corollaries 5 (closed-form epsilon, full order) / 10 (closed-form epsilon, reduced order)).
        None means the gains' own accountant, as in :func:`design_gains`: given gains have
        no method of their own, so it is the sound "tight".
    T : array_like, optional
        Reduced-order transform the gains are written in; required for ``observer="reduced"``.
    eps_star : float, optional
        Budget; adds the condition epsilon <= eps_star.
    max_onset : int, optional
        Onset horizon (sound accountant only).
    lyapunov : array_like, optional
        P > 0 to check as a consensus certificate on [lambda_2, lambda_N].
    noise : {"laplace", "gaussian"}
        The broadcast noise: Laplace of scale ``c_i g_i^k`` (default, pure epsilon-DP) or
        Gaussian of standard deviation ``c_i g_i^k`` per component ((epsilon, delta)-DP,
        the sound accountant; on switching graphs for every switching signal,
        :mod:`dpdesign.privacy.gaussian_switching`).
    delta : float, optional
        The delta of a Gaussian design (required with ``noise="gaussian"``).
    runs : int
        Runs on the same private data that ``eps_star`` covers (:func:`dpdesign.compose`); on
        switching graphs only with ``noise="gaussian"``.
    neighbouring : {"output", "initial_state"}
        The privacy relation: "output" (default, the paper's: each agent's whole output
        trajectory within ``||dy(k)||_1 <= m alpha^k``) or "initial_state" (each agent's initial
        state within ``||dx_i(0)||_1 <= m``, priced exactly by :mod:`dpdesign.privacy.initial_state`).
    schedule : {"private_start", "paper"}
        "private_start" (default): no noise on the broadcasts no neighbouring pair can move
        (k = 0 for the full-order observer), ``c_i g_i^k`` after; "paper": ``c_i g_i^k`` from k = 0.
        Every epsilon is the same for both (the dropped steps carry no secret).

    Returns
    -------
    Design

    Raises
    ------
    DpdesignInputError
        Bad input (named argument, expected, found, fix).

    References
    ----------
    Theorems 2 (mean-square rate, full order), 4 (private consensus, full order); Corollaries 5 (closed-form epsilon, full order), 10 (closed-form epsilon, reduced order).

    Examples
    --------
    >>> from dpdesign.examples import example1
    >>> ex = example1()
    >>> d = analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha)
    >>> bool(d.certified), round(d.epsilon, 2) < round(float(np.max(d.epsilon_i_paper)), 2)
    (True, True)
    """
    A, B, C, graph, _ = split_model(A, B, C, graph)
    system, network, observer, accountant, m, alpha = validate_common(A, B, C, graph, observer, accountant, "given", m, alpha,
                                                                      max_onset, T)
    require_transform(observer, T, ["K", "Lbar"])
    k_shape, l_shape = gain_shapes(system, observer)
    K = as_matrix("K", K, rows=k_shape[0], cols=k_shape[1])
    obs = observer_gain(system, observer=observer, L=as_matrix("L", L, rows=l_shape[0], cols=l_shape[1]), T=T)
    Ac, Bc = consensus_pair(system, observer, T)
    P = None if lyapunov is None else as_matrix("lyapunov", lyapunov, rows=Ac.shape[0], cols=Ac.shape[0])
    g = per_agent("g", g, network.N, check=open_unit_interval)
    c = per_agent("c", c, network.N)
    if eps_star is not None:
        eps_star = positive_finite("eps_star", eps_star)
    noise, delta, runs = validate_noise(noise, delta, runs, accountant)
    neighbouring, schedule = validate_relation(neighbouring, schedule, accountant, max_onset)
    if neighbouring == "initial_state":  # its own accountant and conditions (dpdesign.design.initial_state)
        return analyze_initial_state(system, network, (Ac, Bc), K, obs, g, c, m, alpha, observer, eps_star, P,
                                     noise=noise, delta=delta, runs=runs, schedule=schedule)
    if isinstance(network, SwitchingNetwork):
        switching_options(accountant)
        switching_runs(noise, runs)
        relation = Neighbouring(m=m, alpha=alpha, max_onset=max_onset)
        spec = SwitchingNoise(noise, delta, runs)
        cons, cert, priv, loss = analyze_switching(system, network, (Ac, Bc), K, obs, g, c, relation, P, noise=spec)
        return build_switching_design(system, network, cons, cert, obs, priv, g, c, spec.epsilon(loss), m, alpha, "given", eps_star,
                                      max_onset, noise=noise, delta=delta, mu=loss if spec.gaussian else None, runs=runs,
                                      schedule=schedule)
    cons = given_consensus_gain(Ac, Bc, K, network, P)
    return build_design(system, network, cons, obs, g, c, m, alpha, observer, accountant, "given", eps_star, max_onset,
                        noise=noise, delta=delta, runs=runs, schedule=schedule)


def design_gains(A, B=None, C=None, graph=None, eps_star: float | None = None, *, observer: str = "full", m: float = 1.0,
                 alpha: float = 0.5, c: Any = 1.0, method: str = "auto", accountant: str | None = None, K=None, L=None, T=None,
                 poles=None, max_onset: int | None = None, objective: str = "rate", max_rate: float | None = None,
                 noise: str = "laplace", delta: float | None = None, runs: int = 1, neighbouring: str = "output",
                 schedule: str = "private_start") -> Design:
    """Design K, L (or Lbar) and the noise schedule for an epsilon*-private consensus.

    The returned Design is certified: every required condition holds and epsilon_i,
    c_i, g_i are finite.  Otherwise a :class:`~dpdesign.core.errors.DpdesignError` says why
    and what would fix it, with numbers.

    Parameters
    ----------
    A, B, C : array_like or control.StateSpace
        System matrices, or a discrete-time StateSpace as ``A``: ``design_gains(sys, graph, eps_star)``.
    graph : networkx.Graph, networkx.DiGraph, array_like, list of graphs or SwitchingNetwork
        Undirected (connected) or directed (with a directed spanning tree; edge ``j -> i``
        means agent i hears agent j, row i of an adjacency lists i's in-neighbours), weights
        allowed; or a list of graphs over the same agents / a
        :class:`~dpdesign.model.switching.SwitchingNetwork`: gains and noise certified for
        arbitrary switching among them (sound accountant only).
    eps_star : float
        Privacy budget > 0.
    observer : {"full", "reduced"}
        Full-order observer (eq. (6)) or reduced-order (eq. (24)).
    m, alpha : float
        Neighbouring envelope ``||dy(k)||_1 <= m alpha^k``.
    c : float, array_like or None
        Noise amplitude, scalar or per agent; None picks the least c_i that meets
        eps_star at the fastest rate the gains allow.
    method : {"auto", "paper", "riccati", "lmi"}
        "auto" (default): the privacy-aware joint search of :mod:`dpdesign.design.search`;
        "paper": Riccati K, placed L, the paper's accountant and quadratic;
        "riccati" or "lmi": that consensus gain with the placed L.
    accountant : {"tight", "paper"} or None
        None (default) means the method's own: "paper" for ``method="paper"``, else the
        sound "tight".  An explicit value is honoured.  A claim under "paper" must still
        be at least the sound epsilon of every agent, or the design is refused.
    K, L, T : array_like, optional
        Gains or transform to keep; the rest is designed.  Reduced-order gains need the
        T they are written in.
    poles : array_like, optional
        Observer poles for placement (default: A's eigenvalues pulled inside 0.5).
    max_onset : int, optional
        Protect onsets up to this step as well (sound accountant).
    objective : {"rate", "accuracy"}
        With c None: "rate" (default) takes the fastest decay the gains allow;
        "accuracy" takes the point of the sound budget curve ``c_i = eps_1,i(g_i) / eps_star``
        whose noise moves the agents' agreement least
        (:func:`dpdesign.budget.accuracy.accuracy_schedule`; for method="auto" the gains the
        search picks get that schedule).  With c given both objectives coincide.
    max_rate : float, optional
        Ceiling on the noise decays g_i for ``objective="accuracy"``.  Default: the rate
        objective's certified rate rho for the same method, slowed to at most
        ``ACCURACY_SLOWDOWN`` (10) times its convergence time ``1 / (1 - rho)``:
        ``1 - (1 - rho) / 10`` (e.g. 0.99 for rho = 0.9).  Without a ceiling the least
        offset can sit at g_i -> 1 (seen: 1 - 1e-9), a protocol that never agrees; the
        interior optima seen on the examples and the benchmark systems lie below it.
    noise : {"laplace", "gaussian"}
        Laplace noise of scale ``c_i g_i^k`` (default, pure epsilon-DP) or Gaussian noise of
        standard deviation ``c_i g_i^k`` per component, priced at ``delta`` by the Gaussian
        accountant (:mod:`dpdesign.privacy.gaussian`; on switching graphs
        :mod:`dpdesign.privacy.gaussian_switching`, every switching signal; objective "rate").
    delta : float, optional
        The delta of the (eps_star, delta) budget (required with ``noise="gaussian"``).
    runs : int
        The design must stay within eps_star over this many runs on the same private data:
        ``runs * epsilon`` under Laplace, sensitivity ``mu sqrt(runs)`` under Gaussian noise
        (:func:`dpdesign.compose`).  On switching graphs only with ``noise="gaussian"``.
    neighbouring : {"output", "initial_state"}
        The privacy relation (see :func:`analyze`).  With "initial_state" the gain pairs the
        search proposes (``method="auto"``) or the named method's pair are priced under it and
        the fastest certified one is kept (:func:`dpdesign.design.initial_state.design_initial_state`);
        fixed graphs; ``objective="accuracy"`` picks each pair's least-offset point of its budget curve.
    schedule : {"private_start", "paper"}
        Where the noise starts (see :func:`analyze`); the same epsilon either way.

    Returns
    -------
    Design
        Certified.

    Raises
    ------
    DpdesignInputError, NotStabilizableError, NotDetectableError, GraphError
        Bad input.
    NotConsensusableError, BudgetInfeasibleError, InfeasibleDesignError
        No design, with the numbers that would make one.
    UnsoundClaimError
        The requested accountant claims less than the sound epsilon of some agent.

    References
    ----------
    Remark 10 (the Riccati consensus gain) (Riccati K); Theorems 5 (design for a privacy budget, full order), 10 (design for a privacy budget, reduced order).

    Examples
    --------
    >>> from dpdesign.examples import example1
    >>> ex = example1()
    >>> d = design_gains(ex.A, ex.B, ex.C, ex.graph, 5.0, c=1.2, m=ex.m, alpha=ex.alpha)
    >>> bool(d.certified), d.epsilon <= 5.0 * (1 + 1e-9)
    (True, True)
    """
    A, B, C, graph, eps_star = split_model(A, B, C, graph, eps_star)
    method = choice("method", method, METHODS)
    system, network, observer, accountant, m, alpha = validate_common(A, B, C, graph, observer, accountant, method, m, alpha,
                                                                      max_onset, T)
    if eps_star is None:
        raise DpdesignInputError(explain("eps_star", "a privacy budget > 0", "None", "Pass eps_star, e.g. design_gains(A, B, C, G, 5.0)."))
    eps_star = positive_finite("eps_star", eps_star)
    require_transform(observer, T, [name for name, v in (("K", K), ("Lbar", L)) if v is not None])
    objective, max_rate = check_objective(objective, max_rate, accountant)
    noise, delta, runs = validate_noise(noise, delta, runs, accountant)
    neighbouring, schedule = validate_relation(neighbouring, schedule, accountant, max_onset)
    if neighbouring == "initial_state":  # its own accountant and gain choice (dpdesign.design.initial_state)
        return design_gains_initial_state(system, network, eps_star, observer=observer, m=m, alpha=alpha, c=c, method=method, K=K,
                                          L=L, T=T, poles=poles, objective=objective, noise=noise, delta=delta, runs=runs,
                                          schedule=schedule, max_rate=max_rate)
    if noise == "gaussian" and objective != "rate":
        raise DpdesignInputError(explain("objective", "'rate' with noise='gaussian'", repr(objective),
                                         "The accuracy schedule is priced for Laplace noise; use objective='rate'."))
    if isinstance(network, SwitchingNetwork):
        switching_runs(noise, runs)
    # Laplace over R runs: each run gets eps_star / R (basic composition); the design records the budget of all R.
    eps_run = eps_star / runs if noise == "laplace" else eps_star
    if method == "paper" and max_onset:
        raise DpdesignInputError(explain("max_onset", "None with method='paper'", repr(max_onset), "Use method='auto' for onset protection."))
    c_arr = None if c is None else per_agent("c", c, network.N)
    k_shape, l_shape = gain_shapes(system, observer)
    L = None if L is None else as_matrix("L", L, rows=l_shape[0], cols=l_shape[1])
    Ac, Bc = consensus_pair(system, observer, T)
    K = None if K is None else as_matrix("K", K, rows=k_shape[0], cols=k_shape[1])
    graphs = network.graphs if isinstance(network, SwitchingNetwork) else (network,)
    given_K = None if K is None else max((given_consensus_gain(Ac, Bc, K, net) for net in graphs), key=lambda gain: gain.radius)
    if given_K is not None and given_K.radius >= 1:
        raise InfeasibleDesignError(explain("K", "rho(I (x) A - Lambda (x) BK) < 1", f"{given_K.radius:.6g}",
                                            "Pass another K or let dpdesign design it."))
    if L is not None:
        given_obs = observer_gain(system, observer=observer, T=T, L=L)
        if given_obs.radius >= 1:
            raise InfeasibleDesignError(explain("L", "an observer gain with spectral radius < 1", f"rho = {given_obs.radius:.6g}",
                                                "Pass other poles or another L, or let dpdesign design it."))
    relation = Neighbouring(m=m, alpha=alpha, max_onset=max_onset)
    if isinstance(network, SwitchingNetwork):
        return scheduled(_design_for_switching(system, network, (Ac, Bc), K, L, T, poles, eps_star, c_arr, relation, method, observer,
                                               accountant, max_onset, objective, SwitchingNoise(noise, delta, runs)), schedule)
    notes = []
    if observer == "reduced" and accountant == "paper":
        notes.append("the paper's reduced-order formula (Corollary 10 (closed-form epsilon, reduced order)) drops the Lbar terms of the observer as implemented; "
                     "it can be below the loss of an adjacent pair (see accountant='tight')")
    if method == "auto" and noise == "gaussian":
        # The gain search prices Laplace noise.  With c given, the pairs whose Laplace epsilon meets mu_star are searched
        # (the Laplace loss bounds mu, so they meet the Gaussian budget too); the pairs at the fastest rate their gains
        # allow (c free, always within budget) are added, and the fastest of them are priced under Gaussian noise.
        searches = []
        if c_arr is not None:
            mu_star = gaussian_target(eps_star, delta, runs)
            try:
                searches.append((f"gain search at the given c, Laplace epsilon <= mu* = {mu_star:.4g}",
                                 privacy_aware_search(system, network, observer=observer, T=T, c=c_arr, neighbouring=relation,
                                                      eps_star=mu_star, accountant=accountant,
                                                      consensus_pair=(Ac, Bc), K=given_K, L=L, poles=poles)))
            except DpdesignError:
                pass
        searches.append(("gain search with c free (every pair at its fastest rate)",
                         privacy_aware_search(system, network, observer=observer, T=T, eps_star=eps_star, c=None, neighbouring=relation,
                                              accountant=accountant, consensus_pair=(Ac, Bc), K=given_K, L=L, poles=poles)))
        return scheduled(gaussian_candidate(system, network, searches, c_arr, m, alpha, observer, eps_star, delta, runs, max_onset,
                                            relation, notes), schedule)
    if method == "auto":
        search = privacy_aware_search(system, network, observer=observer, T=T, eps_star=eps_run, c=c_arr, neighbouring=relation,
                                      accountant=accountant, consensus_pair=(Ac, Bc), K=given_K, L=L, poles=poles)
        best = certified_candidate(system, network, search, m, alpha, observer, accountant, eps_star, max_onset, notes, runs=runs)
        if objective == "accuracy" and c_arr is None:
            return scheduled(most_accurate(system, network, search, best, m, alpha, observer, accountant, eps_star, max_onset, relation,
                                           default_max_rate(best.rate) if max_rate is None else max_rate, runs=runs,
                                           start=schedule_start(schedule, observer)), schedule)
        return scheduled(best, schedule)
    obs = observer_gain(system, observer=observer, poles=poles, T=T, L=L)
    if obs.radius >= 1:
        raise InfeasibleDesignError(explain("poles", "observer poles inside the unit circle", f"rho = {obs.radius:.6g}", "Pass other poles."))
    cons = given_K if given_K is not None else consensus_gain(Ac, Bc, network, method={"paper": "riccati"}.get(method, method))
    if cons.radius >= 1:
        raise InfeasibleDesignError(explain("K", "rho(I (x) A - Lambda (x) BK) < 1", f"{cons.radius:.6g}",
                                            "Use method='auto' or 'lmi', or a better-connected graph."))
    priv = gain_privacy(system, network, cons.K, obs)
    floor = np.full(network.N, max(cons.radius, obs.radius))
    if noise == "gaussian":
        g, c_arr = gaussian_schedule(priv, c_arr, eps_star, delta, relation, floor, runs=runs)
    elif objective == "accuracy" and c_arr is None:
        if max_rate is None:  # the rate objective's schedule for these gains sets the default ceiling
            g_rate, _ = noise_schedule(priv, observer, accountant, None, eps_run, relation, floor)
            max_rate = default_max_rate(max(float(np.max(floor)), float(np.max(g_rate))))
        g, c_arr = accuracy_schedule(priv, observer, eps_run, relation, floor, system=system, coords=obs.coordinates, K=cons.K,
                                     network=network, max_rate=max_rate, start=schedule_start(schedule, observer))
    else:
        g, c_arr = noise_schedule(priv, observer, accountant, c_arr, eps_run, relation, floor)
    return certified_or_refused(build_design(system, network, cons, obs, g, c_arr, m, alpha, observer, accountant, method, eps_star, max_onset, notes,
                             noise=noise, delta=delta, runs=runs, schedule=schedule))


def _design_for_switching(system, network, pair, K, L, T, poles, eps_star, c_arr, relation, method, observer, accountant,
                          max_onset, objective, noise: SwitchingNoise) -> Design:
    """design_gains on switching graphs: the fastest certified pair of :func:`dpdesign.design.switching.design_switching`."""
    # method first: method="paper" implies accountant="paper", and the method is what the user chose
    if method == "paper":
        raise DpdesignInputError(explain("method", "'auto', 'riccati' or 'lmi' for switching graphs", "'paper'",
                                         "The paper's recipe is for one fixed graph; use method='auto'."))
    switching_options(accountant)
    if objective != "rate":
        raise DpdesignInputError(explain("objective", "'rate' for switching graphs", repr(objective),
                                         "The agreement value depends on the switching signal unless all graphs share r; use objective='rate'."))
    obs = observer_gain(system, observer=observer, poles=poles, T=T, L=L)
    if obs.radius >= 1:
        raise InfeasibleDesignError(explain("poles", "observer poles inside the unit circle", f"rho = {obs.radius:.6g}", "Pass other poles."))
    found = design_switching(system, network, pair, eps_star=eps_star, c=c_arr, neighbouring=relation, method=method, observer=obs,
                             T=T, K=K, given_L=L is not None, noise=noise)
    first = None
    target = noise.target(eps_star)
    for cand in found:
        # priced like analyze prices it (load_design reproduces the claim); never above the candidate's own sound loss
        priv, loss = switching_priced(system, network, cand.consensus.K, cand.observer, cand.g, cand.c, relation, cand.accountings,
                                      noise=noise)
        c = cand.c
        if c_arr is None and np.all(np.isfinite(loss)):
            # c free: the least c for this pricing (the loss, epsilon or mu, is exactly 1/c), so every loss is the target again
            c = np.asarray(cand.c, float) * loss / target
            loss = noise.loss(priv, c, cand.g, relation)
        design = build_switching_design(system, network, cand.consensus, cand.certificate, cand.observer, priv, cand.g, c,
                                        noise.epsilon(loss), relation.m, relation.alpha, method,
                                        eps_star, max_onset, (f"switching search: {len(found)} certified pairs; kept {cand.label}",),
                                        noise=noise.noise, delta=noise.delta, mu=loss if noise.gaussian else None, runs=noise.runs)
        if design.certified:
            return design
        first = first or design
    if first is None:
        raise InfeasibleDesignError(explain("design", "a gain pair whose noise meets eps_star for every switching signal", "none",
                                            "Raise eps_star or c, or use fewer graphs (each graph's degrees widen the joint spectral radius)."))
    raise refusal(first)


def accuracy(design: Design, *, steps: int | None = None) -> Accuracy:
    """The exact accuracy of a design: the agreement's deviation, its offset and the added disagreement.

    Exact (no simulation): the network average obeys ``xbar(k+1) = A xbar(k) + (1/N) B K
    sum_j d_j eta_j(k)`` on an undirected graph (the r-weighted average on a digraph), so its
    deviation is a Stein-type sum over the noise schedule.

    Parameters
    ----------
    design : a :class:`~dpdesign.design.Design` (from ``design_gains``, ``analyze`` or ``load_design``).
    steps : horizon of the per-step arrays (default: until the slowest term falls by 1e-6).

    Returns
    -------
    Accuracy

    Raises
    ------
    DpdesignInputError
        ``design`` is not a Design, or ``steps`` is not an integer in [1, MAX_STEPS], or a
        switching network whose agreement value depends on the sequence (graphs with
        different left vectors, a given signal, a Markov chain out of stationarity).

    Examples
    --------
    >>> import dpdesign as dp
    >>> from dpdesign.examples import example1
    >>> ex = example1()
    >>> d = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha)
    >>> dp.accuracy(d).offset.kind
    'unstable'
    """
    return design_accuracy(check_design(design), steps=steps)
