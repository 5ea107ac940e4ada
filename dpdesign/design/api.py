"""The user's entry points: :func:`design_gains`, :func:`analyze` and the frozen :class:`Design`.

Data flows one way: model -> synthesis -> accounting -> budget -> Design.  A Design
holds its inputs, gains, noise schedule, per-agent epsilon, rate, and the named
conditions that certify it; nothing in it is recomputed later.

References
----------
Zong et al., Theorems 1 (consensus, full order), 2 (mean-square rate, full order), 4 (private consensus, full order), 5 (design for a privacy budget, full order), 10 (design for a privacy budget, reduced order) and Corollaries 5 (closed-form epsilon, full order), 10 (closed-form epsilon, reduced order).
"""

from __future__ import annotations

import json
import textwrap
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Any, Mapping

import numpy as np

from dpdesign.model.agreement import accuracy_schedule, average_amplitude, deviation, protocol_pair
from dpdesign.privacy.dynamics import GainPrivacy, gain_privacy
from dpdesign.budget.fixed import noise_schedule, paper_design_epsilon, tight_design_epsilon
from dpdesign.core.errors import DpdesignError, DpdesignInputError, InfeasibleDesignError, UnsoundClaimError, explain
from dpdesign.model.network import Network, as_network
from dpdesign.model.switching import SwitchingNetwork, as_switching_network, as_topology
from dpdesign.privacy.adjacency import Adjacency
from dpdesign.synthesis.consensus import ConsensusGain, consensus_gain, given_consensus_gain
from dpdesign.synthesis.observer import ObserverGain, observer_gain
from dpdesign.design.search import JointSearch, privacy_aware_search
from dpdesign.design.switching import analyze_switching, design_switching, switching_conditions
from dpdesign.design.switching import priced as switching_priced
from dpdesign.privacy.switching import switching_epsilon
from dpdesign.design.switching import rate_parts as switching_rate_parts
from dpdesign.model.system import System, as_system
from dpdesign.core.validation import as_matrix, choice, open_unit_interval, per_agent, positive_finite

__all__ = ["Condition", "Design", "design_gains", "analyze", "METHODS", "ACCOUNTANTS", "OBSERVERS"]

METHODS = ("auto", "paper", "riccati", "lmi")
ACCOUNTANTS = ("tight", "paper")
OBSERVERS = ("full", "reduced")


@dataclass(frozen=True)
class Condition:
    """One named certificate: ``holds`` is ``value < bound`` (or ``value <= bound`` for budgets).

    Attributes
    ----------
    name : str
        What is checked, in words and symbols.
    value, bound : float
        The computed value and its bound.
    holds : bool
    theorem : str
        The paper's result (printed number and plain name) or dpdesign's own rule.
    required : bool
        False for conditions shown for comparison only (the paper's hypotheses under the
        sound accountant, and vice versa).
    """

    name: str
    value: float
    bound: float
    holds: bool
    theorem: str
    required: bool = True

    def to_dict(self) -> dict:
        return {"name": self.name, "value": _num(self.value), "bound": _num(self.bound), "holds": bool(self.holds),
                "theorem": self.theorem, "required": self.required}


def _cond(name: str, value: float, bound: float, theorem: str, *, strict: bool = True, required: bool = True) -> Condition:
    holds = bool(value < bound) if strict else bool(value <= bound)
    return Condition(name, float(value), float(bound), holds, theorem, required)


