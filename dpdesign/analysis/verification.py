"""Verifier: confirms a Design by simulation, by a worst adjacent pair and by a statistical audit.

It never re-derives the design.  Consensus comes from :func:`~dpdesign.analysis.simulation.simulate`
and is compared with the claimed rate.  Privacy comes from the protocol's own observer run on
adjacent outputs with the same broadcasts, whose loss ``sum_k ||beta(k)||_1 / b(k)`` is exact
for that pair (:mod:`dpdesign.analysis.pairs` searches every agent class for the worst one), and from a
black-box audit of the simulated broadcasts (:mod:`dpdesign.analysis.audit`), which can only find
violations.  Every verification carries a tightness certificate: per agent class the interval
[worst pair found, sound epsilon] that contains the exact worst case.

References
----------
Zong et al., Theorem 1 (consensus, full order), Theorem 2 (mean-square rate, full order), Theorems 3 and 8
(differential privacy of the full- and reduced-order protocols); Bichsel et al., S&P 2021.
"""

from __future__ import annotations

import json
import os
import sys
from dataclasses import asdict, dataclass, field

import numpy as np

from dpdesign.analysis.audit import DEFAULT_TRIALS as DEFAULT_AUDIT_TRIALS
from dpdesign.analysis.audit import AuditResult, audit, auditable_pair
from dpdesign.design.api import accuracy
from dpdesign.model.switching import is_graph_list, is_one_graph
from dpdesign.core.errors import DpdesignError, DpdesignInputError, explain
from dpdesign.analysis.pairs import agent_classes, check_design, check_int, pair_loss, search_worst_pair, worst_pair
from dpdesign.core.linalg import ALMOST_ONE
from dpdesign.core.citations import cite, result
from dpdesign.analysis.simulation import simulate
from dpdesign.core.validation import as_rng

__all__ = ["ConsensusCheck", "PrivacyCheck", "AccuracyCheck", "ClassTightness", "VerificationReport", "verify", "verification_steps",
           "claimed_rate", "pair_loss", "worst_pair", "audit"]

RATE_CITATION = cite("mscr1", name=False) + " / " + result("Theorem", 7).cite(name=False) + ", mean-square rate"
#: Noise-only runs that measure the agreement's deviation hold at most this many values (steps x N x trials x n).
ACCURACY_ELEMENTS = 4_000_000

#: Largest Monte Carlo size verify accepts: simulate holds (steps, N, trials, n) noise values.
MAX_ELEMENTS = 500_000_000
MAX_STEPS = 1_000_000
MAX_TRIALS = 10_000_000


@dataclass(frozen=True)
class ConsensusCheck:
    """Monte Carlo consensus evidence, and the measured rate against the claimed one.

    ``ms_error[k]`` = mean over runs of ``sum_i ||x_i(k) - mean_j x_j(k)||^2``;
    ``empirical_rate`` is ``exp(slope / 2)`` of ``log ms_error`` fitted on the second half of the
    decay, with a bootstrap 95% interval over runs; ``poly_rate`` / ``poly_interval`` / ``poly_power``
    the fit ``log ms = a + 2 k log r + p log k`` that allows the polynomial factor ``k^p`` of
    coinciding radii.  ``rate_holds`` is False when both intervals lie above the claimed rate
    by more than ``rate_tolerance``.  ``as_share`` is the share of runs whose final consensus
    error is below ``tolerance`` (almost-sure evidence).

    On digraphs the error is still measured from the plain mean (zero exactly at
    agreement, whatever value the agents agree on).  Under switching the runs' graph
    sequences are in the report's ``simulation.switching``; ``theoretical_rate`` is
    :func:`claimed_rate`, nan when no certificate covers the graphs that were run (then the
    rate is measured, not compared, and ``rate_note`` says so).
    """

    holds: bool
    ms_error: np.ndarray
    observer_error: np.ndarray
    empirical_rate: float
    rate_interval: tuple[float, float]
    theoretical_rate: float
    as_share: float
    tolerance: float
    rate_holds: bool = True
    rate_tolerance: float = 0.0
    poly_rate: float = float("nan")
    poly_interval: tuple[float, float] = (float("nan"), float("nan"))
    poly_power: float = float("nan")
    coincident: bool = False
    rate_note: str = ""


