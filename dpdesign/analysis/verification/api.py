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
from dpdesign.analysis.verification.report import VerificationReport
from dpdesign.core.errors import DpdesignInputError, explain
from dpdesign.core.validation import as_rng, integer
from dpdesign.design.result import check_design

__all__ = ["verify", "MAX_ELEMENTS", "MAX_STEPS", "MAX_TRIALS"]

#: Largest Monte Carlo size verify accepts: simulate holds (steps, N, trials, n) noise values.
MAX_ELEMENTS = 500_000_000
MAX_STEPS = 1_000_000
MAX_TRIALS = 10_000_000


def _check_verify_args(design, trials, steps, tolerance, search_agents, audit_trials, rate_tolerance, progress):
    check_design(design)
    trials = integer("trials", trials, minimum=2, maximum=MAX_TRIALS, fix="Pass the number of Monte Carlo runs, e.g. 500.")
    if steps is not None:
        steps = integer("steps", steps, minimum=2, maximum=MAX_STEPS, fix="Pass a horizon such as 200, or None for verification_steps(design.rate).")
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
    return trials, steps, tolerance, search_agents, audit_trials, rtol


def verify(design, *, trials: int = 500, steps: int | None = None, rng=None, tolerance: float | None = None,
           search_agents: int | None = None, audit_trials: int | None = None, rate_tolerance: float = 1e-3,
           progress: bool | None = None, executor=None, switching=None) -> VerificationReport:
    """Check a Design: consensus and its rate by Monte Carlo, privacy by worst pairs and an audit.

    Parameters
    ----------
    design : Design
    trials, steps : Monte Carlo size; steps None picks :func:`~dpdesign.analysis.verification.verification_steps` of the design's rate.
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
    switching = default_switching(design, switching)
    if steps is None:
        claim = claimed_rate(design, switching)
        steps = verification_steps(claim if np.isfinite(claim) else design.rate)
    extra = {} if executor is None else {"executor": executor}
    cons, sim = consensus_check(design, steps, trials, gen, tolerance, rate_tolerance, bool(progress), extra, switching)
    priv = privacy_check(design, gen, search_agents, audit_trials, extra)
    samples = () if priv.audit is None else priv.audit.samples
    acc = accuracy_check(design, steps, trials, gen)
    holds = bool(cons.holds and priv.holds and (acc is None or acc.holds))
    return VerificationReport(holds, cons, priv, trials, steps, sim, samples, acc)
