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
from dpdesign.model.agreement import average_amplitude, deviation
from dpdesign.model.protocol import protocol_pair
from dpdesign.privacy.dynamics import gain_privacy
from dpdesign.budget.fixed import noise_schedule, paper_design_epsilon, tight_design_epsilon
from dpdesign.budget.gaussian import gaussian_design_epsilon, gaussian_design_mu, gaussian_schedule, gaussian_target
from dpdesign.design.composition import MAX_RUNS, composed_epsilon_i
from dpdesign.design.accuracy import Accuracy, design_accuracy
from dpdesign.design.result import EPS_SLACK, Design, check_design, condition
from dpdesign.design.conditions import fixed_conditions, fixed_rate_parts, switching_conditions, switching_rate_parts
from dpdesign.core.citations import for_observer
from dpdesign.core.errors import DpdesignError, DpdesignInputError, InfeasibleDesignError, UnsoundClaimError, explain
from dpdesign.model.switching import SwitchingNetwork, as_topology
from dpdesign.privacy.neighbouring import Neighbouring
from dpdesign.synthesis.consensus import consensus_gain, given_consensus_gain
from dpdesign.synthesis.observer import observer_gain
from dpdesign.design.search import JointSearch, privacy_aware_search
from dpdesign.design.switching import analyze_switching, design_switching
from dpdesign.design.switching import priced as switching_priced
from dpdesign.privacy.switching import switching_epsilon
from dpdesign.model.system import System, as_system
from dpdesign.core.validation import as_matrix, choice, integer, open_unit_interval, per_agent, positive_finite, readonly
from dpdesign.privacy.gaussian import check_delta

__all__ = ["design_gains", "analyze", "accuracy", "METHODS", "RECORD_METHODS", "ACCOUNTANTS", "OBSERVERS", "NOISES"]

METHODS = ("auto", "paper", "riccati", "lmi")
#: Methods a record may carry besides METHODS: "given" for gains priced by :func:`analyze`.
RECORD_METHODS = ("given",)
ACCOUNTANTS = ("tight", "paper")
OBSERVERS = ("full", "reduced")
#: Noise mechanisms, the default first: Laplace (pure epsilon-DP, the paper's) and Gaussian ((epsilon, delta)-DP).
NOISES = ("laplace", "gaussian")








# --------------------------------------------------------------------------- internals





























def _validate_noise(noise: Any, delta: Any, runs: Any, accountant: str, network: Any) -> tuple[str, float | None, int]:
    """The noise mechanism, its delta and the number of runs the budget covers."""
    noise = choice("noise", noise, NOISES)
    runs = integer("runs", runs, minimum=1, maximum=MAX_RUNS, fix="Pass the number of runs on the same data, e.g. runs=10.")
    if noise == "laplace":
        if delta is not None:
            raise DpdesignInputError(explain("delta", "None with noise='laplace' (pure epsilon-DP)", repr(delta),
                                             "Drop delta, or pass noise='gaussian'."))
        return noise, None, runs
    if delta is None:
        raise DpdesignInputError(explain("delta", "a probability in (0, 1) with noise='gaussian'", "None",
                                         "Pass e.g. noise='gaussian', delta=1e-6."))
    delta = check_delta(delta)
    if accountant == "paper":
        raise DpdesignInputError(explain("accountant", "'tight' with noise='gaussian'", "'paper'",
                                         "The paper's formulas are for Laplace noise; use accountant='tight' (or method='auto')."))
    if isinstance(network, SwitchingNetwork):
        raise DpdesignInputError(explain("noise", "'laplace' on switching graphs", "'gaussian'",
                                         "The Gaussian accountant covers one fixed graph (undirected or directed); "
                                         "use noise='laplace' for a switching set."))
    return noise, delta, runs


def _is_statespace(value: Any) -> bool:
    return all(hasattr(value, name) for name in ("A", "B", "C", "dt"))


