"""The three checks of :func:`~dpdesign.analysis.verification.verify`: consensus and its rate, privacy, accuracy.

Consensus comes from :func:`~dpdesign.analysis.simulation.simulate` and is compared with
the claimed rate.  Privacy comes from the protocol's own observer run on adjacent outputs
with the same broadcasts (:mod:`dpdesign.analysis.pairs` searches every agent class for the
worst pair), and from a black-box audit of the simulated broadcasts
(:mod:`dpdesign.analysis.audit`), which can only find violations.  Accuracy compares the
exact agreement deviation with a noise-only run.

References
----------
Zong et al., Theorem 1 (consensus, full order), Theorem 2 (mean-square rate, full order), Theorems 3 and 8
(differential privacy of the full- and reduced-order protocols); Bichsel et al., S&P 2021.
"""

from __future__ import annotations

import numpy as np

from dpdesign.analysis.audit import DEFAULT_TRIALS as DEFAULT_AUDIT_TRIALS
from dpdesign.analysis.audit import audit, auditable_pair
from dpdesign.analysis.pairs.losses import pair_loss
from dpdesign.analysis.pairs.search import agent_classes, search_worst_pair
from dpdesign.analysis.simulation.api import Simulation, simulate
from dpdesign.analysis.verification.claims import claimed_rate
from dpdesign.analysis.verification.fit import fit_poly_rate, fit_rate
from dpdesign.analysis.verification.report import (
    AccuracyCheck, ClassTightness, ConsensusCheck, PrivacyCheck, SwitchingPrivacyCheck,
)
from dpdesign.core.errors import DpdesignError
from dpdesign.design.api import accuracy
from dpdesign.model.switching import SwitchingNetwork
from dpdesign.privacy.switching import periodic_degree_sequences

__all__ = ["consensus_check", "accuracy_check", "privacy_check", "ACCURACY_ELEMENTS"]

#: Noise-only runs that measure the agreement's deviation hold at most this many values (steps x N x trials x n).
ACCURACY_ELEMENTS = 4_000_000


def _coincident(design) -> bool:
    parts = sorted(float(v) for v in design.rate_parts.values())
    top = parts[-1]
    return any(abs(top - v) <= 1e-6 * max(top, 1e-300) for v in parts[:-1])


def _rate_check(design, sim, gen, rate_tolerance: float, claim: float | None = None):
    est, interval = fit_rate(sim.consensus_trials, gen)
    prate, pinterval, power = fit_poly_rate(sim.consensus_trials, gen)
    claim = float(design.rate) if claim is None else float(claim)
    # the claim fails only when every fitted model puts its whole interval above it (never for a nan claim: none made)
    fails = interval[0] > claim + rate_tolerance and pinterval[0] > claim + rate_tolerance
    coincident = _coincident(design)
    note = ("the certified rate r is an upper bound: E sum_i ||x_i - mean x||^2 <= C_r' r'^(2k) for every r' > r"
            + ("; here two of its radii coincide, so the error decays like k^p r^(2k) and the log-linear fit reads high "
               "by about p / (2k); the k^p fit is the one to compare" if coincident else ""))
    if not np.isfinite(claim):
        note = ("no certificate covers this switching (the design's rate is for its own graph): the rate is measured, "
                "not compared")
    return est, interval, prate, pinterval, power, not fails, coincident, note


def consensus_check(design, steps: int, trials: int, gen: np.random.Generator, tolerance: float | None, rate_tolerance: float,
                    progress: bool, extra: dict, switching=None) -> tuple[ConsensusCheck, Simulation]:
    """Monte Carlo consensus (under ``switching``) against :func:`~dpdesign.analysis.verification.claimed_rate`: (ConsensusCheck, Simulation)."""
    sim = simulate(design, steps=steps, trials=trials, rng=gen, record="stats", progress=progress, switching=switching, **extra)
    claim = claimed_rate(design, switching)
    est, interval, prate, pinterval, power, rate_ok, coincident, note = _rate_check(design, sim, gen, rate_tolerance, claim)
    tol = 1e-3 * float(sim.consensus_ms[0]) if tolerance is None else tolerance
    share = float(np.mean(sim.consensus_final < tol))
    finite = bool(np.all(np.isfinite(sim.consensus_ms)))
    converges = bool(finite and sim.consensus_ms[-1] < sim.consensus_ms[0] and est < 1 and share > 0.95)
    if sim.switching is not None:
        note += f"; runs switched among {sim.graphs.count} graphs ({_switching_kind(sim.graphs, switching)})"
    cons = ConsensusCheck(bool(converges and rate_ok), sim.consensus_ms, sim.observer_ms, est, interval, claim, share, tol,
                          bool(rate_ok), rate_tolerance, prate, pinterval, power, coincident, note)
    return cons, sim