@dataclass(frozen=True)
class AccuracyCheck:
    """Where the agents agree: the exact ``E||xbar(k) - xbar_0(k)||^2`` against a noise-only simulation.

    ``xbar = sum_i r_i x_i`` with r the network's left vector (1/N on undirected graphs, the
    digraph's own weights otherwise).  With ``x0 = 0`` the noiseless run is identically
    zero, so the simulated weighted average is the deviation itself.  ``holds`` when the prediction lies within 4 standard errors of
    the measured mean at every checkpoint ``steps``; ``measured`` is False-free evidence only
    when ``trials > 0`` (large networks skip it and say so in ``note``).
    """

    holds: bool
    steps: tuple[int, ...]
    predicted: np.ndarray
    measured: np.ndarray
    stderr: np.ndarray
    trials: int
    summary: str
    note: str = ""


@dataclass(frozen=True)
class ClassTightness:
    """One agent class (same degree, g_i, c_i): the exact worst pair lies in [worst_found, sound_epsilon].

    ``gap`` = ``sound_epsilon / worst_found - 1``: how much the sound accountant can overstate the
    loss; ``neglected`` bounds what the search horizons can hide.
    """

    agents: tuple[int, ...]
    degree: float
    g: float
    c: float
    worst_found: float
    sound_epsilon: float
    claimed_epsilon: float
    gap: float
    neglected: float


@dataclass(frozen=True)
class PrivacyCheck:
    """Worst pairs against the claim, the tightness certificate, and the audit's lower bound."""

    holds: bool
    claimed_epsilon: float
    paper_pair_loss: float
    worst_loss: float
    worst_agent: int
    worst_pair: np.ndarray = field(repr=False)
    audit_lower: float = 0.0
    audit_step: int = 0
    tightness: tuple[ClassTightness, ...] = ()
    sound_holds: bool = True
    audit: AuditResult | None = field(repr=False, default=None)
    searched_classes: int = 0
    total_classes: int = 0


def _clean(obj):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (tuple, list)):
        return [_clean(v) for v in obj]
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        obj = obj.item()
    if isinstance(obj, float) and not np.isfinite(obj):
        return "inf" if obj > 0 else ("-inf" if obj < 0 else "nan")
    return obj