def _split_model(A: Any, B: Any, C: Any, graph: Any, rest: Any = None) -> tuple[Any, Any, Any, Any, Any]:
    """Accept ``f(A, B, C, graph, ...)`` and the python-control style ``f(sys, graph, ...)``.

    With a StateSpace first, the positional slots shift: ``f(sys, graph, eps_star)`` puts
    the graph in ``B`` and the budget in ``C``.
    """
    if not _is_statespace(A):
        return A, B, C, graph, rest
    if graph is not None and (B is not None or C is not None):
        raise DpdesignInputError(explain("B, C", "None when the first argument is a control.StateSpace",
                                         f"B = {type(B).__name__}, C = {type(C).__name__}, graph given",
                                         "Call design_gains(sys, graph, eps_star, ...) or design_gains(A, B, C, graph, eps_star, ...)."))
    if graph is None:
        graph, rest, B, C = B, (C if rest is None else rest), None, None
    return A, None, None, graph, rest


def _validate_common(A, B, C, graph, observer, accountant, method, m, alpha, max_onset, T):
    system = as_system(A, B, C)
    if graph is None:
        raise DpdesignInputError(explain("graph", "a networkx graph or an adjacency matrix", "None", "Pass the communication graph."))
    network = as_topology(graph)
    observer = choice("observer", observer, OBSERVERS)
    if accountant is None:
        accountant = "paper" if method == "paper" else "tight"
    accountant = choice("accountant", accountant, ACCOUNTANTS)
    m = positive_finite("m", m)
    alpha = open_unit_interval("alpha", alpha)
    if max_onset is not None:
        if isinstance(max_onset, bool) or not isinstance(max_onset, (int, np.integer)) or max_onset < 1:
            raise DpdesignInputError(explain("max_onset", "None or an integer >= 1", repr(max_onset), "Pass the largest onset step to protect, e.g. 10."))
        if accountant == "paper":
            raise DpdesignInputError(explain("max_onset", "a sound accountant (accountant='tight')", "accountant='paper'",
                                             "The paper's corollaries drop the onset (their proof of "
                                             + for_observer("Theorem", 3, observer) + " is wrong there); use accountant='tight'."))
    if T is not None and observer == "full":
        raise DpdesignInputError(explain("T", "None for the full-order observer", "a transform",
                                         "T is the reduced-order coordinate change; drop it, or pass observer='reduced'."))
    return system, network, observer, accountant, m, alpha


def _gain_shapes(system: System, observer: str) -> tuple[tuple[int, int], tuple[int, int]]:
    n, r, q = system.n, system.r, system.q
    return (r, n), ((n, q) if observer == "full" else (n - q, q))


def _require_transform(observer: str, T: Any, given: list[str]) -> None:
    """Reduced-order gains only mean something in the coordinates they were written in."""
    if observer == "reduced" and given and T is None:
        raise DpdesignInputError(
            explain("T", f"the transform xbar = T x that the given {' and '.join(given)} act(s) in", "T=None",
                    "Pass T (e.g. the paper's Example 2 uses T = [[1, 1], [1, 0]], or T=design.T of an earlier design); "
                    "dpdesign's own default T is only used when it designs every gain itself.")
        )