def _switching_kind(graphs, switching) -> str:
    if switching is not None and not isinstance(switching, SwitchingNetwork):
        return "given indices"
    return graphs.kind + (", independently per run" if graphs.kind != "given signal" else "")


def accuracy_check(design, steps: int, trials: int, gen: np.random.Generator) -> AccuracyCheck | None:
    """Measure the agreement's deviation on a noise-only run and compare it with :func:`dpdesign.accuracy`."""
    try:
        exact = accuracy(design, steps=min(steps, 60))
    except DpdesignError as exc:
        return AccuracyCheck(True, (), np.empty(0), np.empty(0), np.empty(0), 0, "accuracy: not available", str(exc).split(". ")[0])
    N, n = design.network.N, design.system.n
    horizon = exact.steps
    runs = int(min(trials, 400, ACCURACY_ELEMENTS // max(1, (horizon + 1) * N * n)))
    if runs < 50:
        return AccuracyCheck(True, (), np.empty(0), np.empty(0), np.empty(0), 0, exact.summary_line(),
                             f"not measured: a noise-only run of {N} agents over {horizon} steps exceeds the memory set aside for it")
    sim = simulate(design, steps=horizon, trials=runs, rng=gen, x0=np.zeros((N, n)), record="all")
    # (steps + 1, trials, n): the agreement value sum_i r_i x_i (r = 1/N undirected, the left vector of a digraph)
    average = np.einsum("i,kitd->ktd", np.asarray(exact.weights, float), sim.x)
    if design.T is not None:
        average = average @ np.linalg.inv(design.T).T  # back to the plant's coordinates x = T^-1 xbar
    sq = np.sum(average**2, axis=-1)
    checkpoints = tuple(sorted({max(1, horizon // 4), max(1, horizon // 2), horizon}))
    idx = list(checkpoints)
    measured, stderr = sq[idx].mean(axis=1), sq[idx].std(axis=1, ddof=1) / np.sqrt(runs)
    predicted = exact.agreement_msd[idx]
    holds = bool(np.all(np.abs(measured - predicted) <= 4 * stderr + 1e-9 * predicted))
    return AccuracyCheck(holds, checkpoints, predicted, measured, stderr, runs, exact.summary_line())


#: Random signals tried per class, and their period (steps), by the switching privacy check.
SWITCHING_RANDOM_SIGNALS = 3
SWITCHING_RANDOM_PERIOD = 12


def _switching_classes(design) -> list[tuple[int, ...]]:
    """Agents grouped by (set of degrees across the graphs, g_i, c_i): one worst pair per group."""
    table = np.asarray(design.network.degree_table, float)
    groups: dict[tuple, list[int]] = {}
    for i in range(design.network.N):
        key = (tuple(sorted(set(table[:, i].tolist()))), float(design.g[i]), float(design.c[i]))
        groups.setdefault(key, []).append(i)
    return [tuple(v) for v in sorted(groups.values(), key=lambda v: v[0])]


def _switching_signals(table: np.ndarray, agent: int, gen: np.random.Generator) -> list[np.ndarray]:
    """Graph-index signals for one agent: each graph, every primitive period <= 3 of its distinct degrees, random ones."""
    col = table[:, agent]
    degrees = tuple(sorted(set(col.tolist())))
    graph_of = {d: int(np.flatnonzero(col == d)[0]) for d in degrees}  # a graph giving the agent that degree
    seqs = [np.array([l]) for l in range(table.shape[0])]
    seqs += [np.array([graph_of[d] for d in seq]) for seq in periodic_degree_sequences(degrees, 3) if len(seq) > 1]
    seqs += [gen.integers(0, table.shape[0], size=SWITCHING_RANDOM_PERIOD) for _ in range(SWITCHING_RANDOM_SIGNALS)]
    return seqs


def _switching_privacy_check(design, gen, search_agents) -> SwitchingPrivacyCheck:
    """Worst pairs along fixed, periodic and random signals against the claim (the claim must hold for every signal).

    The audit runs the fixed-graph protocol and is skipped here (``audit`` None); the paper's
    single-output pair is evaluated with graph 0 held.
    """
    q = design.system.q
    table = np.asarray(design.network.degree_table, float)
    H = 60
    paper_dy = np.zeros((H, q))
    paper_dy[:, 0] = design.m * design.alpha ** np.arange(H)
    claim = np.asarray(design.epsilon_i, float)
    sound_eps = np.asarray(design.epsilon_i_tight, float)
    paper_loss = pair_loss(design, 0, paper_dy, sequence=[0])
    holds = bool(paper_loss <= claim[0] * (1 + 1e-9))
    classes = sorted(_switching_classes(design), key=lambda cl: (-float(np.max(claim[list(cl)])), cl[0]))
    chosen = classes if search_agents is None else classes[: min(search_agents, len(classes))]
    rows, found = [], []
    sound_holds = True
    count = 0
    for cl in chosen:
        rep = cl[0]
        signals = _switching_signals(table, rep, gen)
        count = max(count, len(signals))
        best = None
        for seq in signals:
            res = search_worst_pair(design, rep, rng=gen, sequence=seq)
            if best is None or res.loss > best[0].loss:
                best = (res, seq)
        res, seq = best
        sound = float(sound_eps[rep])
        gap = sound / res.loss - 1.0 if res.loss > 0 else float("inf")
        rows.append(ClassTightness(tuple(int(i) for i in cl), float(np.max(table[:, rep])), float(design.g[rep]),
                                   float(design.c[rep]), res.loss, sound, float(claim[rep]), gap, res.neglected))
        holds = holds and res.loss <= claim[rep] * (1 + 1e-9)
        sound_holds = sound_holds and res.loss <= sound * (1 + 1e-9)
        found.append((res.loss - claim[rep], res.loss, rep, res.dy, tuple(int(x) for x in seq)))
    _, worst, worst_agent, worst_dy, worst_seq = max(found, key=lambda f: f[0])
    return SwitchingPrivacyCheck(bool(holds), float(design.epsilon), float(paper_loss), float(worst), int(worst_agent), worst_dy,
                                 0.0, 0, tuple(rows), bool(sound_holds), None, len(chosen), len(classes), worst_seq, count)


def privacy_check(design, gen, search_agents, audit_trials, extra) -> PrivacyCheck:
    if isinstance(design.network, SwitchingNetwork):
        return _switching_privacy_check(design, gen, search_agents)
    q = design.system.q
    H = 60
    paper_dy = np.zeros((H, q))
    paper_dy[:, 0] = design.m * design.alpha ** np.arange(H)
    claim = np.asarray(design.epsilon_i, float)
    paper_loss = pair_loss(design, 0, paper_dy)
    holds = bool(paper_loss <= claim[0] * (1 + 1e-9))
    classes = sorted(agent_classes(design), key=lambda cl: (-float(np.max(claim[list(cl)])), cl[0]))
    chosen = classes if search_agents is None else classes[: min(search_agents, len(classes))]
    rows, found = [], []
    sound_holds = True
    for cl in chosen:
        rep = cl[0]
        res = search_worst_pair(design, rep, rng=gen)
        sound = float(design.epsilon_i_tight[rep])
        gap = sound / res.loss - 1.0 if res.loss > 0 else float("inf")
        rows.append(ClassTightness(tuple(int(i) for i in cl), float(design.network.degrees[rep]), float(design.g[rep]),
                                   float(design.c[rep]), res.loss, sound, float(claim[rep]), gap, res.neglected))
        holds = holds and res.loss <= claim[rep] * (1 + 1e-9)
        sound_holds = sound_holds and res.loss <= sound * (1 + 1e-9)
        found.append((res.loss - claim[rep], res.loss, rep, res.dy))
    _, worst, worst_agent, worst_dy = max(found, key=lambda f: f[0])
    result = None
    if audit_trials != 0:
        # audit an agent whose pair beats its claim if any, else the largest loss, on the pair it can certify best
        n_audit = DEFAULT_AUDIT_TRIALS if audit_trials is None else audit_trials
        _, _, target, target_dy = max(found, key=lambda f: (f[0] > 0, f[1]))  # a violation, else the largest loss
        dy = auditable_pair(design, target, target_dy, n_audit, 0.95, gen)
        result = audit(design, agent=target, dy=dy, trials=n_audit, rng=gen, **extra)
        holds = holds and result.lower <= claim[result.agent] * (1 + 1e-9)
    return PrivacyCheck(bool(holds), float(design.epsilon), float(paper_loss), float(worst), int(worst_agent), worst_dy,
                        0.0 if result is None else float(result.lower), 0 if result is None else int(result.step),
                        tuple(rows), bool(sound_holds), result, len(chosen), len(classes))