@dataclass(frozen=True)
class VerificationReport:
    """Result of :func:`verify`.

    Attributes
    ----------
    holds : bool
        Consensus (with the rate), privacy and accuracy checks together.
    consensus : ConsensusCheck
    privacy : PrivacyCheck
    trials, steps : int
        Monte Carlo size.
    simulation : Simulation
        The run the consensus check used.
    audit_samples : tuple
        The audit's broadcast samples under y and y' (for the histogram figure).
    accuracy : AccuracyCheck or None
        The exact agreement deviation against a noise-only run.
    """

    holds: bool
    consensus: ConsensusCheck
    privacy: PrivacyCheck
    trials: int
    steps: int
    simulation: object = field(repr=False, default=None)
    audit_samples: tuple = field(repr=False, default=())
    accuracy: AccuracyCheck | None = None

    def _rate_source(self) -> str:
        switched = self.simulation is not None and getattr(self.simulation, "switching", None) is not None
        return "switching certificate: worst case over all signals" if switched else RATE_CITATION

    def report(self) -> str:
        c, p = self.consensus, self.privacy
        lo, hi = c.rate_interval
        plo, phi = c.poly_interval
        lines = [
            f"verification over {self.trials} runs x {self.steps} steps: {'HOLDS' if self.holds else 'FAILS'}",
            f"  consensus: {'holds' if c.holds else 'FAILS'}; {100 * c.as_share:.1f}% of runs below {c.tolerance:g} at the end",
            f"  rate:      {'holds' if c.rate_holds else 'FAILS'}; claimed ({self._rate_source()}) {c.theoretical_rate:.4f}; "
            f"measured {c.empirical_rate:.4f} (95% CI {lo:.4f}..{hi:.4f}), with a k^p factor {c.poly_rate:.4f} "
            f"(95% CI {plo:.4f}..{phi:.4f}, p = {c.poly_power:.2f}); tolerance {c.rate_tolerance:g}",
        ]
        if c.rate_note:
            lines.append(f"             {c.rate_note}")
        lines.append(f"  privacy:   {'holds' if p.holds else 'VIOLATED'}; claimed epsilon {p.claimed_epsilon:.5g}; "
                     f"paper's pair (y1' = y1 + m alpha^k) loses {p.paper_pair_loss:.5g}; "
                     f"worst pair found loses {p.worst_loss:.5g} (agent {p.worst_agent})")
        if p.audit is not None:
            a = p.audit
            lines.append(f"  audit:     lower bound {a.lower:.4g} ({100 * a.confidence:.0f}% confidence) on agent {a.agent} "
                         f"from {a.trials} broadcast sequences per hypothesis over {a.steps} steps; its pair loses "
                         f"{a.pair_loss:.4g} (power {a.power:.2f})")
        else:
            lines.append("  audit:     skipped (audit_trials=0)")
        lines.append(f"  tightness: exact worst pair in [found, sound epsilon] per agent class "
                     f"({p.searched_classes} of {p.total_classes} classes searched)")
        switching = hasattr(p, "worst_sequence")
        lines.append(f"    {'agents':>14} {'max deg' if switching else 'degree':>7} {'g_i':>9} {'c_i':>8} {'found':>10} {'sound':>10} "
                     f"{'claimed':>10} {'gap':>8}")
        for t in p.tightness:
            who = ",".join(str(i) for i in t.agents[:4]) + ("..." if len(t.agents) > 4 else "")
            lines.append(f"    {who:>14} {t.degree:>7.4g} {t.g:>9.6f} {t.c:>8.4g} {t.worst_found:>10.5g} {t.sound_epsilon:>10.5g} "
                         f"{t.claimed_epsilon:>10.5g} {100 * t.gap:>7.2f}%")
        if self.accuracy is not None:
            a = self.accuracy
            lines.append(f"  {a.summary}")
            if a.trials:
                pairs = ", ".join(f"k={k}: {pr:.4g} vs {me:.4g} +- {se:.2g}" for k, pr, me, se in zip(a.steps, a.predicted, a.measured, a.stderr))
                lines.append(f"  accuracy check: {'holds' if a.holds else 'FAILS'}; exact E||xbar - xbar_0||^2 vs a noise-only run of "
                             f"{a.trials} trials ({pairs})")
            elif a.note:
                lines.append(f"  accuracy check: {a.note}")
        if not p.sound_holds:
            lines.append("  SOUND ACCOUNTANT BEATEN: a pair loses more than epsilon_i_tight (a bug; please report it)")
        if not p.holds:
            lines.append(f"  violating pair (agent {p.worst_agent}), dy(k) for the first steps: {np.round(p.worst_pair[:6], 5).tolist()}")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        priv = asdict(self.privacy)
        audit_d = priv.pop("audit")
        if audit_d is not None:
            audit_d.pop("samples", None)
            audit_d.pop("llr", None)
        priv["audit"] = audit_d
        return {"holds": self.holds, "trials": self.trials, "steps": self.steps,
                "consensus": _clean(asdict(self.consensus)), "privacy": _clean(priv),
                "accuracy": None if self.accuracy is None else _clean(asdict(self.accuracy))}

    def to_json(self) -> str:
        return json.dumps(self.to_dict())

    def save_figures(self, folder: str) -> list[str]:
        """Write the paper's figures (observation and consensus errors, histograms, rate fit) and the tightness figure as PNG."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from dpdesign import plots

        os.makedirs(folder, exist_ok=True)
        paths = []
        figures = [("observation_errors", lambda ax: plots.plot_observer_errors(self, ax=ax)),
                   ("consensus_errors", lambda ax: plots.plot_consensus_errors(self, ax=ax)),
                   ("rate_fit", lambda ax: plots.plot_rate_fit(self, ax=ax)),
                   ("tightness", lambda ax: plots.plot_tightness(self, ax=ax))]
        if self.audit_samples:
            figures.append(("theta_histograms", lambda ax: plots.plot_histograms(self, ax=ax)))
        for name, draw in figures:
            fig, ax = plt.subplots(figsize=(5, 3.2))
            draw(ax)
            fig.tight_layout()
            path = os.path.join(folder, f"{name}.png")
            fig.savefig(path, dpi=110)
            plt.close(fig)
            paths.append(path)
        return paths


# --------------------------------------------------------------------------- verify


def _fit_rate(trials_err: np.ndarray, rng: np.random.Generator) -> tuple[float, tuple[float, float]]:
    """Log-linear fit of the mean-square error over the second half of its decay.

    The window ends where the mean-square error is smallest: with an unstable A the
    agreement value grows like rho(A)^k and the disagreement, a difference of large
    numbers, hits a rounding floor that then grows with it (seen: 1e-20 at k = 60 on
    Example 1, rising at 1.2 per step after it), which is not the protocol's rate.
    """
    ms_all = np.mean(trials_err, axis=1)
    end = int(np.argmin(np.where(np.isfinite(ms_all), ms_all, np.inf)))
    if end < 20:
        end = trials_err.shape[0] - 1
    k = np.arange(end // 2, end + 1)

    def rate(sample: np.ndarray) -> float:
        ms = np.mean(sample[k], axis=1)
        return float(np.exp(np.polyfit(k, np.log(np.maximum(ms, 1e-300)), 1)[0] / 2))

    est = rate(trials_err)
    boots = [rate(trials_err[:, rng.integers(0, trials_err.shape[1], trials_err.shape[1])]) for _ in range(200)]
    return est, (float(np.quantile(boots, 0.025)), float(np.quantile(boots, 0.975)))


def verification_steps(rate: float) -> int:
    """Default Monte Carlo horizon: long enough for rate^k to fall by 1e-8 (60 to 5000 steps).

    A slow design (rate 0.95) is still in its transient after 60 steps, and the
    almost-sure test (final error below 1e-3 of the initial) would fail for that reason.
    """
    return int(min(5000, max(60, np.ceil(np.log(1e-8) / np.log(min(max(rate, 1e-3), ALMOST_ONE))))))


def _fit_poly_rate(trials_err: np.ndarray, rng: np.random.Generator) -> tuple[float, tuple[float, float], float]:
    """Fit ``log ms = a + 2 k log r + p log k`` on the same window as :func:`_fit_rate`.

    When two of the rate's radii coincide (or a closed-loop matrix has a Jordan block) the
    error decays like ``k^p r^(2k)``; a log-linear fit then reads ``r exp(p / (2 k))`` instead.
    """
    ms_all = np.mean(trials_err, axis=1)
    end = int(np.argmin(np.where(np.isfinite(ms_all), ms_all, np.inf)))
    if end < 20:
        end = trials_err.shape[0] - 1
    k = np.arange(max(1, end // 2), end + 1)
    X = np.stack([np.ones(k.size), k, np.log(k)], axis=1)

    def fit(sample: np.ndarray) -> np.ndarray:
        ms = np.mean(sample[k], axis=1)
        return np.linalg.lstsq(X, np.log(np.maximum(ms, 1e-300)), rcond=None)[0]

    coef = fit(trials_err)
    boots = np.array([fit(trials_err[:, rng.integers(0, trials_err.shape[1], trials_err.shape[1])])[1] for _ in range(200)])
    rates = np.exp(boots / 2)
    return float(np.exp(coef[1] / 2)), (float(np.quantile(rates, 0.025)), float(np.quantile(rates, 0.975))), float(coef[2])


def _coincident(design) -> bool:
    parts = sorted(float(v) for v in design.rate_parts.values())
    top = parts[-1]
    return any(abs(top - v) <= 1e-6 * max(top, 1e-300) for v in parts[:-1])


def _rate_check(design, sim, gen, rate_tolerance: float, claim: float | None = None):
    est, interval = _fit_rate(sim.consensus_trials, gen)
    prate, pinterval, power = _fit_poly_rate(sim.consensus_trials, gen)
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


def _is_switching(network) -> bool:
    from dpdesign.model.switching import SwitchingNetwork

    return isinstance(network, SwitchingNetwork)


def _covered(design, switching) -> bool:
    """The design's certificate covers the run: its own graph, or any switching among its own graphs."""
    from dpdesign.core.errors import DpdesignError
    from dpdesign.model.switching import as_switching_network

    own = design.network
    if switching is None:
        return True
    if not _is_switching(own):
        return False
    pair = isinstance(switching, tuple) and len(switching) == 2 and not is_one_graph(switching[1])
    graphs = switching[0] if pair else switching
    if not pair and not (_is_switching(graphs) or is_graph_list(graphs)):
        return True  # indices into the design's own graphs
    try:
        run = as_switching_network(graphs)
    except DpdesignError:
        return False
    return _among(run, own)