@dataclass(frozen=True, eq=False)
class Design:
    """A certified observer-based differentially private consensus design.

    Attributes
    ----------
    K : consensus gain (r x n); for the reduced observer it acts on ``xbar = T x``.
    L : observer gain: L (n x q), or Lbar ((n-q) x q) for the reduced observer.
    T : reduced-order transform (None for full order).
    g, c : noise schedule ``b_i(k) = c_i g_i^k`` per agent.
    m, alpha : adjacency envelope ``m alpha^k``.
    observer, accountant, method : how it was made.
    epsilon_i : per-agent epsilon under ``accountant``; ``epsilon`` = max.
    epsilon_i_paper, epsilon_i_tight : both accountants (nan where the paper's
        corollary does not apply).
    rate : mean-square rate of Theorem 2 (mean-square rate, full order); ``rate_parts`` its three terms.
        For switching designs the consensus term is the per-step contraction of the
        switching certificate (a bound on the worst rate over all signals).
    conditions : named certificates.
    network : the graph (:class:`~dpdesign.model.network.Network`), or the graphs of a
        switching design (:class:`~dpdesign.model.switching.SwitchingNetwork`).
    switching_privacy : for switching designs, the accounting inputs their epsilon was priced
        with (:class:`dpdesign.privacy.SwitchingPrivacy`); None otherwise.
    consensus : the consensus gain and its certificate; for switching designs
        ``consensus.switching`` is the certificate for arbitrary switching
        (:func:`dpdesign.synthesis.switching_consensus_certificate`).
    """

    system: System
    network: Network
    K: np.ndarray
    L: np.ndarray
    T: np.ndarray | None
    g: np.ndarray
    c: np.ndarray
    m: float
    alpha: float
    observer: str
    accountant: str
    method: str
    eps_star: float | None
    epsilon_i: np.ndarray
    epsilon_i_tight: np.ndarray
    epsilon_i_paper: np.ndarray
    rate: float
    rate_parts: Mapping[str, float]
    conditions: tuple[Condition, ...]
    consensus: ConsensusGain = field(repr=False)
    observer_gain: ObserverGain = field(repr=False)
    max_onset: int | None = None
    notes: tuple[str, ...] = ()
    switching_privacy: Any = field(default=None, repr=False)

    @property
    def switching(self) -> bool:
        """True when the design is certified for switching among several graphs (``network`` is a SwitchingNetwork)."""
        return isinstance(self.network, SwitchingNetwork)

    @property
    def epsilon(self) -> float:
        """``max_i epsilon_i``: the privacy level the design claims."""
        return float(np.max(self.epsilon_i))

    @property
    def certified(self) -> bool:
        """True when every required condition holds."""
        return all(c.holds for c in self.conditions if c.required)

    @property
    def coordinates(self):
        return self.observer_gain.coordinates

    def report(self) -> str:
        """A readable table: gains, schedule, per-agent epsilon under both accountants, rate, conditions."""
        fmt = _format_matrix
        lines = [
            f"dpdesign design ({self.observer}-order observer, method={self.method}, accountant={self.accountant})",
            *_topology_lines(self.network),
        ]
        lines += [f"  K       = {fmt(self.K)}", f"  {'Lbar' if self.observer == 'reduced' else 'L':8s}= {fmt(self.L)}"]
        if self.T is not None:
            lines.append(f"  T       = {fmt(self.T)}")
        lines.append(f"  adjacency: ||dy(k)||_1 <= m alpha^k, m = {self.m:g}, alpha = {self.alpha:g}"
                     + (f", onsets up to k0 = {self.max_onset}" if self.max_onset else " (absolute time)"))
        lines.append(f"  epsilon = {self.epsilon:.6g} ({self.accountant})" + (f", budget eps_star = {self.eps_star:g}" if self.eps_star else ""))
        source = ("worst case over all switching signals: the certificate's contraction" if self.switching
                  else "Theorem 2 (mean-square rate, full order)")
        lines.append(f"  rate    = {self.rate:.6g}  (consensus {self.rate_parts['consensus']:.4g}, observer {self.rate_parts['observer']:.4g}, "
                     f"noise max g_i {self.rate_parts['noise']:.4g}; {source})")
        lines.append(f"  {self._accuracy_line()}")
        lines.append("")
        eps_head = "eps (any signal)" if self.switching else "eps tight"
        degree_head = "degrees" if self.switching else ("in-deg" if self.network.directed else "degree")
        lines.append(f"  {'agent':>5} {degree_head:>7} {'c_i':>9} {'g_i':>9} {eps_head:>11} {'eps paper':>11}")
        N = self.network.N
        show = range(N) if N <= 20 else list(range(10)) + list(range(N - 5, N))
        for i in show:
            paper = f"{self.epsilon_i_paper[i]:>11.5g}" if np.isfinite(self.epsilon_i_paper[i]) else f"{'n/a':>11s}"
            lines.append(f"  {i:>5} {_degree_text(self.network, i):>7s} {self.c[i]:>9.4g} {self.g[i]:>9.6f} "
                         f"{self.epsilon_i_tight[i]:>11.5g} {paper}")
        if N > 20:
            lines.insert(len(lines) - 5, f"  {'...':>5} ({N - 15} agents not shown)")
        lines.append("")
        width = max(len(c.name) for c in self.conditions)
        lines.append(f"  {'condition':{width}s} {'value':>11} {'bound':>9}  holds  theorem")
        for c in self.conditions:
            mark = ("yes" if c.holds else "NO ") if c.required else ("(yes)" if c.holds else "(no)")
            lines.append(f"  {c.name:{width}s} {c.value:>11.5g} {c.bound:>9.4g}  {mark:5s}  {c.theorem}")
        lines.append("  (values in parentheses are shown for comparison and not required by this accountant)")
        if self.switching:
            lines.append("  eps paper n/a: the paper's formulas assume one fixed graph; degrees are listed per graph")
        elif not np.all(np.isfinite(self.epsilon_i_paper)):
            lines.append("  eps paper n/a: the paper's corollary does not apply there (its hypothesis l_i < g_i or alpha < g_i fails)")
        for note in self.notes:
            for k, part in enumerate(note.splitlines()):
                lines.extend(textwrap.wrap(part, width=100, initial_indent="  note: " if k == 0 else "        ",
                                           subsequent_indent="        "))
        lines.append(f"  certified: {'yes' if self.certified else 'NO (failing: ' + ', '.join(self.failing) + ')'}")
        return "\n".join(lines)

    def _accuracy_line(self) -> str:
        """Where the agents agree, beside epsilon and rate (exact, from :func:`dpdesign.accuracy`)."""
        from dpdesign.analysis.accuracy import accuracy  # accuracy is a layer above Design

        try:
            return accuracy(self).summary_line()
        except DpdesignError as exc:
            return f"accuracy: not available ({str(exc).split('. ')[0]})"

    @property
    def failing(self) -> tuple[str, ...]:
        """Names of the required conditions that do not hold (empty for a certified design)."""
        return tuple(c.name for c in self.conditions if c.required and not c.holds)

    def to_dict(self) -> dict:
        """JSON-serialisable record; :meth:`from_dict` rebuilds and re-certifies it."""
        net = self.network
        graphs = net.graphs if isinstance(net, SwitchingNetwork) else (net,)
        topology = {"agents": int(net.N), **_graph_record(graphs[0])}
        if isinstance(net, SwitchingNetwork):
            topology["switching"] = {
                "graphs": [_graph_record(g) for g in graphs],
                "signal": None if net.signal is None else net.signal.tolist(),
                "transition": None if net.transition is None else net.transition.tolist(),
                "initial": None if net.initial is None else net.initial.tolist(),
            }
        return {
            "A": self.system.A.tolist(), "B": self.system.B.tolist(), "C": self.system.C.tolist(),
            **topology,
            "K": self.K.tolist(), "L": self.L.tolist(), "T": None if self.T is None else self.T.tolist(),
            "g": self.g.tolist(), "c": self.c.tolist(), "m": self.m, "alpha": self.alpha,
            "lyapunov": None if self.consensus.lyapunov is None else self.consensus.lyapunov.tolist(),
            "observer": self.observer, "accountant": self.accountant, "method": self.method,
            "eps_star": self.eps_star, "max_onset": self.max_onset,
            "epsilon": _num(self.epsilon), "epsilon_i": [_num(x) for x in self.epsilon_i],
            "epsilon_i_tight": [_num(x) for x in self.epsilon_i_tight], "epsilon_i_paper": [_num(x) for x in self.epsilon_i_paper],
            "rate": self.rate, "rate_parts": {k: float(v) for k, v in self.rate_parts.items()},
            "conditions": [c.to_dict() for c in self.conditions],
            "notes": list(self.notes),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "Design":
        """Rebuild a Design from :meth:`to_dict` output by re-running :func:`analyze` on its gains.

        Every field is checked: a missing key, a wrong type or an edge list that does not
        describe a graph on ``agents`` nodes raises :class:`~dpdesign.core.errors.DpdesignInputError`.
        """
        data = _record(data)
        N = data["agents"]
        topology = _graph_from_record(data, N)
        if data.get("switching") is not None:
            sw = data["switching"]
            if not isinstance(sw, Mapping) or not isinstance(sw.get("graphs"), (list, tuple)) or not sw["graphs"]:
                raise DpdesignInputError(explain("data['switching']", "a dict with a non-empty 'graphs' list", repr(sw)[:60],
                                                 "Pass the unchanged output of Design.to_dict()."))
            graphs = [_graph_from_record(g, N, f"data['switching']['graphs'][{l}]") for l, g in enumerate(sw["graphs"])]
            topology = as_switching_network(graphs, signal=sw.get("signal"), transition=sw.get("transition"), initial=sw.get("initial"))
        d = analyze(data["A"], data["B"], data["C"], topology, K=data["K"], L=data["L"], T=data["T"], g=data["g"], c=data["c"],
                    m=data["m"], alpha=data["alpha"], observer=data["observer"], accountant=data["accountant"],
                    max_onset=data.get("max_onset"), eps_star=data.get("eps_star"), lyapunov=data.get("lyapunov"))
        return replace(d, method=data["method"], notes=tuple(data.get("notes", ())))

    def to_json(self) -> str:
        return json.dumps(self.to_dict())


# --------------------------------------------------------------------------- internals

#: Relative slack of "epsilon <= bound" comparisons (the budget is met to ~1e-12).
_EPS_SLACK = 1e-9
#: Keys a :meth:`Design.to_dict` record must carry.
_RECORD_KEYS = ("A", "B", "C", "agents", "edges", "K", "L", "T", "g", "c", "m", "alpha", "observer", "accountant", "method")


def _topology_lines(network: "Network | SwitchingNetwork") -> list[str]:
    """The report's lines on the graph(s): size, spectrum (or its proven region), degrees."""
    if isinstance(network, SwitchingNetwork):
        lines = [f"  switching among {network.count} graphs over N = {network.N} agents (certified for arbitrary switching; "
                 f"runs use: {network.kind})"]
        for l, net in enumerate(network.graphs):
            lines.extend("  " + line if k else f"  graph {l}:" + line[1:] for k, line in enumerate(_topology_lines(net)))
        return lines
    degrees = np.round(network.distinct_degrees, 6).tolist()
    shown = f"{degrees[:12]}" + (" ..." if len(degrees) > 12 else "")
    if network.directed:
        lines = [f"  agents N = {network.N}, directed (edge j -> i: i hears j), min Re lambda >= {network.lambda_2:.4g}, "
                 f"max |lambda| <= {network.lambda_N:.4g}, in-degrees {shown}"]
    else:
        lines = [f"  agents N = {network.N}, lambda_2 = {network.lambda_2:.4g}, lambda_N = {network.lambda_N:.4g}, degrees {shown}"]
    if not network.spectrum_exact:
        lines.append(f"  spectrum: {network.spectrum_proof}")
    return lines


def _degree_text(network: "Network | SwitchingNetwork", agent: int) -> str:
    if isinstance(network, SwitchingNetwork):
        return "/".join(f"{d:.3g}" for d in network.degree_table[:, agent])
    return f"{network.degrees[agent]:.4g}"


def _format_matrix(M: np.ndarray) -> str:
    """Rows of a gain as python-control prints them, with rounding residue shown as 0 (never ``-0.``)."""
    M = np.array(M, dtype=float)
    M[np.abs(M) < 1e-12 * max(1.0, float(np.max(np.abs(M))))] = 0.0
    text = np.array2string(M + 0.0, separator=", ", formatter={"float_kind": lambda x: f"{x:.4g}"})
    return text.replace("\n", "\n" + " " * 12)


def _num(x: float) -> float | str:
    x = float(x)
    return x if np.isfinite(x) else ("inf" if x > 0 else ("-inf" if x < 0 else "nan"))


def _frozen(a: np.ndarray | None) -> np.ndarray | None:
    """A read-only copy: a Design's arrays must keep describing the design it certified."""
    if a is None:
        return None
    out = np.array(a, dtype=float)
    out.setflags(write=False)
    return out


def _record(data: Any) -> dict:
    if not isinstance(data, Mapping):
        raise DpdesignInputError(explain("data", "a dict from Design.to_dict()", type(data).__name__, "Pass json.load(...) of a saved design."))
    missing = [k for k in _RECORD_KEYS if k not in data]
    if missing:
        raise DpdesignInputError(explain("data", f"the keys {list(_RECORD_KEYS)}", f"missing {missing}",
                                         "Pass the unchanged output of Design.to_dict()."))
    agents = data["agents"]
    if isinstance(agents, bool) or not isinstance(agents, (int, np.integer)) or agents < 2:
        raise DpdesignInputError(explain("data['agents']", "an integer >= 2", repr(agents)[:40], "Pass the unchanged output of Design.to_dict()."))
    for key in ("observer", "accountant", "method"):
        if not isinstance(data[key], str):
            raise DpdesignInputError(explain(f"data[{key!r}]", "a string", repr(data[key])[:40], "Pass the unchanged output of Design.to_dict()."))
    notes = data.get("notes", ())
    if not isinstance(notes, (list, tuple)) or not all(isinstance(n, str) for n in notes):
        raise DpdesignInputError(explain("data['notes']", "a list of strings", repr(notes)[:40], "Pass the unchanged output of Design.to_dict()."))
    return dict(data)


def _graph_record(network: Network) -> dict:
    """Undirected: each edge once as [i, j, w] with i < j.  Directed: every a_ij > 0 as [i, j, w] (i hears j)."""
    adj = network.adjacency.tocoo()
    keep = adj.row != adj.col if network.directed else adj.row < adj.col
    return {"directed": bool(network.directed),
            "edges": [[int(i), int(j), float(w)] for i, j, w in zip(adj.row[keep], adj.col[keep], adj.data[keep])]}


def _graph_from_record(data: Mapping[str, Any], N: int, where: str = "data") -> Any:
    """The sparse adjacency a :func:`_graph_record` describes (validated)."""
    import scipy.sparse as sp

    if not isinstance(data, Mapping) or "edges" not in data:
        raise DpdesignInputError(explain(where, "a dict with 'edges'", repr(data)[:60], "Pass the unchanged output of Design.to_dict()."))
    directed = data.get("directed", False)
    if not isinstance(directed, bool):
        raise DpdesignInputError(explain(f"{where}['directed']", "true or false", repr(directed)[:40], "Pass the unchanged output of Design.to_dict()."))
    e = _edge_list(data["edges"], N, directed=directed, where=f"{where}['edges']")
    rows, cols, w = e[:, 0].astype(int), e[:, 1].astype(int), e[:, 2]
    if not directed:
        rows, cols, w = np.r_[rows, cols], np.r_[cols, rows], np.r_[w, w]
    return sp.coo_array((w, (rows, cols)), shape=(N, N))


def _edge_list(edges: Any, N: int, *, directed: bool = False, where: str = "data['edges']") -> np.ndarray:
    """Validate ``[[i, j, w], ...]`` (integers below N, i < j undirected or i != j directed, w > 0 finite, no repeats)."""
    fix = "Pass the unchanged output of Design.to_dict()."
    try:
        e = np.array(edges, dtype=float).reshape(-1, 3)
    except (TypeError, ValueError):
        raise DpdesignInputError(explain(where, "a list of [i, j, weight] triples", repr(edges)[:60], fix)) from None
    ij = e[:, :2]
    order = (e[:, 0] == e[:, 1]) if directed else (e[:, 0] >= e[:, 1])
    if e.size == 0 or not np.all(np.isfinite(e)) or np.any(ij != np.round(ij)) or np.any(ij < 0) or np.any(ij >= N) \
            or np.any(order) or np.any(e[:, 2] <= 0):
        form = f"0 <= i, j < {N}, i != j" if directed else f"0 <= i < j < {N}"
        raise DpdesignInputError(explain(where, f"triples [i, j, w] with integers {form} and w > 0",
                                         f"{len(e)} rows, not all of that form", fix))
    if len(np.unique(ij, axis=0)) != len(ij):
        raise DpdesignInputError(explain(where, "each edge once", "repeated edges", fix))
    if len(e) < N - 1:
        # a connected graph (or a directed spanning tree) on N agents has at least N - 1 edges (this also bounds what N may allocate)
        raise DpdesignInputError(explain("data['agents']", f"at most {len(e) + 1} agents for {len(e)} edges (a connected graph)",
                                         f"agents = {N}", fix))
    return e


def _conditions(network: Network, cons: ConsensusGain, obs: ObserverGain, priv: GainPrivacy, g: np.ndarray, c: np.ndarray,
                eps_sound: np.ndarray, eps_paper: np.ndarray, accountant: str, eps_star: float | None,
                alpha: float) -> tuple[Condition, ...]:
    full = obs.observer == "full"
    exact = network.spectrum_exact
    where = _region_name(network)
    sampled = "" if exact else (" at the computed eigenvalues" if network.eigenvalues is not None else f" sampled on {where}")
    conds = [
        _cond("observer: rho(A - LC)" if full else "observer: rho(A11 - Lbar A21)", obs.radius, 1.0,
              "Theorem 1 (consensus, full order)" if full else "Theorem 6 (consensus, reduced order)"),
        _cond("consensus: rho(I (x) A - Lambda (x) BK)" + sampled, cons.radius, 1.0, "Theorem 1 (consensus, full order)"),
    ]
    if cons.lyapunov is not None:
        conds.append(_cond(f"consensus certificate: Lyapunov radius on {where}", cons.certified_radius, 1.0,
                           "Lyapunov (convex in lambda)"))
    elif not exact:
        # Without the whole (proven) spectrum, radii at sample points prove nothing between them.
        conds.append(_cond(f"consensus certificate on {where}: none (not proven)", float("inf"), 1.0,
                           "Lyapunov (convex in lambda)"))
    conds.append(_cond("noise decays: max g_i", float(np.max(g)), 1.0, "Corollary 1 (consensus under exponentially decaying noise, full order)"))
    rho_m = priv.norms.radius()[priv.idx]
    sound, paper = accountant != "paper", accountant == "paper"
    conds.append(_cond("sound accountant domain: max_i (max(rho(M_i), alpha) - g_i)", float(np.max(np.maximum(rho_m, alpha) - g)), 0.0,
                       "dpdesign sound accountant", required=sound))
    lname = "l_i = ||A - LC - d_i BK||_1" if full else "v_i = ||A11 - d_i B1 K1||_1"
    lvals = priv.paper_l[priv.idx]
    conds.append(_cond(f"paper: max_i ({lname} - g_i)", float(np.max(lvals - g)), 0.0, "Corollary 5 (closed-form epsilon, full order)" if full else "Corollary 10 (closed-form epsilon, reduced order)",
                       required=paper))
    if full:
        conds.append(_cond(f"paper: alpha - min_i {lname.split(' =')[0]}", float(alpha - np.min(lvals)), 0.0, "Corollary 5 (closed-form epsilon, full order) (l_i > alpha)",
                           required=False))
    conds.append(_cond("noise amplitudes finite: max_i c_i", float(np.max(c)) if np.all(np.isfinite(c)) else float("inf"),
                       float("inf"), "noise schedule b_i(k) = c_i g_i^k"))
    claim = eps_sound if sound else eps_paper
    conds.append(_cond(f"claimed epsilon finite: max_i epsilon_i ({accountant})", _max_or_nan(claim), float("inf"), "Theorem 4 (private consensus, full order)"))
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = _max_or_nan(eps_sound / claim)
    conds.append(_cond("no adjacent pair beats the claim: max_i sound epsilon_i / claimed epsilon_i", ratio, 1.0 + _EPS_SLACK,
                       "dpdesign sound accountant", strict=False))
    if eps_star is not None:
        conds.append(_cond(f"privacy: epsilon ({accountant}) <= eps_star", _max_or_nan(claim), eps_star * (1 + _EPS_SLACK), "Theorem 4 (private consensus, full order)",
                           strict=False))
    return tuple(conds)


def _region_name(network: Network) -> str:
    """Where consensus certificates are checked: the interval, or the directed graph's proven polygon."""
    if network.directed:
        return f"the spectral region ({len(network.region)}-gon holding every eigenvalue)"
    return "[lambda_2, lambda_N]"


def _max_or_nan(x: np.ndarray) -> float:
    """``max(x)``, but NaN if any entry is NaN (so a NaN never passes a ``<=`` test)."""
    x = np.asarray(x, dtype=float)
    return float("nan") if np.any(np.isnan(x)) else float(np.max(x))


def _rate_parts(cons: ConsensusGain, obs: ObserverGain, g: np.ndarray) -> Mapping[str, float]:
    return MappingProxyType({"consensus": float(cons.radius), "observer": float(obs.radius), "noise": float(np.max(g))})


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
                                             "The paper's corollaries drop the onset (their proof of Theorem 3 (differential privacy, full order) is wrong there); use accountant='tight'."))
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