def _build(system, network, cons, obs, g, c, m, alpha, observer, accountant, method, eps_star, max_onset, notes=(), *,
           noise: str = "laplace", delta: float | None = None, runs: int = 1) -> Design:
    priv = gain_privacy(system, network, cons.K, obs)
    adjacency = Neighbouring(m=m, alpha=alpha, max_onset=max_onset)
    g, c = readonly(g), readonly(c)
    mu = None
    if noise == "gaussian":
        mu = readonly(gaussian_design_mu(priv, c, g, adjacency))
        eps_sound = gaussian_design_epsilon(mu, delta)
        eps_paper = np.full(g.shape, np.nan)
        notes = (*notes, "Gaussian noise: the paper's formulas, verify's pair search and the audit are for Laplace noise; "
                         "epsilon_i is the Gaussian mechanism's at delta with sensitivity mu_i (privacy.gaussian)")
    else:
        eps_sound = tight_design_epsilon(priv, c, g, adjacency)
        eps_paper = np.full(g.shape, np.nan) if max_onset else paper_design_epsilon(priv, observer, c, g, m, alpha)
    eps = eps_sound if accountant != "paper" else eps_paper
    conds = fixed_conditions(network, cons, obs, priv, g, c, eps_sound, eps_paper, accountant, eps_star if runs == 1 else None, alpha)
    if eps_star is not None and runs > 1:
        conds = (*conds, _runs_condition(noise, eps, mu, delta, runs, eps_star, accountant))
    parts = fixed_rate_parts(cons, obs, g)
    coords = obs.coordinates
    return Design(system, network, readonly(cons.K), readonly(obs.L), None if coords is None else readonly(coords.T), g, c, m, alpha,
                  observer, accountant, method, eps_star, readonly(eps), readonly(eps_sound), readonly(eps_paper), max(parts.values()),
                  parts, conds, cons, obs, max_onset, tuple(notes), noise=noise, delta=delta, mu_i=mu, runs=runs)


def _runs_condition(noise: str, eps: np.ndarray, mu: np.ndarray | None, delta: float | None, runs: int, eps_star: float,
                    accountant: str):
    """The budget over ``runs`` runs on the same data (:func:`dpdesign.compose`)."""
    total = composed_epsilon_i(noise, eps, mu, delta, runs)
    value = float("nan") if np.any(np.isnan(total)) else float(np.max(total))
    rule = "Gaussian composition: sensitivity mu sqrt(R)" if noise == "gaussian" else "basic composition: R epsilon"
    return condition(f"privacy over {runs} runs: epsilon ({accountant}) <= eps_star", value, eps_star * (1 + EPS_SLACK), rule,
                     strict=False)


def _refusal(design: Design) -> InfeasibleDesignError:
    """Why a built design is not returned, with its numbers and what to do.

    The refused Design rides along as ``error.design`` so that it can be inspected
    (never used by mistake: it is only reachable by catching the error).
    """
    error = _refusal_error(design)
    error.design = design
    return error


def _refusal_error(design: Design) -> InfeasibleDesignError:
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


def _consensus_pair(system: System, observer: str, T: Any):
    if observer == "full":
        return system.A, system.B
    coords = system.reduced(T)
    return coords.Abar, coords.Bbar


# --------------------------------------------------------------------------- public API


def analyze(A, B=None, C=None, graph=None, *, K, L, g, c, m: float = 1.0, alpha: float = 0.5, observer: str = "full",
            accountant: str | None = "tight", T=None, eps_star: float | None = None, max_onset: int | None = None,
            lyapunov=None, noise: str = "laplace", delta: float | None = None, runs: int = 1) -> Design:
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
        fixed graphs, the sound accountant).
    delta : float, optional
        The delta of a Gaussian design (required with ``noise="gaussian"``).
    runs : int
        Runs on the same private data that ``eps_star`` covers (:func:`dpdesign.compose`).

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
    A, B, C, graph, _ = _split_model(A, B, C, graph)
    system, network, observer, accountant, m, alpha = _validate_common(A, B, C, graph, observer, accountant, "given", m, alpha,
                                                                       max_onset, T)
    _require_transform(observer, T, ["K", "Lbar"])
    k_shape, l_shape = _gain_shapes(system, observer)
    K = as_matrix("K", K, rows=k_shape[0], cols=k_shape[1])
    obs = observer_gain(system, observer=observer, L=as_matrix("L", L, rows=l_shape[0], cols=l_shape[1]), T=T)
    Ac, Bc = _consensus_pair(system, observer, T)
    P = None if lyapunov is None else as_matrix("lyapunov", lyapunov, rows=Ac.shape[0], cols=Ac.shape[0])
    g = per_agent("g", g, network.N, check=open_unit_interval)
    c = per_agent("c", c, network.N)
    if eps_star is not None:
        eps_star = positive_finite("eps_star", eps_star)
    noise, delta, runs = _validate_noise(noise, delta, runs, accountant, network)
    if isinstance(network, SwitchingNetwork):
        _switching_options(accountant)
        if runs > 1:
            raise DpdesignInputError(explain("runs", "1 on switching graphs", repr(runs),
                                             "Use dpdesign.compose(design, runs=R) on the one-run design."))
        adjacency = Neighbouring(m=m, alpha=alpha, max_onset=max_onset)
        cons, cert, priv, eps = analyze_switching(system, network, (Ac, Bc), K, obs, g, c, adjacency, P)
        return _build_switching(system, network, cons, cert, obs, priv, g, c, eps, m, alpha, "given", eps_star, max_onset)
    cons = given_consensus_gain(Ac, Bc, K, network, P)
    return _build(system, network, cons, obs, g, c, m, alpha, observer, accountant, "given", eps_star, max_onset,
                  noise=noise, delta=delta, runs=runs)