def _among(run, own) -> bool:
    """Every graph of ``run`` is one of ``own``'s (same adjacency): the certificate covers every signal among
    ``own``'s graphs, hence every signal among any of them."""
    def same(a, b) -> bool:
        return a is b or (a.adjacency.shape == b.adjacency.shape and (a.adjacency != b.adjacency).nnz == 0)

    return all(any(same(g, h) for h in own.graphs) for g in run.graphs)


def _default_switching(design, switching):
    """verify's default for a switching design: uniform random switching among its graphs, independently per run.

    The certificate claims consensus for every signal, so runs that draw a fresh random
    signal each test more of them than one given signal or one chain would.
    """
    if switching is not None or not _is_switching(design.network):
        return switching
    from dpdesign.model.switching import SwitchingNetwork

    return SwitchingNetwork(design.network.graphs)


def claimed_rate(design, switching=None) -> float:
    """The mean-square rate the design's certificates promise for a run with ``switching`` (nan: none do).

    A fixed graph: ``design.rate`` (Theorem 2 (mean-square rate, full order)).  A switching
    design run among its own graphs: the common Lyapunov certificate's per-step contraction
    ``design.consensus.certified_radius`` in place of the consensus radius (arbitrary
    switching), with the observer's radius and the noise decay.  Graphs the design was not
    certified for: nan.

    Parameters
    ----------
    design : Design
    switching : as for :func:`~dpdesign.analysis.simulation.simulate`.

    Returns
    -------
    float

    Examples
    --------
    >>> import dpdesign as dp
    >>> from dpdesign.examples import example1
    >>> ex = example1()
    >>> d = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha)
    >>> claimed_rate(d) == d.rate
    True
    """
    if not _covered(design, switching):
        return float("nan")
    if not _is_switching(design.network):
        return float(design.rate)
    cert = _switching_contraction(design)
    if not (np.isfinite(cert) and cert < 1):
        return float("nan")
    parts = design.rate_parts
    return float(max(cert, float(parts["observer"]), float(parts["noise"])))


