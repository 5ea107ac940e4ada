"""The three checks of :func:`~dpdesign.analysis.verification.verify`: consensus and its rate, privacy, accuracy.

Consensus comes from :func:`~dpdesign.analysis.simulation.simulate` and is compared with
the claimed rate.  Privacy comes from the protocol's own observer run on adjacent outputs
with the same broadcasts (:mod:`dpdesign.analysis.pairs` searches every agent class for the
worst pair), and from a black-box audit of the simulated broadcasts
(:mod:`dpdesign.analysis.audit`), which can only find violations.  A Gaussian design is
checked in its own geometry: pairs of largest sensitivity mu, epsilon at the design's delta,
the Gaussian likelihood ratio (see :mod:`dpdesign.analysis.pairs.gaussian`).  Accuracy compares the
exact agreement deviation with a noise-only run.

References
----------
Zong et al., Theorem 1 (consensus, full order), Theorem 2 (mean-square rate, full order), Theorems 3 and 8
(differential privacy of the full- and reduced-order protocols); Bichsel et al., S&P 2021.
"""

from __future__ import annotations

import numpy as np

from dpdesign.analysis.audit import DEFAULT_TRIALS as DEFAULT_AUDIT_TRIALS
from dpdesign.analysis.audit import auditable_pair, design_audit
from dpdesign.analysis.pairs.losses import design_pair_loss, is_gaussian
from dpdesign.analysis.pairs.search import agent_classes, worst_pair_search
from dpdesign.analysis.simulation.api import Simulation, simulate
from dpdesign.analysis.verification.claims import claimed_rate, jordan_chain_radii, switching_contraction
from dpdesign.analysis.verification.initial_state import initial_state_privacy_check
from dpdesign.analysis.verification.fit import fit_poly_rate, fit_rate, fit_window, transient_bias
from dpdesign.analysis.verification.report import (
    AccuracyCheck, ClassTightness, ConsensusCheck, PrivacyCheck, SwitchingPrivacyCheck,
)
from dpdesign.core.errors import DpdesignError
from dpdesign.design.agreement_offset import design_accuracy
from dpdesign.model.switching import SwitchingNetwork
from dpdesign.privacy.gaussian import gaussian_delta
from dpdesign.privacy.switching import periodic_degree_sequences

__all__ = ["consensus_check", "accuracy_check", "privacy_check", "claim_radii", "accuracy_interval", "ACCURACY_ELEMENTS"]

#: Noise-only runs that measure the agreement's deviation hold at most this many values (steps x N x trials x n).
ACCURACY_ELEMENTS = 4_000_000
#: Nominal false-alarm rate of the rate verdict (the lower end of a two-sided 95% bootstrap interval above the allowance).
RATE_FALSE_ALARM = 0.025
#: The noise-only run's trials: this many when they fit (or the consensus check's trials if more); not measured below the min.
ACCURACY_RUNS = 2000
ACCURACY_MIN_TRIALS = 50
#: The accuracy verdict's false-alarm rate bound, at any number of runs (see accuracy_interval).
ACCURACY_FALSE_ALARM = 0.05


def _coincident(radii) -> bool:
    parts = sorted(float(v) for v in radii)
    top = parts[-1]
    return any(abs(top - v) <= 1e-6 * max(top, 1e-300) for v in parts[:-1])


def claim_radii(design, claim: float) -> list[float]:
    """The radii of the cascade behind the consensus error, whose largest is the claim.

    The design's rate parts (the switching certificate's contraction in place of the consensus
    radius), and the chained copies of a mode that a defective directed Laplacian adds
    (:func:`~dpdesign.analysis.verification.claims.jordan_chain_radii`).
    """
    parts = dict(design.rate_parts)
    if isinstance(design.network, SwitchingNetwork) and np.isfinite(claim):
        parts["consensus"] = switching_contraction(design)
    return [float(v) for v in parts.values()] + [v for v in jordan_chain_radii(design) if v <= max(parts.values())]