def design_gains(A, B=None, C=None, graph=None, eps_star: float | None = None, *, observer: str = "full", m: float = 1.0,
                 alpha: float = 0.5, c: Any = 1.0, method: str = "auto", accountant: str | None = None, K=None, L=None, T=None,
                 poles=None, max_onset: int | None = None, objective: str = "rate", max_rate: float | None = None,
                 noise: str = "laplace", delta: float | None = None, runs: int = 1) -> Design:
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
        accountant (:mod:`dpdesign.privacy.gaussian`; fixed graphs, objective "rate").
    delta : float, optional
        The delta of the (eps_star, delta) budget (required with ``noise="gaussian"``).
    runs : int
        The design must stay within eps_star over this many runs on the same private data:
        ``runs * epsilon`` under Laplace, sensitivity ``mu sqrt(runs)`` under Gaussian noise
        (:func:`dpdesign.compose`).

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
    A, B, C, graph, eps_star = _split_model(A, B, C, graph, eps_star)
    method = choice("method", method, METHODS)
    system, network, observer, accountant, m, alpha = _validate_common(A, B, C, graph, observer, accountant, method, m, alpha,
                                                                       max_onset, T)
    if eps_star is None:
        raise DpdesignInputError(explain("eps_star", "a privacy budget > 0", "None", "Pass eps_star, e.g. design_gains(A, B, C, G, 5.0)."))
    eps_star = positive_finite("eps_star", eps_star)
    _require_transform(observer, T, [name for name, v in (("K", K), ("Lbar", L)) if v is not None])
    objective, max_rate = _check_objective(objective, max_rate, accountant)
    noise, delta, runs = _validate_noise(noise, delta, runs, accountant, network)
    if noise == "gaussian" and objective != "rate":
        raise DpdesignInputError(explain("objective", "'rate' with noise='gaussian'", repr(objective),
                                         "The accuracy schedule is priced for Laplace noise; use objective='rate'."))
    if runs > 1 and isinstance(network, SwitchingNetwork):
        raise DpdesignInputError(explain("runs", "1 on switching graphs", repr(runs),
                                         "Design for eps_star / runs, or use dpdesign.compose(design, runs=R) on the one-run design."))
    # Laplace over R runs: each run gets eps_star / R (basic composition); the design records the budget of all R.
    eps_run = eps_star / runs if noise == "laplace" else eps_star
    if method == "paper" and max_onset:
        raise DpdesignInputError(explain("max_onset", "None with method='paper'", repr(max_onset), "Use method='auto' for onset protection."))
    c_arr = None if c is None else per_agent("c", c, network.N)
    k_shape, l_shape = _gain_shapes(system, observer)
    L = None if L is None else as_matrix("L", L, rows=l_shape[0], cols=l_shape[1])
    Ac, Bc = _consensus_pair(system, observer, T)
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
    adjacency = Neighbouring(m=m, alpha=alpha, max_onset=max_onset)
    if isinstance(network, SwitchingNetwork):
        return _design_for_switching(system, network, (Ac, Bc), K, L, T, poles, eps_star, c_arr, adjacency, method, observer,
                                     accountant, max_onset, objective)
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
            try:
                searches.append(privacy_aware_search(system, network, observer=observer, T=T, c=c_arr, adjacency=adjacency,
                                                     eps_star=gaussian_target(eps_star, delta, runs), accountant=accountant,
                                                     consensus_pair=(Ac, Bc), K=given_K, L=L, poles=poles))
            except DpdesignError:
                pass
        searches.append(privacy_aware_search(system, network, observer=observer, T=T, eps_star=eps_star, c=None, adjacency=adjacency,
                                             accountant=accountant, consensus_pair=(Ac, Bc), K=given_K, L=L, poles=poles))
        return _gaussian_candidate(system, network, searches, c_arr, m, alpha, observer, eps_star, delta, runs, max_onset,
                                   adjacency, notes)
    if method == "auto":
        search = privacy_aware_search(system, network, observer=observer, T=T, eps_star=eps_run, c=c_arr, adjacency=adjacency,
                                      accountant=accountant, consensus_pair=(Ac, Bc), K=given_K, L=L, poles=poles)
        best = _certified_candidate(system, network, search, m, alpha, observer, accountant, eps_star, max_onset, notes, runs=runs)
        if objective == "accuracy" and c_arr is None:
            return _most_accurate(system, network, search, best, m, alpha, observer, accountant, eps_star, max_onset, adjacency,
                                  default_max_rate(best.rate) if max_rate is None else max_rate, runs=runs)
        return best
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
        g, c_arr = gaussian_schedule(priv, c_arr, eps_star, delta, adjacency, floor, runs=runs)
    elif objective == "accuracy" and c_arr is None:
        if max_rate is None:  # the rate objective's schedule for these gains sets the default ceiling
            g_rate, _ = noise_schedule(priv, observer, accountant, None, eps_run, adjacency, floor)
            max_rate = default_max_rate(max(float(np.max(floor)), float(np.max(g_rate))))
        g, c_arr = accuracy_schedule(priv, observer, eps_run, adjacency, floor, system=system, coords=obs.coordinates, K=cons.K,
                                     network=network, max_rate=max_rate)
    else:
        g, c_arr = noise_schedule(priv, observer, accountant, c_arr, eps_run, adjacency, floor)
    return _certified(_build(system, network, cons, obs, g, c_arr, m, alpha, observer, accountant, method, eps_star, max_onset, notes,
                             noise=noise, delta=delta, runs=runs))