def _build(system, network, cons, obs, g, c, m, alpha, observer, accountant, method, eps_star, max_onset, notes=()) -> Design:
    priv = gain_privacy(system, network, cons.K, obs)
    adjacency = Adjacency(m=m, alpha=alpha, max_onset=max_onset)
    g, c = _frozen(g), _frozen(c)
    eps_sound = tight_design_epsilon(priv, c, g, adjacency)
    eps_paper = np.full(g.shape, np.nan) if max_onset else paper_design_epsilon(priv, observer, c, g, m, alpha)
    eps = eps_sound if accountant != "paper" else eps_paper
    conds = _conditions(network, cons, obs, priv, g, c, eps_sound, eps_paper, accountant, eps_star, alpha)
    parts = _rate_parts(cons, obs, g)
    coords = obs.coordinates
    return Design(system, network, _frozen(cons.K), _frozen(obs.L), None if coords is None else _frozen(coords.T), g, c, m, alpha,
                  observer, accountant, method, eps_star, _frozen(eps), _frozen(eps_sound), _frozen(eps_paper), max(parts.values()),
                  parts, conds, cons, obs, max_onset, tuple(notes))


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
            explain("accountant", f"a claim no adjacent pair can beat (sound epsilon_i <= claimed epsilon_i)",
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
            accountant: str = "tight", T=None, eps_star: float | None = None, max_onset: int | None = None,
            lyapunov=None) -> Design:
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
        Adjacency envelope ``||dy(k)||_1 <= m alpha^k``.
    observer : {"full", "reduced"}
    accountant : {"tight", "paper"}
        "tight" (sound, default) or "paper" (Corollaries 5 (closed-form epsilon, full order) / 10 (closed-form epsilon, reduced order)).
    T : array_like, optional
        Reduced-order transform the gains are written in; required for ``observer="reduced"``.
    eps_star : float, optional
        Budget; adds the condition epsilon <= eps_star.
    max_onset : int, optional
        Onset horizon (sound accountant only).
    lyapunov : array_like, optional
        P > 0 to check as a consensus certificate on [lambda_2, lambda_N].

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
    if isinstance(network, SwitchingNetwork):
        _switching_options(accountant)
        adjacency = Adjacency(m=m, alpha=alpha, max_onset=max_onset)
        cons, cert, priv, eps = analyze_switching(system, network, (Ac, Bc), K, obs, g, c, adjacency, P)
        return _build_switching(system, network, cons, cert, obs, priv, g, c, eps, m, alpha, "given", eps_star, max_onset)
    cons = given_consensus_gain(Ac, Bc, K, network, P)
    return _build(system, network, cons, obs, g, c, m, alpha, observer, accountant, "given", eps_star, max_onset)