def _rate_check(design, sim, gen, rate_tolerance: float, claim: float | None = None):
    """The one rate verdict: the log-linear fit's interval against the claim, allowing the fit's transient bias.

    The claim fails when the lower end of the bootstrap interval exceeds
    ``claim * exp(bias) + rate_tolerance`` with ``bias`` of
    :func:`~dpdesign.analysis.verification.fit.transient_bias` (the most a ``k^p`` transient of
    the claim's own radii can raise the fit); an excess within that bias is reported, not failed.
    The ``k^p`` fit is computed for the report only.
    """
    est, interval = fit_rate(sim.consensus_trials, gen)
    prate, pinterval, power = fit_poly_rate(sim.consensus_trials, gen)
    claim = float(design.rate) if claim is None else float(claim)
    window = fit_window(sim.consensus_ms)
    radii = claim_radii(design, claim) if np.isfinite(claim) else [claim]
    bias = transient_bias(radii, window) if np.isfinite(claim) else 0.0
    allowed = claim * float(np.exp(bias)) + rate_tolerance
    fails = bool(interval[0] > allowed)
    coincident = bool(np.isfinite(claim) and _coincident(radii))
    excess = interval[0] - (claim + rate_tolerance)
    note = (f"the verdict is the log-linear fit on k = {window[0]}..{window[-1]} against the certified rate r, an upper bound "
            f"(E sum_i ||x_i - mean x||^2 <= C_r' r'^(2k) for every r' > r); its transient (the claim's radii "
            f"{', '.join(f'{v:.4g}' for v in sorted(radii, reverse=True))}"
            + (", two of them coinciding" if coincident else "")
            + f") can raise the fit by at most a factor {np.exp(bias):.4f}, so it fails only above {allowed:.4f} "
            f"(false-alarm rate at most {100 * RATE_FALSE_ALARM:.1f}%: the lower end of a 95% bootstrap interval)")
    if fails:
        note += f"; the interval's lower end {interval[0]:.4f} is beyond that transient bias by {interval[0] - allowed:.2g}"
    elif excess > 0:
        note += (f"; the interval lies above the claim + tolerance by {excess:.2g}, within the transient bias "
                 f"({allowed - claim - rate_tolerance:.2g})")
    if not np.isfinite(claim):
        note = ("no certificate covers this switching (the design's rate is for its own graph): the rate is measured, "
                "not compared")
    return est, interval, prate, pinterval, power, not fails, coincident, note, float(np.exp(bias)), (int(window[0]), int(window[-1]))


def consensus_check(design, steps: int, trials: int, gen: np.random.Generator, tolerance: float | None, rate_tolerance: float,
                    progress: bool, extra: dict, switching=None, sim: Simulation | None = None) -> tuple[ConsensusCheck, Simulation]:
    """Monte Carlo consensus (under ``switching``) against :func:`~dpdesign.analysis.verification.claimed_rate`: (ConsensusCheck, Simulation).

    ``sim``: a ``record="stats"`` run already made (e.g. by :mod:`~dpdesign.analysis.verification.plan`); else one is run here.
    """
    if sim is None:
        sim = simulate(design, steps=steps, trials=trials, rng=gen, record="stats", progress=progress, switching=switching, **extra)
    claim = claimed_rate(design, switching)
    est, interval, prate, pinterval, power, rate_ok, coincident, note, bias, window = _rate_check(design, sim, gen, rate_tolerance, claim)
    tol = 1e-3 * float(sim.consensus_ms[0]) if tolerance is None else tolerance
    share = float(np.mean(sim.consensus_final < tol))
    finite = bool(np.all(np.isfinite(sim.consensus_ms)))
    converges = bool(finite and sim.consensus_ms[-1] < sim.consensus_ms[0] and est < 1 and share > 0.95)
    if sim.switching is not None:
        note += f"; runs switched among {sim.graphs.count} graphs ({_switching_kind(sim.graphs, switching)})"
    cons = ConsensusCheck(bool(converges and rate_ok), sim.consensus_ms, observer_error=sim.observer_ms, empirical_rate=est,
                          rate_interval=interval, theoretical_rate=claim, as_share=share, tolerance=tol,
                          rate_holds=bool(rate_ok), rate_tolerance=rate_tolerance, poly_rate=prate, poly_interval=pinterval,
                          poly_power=power, coincident=coincident, rate_note=note, transient_factor=bias, fit_steps=window)
    return cons, sim


def _switching_kind(graphs, switching) -> str:
    if switching is not None and not isinstance(switching, SwitchingNetwork):
        return "given indices"
    return graphs.kind + (", independently per run" if graphs.kind != "given signal" else "")


