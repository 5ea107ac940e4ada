"""The user's entry points: :func:`design_gains`, :func:`analyze` and the frozen :class:`Design`.

Data flows one way: model -> synthesis -> accounting -> budget -> Design.  A Design
holds its inputs, gains, noise schedule, per-agent epsilon, rate, and the named
conditions that certify it; nothing in it is recomputed later.

References
----------
Zong et al., Theorems 1 (consensus, full order), 2 (mean-square rate, full order), 4 (private consensus, full order), 5 (design for a privacy budget, full order), 10 (design for a privacy budget, reduced order) and Corollaries 5 (closed-form epsilon, full order), 10 (closed-form epsilon, reduced order).
"""

from __future__ import annotations

from functools import singledispatch
from typing import Any

import numpy as np

from dpdesign.budget.offset_schedule import accuracy_schedule
from dpdesign.budget.fixed import noise_schedule
from dpdesign.budget.gaussian import gaussian_schedule
from dpdesign.core.errors import DpdesignError, InfeasibleDesignError, explain
from dpdesign.design.agreement_offset import Accuracy, design_accuracy
from dpdesign.design.arguments import ACCOUNTANTS, METHODS, NOISES, OBSERVERS, RECORD_METHODS
from dpdesign.design.build import (
    build_design,
    build_switching_design,
    certified_or_refused,
    refusal,
)
from dpdesign.design.initial_state import analyze_initial_state, design_gains_initial_state
from dpdesign.design.parts import GainPair, NoiseSchedule, Provenance
from dpdesign.design.candidates import (
    ACCURACY_CANDIDATES,
    ACCURACY_SLOWDOWN,
    GAUSSIAN_CANDIDATES,
    certified_candidate,
    default_max_rate,
    gaussian_candidate,
    most_accurate,
)
from dpdesign.design.request import DesignRequest, SwitchingGraphs, Topology, analysis_request, design_request
from dpdesign.design.result import Design, check_design
from dpdesign.design.search import JointSearch, privacy_aware_search
from dpdesign.design.switching import (
    SwitchingNoise,
    analyze_switching,
    design_switching,
)
from dpdesign.design.switching import priced as switching_priced
from dpdesign.privacy.dynamics import GainPrivacy, gain_privacy
from dpdesign.privacy.mechanism import Gaussian, Laplace, Mechanism
from dpdesign.privacy.neighbouring import schedule_start
from dpdesign.synthesis.consensus import ConsensusGain, consensus_gain, given_consensus_gain
from dpdesign.synthesis.observer import ObserverGain, observer_gain

__all__ = ["ACCOUNTANTS", "ACCURACY_CANDIDATES", "ACCURACY_SLOWDOWN", "GAUSSIAN_CANDIDATES", "METHODS", "NOISES", "OBSERVERS",
           "RECORD_METHODS", "accuracy", "analyze", "default_max_rate", "design_gains"]


def analyze(A, B=None, C=None, graph=None, *, K, L, g, c, m: float = 1.0, alpha: float = 0.5, observer: str = "full",
            accountant: str | None = "sound", T=None, eps_star: float | None = None, max_onset: int | None = None,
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
    m : float, default 1.0
        How large a change of one agent's outputs (or, with ``neighbouring="initial_state"``, of its
        initial state) stays hidden (``||dy(k)||_1 <= m alpha^k``).
    alpha : float, default 0.5
        How fast that change fades, in (0, 1).
    observer : {"full", "reduced"}, default "full"
    accountant : {"sound", "paper"} or None, default "sound"
        "sound" or "paper" (Corollaries 5 (closed-form epsilon, full order) / 10 (closed-form epsilon, reduced order));
        "tight" is accepted as an alias of "sound".
        None means the gains' own accountant, as in :func:`design_gains`: given gains have
        no method of their own, so it is "sound".
    T : array_like, optional
        Reduced-order transform the gains are written in; required for ``observer="reduced"``.
    eps_star : float, optional
        Budget; adds the condition epsilon <= eps_star.  None (default): no budget, the
        design's epsilon is reported without a condition on it.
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
    request = analysis_request(A, B, C, graph, K=K, L=L, g=g, c=c, m=m, alpha=alpha, observer=observer, accountant=accountant,
                               T=T, eps_star=eps_star, max_onset=max_onset, lyapunov=lyapunov, noise=noise, delta=delta, runs=runs,
                               neighbouring=neighbouring, schedule=schedule)
    if request.neighbouring == "initial_state":  # its own accountant and conditions (dpdesign.design.initial_state)
        return analyze_initial_state(request)
    return _priced(request.topology, request)