def design_gains(A, B=None, C=None, graph=None, eps_star: float | None = None, *, observer: str = "full", m: float = 1.0,
                 alpha: float = 0.5, c: Any = 1.0, method: str = "auto", accountant: str | None = None, K=None, L=None, T=None,
                 poles=None, max_onset: int | None = None, objective: str = "rate", max_rate: float | None = None) -> Design:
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
        Adjacency envelope ``||dy(k)||_1 <= m alpha^k``.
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
        (:func:`dpdesign.model.agreement.accuracy_schedule`; for method="auto" the gains the
        search picks get that schedule).  With c given both objectives coincide.
    max_rate : float, optional
        Ceiling on the noise decays g_i for ``objective="accuracy"``.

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
    adjacency = Adjacency(m=m, alpha=alpha, max_onset=max_onset)
    if isinstance(network, SwitchingNetwork):
        return _design_for_switching(system, network, (Ac, Bc), K, L, T, poles, eps_star, c_arr, adjacency, method, observer,
                                     accountant, max_onset, objective)
    notes = []
    if observer == "reduced" and accountant == "paper":
        notes.append("the paper's reduced-order formula (Corollary 10 (closed-form epsilon, reduced order)) drops the Lbar terms of the observer as implemented; "
                     "it can be below the loss of an adjacent pair (see accountant='tight')")
    if method == "auto":
        search = privacy_aware_search(system, network, observer=observer, T=T, eps_star=eps_star, c=c_arr, adjacency=adjacency,
                                      accountant=accountant, consensus_pair=(Ac, Bc), K=given_K, L=L, poles=poles)
        best = _certified_candidate(system, network, search, m, alpha, observer, accountant, eps_star, max_onset, notes)
        if objective == "accuracy" and c_arr is None:
            return _most_accurate(system, network, search, best, m, alpha, observer, accountant, eps_star, max_onset, adjacency,
                                  max_rate)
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
    if objective == "accuracy" and c_arr is None:
        g, c_arr = accuracy_schedule(priv, observer, eps_star, adjacency, floor, system=system, coords=obs.coordinates, K=cons.K,
                                     network=network, max_rate=max_rate)
    else:
        g, c_arr = noise_schedule(priv, observer, accountant, c_arr, eps_star, adjacency, floor)
    return _certified(_build(system, network, cons, obs, g, c_arr, m, alpha, observer, accountant, method, eps_star, max_onset, notes))