def _switching_contraction(design) -> float:
    """The per-step contraction a switching design's consensus certificate proves, or nan.

    A switching certificate attached to the gain (``design.consensus.switching``, from
    :func:`~dpdesign.synthesis.switched.switching_consensus_gain`) counts when proven.
    Without one, the gain's own n x n Lyapunov matrix P proves switching consensus only
    for undirected graphs and only at the ends of the union of their spectra (one P for
    every Laplacian mode, whatever the graph); that is checked here from the matrices.
    """
    from dpdesign.model.agreement import protocol_pair
    from dpdesign.synthesis.certificates import lyapunov_radius

    cons = design.consensus
    cert = getattr(cons, "switching", None)
    if cert is not None:
        return float(cert.radius) if cert.proven else float("nan")
    net, P = design.network, getattr(cons, "lyapunov", None)
    if net.directed or P is None:
        return float("nan")
    A, B, _ = protocol_pair(design.system, design.coordinates if design.observer == "reduced" else None)
    ends = (min(g.lambda_2 for g in net.graphs), max(g.lambda_N for g in net.graphs))
    rho = lyapunov_radius(A, B, np.asarray(design.K, float), np.asarray(P, float), ends)
    return float(rho) if rho < 1 else float("nan")


def _check_verify_args(design, trials, steps, tolerance, search_agents, audit_trials, rate_tolerance, progress):
    check_design(design)
    trials = check_int("trials", trials, low=2, high=MAX_TRIALS, fix="Pass the number of Monte Carlo runs, e.g. 500.")
    if steps is not None:
        steps = check_int("steps", steps, low=2, high=MAX_STEPS, fix="Pass a horizon such as 200, or None for verification_steps(design.rate).")
    size = (steps or verification_steps(design.rate)) * trials * design.network.N * design.system.n
    if size > MAX_ELEMENTS:
        raise DpdesignInputError(explain("steps x trials", f"at most {MAX_ELEMENTS:.0e} simulated values (steps x trials x N x n)",
                                         f"{size:.3g} ({size * 8 / 2**30:.1f} GiB of noise)", "Reduce steps or trials."))
    if tolerance is not None:
        try:
            tol = float(tolerance)
        except (TypeError, ValueError):
            tol = float("nan")
        if not (np.isfinite(tol) and tol > 0):
            raise DpdesignInputError(explain("tolerance", "None or a positive finite number", repr(tolerance),
                                             "Pass the almost-sure threshold on the final consensus error, e.g. 1e-6."))
        tolerance = tol
    if search_agents is not None:
        search_agents = check_int("search_agents", search_agents, low=1, high=10**9,
                                  fix="Pass how many agent classes to search (None: all of them).")
    if audit_trials is not None:
        audit_trials = int(check_int("audit_trials", audit_trials, low=0, high=10**7, fix="Pass 0 to skip the audit or at least 200 samples."))
        if 0 < audit_trials < 200:
            raise DpdesignInputError(explain("audit_trials", "0 (skip) or at least 200", repr(audit_trials), "Pass 0 or a number >= 200."))
    try:
        rtol = float(rate_tolerance)
    except (TypeError, ValueError):
        rtol = float("nan")
    if not (np.isfinite(rtol) and 0 <= rtol < 1):
        raise DpdesignInputError(explain("rate_tolerance", "a number in [0, 1)", repr(rate_tolerance), "Pass e.g. rate_tolerance=1e-3."))
    if progress is not None and not isinstance(progress, (bool, np.bool_)):
        raise DpdesignInputError(explain("progress", "None, True or False", repr(progress), "Pass progress=False to hide the bar."))
    return trials, steps, tolerance, search_agents, audit_trials, rtol


