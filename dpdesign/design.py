"""The user's entry points: :func:`design_gains`, :func:`analyze` and the frozen :class:`Design`.

Data flows one way: model -> synthesis -> accounting -> budget -> Design.  A Design
holds its inputs, gains, noise schedule, per-agent epsilon, rate, and the named
conditions that certify it; nothing in it is recomputed later.

References
----------
Zong et al., Theorems ``consen1``, ``mscr1``, ``DPC``, ``CDP1``, ``CDP2`` and Corollaries
``CDPP``, ``CDPPP``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .agreement import accuracy_schedule
from .budget import GainPrivacy, gain_privacy, noise_schedule, paper_design_epsilon, tight_design_epsilon
from .errors import DpdesignInputError, InfeasibleDesignError, explain
from .network import Network, as_network
from .privacy import Adjacency
from .synthesis import ConsensusGain, ObserverGain, consensus_gain, given_consensus_gain, observer_gain
from .search import JointSearch, privacy_aware_search
from .system import System, as_system
from .validation import as_matrix, choice, open_unit_interval, per_agent, positive_finite

__all__ = ["Condition", "Design", "design_gains", "analyze", "METHODS", "ACCOUNTANTS", "OBSERVERS"]

METHODS = ("auto", "paper", "riccati", "lmi")
ACCOUNTANTS = ("tight", "paper")
OBSERVERS = ("full", "reduced")


@dataclass(frozen=True)
class Condition:
    """One named certificate: ``holds`` is ``value < bound`` (or ``<=`` when ``strict`` is False).

    ``required`` is False for conditions shown for comparison only (the paper's
    hypotheses under the tight accountant, and vice versa).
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