#: Gain pairs of the auto search (fastest first) priced under Gaussian noise.
GAUSSIAN_CANDIDATES = 4


def _gaussian_candidate(system, network, searches: list[JointSearch], c_arr, m, alpha, observer, eps_star, delta, runs, max_onset,
                        adjacency, notes) -> Design:
    """``noise="gaussian"`` with ``method="auto"``: the fastest certified design among the searches' fastest gain pairs."""
    search = searches[-1]
    notes = [*notes, *(s.summary() for s in searches)]
    best, first, reasons = None, None, []
    for cand in [cd for s in searches for cd in s.candidates[:GAUSSIAN_CANDIDATES]]:
        priv = gain_privacy(system, network, cand.consensus.K, cand.observer)
        try:
            g, c = gaussian_schedule(priv, c_arr, eps_star, delta, adjacency, cand.floor, runs=runs)
        except DpdesignError as exc:
            reasons.append(str(exc).split(". ")[0])
            continue
        design = _build(system, network, cand.consensus, cand.observer, g, c, m, alpha, observer, "tight", "auto", eps_star,
                        max_onset, notes, noise="gaussian", delta=delta, runs=runs)
        first = first or design
        if design.certified and (best is None or design.rate < best.rate):
            best = design
    if best is not None:
        return best
    if first is not None:
        raise _refusal(first)
    raise InfeasibleDesignError(explain("design", "a gain pair whose Gaussian noise meets (eps_star, delta)", "none",
                                        "; ".join(reasons[:2]) or search.summary()))