def verify(design, *, trials: int = 500, steps: int | None = None, rng=None, tolerance: float | None = None,
           search_agents: int | None = None, audit_trials: int | None = None, rate_tolerance: float = 1e-3,
           progress: bool | None = None, executor=None, switching=None) -> VerificationReport:
    """Check a Design: consensus and its rate by Monte Carlo, privacy by worst pairs and an audit.

    Parameters
    ----------
    design : Design
    trials, steps : Monte Carlo size; steps None picks :func:`verification_steps` of the design's rate.
        ``steps x trials x N x n`` is limited to 5e8 simulated values.
    rng : None, int or Generator; everything is reproducible from it.
    tolerance : almost-sure threshold on the final consensus error (default: 1e-3 of the initial).
    search_agents : agent classes (same degree, g_i, c_i) searched for a worst pair, largest claimed
        epsilon first; None (default) searches every class.
    audit_trials : broadcast sequences per hypothesis for the audit (default that of
        :func:`~dpdesign.analysis.audit.audit`); 0 skips it.
    rate_tolerance : the rate claim fails when the measured intervals lie above it by more than this.
    progress : tqdm bar; default on only when stderr is a terminal.
    executor : passed to :func:`~dpdesign.analysis.simulation.simulate` (and the audit) when given.
    switching : the graphs the consensus runs use, as for :func:`~dpdesign.analysis.simulation.simulate`.
        None: the design's own graph; for a switching design uniform random switching
        among its graphs, independently per run (pass ``switching=design.network`` to run
        its own signal or Markov chain instead).  The
        claimed rate is :func:`claimed_rate`: for switching among a switching design's own
        graphs the certificate's per-step contraction; for graphs a fixed design was not
        certified for none (the rate is then measured, not compared, and the report says so).
        Directed graphs need nothing special: the consensus error is the deviation from
        the plain mean, zero exactly at agreement; the accuracy check weighs the agreement
        value by the left vector r.

    Returns
    -------
    VerificationReport

    Examples
    --------
    >>> import dpdesign as dp
    >>> from dpdesign.examples import example1
    >>> ex = example1()
    >>> d = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 5.0, c=1.2, m=ex.m, alpha=ex.alpha, method="riccati")
    >>> report = verify(d, trials=50, steps=30, rng=0, audit_trials=0)
    >>> report.privacy.holds
    True

    Raises
    ------
    DpdesignInputError
        For any argument out of its range, with what to change.
    """
    trials, steps, tolerance, search_agents, audit_trials, rate_tolerance = _check_verify_args(
        design, trials, steps, tolerance, search_agents, audit_trials, rate_tolerance, progress)
    gen = as_rng(rng)
    if progress is None:
        progress = sys.stderr.isatty()
    switching = _default_switching(design, switching)
    if steps is None:
        claim = claimed_rate(design, switching)
        steps = verification_steps(claim if np.isfinite(claim) else design.rate)
    extra = {} if executor is None else {"executor": executor}
    cons, sim = _consensus_check(design, steps, trials, gen, tolerance, rate_tolerance, bool(progress), extra, switching)
    priv = _privacy_check(design, gen, search_agents, audit_trials, extra)
    samples = () if priv.audit is None else priv.audit.samples
    acc = _accuracy_check(design, steps, trials, gen)
    holds = bool(cons.holds and priv.holds and (acc is None or acc.holds))
    return VerificationReport(holds, cons, priv, trials, steps, sim, samples, acc)


