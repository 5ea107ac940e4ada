"""Verifier: confirms a Design by simulation, by a worst adjacent pair and by a statistical audit.

It never re-derives the design.  Every verification carries a tightness certificate: per
agent class the interval [worst pair found, sound epsilon] that contains the exact worst
case.  The checks themselves are in :mod:`~dpdesign.analysis.verification.checks`.

References
----------
Zong et al., Theorem 1 (consensus, full order), Theorem 2 (mean-square rate, full order), Theorems 3 and 8
(differential privacy of the full- and reduced-order protocols); Bichsel et al., S&P 2021.
"""

from __future__ import annotations

import sys

import numpy as np

from dpdesign.analysis.verification.checks import accuracy_check, consensus_check, privacy_check
from dpdesign.analysis.verification.claims import claimed_rate, default_switching
from dpdesign.analysis.verification.fit import verification_steps
from dpdesign.analysis.verification.plan import DEFAULT_TIME_BUDGET, NOMINAL_SECONDS_PER_VALUE, planned_run
from dpdesign.analysis.verification.report import VerificationReport
from dpdesign.core.errors import DpdesignInputError, explain
from dpdesign.core.validation import as_rng, integer
from dpdesign.design.result import check_design

__all__ = ["verify", "MAX_ELEMENTS", "MAX_STEPS", "MAX_TRIALS"]

#: Largest Monte Carlo size verify accepts (steps x trials x N x n simulated values): the noise is streamed,
#: so the limit is time, about an hour at NOMINAL_SECONDS_PER_VALUE.
MAX_ELEMENTS = 40_000_000_000
MAX_STEPS = 1_000_000
MAX_TRIALS = 10_000_000