def _spread(design) -> tuple[float, float]:
    """``(kurtosis excess of the noise, rho)``: what bounds the moments of ``S = ||xbar(k) - xbar_0(k)||^2``.

    With ``x0 = 0`` the deviation is ``X = Phi xi``, linear in the noise's standardised,
    independent variates ``xi`` (excess kurtosis ``kappa``: 3 for Laplace, 0 for Gaussian),
    so ``S = xi' M xi`` with ``M = Phi' Phi`` positive semidefinite and ``E S = tr M``.  For
    such a quadratic form ``Var S = 2 tr M^2 + kappa sum_i M_ii^2 <= (2 + kappa) tr M^2 <=
    (2 + kappa) (tr M)^2``.  On a switching network the signal, drawn independently of the
    noise, only rescales agent j's variates by its degree, so ``tr M <= rho E S`` for every
    signal with ``rho = max_j max_l d_j(l)^2 / E d_j^2`` (1 on a fixed graph); then
    ``E S^2 <= (3 + kappa) rho^2 (E S)^2``.
    """
    kappa = 0.0 if is_gaussian(design) else 3.0
    net = design.network
    if not isinstance(net, SwitchingNetwork):
        return kappa, 1.0
    d2 = np.asarray(net.degree_table, float) ** 2  # (graphs, N)
    mean = d2.mean(axis=0) if net.kind == "uniform random" else d2.min(axis=0)  # E d^2, or a lower bound on it
    spread = np.where(mean > 0, d2.max(axis=0) / np.where(mean > 0, mean, 1.0), np.where(d2.max(axis=0) > 0, np.inf, 1.0))
    return kappa, float(np.max(spread))


def accuracy_interval(predicted: np.ndarray, runs: int, kappa: float, rho: float,
                      false_alarm: float = ACCURACY_FALSE_ALARM) -> tuple[np.ndarray, np.ndarray]:
    """Where the mean of ``runs`` noise-only values of S must fall at each checkpoint, whatever the tails.

    The false-alarm rate (a correct prediction outside its interval at one checkpoint or
    more) is at most ``false_alarm`` at any number of runs, split evenly over the checkpoints
    and the two sides (Bonferroni).  Each side uses only the moment bounds of :func:`_spread`,
    no normal approximation:

    * below (``S >= 0``): ``e^(-x) <= 1 - x + x^2 / 2`` for ``x >= 0`` gives
      ``E e^(-lam S) <= exp(-lam E S + lam^2 E S^2 / 2)``, so by Chernoff
      ``P(mean <= E S - t) <= exp(-runs t^2 / (2 E S^2))`` (Maurer's lower tail);
    * above: Cantelli's inequality, ``P(mean >= E S + t) <= v / (v + t^2)`` with
      ``v = Var S / runs``.

    Parameters
    ----------
    predicted : (checkpoints,) the exact ``E S``.
    runs : noise-only runs averaged.
    kappa, rho : from :func:`_spread`.
    false_alarm : the rate bound over all checkpoints.

    Returns
    -------
    (lower, upper) : arrays like ``predicted``.

    Examples
    --------
    >>> lo, hi = accuracy_interval(np.array([1.0]), 2000, 3.0, 1.0)
    >>> bool(0.8 < lo[0] < 1 < hi[0] < 1.6)
    True
    """
    mu = np.asarray(predicted, float)
    each = false_alarm / (2 * mu.size)
    second = (3.0 + kappa) * rho**2 * mu**2  # E S^2
    variance = np.maximum(second - mu**2, 0.0)
    below = np.sqrt(2.0 * second * np.log(1.0 / each) / runs)
    above = np.sqrt(variance * (1.0 / each - 1.0) / runs)
    return mu - below, mu + above