@singledispatch
def _priced(topology: Topology, request: DesignRequest) -> Design:
    """analyze on one fixed graph (undirected or directed): the given gains and noise, priced and checked."""
    obs = observer_gain(request.system, observer=request.observer, L=request.gains.L, T=request.T)
    Ac, Bc = request.consensus_pair
    cons = given_consensus_gain(Ac, Bc, request.gains.K, topology.network, request.gains.lyapunov)
    return build_design(request.system, topology.network, gains=GainPair(cons, obs), schedule=_given_schedule(request),
                        neighbouring=request.relation, provenance=Provenance(request.accountant, "given", request.eps_star))


def _given_schedule(request: DesignRequest) -> NoiseSchedule:
    return request.noise_schedule(request.g, request.c)


@_priced.register
def _(topology: SwitchingGraphs, request: DesignRequest) -> Design:
    """analyze on switching graphs: priced for every switching signal."""
    obs = observer_gain(request.system, observer=request.observer, L=request.gains.L, T=request.T)
    spec = SwitchingNoise(request.mechanism, request.runs)
    cons, cert, priv, loss = analyze_switching(request.system, topology.network, request.consensus_pair, request.gains.K, obs,
                                               request.g, request.c, request.relation, request.gains.lyapunov, noise=spec)
    return build_switching_design(request.system, topology.network, gains=GainPair(cons, obs), certificate=cert, privacy=priv,
                                  schedule=_given_schedule(request), loss=loss, neighbouring=request.relation,
                                  provenance=Provenance("sound", "given", request.eps_star))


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
        Privacy budget > 0, required.  (The signature's ``None`` only lets a StateSpace take
        the place of ``A, B, C``, as in ``design_gains(sys, graph, eps_star)``; a missing budget
        is refused.)
    observer : {"full", "reduced"}, default "full"
        Full-order observer (eq. (6)) or reduced-order (eq. (24)).
    m : float, default 1.0
        How large a change of one agent's outputs stays hidden: the neighbouring envelope
        ``||dy(k)||_1 <= m alpha^k``.
    alpha : float, default 0.5
        How fast that change fades, in (0, 1).  (``dpdesign demo`` and ``dpdesign tradeoff``
        use the paper's Example 1 values m = 0.5, alpha = 0.5, c = 1.2 instead; their
        ``--help`` says so.)
    c : float, array_like or None, default 1.0
        Noise amplitude, scalar or per agent; None picks the least c_i that meets
        eps_star at the fastest rate the gains allow.
    method : {"auto", "paper", "riccati", "lmi"}
        "auto" (default): the privacy-aware joint search of :mod:`dpdesign.design.search`;
        "paper": Riccati K, placed L, the paper's accountant and quadratic;
        "riccati" or "lmi": that consensus gain with the placed L.
    accountant : {"sound", "paper"} or None
        None (default) means the method's own: "paper" for ``method="paper"``, else the
        "sound" ("tight" is accepted as an alias).  An explicit value is honoured.  A claim under "paper" must still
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
        (:func:`dpdesign.budget.offset_schedule.accuracy_schedule`; for method="auto" the gains the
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
    request = design_request(A, B, C, graph, eps_star, observer=observer, m=m, alpha=alpha, c=c, method=method, accountant=accountant,
                             K=K, L=L, T=T, poles=poles, max_onset=max_onset, objective=objective, max_rate=max_rate, noise=noise,
                             delta=delta, runs=runs, neighbouring=neighbouring, schedule=schedule)
    if request.neighbouring == "initial_state":  # its own accountant and gain choice (dpdesign.design.initial_state)
        return design_gains_initial_state(request)
    return _designed(request.topology, request)


def _given_consensus(request: DesignRequest) -> ConsensusGain | None:
    """The user's K, certified on every graph (the slowest graph's certificate), or None; a K that fails is refused."""
    if request.gains.K is None:
        return None
    Ac, Bc = request.consensus_pair
    net = request.network
    graphs = net.graphs if isinstance(request.topology, SwitchingGraphs) else (net,)
    given = max((given_consensus_gain(Ac, Bc, request.gains.K, g) for g in graphs), key=lambda gain: gain.radius)
    if given.radius >= 1:
        raise InfeasibleDesignError(explain("K", "rho(I (x) A - Lambda (x) BK) < 1", f"{given.radius:.6g}",
                                            "Pass another K or let dpdesign design it."))
    return given


def _check_given_observer(request: DesignRequest) -> None:
    """A given L must make the observer converge."""
    if request.gains.L is None:
        return
    given = observer_gain(request.system, observer=request.observer, T=request.T, L=request.gains.L)
    if given.radius >= 1:
        raise InfeasibleDesignError(explain("L", "an observer gain with spectral radius < 1", f"rho = {given.radius:.6g}",
                                            "Pass other poles or another L, or let dpdesign design it."))


def _placed_observer(request: DesignRequest) -> ObserverGain:
    """The given L, or one placed at ``poles``; refused unless it converges."""
    obs = observer_gain(request.system, observer=request.observer, poles=request.gains.poles, T=request.T, L=request.gains.L)
    if obs.radius >= 1:
        raise InfeasibleDesignError(explain("poles", "observer poles inside the unit circle", f"rho = {obs.radius:.6g}", "Pass other poles."))
    return obs


@singledispatch
def _designed(topology: Topology, request: DesignRequest) -> Design:
    """design_gains on one fixed graph (undirected or directed): the auto search, or a fixed recipe."""
    given_K = _given_consensus(request)
    _check_given_observer(request)
    notes = []
    if request.observer == "reduced" and request.accountant == "paper":
        notes.append("the paper's reduced-order formula (Corollary 10 (closed-form epsilon, reduced order)) drops the Lbar terms of the observer as implemented; "
                     "it can be below the loss of an adjacent pair (see accountant='sound')")
    if request.method == "auto":
        return _auto(request.mechanism, request, given_K, notes)
    return _recipe(request, given_K, notes)


def _search(request: DesignRequest, given_K: ConsensusGain | None, eps_star: float, c: np.ndarray | None) -> JointSearch:
    """The privacy-aware joint gain search at one budget (Laplace accountant) and amplitude."""
    return privacy_aware_search(request.system, request.network, observer=request.observer, T=request.T, eps_star=eps_star, c=c,
                                neighbouring=request.relation, accountant=request.accountant, consensus_pair=request.consensus_pair,
                                K=given_K, L=request.gains.L, poles=request.gains.poles)


@singledispatch
def _auto(mechanism: Mechanism, request: DesignRequest, given_K: ConsensusGain | None, notes: list[str]) -> Design:
    raise TypeError(f"no auto design for {type(mechanism).__name__}")  # as_mechanism only makes the registered ones


@_auto.register
def _(mechanism: Laplace, request: DesignRequest, given_K: ConsensusGain | None, notes: list[str]) -> Design:
    """method="auto" under Laplace noise: the search's fastest certified pair (or, for objective="accuracy", its most accurate)."""
    eps_run = mechanism.loss_target(request.eps_star, request.runs)  # basic composition: each run gets eps_star / R
    search = _search(request, given_K, eps_run, request.c)
    best = certified_candidate(request, search, notes)
    if request.objective == "accuracy" and request.c is None:
        return most_accurate(request, search, best, default_max_rate(best.rate) if request.max_rate is None else request.max_rate)
    return best


@_auto.register
def _(mechanism: Gaussian, request: DesignRequest, given_K: ConsensusGain | None, notes: list[str]) -> Design:
    """method="auto" under Gaussian noise: the searches' fastest pairs, priced under Gaussian noise.

    The gain search prices Laplace noise.  With c given, the pairs whose Laplace epsilon meets mu_star are searched
    (the Laplace loss bounds mu, so they meet the Gaussian budget too); the pairs at the fastest rate their gains
    allow (c free, always within budget) are added, and the fastest of them are priced under Gaussian noise.
    """
    searches = []
    if request.c is not None:
        mu_star = mechanism.loss_target(request.eps_star, request.runs)
        try:
            searches.append((f"gain search at the given c, Laplace epsilon <= mu* = {mu_star:.4g}",
                             _search(request, given_K, mu_star, request.c)))
        except DpdesignError:
            pass
    searches.append(("gain search with c free (every pair at its fastest rate)", _search(request, given_K, request.eps_star, None)))
    return gaussian_candidate(request, searches, notes)


def _recipe(request: DesignRequest, given_K: ConsensusGain | None, notes: list[str]) -> Design:
    """method="paper", "riccati" or "lmi": that consensus gain (or the given K), the placed observer and their noise schedule."""
    obs = _placed_observer(request)
    Ac, Bc = request.consensus_pair
    cons = given_K if given_K is not None else consensus_gain(Ac, Bc, request.network, method={"paper": "riccati"}.get(request.method, request.method))
    if cons.radius >= 1:
        raise InfeasibleDesignError(explain("K", "rho(I (x) A - Lambda (x) BK) < 1", f"{cons.radius:.6g}",
                                            "Use method='auto' or 'lmi', or a better-connected graph."))
    priv = gain_privacy(request.system, request.network, cons.K, obs)
    floor = np.full(request.network.N, max(cons.radius, obs.radius))
    g, c = _schedule(request.mechanism, request, priv, floor, cons, obs)
    return certified_or_refused(build_design(request.system, request.network, gains=GainPair(cons, obs),
                                             schedule=request.noise_schedule(g, c), neighbouring=request.relation,
                                             provenance=Provenance(request.accountant, request.method, request.eps_star, tuple(notes))))


@singledispatch
def _schedule(mechanism: Mechanism, request: DesignRequest, priv: GainPrivacy, floor: np.ndarray, cons: ConsensusGain,
              obs: ObserverGain) -> tuple[np.ndarray, np.ndarray]:
    raise TypeError(f"no noise schedule for {type(mechanism).__name__}")  # as_mechanism only makes the registered ones


@_schedule.register
def _(mechanism: Gaussian, request: DesignRequest, priv: GainPrivacy, floor: np.ndarray, cons: ConsensusGain,
      obs: ObserverGain) -> tuple[np.ndarray, np.ndarray]:
    """g_i (and c_i when free) meeting (eps_star, delta) over the runs under Gaussian noise."""
    return gaussian_schedule(priv, request.c, request.eps_star, mechanism.delta, request.relation, floor, runs=request.runs)


@_schedule.register
def _(mechanism: Laplace, request: DesignRequest, priv: GainPrivacy, floor: np.ndarray, cons: ConsensusGain,
      obs: ObserverGain) -> tuple[np.ndarray, np.ndarray]:
    """Laplace: the fastest decay meeting eps_star / R, or (objective="accuracy", c free) the most accurate point of the budget curve."""
    eps_run = mechanism.loss_target(request.eps_star, request.runs)
    if request.objective != "accuracy" or request.c is not None:
        return noise_schedule(priv, request.observer, request.accountant, request.c, eps_run, request.relation, floor)
    max_rate = request.max_rate
    if max_rate is None:  # the rate objective's schedule for these gains sets the default ceiling
        g_rate, _ = noise_schedule(priv, request.observer, request.accountant, None, eps_run, request.relation, floor)
        max_rate = default_max_rate(max(float(np.max(floor)), float(np.max(g_rate))))
    return accuracy_schedule(priv, request.observer, eps_run, request.relation, floor, system=request.system, coords=obs.coordinates,
                             K=cons.K, network=request.network, max_rate=max_rate, start=schedule_start(request.schedule, request.observer))


@_designed.register
def _(topology: SwitchingGraphs, request: DesignRequest) -> Design:
    """design_gains on switching graphs: the fastest certified pair of :func:`dpdesign.design.switching.design_switching`."""
    _given_consensus(request)
    _check_given_observer(request)
    obs = _placed_observer(request)
    noise = SwitchingNoise(request.mechanism, request.runs)
    found = design_switching(request.system, topology.network, request.consensus_pair, eps_star=request.eps_star, c=request.c,
                             neighbouring=request.relation, method=request.method, observer=obs, T=request.T, K=request.gains.K,
                             given_L=request.gains.L is not None, noise=noise)
    first = None
    target = noise.target(request.eps_star)
    for cand in found:
        # priced like analyze prices it (load_design reproduces the claim); never above the candidate's own sound loss
        priv, loss = switching_priced(request.system, topology.network, cand.consensus.K, cand.observer, cand.g, cand.c,
                                      request.relation, cand.accountings, noise=noise)
        c = cand.c
        if request.c is None and np.all(np.isfinite(loss)):
            # c free: the least c for this pricing (the loss, epsilon or mu, is exactly 1/c), so every loss is the target again
            c = np.asarray(cand.c, float) * loss / target
            loss = noise.loss(priv, c, cand.g, request.relation)
        note = f"switching search: {len(found)} certified pairs; kept {cand.label}"
        design = build_switching_design(request.system, topology.network, gains=GainPair(cand.consensus, cand.observer),
                                        certificate=cand.certificate, privacy=priv,
                                        schedule=request.noise_schedule(cand.g, c), loss=loss,
                                        neighbouring=request.relation, provenance=Provenance("sound", request.method, request.eps_star, (note,)))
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