def _duration(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 120 else (f"{seconds / 60:.0f} min" if seconds < 7200 else f"{seconds / 3600:.1f} h")


def _check_verify_args(design, trials, steps, tolerance, search_agents, audit_trials, rate_tolerance, progress, time_budget):
    check_design(design)
    if trials is not None:
        trials = integer("trials", trials, minimum=2, maximum=MAX_TRIALS,
                         fix="Pass the number of Monte Carlo runs, e.g. 500, or None to let verify choose it.")
    if steps is not None:
        steps = integer("steps", steps, minimum=2, maximum=MAX_STEPS, fix="Pass a horizon such as 200, or None for verification_steps(design.rate).")
    if trials is not None:
        size = (steps or verification_steps(design.rate)) * trials * design.network.N * design.system.n
        if size > MAX_ELEMENTS:
            raise DpdesignInputError(explain(
                "steps x trials", f"at most {MAX_ELEMENTS:.0e} simulated values (steps x trials x N x n: about "
                                  f"{_duration(MAX_ELEMENTS * NOMINAL_SECONDS_PER_VALUE)} of simulation at the "
                                  f"{NOMINAL_SECONDS_PER_VALUE * 1e9:.0f} ns per value measured on a 2-core machine)",
                f"{size:.3g} (about {_duration(size * NOMINAL_SECONDS_PER_VALUE)})",
                "Reduce steps or trials, or pass trials=None to let verify choose the runs within time_budget."))
    try:
        budget = float(time_budget)
    except (TypeError, ValueError):
        budget = float("nan")
    if not (np.isfinite(budget) and budget > 0):
        raise DpdesignInputError(explain("time_budget", "a positive number of seconds", repr(time_budget)[:60],
                                         "Pass e.g. time_budget=40.0 (used when trials is None)."))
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
        search_agents = integer("search_agents", search_agents, minimum=1, maximum=10**9,
                                fix="Pass how many agent classes to search (None: all of them).")
    if audit_trials is not None:
        audit_trials = integer("audit_trials", audit_trials, minimum=0, maximum=10**7, fix="Pass 0 to skip the audit or at least 200 samples.")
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
    return trials, steps, tolerance, search_agents, audit_trials, rtol, budget


def verify(design, *, trials: int | None = None, steps: int | None = None, rng=None, tolerance: float | None = None,
           search_agents: int | None = None, audit_trials: int | None = None, rate_tolerance: float = 1e-3,
           progress: bool | None = None, executor=None, switching=None,
           time_budget: float = DEFAULT_TIME_BUDGET) -> VerificationReport:
    """Check a Design: consensus and its rate by Monte Carlo, privacy by worst pairs and an audit.

    Parameters
    ----------
    design : Design
    trials, steps : Monte Carlo size, honoured when given.  steps None picks
        :func:`~dpdesign.analysis.verification.verification_steps` of the claimed rate; trials
        None (default) lets verify choose them (:mod:`~dpdesign.analysis.verification.plan`): a
        pilot of 4 runs gives the runs that put the rate fit's 95% interval within
        ``rate_tolerance`` and the mean-square error within 10%, at least 10 and at most 2000,
        and no more than fit in ``time_budget``.  Given trials, ``steps x trials x N x n`` is
        limited to 4e10 simulated values (about an hour of simulation).
    rng : None, int or Generator; everything is reproducible from it.
    tolerance : almost-sure threshold on the final consensus error (default: 1e-3 of the initial).
    search_agents : agent classes (same degree, g_i, c_i) searched for a worst pair, largest claimed
        epsilon first; None (default) searches every class.
    audit_trials : broadcast sequences per hypothesis for the audit (default that of
        :func:`~dpdesign.analysis.audit.audit`); 0 skips it.
        For a Gaussian design (``design.mechanism`` a ``Gaussian``) the pairs are searched for their
        sensitivity mu and priced at the design's delta (``gaussian_epsilon(delta, mu)``), and
        the audit bounds epsilon at that delta from the Gaussian likelihood ratio; the report
        names the mechanism and delta.
    rate_tolerance : the rate claim fails when the measured intervals lie above it by more than this.
    progress : tqdm bar; default on only when stderr is a terminal.
    executor : passed to :func:`~dpdesign.analysis.simulation.simulate` (and the audit) when given.
    switching : the graphs the consensus runs use, as for :func:`~dpdesign.analysis.simulation.simulate`.
        None: the design's own graph; for a switching design its own switching model (its
        signal, its Markov chain, or uniform random switching independently per run when it
        has neither; pass ``switching=SwitchingNetwork(design.network.graphs)`` to draw
        uniform random signals instead).  The
        claimed rate is :func:`~dpdesign.analysis.verification.claimed_rate`: for switching among a switching design's own
        graphs the certificate's per-step contraction; for graphs a fixed design was not
        certified for none (the rate is then measured, not compared, and the report says so).
        Directed graphs need nothing special: the consensus error is the deviation from
        the plain mean, zero exactly at agreement; the accuracy check weighs the agreement
        value by the left vector r.
    time_budget : seconds the consensus runs may take when verify chooses ``trials``
        (default 40); the report states it and the time taken.  The choice depends on the
        machine's speed only when the budget, not the precision target, binds.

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
    trials, steps, tolerance, search_agents, audit_trials, rate_tolerance, budget = _check_verify_args(
        design, trials, steps, tolerance, search_agents, audit_trials, rate_tolerance, progress, time_budget)
    gen = as_rng(rng)
    if progress is None:
        progress = sys.stderr.isatty()
    switching = default_switching(design, switching)
    if steps is None:
        claim = claimed_rate(design, switching)
        steps = verification_steps(claim if np.isfinite(claim) else design.rate)
    extra = {} if executor is None else {"executor": executor}
    runs, plan = planned_run(design, steps, trials, gen, budget, bool(progress), extra, switching, rate_tolerance)
    cons, sim = consensus_check(design, steps, plan.trials, gen, tolerance, rate_tolerance, bool(progress), extra, switching, sim=runs)
    priv = privacy_check(design, gen, search_agents, audit_trials, extra)
    samples = () if priv.audit is None else priv.audit.samples
    acc = accuracy_check(design, steps, plan.trials, gen)
    holds = bool(cons.holds and priv.holds and (acc is None or acc.holds))
    return VerificationReport(holds, cons, priv, plan.trials, steps, sim, samples, acc, plan)