#: Gain pairs of the auto search (fastest first) that objective="accuracy" compares by their deviation.
ACCURACY_CANDIDATES = 6

#: Default rate ceiling of objective="accuracy": at most this many times the rate objective's
#: convergence time ``1 / (1 - rho)``, i.e. ``max_rate = 1 - (1 - rho) / ACCURACY_SLOWDOWN``.
ACCURACY_SLOWDOWN = 10.0


def default_max_rate(rate: float) -> float:
    """The default ``max_rate`` of objective="accuracy" from the rate objective's certified rate."""
    return float(1.0 - (1.0 - rate) / ACCURACY_SLOWDOWN)


def _most_accurate(system, network, search: JointSearch, best: Design, m, alpha, observer, accountant, eps_star, max_onset,
                   adjacency, max_rate, *, runs: int = 1) -> Design:
    """``objective="accuracy"`` with ``method="auto"``: among the search's fastest gain pairs, each on
    its own accuracy schedule, the certified design whose noise moves the agreement least."""
    pairs = [(best.consensus, best.observer_gain)] + [(cd.consensus, cd.observer) for cd in search.candidates[1:]]
    chosen, least = None, np.inf
    for cons, obs in pairs[:ACCURACY_CANDIDATES]:
        priv = gain_privacy(system, network, cons.K, obs)
        floor = np.full(network.N, max(cons.radius, obs.radius))
        try:
            g, c = accuracy_schedule(priv, observer, eps_star / runs, adjacency, floor, system=system, coords=obs.coordinates,
                                     K=cons.K, network=network, max_rate=max_rate)
        except DpdesignError:
            continue
        design = _build(system, network, cons, obs, g, c, m, alpha, observer, accountant, "auto", eps_star, max_onset, best.notes,
                        runs=runs)
        A, B, back = protocol_pair(system, obs.coordinates)
        _, dev = deviation(A, B @ design.K, average_amplitude(network, design.c), design.g, back=back)
        if design.certified and dev < least:
            chosen, least = design, dev
    if chosen is None:
        raise InfeasibleDesignError(explain("objective", "an accuracy schedule for one of the search's gain pairs",
                                            "none certified", "Use objective='rate', or pass c."))
    return chosen


def _switching_options(accountant: str) -> None:
    """The switching accountant is dpdesign's own: the paper's formulas do not apply."""
    if accountant == "paper":
        raise DpdesignInputError(explain("accountant", "'tight' for switching graphs", "'paper'",
                                         "The paper's formulas assume one fixed graph; use accountant='tight' (sound for every switching signal)."))


def _build_switching(system, network, cons, cert, obs, priv, g, c, eps, m, alpha, method, eps_star, max_onset, notes=()) -> Design:
    g, c, eps = readonly(g), readonly(c), readonly(eps)
    conds = switching_conditions(cert, obs, priv, g, c, eps, eps_star, alpha)
    parts = switching_rate_parts(cert, obs, g)
    coords = obs.coordinates
    nan = readonly(np.full(g.shape, np.nan))
    return Design(system, network, readonly(cons.K), readonly(obs.L), None if coords is None else readonly(coords.T), g, c, m, alpha,
                  obs.observer, "tight", method, eps_star, eps, eps, nan, max(parts.values()), parts, conds, cons, obs, max_onset,
                  tuple(notes), priv)