#: Gain pairs of the auto search (fastest first) that objective="accuracy" compares by their deviation.
ACCURACY_CANDIDATES = 6


def _most_accurate(system, network, search: JointSearch, best: Design, m, alpha, observer, accountant, eps_star, max_onset,
                   adjacency, max_rate) -> Design:
    """``objective="accuracy"`` with ``method="auto"``: among the search's fastest gain pairs, each on
    its own accuracy schedule, the certified design whose noise moves the agreement least."""
    pairs = [(best.consensus, best.observer_gain)] + [(cd.consensus, cd.observer) for cd in search.candidates[1:]]
    chosen, least = None, np.inf
    for cons, obs in pairs[:ACCURACY_CANDIDATES]:
        priv = gain_privacy(system, network, cons.K, obs)
        floor = np.full(network.N, max(cons.radius, obs.radius))
        try:
            g, c = accuracy_schedule(priv, observer, eps_star, adjacency, floor, system=system, coords=obs.coordinates, K=cons.K,
                                     network=network, max_rate=max_rate)
        except DpdesignError:
            continue
        design = _build(system, network, cons, obs, g, c, m, alpha, observer, accountant, "auto", eps_star, max_onset, best.notes)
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
    g, c, eps = _frozen(g), _frozen(c), _frozen(eps)
    conds = switching_conditions(cons, cert, obs, priv, g, c, eps, eps_star, alpha, _cond)
    parts = switching_rate_parts(cert, obs, g)
    coords = obs.coordinates
    nan = _frozen(np.full(g.shape, np.nan))
    return Design(system, network, _frozen(cons.K), _frozen(obs.L), None if coords is None else _frozen(coords.T), g, c, m, alpha,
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
        # priced like analyze prices it (from_dict reproduces the claim); never above the candidate's own sound epsilon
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


def _certified_candidate(system, network, search: JointSearch, m, alpha, observer, accountant, eps_star, max_onset, notes) -> Design:
    """Re-certify the search's candidates from scratch, best rate first; the first that holds, or a refusal."""
    notes = [*notes, search.summary()]
    first = None
    for cand in search.candidates:
        design = _build(system, network, cand.consensus, cand.observer, cand.g, cand.c, m, alpha, observer, accountant,
                        "auto", eps_star, max_onset, notes)
        if design.certified:
            return design
        first = first or design
    if first is None:
        raise InfeasibleDesignError(explain("design", "at least one (K, L) pair from the search", "none", search.summary()))
    raise _refusal(first)