def accuracy_check(design, steps: int, trials: int, gen: np.random.Generator) -> AccuracyCheck | None:
    """Measure the agreement's deviation on a noise-only run and compare it with :func:`dpdesign.accuracy`.

    The run takes ``max(trials, ACCURACY_RUNS)`` runs, as many as fit in ``ACCURACY_ELEMENTS``
    recorded values (not measured below ``ACCURACY_MIN_TRIALS``), and holds when every
    checkpoint's mean lies in :func:`accuracy_interval`: a false-alarm rate of at most
    ``ACCURACY_FALSE_ALARM`` whatever the number of runs and however heavy the tails.
    """
    try:
        exact = design_accuracy(design, steps=min(steps, 60))
    except DpdesignError as exc:
        return AccuracyCheck(True, (), np.empty(0), np.empty(0), np.empty(0), 0, "accuracy: not available", str(exc).split(". ")[0])
    N, n = design.network.N, design.system.n
    horizon = exact.steps
    # its own run count, whatever the consensus check's trials: the most that fit, up to ACCURACY_RUNS (or trials)
    fit = ACCURACY_ELEMENTS // max(1, (horizon + 1) * N * n)
    runs = int(min(max(trials, ACCURACY_RUNS), fit))
    if runs < ACCURACY_MIN_TRIALS:
        return AccuracyCheck(True, (), np.empty(0), np.empty(0), np.empty(0), 0, exact.summary_line(),
                             f"not measured: {ACCURACY_MIN_TRIALS} noise-only runs of {N} agents over {horizon} steps "
                             f"would record {ACCURACY_MIN_TRIALS * (horizon + 1) * N * n:.3g} values, more than the "
                             f"{ACCURACY_ELEMENTS:.3g} set aside for this check (at most {fit} runs fit)")
    sim = simulate(design, steps=horizon, trials=runs, rng=gen, x0=np.zeros((N, n)), record="all")
    # (steps + 1, trials, n): the agreement value sum_i r_i x_i (r = 1/N undirected, the left vector of a digraph)
    average = np.einsum("i,kitd->ktd", np.asarray(exact.weights, float), sim.x)
    if design.T is not None:
        average = average @ np.linalg.inv(design.T).T  # back to the plant's coordinates x = T^-1 xbar
    sq = np.sum(average**2, axis=-1)
    checkpoints = tuple(sorted({max(1, horizon // 4), max(1, horizon // 2), horizon}))
    idx = list(checkpoints)
    measured, stderr = sq[idx].mean(axis=1), sq[idx].std(axis=1, ddof=1) / np.sqrt(runs)
    predicted = np.asarray(exact.agreement_msd[idx], float)
    kappa, rho = _spread(design)
    lower, upper = accuracy_interval(predicted, runs, kappa, rho)
    slack = 1e-9 * predicted  # rounding of the exact recursion
    holds = bool(np.all((measured >= lower - slack) & (measured <= upper + slack)))
    return AccuracyCheck(holds, checkpoints, predicted, measured, stderr, runs, exact.summary_line(), lower=lower, upper=upper)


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
    paper_loss = design_pair_loss(design, 0, paper_dy, sequence=[0])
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
            res = worst_pair_search(design, rep, rng=gen, sequence=seq)
            if best is None or res.loss > best[0].loss:
                best = (res, seq)
        res, seq = best
        row, within, sound_ok = _class_row(design, cl, res, float(np.max(table[:, rep])))
        rows.append(row)
        holds, sound_holds = holds and within, sound_holds and sound_ok
        found.append((res.loss - claim[rep], res.loss, rep, res.dy, tuple(int(x) for x in seq), getattr(res, "mu", np.nan)))
    worst, closest = _largest_and_closest(found)
    return SwitchingPrivacyCheck(bool(holds), float(design.epsilon), paper_pair_loss=float(paper_loss), worst_loss=worst[1],
                                 worst_agent=worst[2], worst_pair=worst[3], audit_lower=0.0, audit_step=0,
                                 tightness=tuple(rows), sound_holds=bool(sound_holds), audit=None,
                                 searched_classes=len(chosen), total_classes=len(classes), closest_loss=closest[1],
                                 closest_agent=closest[2], closest_pair=closest[3], **_mechanism_fields(design, found),
                                 worst_sequence=worst[4], sequences=count)


def _class_row(design, cl: tuple[int, ...], res, degree: float) -> tuple[ClassTightness, bool, bool]:
    """(the tightness row of one class, its found pair within the claim, within the sound bound).

    Laplace: the pair's loss against ``epsilon_i`` and ``epsilon_i_tight``.  Gaussian (``res`` a
    :class:`~dpdesign.analysis.pairs.gaussian.GaussianPairSearch`): the pair's exact delta at the
    claimed ``epsilon_i`` against the design's delta, and its mu against the sound ``mu_i``.
    """
    rep = cl[0]
    claim, sound = float(design.epsilon_i[rep]), float(design.epsilon_i_tight[rep])
    gap = sound / res.loss - 1.0 if res.loss > 0 else float("inf")
    mus = (float("nan"), float("nan"))
    if is_gaussian(design):
        mus = (float(res.mu), float(design.mu_i[rep]))
        within = bool(gaussian_delta(claim, res.mu) <= float(design.delta) * (1 + 1e-9))
        sound_ok = bool(res.mu <= mus[1] * (1 + 1e-9))
    else:
        within, sound_ok = bool(res.loss <= claim * (1 + 1e-9)), bool(res.loss <= sound * (1 + 1e-9))
    row = ClassTightness(agents=tuple(int(i) for i in cl), degree=float(degree), g=float(design.g[rep]), c=float(design.c[rep]),
                         worst_found=float(res.loss), sound_epsilon=sound, claimed_epsilon=claim, gap=gap,
                         neglected=float(res.neglected), found_mu=mus[0], sound_mu=mus[1])
    return row, within, sound_ok


def _mechanism_fields(design, found: list) -> dict:
    """The PrivacyCheck fields that name the mechanism: noise, delta and (Gaussian) the largest mu found."""
    if not is_gaussian(design):
        return {}
    return {"noise": design.noise, "delta": float(design.delta), "worst_mu": float(max(f[-1] for f in found))}


def _largest_and_closest(found: list[tuple]) -> tuple[tuple, tuple]:
    """(the class with the largest loss found, the class whose loss comes closest to its own claim).

    Each entry of ``found`` is ``(loss - claim, loss, agent, dy, ...)``; both picks are
    returned as ``(gap, float loss, int agent, dy, ...)``.  They differ whenever the claims
    differ between classes: the headline loss is the largest, the verdict the closest.
    """
    def clean(f: tuple) -> tuple:
        return (float(f[0]), float(f[1]), int(f[2])) + tuple(f[3:])

    return clean(max(found, key=lambda f: (f[1], f[0]))), clean(max(found, key=lambda f: (f[0], f[1])))


def privacy_check(design, gen, search_agents, audit_trials, extra) -> PrivacyCheck:
    if getattr(design, "neighbouring", "output") == "initial_state":  # its own pairs (the 2n vertices) and audit
        return initial_state_privacy_check(design, gen, search_agents, audit_trials, extra)
    if isinstance(design.network, SwitchingNetwork):
        return _switching_privacy_check(design, gen, search_agents)
    q = design.system.q
    H = 60
    paper_dy = np.zeros((H, q))
    paper_dy[:, 0] = design.m * design.alpha ** np.arange(H)
    claim = np.asarray(design.epsilon_i, float)
    paper_loss = design_pair_loss(design, 0, paper_dy)
    holds = bool(paper_loss <= claim[0] * (1 + 1e-9))
    classes = sorted(agent_classes(design), key=lambda cl: (-float(np.max(claim[list(cl)])), cl[0]))
    chosen = classes if search_agents is None else classes[: min(search_agents, len(classes))]
    rows, found = [], []
    sound_holds = True
    for cl in chosen:
        rep = cl[0]
        res = worst_pair_search(design, rep, rng=gen)  # a Gaussian design is searched for its largest mu
        row, within, sound_ok = _class_row(design, cl, res, float(design.network.degrees[rep]))
        rows.append(row)
        holds, sound_holds = holds and within, sound_holds and sound_ok
        found.append((res.loss - claim[rep], res.loss, rep, res.dy, getattr(res, "mu", np.nan)))
    worst, closest = _largest_and_closest(found)
    result = None
    if audit_trials != 0:
        # audit an agent whose pair beats its claim if any, else the largest loss, on the pair it can certify best
        n_audit = DEFAULT_AUDIT_TRIALS if audit_trials is None else audit_trials
        _, _, target, target_dy, _ = max(found, key=lambda f: (f[0] > 0, f[1]))  # a violation, else the largest loss
        dy = auditable_pair(design, target, target_dy, n_audit, 0.95, gen)
        result = design_audit(design, agent=target, dy=dy, trials=n_audit, rng=gen, **extra)
        holds = holds and result.lower <= claim[result.agent] * (1 + 1e-9)
    return PrivacyCheck(bool(holds), float(design.epsilon), paper_pair_loss=float(paper_loss), worst_loss=worst[1],
                        worst_agent=worst[2], worst_pair=worst[3], audit_lower=0.0 if result is None else float(result.lower),
                        audit_step=0 if result is None else int(result.step), tightness=tuple(rows),
                        sound_holds=bool(sound_holds), audit=result, searched_classes=len(chosen), total_classes=len(classes),
                        closest_loss=closest[1], closest_agent=closest[2], closest_pair=closest[3],
                        **_mechanism_fields(design, found))