def _design_for_switching(system, network, pair, K, L, T, poles, eps_star, c_arr, adjacency, method, observer, accountant,
                          max_onset, objective) -> Design:
    """design_gains on switching graphs: the fastest certified pair of :func:`dpdesign.design.switching.design_switching`."""
    # method first: method="paper" implies accountant="paper", and the method is what the user chose
    if method == "paper":
        raise DpdesignInputError(explain("method", "'auto', 'riccati' or 'lmi' for switching graphs", "'paper'",
                                         "The paper's recipe is for one fixed graph; use method='auto'."))
    _switching_options(accountant)
    if objective != "rate":
        raise DpdesignInputError(explain("objective", "'rate' for switching graphs", repr(objective),
                                         "The agreement value depends on the switching signal unless all graphs share r; use objective='rate'."))
    obs = observer_gain(system, observer=observer, poles=poles, T=T, L=L)
    if obs.radius >= 1:
        raise InfeasibleDesignError(explain("poles", "observer poles inside the unit circle", f"rho = {obs.radius:.6g}", "Pass other poles."))
    found = design_switching(system, network, pair, eps_star=eps_star, c=c_arr, adjacency=adjacency, method=method, observer=obs,
                             T=T, K=K, given_L=L is not None)
    first = None
    for cand in found:
        # priced like analyze prices it (load_design reproduces the claim); never above the candidate's own sound epsilon
        priv, eps = switching_priced(system, network, cand.consensus.K, cand.observer, cand.g, cand.c, adjacency, cand.accountings)
        c = cand.c
        if c_arr is None and np.all(np.isfinite(eps)):
            # c free: the least c for this pricing (epsilon is exactly 1/c), so every epsilon_i is the budget again
            c = np.asarray(cand.c, float) * eps / eps_star
            eps = switching_epsilon(priv, c, cand.g, adjacency)
        design = _build_switching(system, network, cand.consensus, cand.certificate, cand.observer, priv, cand.g, c,
                                  eps, adjacency.m, adjacency.alpha, method,
                                  eps_star, max_onset, (f"switching search: {len(found)} certified pairs; kept {cand.label}",))
        if design.certified:
            return design
        first = first or design
    if first is None:
        raise InfeasibleDesignError(explain("design", "a gain pair whose noise meets eps_star for every switching signal", "none",
                                            "Raise eps_star or c, or use fewer graphs (each graph's degrees widen the joint spectral radius)."))
    raise _refusal(first)


def _certified(design: Design) -> Design:
    """The one exit of design_gains: a certified design, or the refusal that says why."""
    if not design.certified:
        raise _refusal(design)
    return design


def _check_objective(objective: Any, max_rate: Any, accountant: str) -> tuple[str, float | None]:
    objective = choice("objective", objective, ("rate", "accuracy"))
    if max_rate is not None:
        if objective != "accuracy":
            raise DpdesignInputError(explain("max_rate", "None unless objective='accuracy'", repr(max_rate), "Pass objective='accuracy'."))
        max_rate = open_unit_interval("max_rate", max_rate)
    if objective == "accuracy" and accountant != "tight":
        raise DpdesignInputError(explain("objective", "'accuracy' with the sound accountant", f"accountant={accountant!r}",
                                         "Use accountant='tight' (the accuracy schedule lies on the sound budget curve)."))
    return objective, max_rate


def _certified_candidate(system, network, search: JointSearch, m, alpha, observer, accountant, eps_star, max_onset, notes, *,
                         runs: int = 1) -> Design:
    """Re-certify the search's candidates from scratch, best rate first; the first that holds, or a refusal."""
    notes = [*notes, search.summary()]
    first = None
    for cand in search.candidates:
        design = _build(system, network, cand.consensus, cand.observer, cand.g, cand.c, m, alpha, observer, accountant,
                        "auto", eps_star, max_onset, notes, runs=runs)
        if design.certified:
            return design
        first = first or design
    if first is None:
        raise InfeasibleDesignError(explain("design", "at least one (K, L) pair from the search", "none", search.summary()))
    raise _refusal(first)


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