def _consensus_check(design, steps: int, trials: int, gen: np.random.Generator, tolerance: float | None, rate_tolerance: float,
                     progress: bool, extra: dict, switching=None):
    """Monte Carlo consensus (under ``switching``) against :func:`claimed_rate`: (ConsensusCheck, Simulation)."""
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
    if switching is not None and not _is_switching(switching):
        return "given indices"
    return graphs.kind + (", independently per run" if graphs.kind != "given signal" else "")


def _accuracy_check(design, steps: int, trials: int, gen: np.random.Generator) -> AccuracyCheck | None:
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


@dataclass(frozen=True)
class SwitchingPrivacyCheck(PrivacyCheck):
    """:class:`PrivacyCheck` of a design on switching graphs: the worst pair over the signals tried.

    ``worst_sequence`` is the worst signal found (graph indices of one period, repeated from
    step 0); ``sequences`` the number of signals searched per agent class (each graph fixed,
    every periodic signal of period <= 3 over the agent's distinct degrees, and random ones).
    ``tightness`` rows carry the largest of the class's degrees in ``degree``.
    """

    worst_sequence: tuple[int, ...] = ()
    sequences: int = 0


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
    from dpdesign.privacy.switching import periodic_degree_sequences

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


def _privacy_check(design, gen, search_agents, audit_trials, extra) -> PrivacyCheck:
    if hasattr(design.network, "graphs"):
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