def _num(x: float) -> float | str:
    x = float(x)
    return x if np.isfinite(x) else ("inf" if x > 0 else ("-inf" if x < 0 else "nan"))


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
    rate : mean-square rate of Theorem ``mscr1``; ``rate_parts`` its three terms.
    conditions : named certificates.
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
    rate_parts: dict
    conditions: tuple[Condition, ...]
    consensus: ConsensusGain = field(repr=False)
    observer_gain: ObserverGain = field(repr=False)
    max_onset: int | None = None
    notes: tuple[str, ...] = ()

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
        fmt = lambda M: np.array2string(np.asarray(M), precision=4, suppress_small=True, separator=", ").replace("\n", "\n" + " " * 12)
        lines = [
            f"dpdesign design ({self.observer}-order observer, method={self.method}, accountant={self.accountant})",
            f"  agents N = {self.network.N}, lambda_2 = {self.network.lambda_2:.4g}, lambda_N = {self.network.lambda_N:.4g}, "
            f"degrees {sorted(set(np.round(self.network.degrees, 6).tolist()))}",
            f"  K       = {fmt(self.K)}",
            f"  {'Lbar' if self.observer == 'reduced' else 'L':8s}= {fmt(self.L)}",
        ]
        if self.T is not None:
            lines.append(f"  T       = {fmt(self.T)}")
        lines.append(f"  adjacency: ||dy(k)||_1 <= m alpha^k, m = {self.m:g}, alpha = {self.alpha:g}"
                     + (f", onsets up to k0 = {self.max_onset}" if self.max_onset else " (absolute time)"))
        lines.append(f"  epsilon = {self.epsilon:.6g} ({self.accountant})" + (f", budget eps_star = {self.eps_star:g}" if self.eps_star else ""))
        lines.append(f"  rate    = {self.rate:.6g}  (consensus {self.rate_parts['consensus']:.4g}, observer {self.rate_parts['observer']:.4g}, "
                     f"noise max g_i {self.rate_parts['noise']:.4g}; Theorem mscr1)")
        lines.append("")
        lines.append(f"  {'agent':>5} {'degree':>7} {'c_i':>9} {'g_i':>9} {'eps tight':>11} {'eps paper':>11}")
        N = self.network.N
        show = range(N) if N <= 20 else list(range(10)) + list(range(N - 5, N))
        for i in show:
            lines.append(f"  {i:>5} {self.network.degrees[i]:>7.4g} {self.c[i]:>9.4g} {self.g[i]:>9.6f} "
                         f"{self.epsilon_i_tight[i]:>11.5g} {self.epsilon_i_paper[i]:>11.5g}")
        if N > 20:
            lines.insert(len(lines) - 5, f"  {'...':>5} ({N - 15} agents not shown)")
        lines.append("")
        lines.append(f"  {'condition':58s} {'value':>11} {'bound':>9}  holds  theorem")
        for c in self.conditions:
            mark = ("yes" if c.holds else "NO ") if c.required else ("(yes)" if c.holds else "(no)")
            lines.append(f"  {c.name:58s} {c.value:>11.5g} {c.bound:>9.4g}  {mark:5s}  {c.theorem}")
        lines.append("  (values in parentheses are shown for comparison and not required by this accountant)")
        for note in self.notes:
            lines.append(f"  note: {note}")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """JSON-serialisable record; :meth:`from_dict` rebuilds and re-certifies it."""
        adj = self.network.adjacency.tocoo()
        upper = adj.row < adj.col
        return {
            "A": self.system.A.tolist(), "B": self.system.B.tolist(), "C": self.system.C.tolist(),
            "agents": int(self.network.N),
            "edges": [[int(i), int(j), float(w)] for i, j, w in zip(adj.row[upper], adj.col[upper], adj.data[upper])],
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
    def from_dict(cls, data: dict) -> "Design":
        """Rebuild a Design from :meth:`to_dict` output by re-running :func:`analyze` on its gains."""
        import scipy.sparse as sp

        N = int(data["agents"])
        e = np.asarray(data["edges"], dtype=float).reshape(-1, 3)
        adj = sp.coo_array((np.r_[e[:, 2], e[:, 2]], (np.r_[e[:, 0], e[:, 1]].astype(int), np.r_[e[:, 1], e[:, 0]].astype(int))), shape=(N, N))
        d = analyze(data["A"], data["B"], data["C"], adj, K=data["K"], L=data["L"], T=data["T"], g=data["g"], c=data["c"],
                    m=data["m"], alpha=data["alpha"], observer=data["observer"], accountant=data["accountant"],
                    max_onset=data.get("max_onset"), eps_star=data.get("eps_star"), lyapunov=data.get("lyapunov"))
        return replace(d, method=data["method"], notes=tuple(data.get("notes", ())))

    def to_json(self) -> str:
        return json.dumps(self.to_dict())


# --------------------------------------------------------------------------- internals


def _conditions(system, network, cons: ConsensusGain, obs: ObserverGain, priv: GainPrivacy, g, c, eps_tight, eps_paper,
                accountant: str, eps_star: float | None, alpha: float, m: float) -> tuple[Condition, ...]:
    full = obs.observer == "full"
    conds = [
        _cond("observer: rho(A - LC)" if full else "observer: rho(A11 - Lbar A21)", obs.radius, 1.0,
              "Theorem consen1" if full else "Theorem consen2"),
        _cond("consensus: rho(I (x) A - Lambda (x) BK)" + ("" if network.eigenvalues is not None else " on [l2, lN] grid"),
              cons.radius, 1.0, "Theorem consen1"),
    ]
    if cons.lyapunov is not None:
        conds.append(_cond("consensus certificate: Lyapunov radius on [lambda_2, lambda_N]", cons.certified_radius, 1.0, "Lyapunov (convex in lambda)"))
    conds.append(_cond("noise decays: max g_i", float(np.max(g)), 1.0, "Corollary con1"))
    rho_m = priv.norms.radius()[priv.idx]
    tight, paper = accountant == "tight", accountant == "paper"
    conds.append(_cond("tight accountant domain: max_i (max(rho(M_i), alpha) - g_i)", float(np.max(np.maximum(rho_m, alpha) - g)), 0.0,
                       "DESIGN.md s.5", required=tight))
    lname = "l_i = ||A - LC - d_i BK||_1" if full else "v_i = ||A11 - d_i B1 K1||_1"
    lvals = priv.paper_l[priv.idx]
    conds.append(_cond(f"paper: max_i ({lname} - g_i)", float(np.max(lvals - g)), 0.0, "Corollary CDPP" if full else "Corollary CDPPP",
                       required=paper))
    if full:
        conds.append(_cond(f"paper: alpha - min_i {lname.split(' =')[0]}", float(alpha - np.min(lvals)), 0.0, "Corollary CDPP (l_i > alpha)",
                           required=False))
    eps = eps_tight if accountant == "tight" else eps_paper
    if eps_star is not None:
        conds.append(_cond(f"privacy: epsilon ({accountant})", float(np.max(eps)), eps_star * (1 + 1e-9), "Theorem DPC", strict=False))
    return tuple(conds)


def _rate_parts(cons: ConsensusGain, obs: ObserverGain, g: np.ndarray) -> dict:
    return {"consensus": cons.radius, "observer": obs.radius, "noise": float(np.max(g))}


def _validate_common(A, B, C, graph, observer, accountant, m, alpha, max_onset):
    system = as_system(A, B, C)
    network = as_network(graph)
    observer = choice("observer", observer, OBSERVERS)
    accountant = choice("accountant", accountant, ACCOUNTANTS)
    m = positive_finite("m", m)
    alpha = open_unit_interval("alpha", alpha)
    if max_onset is not None:
        if not isinstance(max_onset, (int, np.integer)) or max_onset < 1:
            raise DpdesignInputError(explain("max_onset", "None or an integer >= 1", repr(max_onset), "Pass the largest onset step to protect, e.g. 10."))
        if accountant == "paper":
            raise DpdesignInputError(explain("max_onset", "the tight accountant", "accountant='paper'",
                                             "The paper's corollaries drop the onset (their proof of DP1 is wrong there); use accountant='tight'."))
    return system, network, observer, accountant, m, alpha


def _gain_shapes(system: System, observer: str) -> tuple[tuple[int, int], tuple[int, int]]:
    n, r, q = system.n, system.r, system.q
    return (r, n), ((n, q) if observer == "full" else (n - q, q))


def _build(system, network, cons, obs, g, c, m, alpha, observer, accountant, method, eps_star, max_onset, notes=()):
    priv = gain_privacy(system, network, cons.K, obs)
    adjacency = Adjacency(m=m, alpha=alpha, max_onset=max_onset)
    eps_tight = tight_design_epsilon(priv, c, g, adjacency)
    eps_paper = paper_design_epsilon(priv, observer, c, g, m, alpha)
    if max_onset:
        eps_paper = np.full_like(eps_paper, np.nan)
    eps = eps_tight if accountant == "tight" else eps_paper
    conds = _conditions(system, network, cons, obs, priv, g, c, eps_tight, eps_paper, accountant, eps_star, alpha, m)
    parts = _rate_parts(cons, obs, g)
    coords = obs.coordinates
    return Design(system, network, cons.K, obs.L, None if coords is None else coords.T, g, c, m, alpha, observer, accountant,
                  method, eps_star, eps, eps_tight, eps_paper, max(parts.values()), parts, conds, cons, obs, max_onset, tuple(notes))


def _consensus_pair(system: System, observer: str, T: Any):
    if observer == "full":
        return system.A, system.B
    coords = system.reduced(T)
    return coords.Abar, coords.Bbar


# --------------------------------------------------------------------------- public API


def analyze(A, B, C, graph, *, K, L, g, c, m: float = 1.0, alpha: float = 0.5, observer: str = "full",
            accountant: str = "tight", T=None, eps_star: float | None = None, max_onset: int | None = None,
            lyapunov=None) -> Design:
    """Epsilon, rate and conditions of gains and noise the user already has.

    Parameters
    ----------
    A, B, C : system matrices (or a discrete-time StateSpace as A with B = C = None).
    graph : networkx graph or symmetric adjacency matrix.
    K, L : consensus and observer gains (Lbar for ``observer="reduced"``, with K on xbar).
    g, c : noise decay and amplitude, scalars or one per agent.
    m, alpha : adjacency envelope ``m alpha^k``.
    accountant : "tight" (sound, default) or "paper" (Corollary CDPP / CDPPP).
    T : reduced-order transform (default: computed).
    eps_star : optional budget, adds the condition epsilon <= eps_star.
    max_onset : optional onset horizon (tight accountant only).
    lyapunov : optional P > 0 to check as a consensus certificate on [lambda_2, lambda_N].

    References
    ----------
    Theorems ``mscr1``, ``DPC``; Corollaries ``CDPP``, ``CDPPP``.
    """
    system, network, observer, accountant, m, alpha = _validate_common(A, B, C, graph, observer, accountant, m, alpha, max_onset)
    k_shape, l_shape = _gain_shapes(system, observer)
    K = as_matrix("K", K, rows=k_shape[0], cols=k_shape[1])
    obs = observer_gain(system, observer=observer, L=as_matrix("L", L, rows=l_shape[0], cols=l_shape[1]), T=T)
    Ac, Bc = _consensus_pair(system, observer, T)
    P = None if lyapunov is None else as_matrix("lyapunov", lyapunov, rows=Ac.shape[0], cols=Ac.shape[0])
    cons = given_consensus_gain(Ac, Bc, K, network, P)
    g = per_agent("g", g, network.N, check=open_unit_interval)
    c = per_agent("c", c, network.N)
    if eps_star is not None:
        eps_star = positive_finite("eps_star", eps_star)
    return _build(system, network, cons, obs, g, c, m, alpha, observer, accountant, "given", eps_star, max_onset)


def design_gains(A, B, C, graph, eps_star: float, *, observer: str = "full", m: float = 1.0, alpha: float = 0.5,
                 c: Any = 1.0, method: str = "auto", accountant: str = "tight", K=None, L=None, T=None,
                 poles=None, max_onset: int | None = None, rng=None, objective: str = "rate",
                 max_rate: float | None = None) -> Design:
    """Design K, L (or Lbar) and the noise schedule for an epsilon*-private consensus.

    Parameters
    ----------
    A, B, C : system matrices, or a discrete-time ``control.StateSpace`` as A.
    graph : networkx graph or symmetric adjacency (weights allowed).
    eps_star : privacy budget > 0.
    observer : "full" (eq. ``obser``) or "reduced" (eq. ``obser2``).
    m, alpha : adjacency envelope ``||dy(k)||_1 <= m alpha^k``.
    c : noise amplitude, scalar or per agent; None picks the least c_i that meets
        eps_star at the fastest rate the gains allow.
    method : "auto" (default): the privacy-aware joint search of
        :mod:`dpdesign.search` over Riccati and LMI consensus gains and
        observer gains from a convex program, fastest certified rate under the budget;
        "paper": Riccati K, placed L, the paper's accountant and quadratic;
        "riccati" or "lmi": that consensus gain with the placed L.
    accountant : "tight" (sound, default) or "paper".
    K, L, T : gains or transform to keep; the rest is designed.
    poles : observer poles for placement (default: A's eigenvalues pulled inside 0.5).
    max_onset : protect onsets up to this step as well (tight accountant).
    rng : unused by the deterministic design; accepted for a uniform API.
    objective : "rate" (default) or "accuracy": with c None, the point of the sound budget
        curve ``c_i = eps_1,i(g_i) / eps_star`` whose noise moves the agents' agreement least
        (:func:`dpdesign.agreement.accuracy_schedule`; for method="auto" the gains the
        search picks get that schedule).  With c given both objectives coincide.
    max_rate : optional ceiling on the noise decays g_i for objective="accuracy".

    Returns
    -------
    Design

    Raises
    ------
    DpdesignInputError, NotStabilizableError, NotDetectableError, GraphError
        Bad input.
    NotConsensusableError, BudgetInfeasibleError
        No design, with the numbers that would make one.

    References
    ----------
    Remark after Theorem ``mscr1`` (Riccati K); Theorems ``CDP1``, ``CDP2``.
    """
    system, network, observer, accountant, m, alpha = _validate_common(A, B, C, graph, observer, accountant, m, alpha, max_onset)
    method = choice("method", method, METHODS)
    eps_star = positive_finite("eps_star", eps_star)
    objective, max_rate = _check_objective(objective, max_rate, accountant if method != "paper" else "paper")
    if method == "paper":
        accountant = "paper"
        if max_onset:
            raise DpdesignInputError(explain("max_onset", "None with method='paper'", repr(max_onset), "Use method='auto' for onset protection."))
    c_arr = None if c is None else per_agent("c", c, network.N)
    k_shape, l_shape = _gain_shapes(system, observer)
    L = None if L is None else as_matrix("L", L, rows=l_shape[0], cols=l_shape[1])
    Ac, Bc = _consensus_pair(system, observer, T)
    given_K = None if K is None else given_consensus_gain(Ac, Bc, as_matrix("K", K, rows=k_shape[0], cols=k_shape[1]), network)
    if given_K is not None and given_K.radius >= 1:
        raise InfeasibleDesignError(explain("K", "rho(I (x) A - Lambda (x) BK) < 1", f"{given_K.radius:.6g}",
                                            "Pass another K or let dpdesign design it."))
    if L is not None:
        given_obs = observer_gain(system, observer=observer, T=T, L=L)
        if given_obs.radius >= 1:
            raise InfeasibleDesignError(explain("L", "an observer gain with spectral radius < 1", f"rho = {given_obs.radius:.6g}",
                                                "Pass other poles or another L, or let dpdesign design it."))
    adjacency = Adjacency(m=m, alpha=alpha, max_onset=max_onset)
    notes = []
    if observer == "reduced" and accountant == "paper":
        notes.append("the paper's reduced-order formula (CDPPP) drops the Lbar terms of the observer as implemented; "
                     "it can be below the loss of an adjacent pair (see accountant='tight')")
    if method == "auto":
        search = privacy_aware_search(system, network, observer=observer, T=T, eps_star=eps_star, c=c_arr, adjacency=adjacency,
                                      accountant=accountant, consensus_pair=(Ac, Bc), K=given_K, L=L, poles=poles)
        best = _certified_candidate(system, network, search, m, alpha, observer, accountant, eps_star, max_onset, notes)
        if objective == "accuracy" and c_arr is None and best.certified:
            # The search ranks gains by rate; the chosen gains then get the accuracy schedule.
            priv = gain_privacy(system, network, best.K, best.observer_gain)
            floor = np.full(network.N, max(best.consensus.radius, best.observer_gain.radius))
            g, c_acc = accuracy_schedule(priv, observer, eps_star, adjacency, floor, system=system, coords=best.coordinates,
                                         K=best.K, network=network, max_rate=max_rate)
            return _build(system, network, best.consensus, best.observer_gain, g, c_acc, m, alpha, observer, accountant, "auto",
                          eps_star, max_onset, best.notes)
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
    return _build(system, network, cons, obs, g, c_arr, m, alpha, observer, accountant, method, eps_star, max_onset, notes)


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
    """Re-certify the search's candidates from scratch, best rate first, and return the first that holds."""
    notes = [*notes, search.summary()]
    first = None
    for cand in search.candidates:
        design = _build(system, network, cand.consensus, cand.observer, cand.g, cand.c, m, alpha, observer, accountant,
                        "auto", eps_star, max_onset, notes)
        if design.certified:
            return design
        first = first or design
    failed = "; ".join(cond.name for cond in first.conditions if cond.required and not cond.holds)
    return replace(first, notes=(*first.notes, f"no candidate re-certified; failing: {failed}"))
