"""The Monte Carlo size :func:`~dpdesign.analysis.verification.verify` chooses: trials from a target precision, within a time budget.

The horizon comes from the certified rate
(:func:`~dpdesign.analysis.verification.fit.verification_steps`).  The number of runs comes
from a pilot of :data:`PILOT_TRIALS` runs: their spread says how many runs put the rate
fit's 95% interval within ``rate_tolerance`` of its estimate and the mean-square consensus
error within 10% at the end of the fit window; the pilot's time per run says how many fit
in the time budget.  The pilot's runs are part of the final sample.  A large network needs
few runs: each run's statistic sums over every agent, so its spread shrinks like 1/N.

References
----------
Zong et al., Theorem 2 (mean-square rate, full order).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np
from scipy import stats

from dpdesign.analysis.simulation.api import Simulation, simulate
from dpdesign.analysis.verification.fit import fit_window

__all__ = [
    "DEFAULT_TIME_BUDGET",
    "MAX_AUTO_TRIALS",
    "MIN_TRIALS",
    "NOMINAL_SECONDS_PER_VALUE",
    "PILOT_TRIALS",
    "MonteCarloPlan",
    "join_runs",
    "planned_run",
]

#: Runs of the pilot that measures the spread and the time per run.
PILOT_TRIALS = 4
#: Fewest runs verify chooses (the almost-sure share and the bootstrap need a few), and most.
MIN_TRIALS = 10
MAX_AUTO_TRIALS = 2000
#: Seconds verify may spend on its consensus runs when it chooses their number (default).
DEFAULT_TIME_BUDGET = 40.0
#: Relative precision of the mean-square consensus error at the end of the fit window that the runs target.
MS_PRECISION = 0.1
#: Seconds per simulated value (step x run x agent x state) measured on a 2-core machine (20,000 agents, n = 2):
#: used only to say how long an explicit size would take.
NOMINAL_SECONDS_PER_VALUE = 1.0e-7


@dataclass(frozen=True)
class MonteCarloPlan:
    """How verify sized its consensus runs.

    ``chosen`` is False when the user gave ``trials``; otherwise ``for_precision`` runs meet
    the targets, ``affordable`` fit in ``budget`` seconds at the pilot's ``seconds_per_run``,
    and ``trials`` = max(MIN_TRIALS, min(for_precision, affordable, MAX_AUTO_TRIALS)).
    ``seconds`` is the time the runs took.
    """

    trials: int
    steps: int
    chosen: bool
    budget: float
    seconds_per_run: float = float("nan")
    for_precision: int = 0
    affordable: int = 0
    seconds: float = float("nan")

    def summary(self) -> str:
        """One line for the report."""
        if not self.chosen:
            return f"{self.trials} runs x {self.steps} steps as given ({_seconds(self.seconds)})"
        if self.trials == MIN_TRIALS and min(self.for_precision, self.affordable) <= MIN_TRIALS:
            binding = f"the floor of {MIN_TRIALS} runs"
        elif self.trials == self.for_precision:
            binding = "the precision target"
        elif self.trials == self.affordable:
            binding = "the time budget"
        else:
            binding = f"the cap of {MAX_AUTO_TRIALS} runs"
        over = "" if self.seconds <= self.budget else f"; over the budget: the floor of {MIN_TRIALS} runs needs this long"
        return (f"{self.trials} runs x {self.steps} steps chosen by verify ({binding}): {self.for_precision} runs reach the "
                f"precision targets (rate CI half-width <= rate_tolerance, mean-square error within {100 * MS_PRECISION:.0f}%), "
                f"{self.affordable} fit the time budget of {self.budget:g} s at {self.seconds_per_run:.3g} s per run (a pilot "
                f"of {PILOT_TRIALS}, its fixed costs included, so an overestimate); took {_seconds(self.seconds)}{over}")


def _seconds(x: float) -> str:
    """Two significant digits below a second (0.04 s, not 0.0 s), one decimal above."""
    return f"{x:.2g} s" if x < 1 else f"{x:.1f} s"


def join_runs(a: Simulation, b: Simulation) -> Simulation:
    """Two ``record="stats"`` runs of the same design and horizon as one, the runs of ``a`` first."""
    cons = np.hstack([a.consensus_trials, b.consensus_trials])
    obs = np.hstack([a.observer_trials, b.observer_trials])
    switching = None if a.switching is None else np.vstack([np.asarray(a.switching), np.asarray(b.switching)])
    return replace(a, consensus_ms=cons.mean(axis=1), observer_ms=obs.mean(axis=1), consensus_final=cons[-1].copy(),
                   consensus_trials=cons, observer_trials=obs, chunks=a.chunks + b.chunks, switching=switching)


def _runs_for_precision(sim: Simulation, rate_tolerance: float) -> int:
    """Runs that bring the rate fit's 95% half-width to ``rate_tolerance`` and the window-end error to MS_PRECISION.

    The spread is that of the pilot's runs, its standard deviation raised to its 90% upper
    chi-square bound (few pilot runs must not promise a precision they do not have).
    """
    cons = np.asarray(sim.consensus_trials, float)
    T = cons.shape[1]
    k = fit_window(sim.consensus_ms)
    inflate = (T - 1) / stats.chi2.ppf(0.1, T - 1)  # variance's upper bound over its estimate
    logs = np.log(np.maximum(cons[k], 1e-300))
    slopes = np.polyfit(k.astype(float), logs, 1)[0]  # one log-slope per run
    rate = float(np.exp(np.mean(slopes) / 2))
    sd_rate = rate * float(np.std(slopes, ddof=1)) / 2  # d rate = rate d(slope) / 2
    target = max(float(rate_tolerance), 1e-4)
    need_rate = inflate * (1.96 * sd_rate / target) ** 2
    end = cons[k[-1]]
    cv = float(np.std(end, ddof=1) / max(np.mean(end), 1e-300))
    need_ms = inflate * (cv / MS_PRECISION) ** 2
    need = max(need_rate, need_ms)
    return int(min(MAX_AUTO_TRIALS, np.ceil(need))) if np.isfinite(need) else MAX_AUTO_TRIALS


def planned_run(design, steps: int, trials: int | None, gen: np.random.Generator, budget: float, progress: bool, extra: dict,
                switching, rate_tolerance: float) -> tuple[Simulation, MonteCarloPlan]:
    """The consensus runs of verify: ``trials`` as given, or sized by a pilot (see the module notes)."""
    start = time.perf_counter()

    def run(count: int) -> Simulation:
        return simulate(design, steps=steps, trials=count, rng=gen, record="stats", progress=progress, switching=switching, **extra)

    if trials is not None:
        sim = run(trials)
        return sim, MonteCarloPlan(trials, steps, False, budget, seconds=time.perf_counter() - start)
    pilot = run(PILOT_TRIALS)
    per_run = max((time.perf_counter() - start) / PILOT_TRIALS, 1e-9)
    need = max(PILOT_TRIALS, _runs_for_precision(pilot, rate_tolerance))
    afford = int(max(0.0, budget) // per_run)
    chosen = int(max(MIN_TRIALS, min(need, afford, MAX_AUTO_TRIALS)))
    sim = pilot if chosen <= PILOT_TRIALS else join_runs(pilot, run(chosen - PILOT_TRIALS))
    return sim, MonteCarloPlan(chosen, steps, True, budget, per_run, need, afford, time.perf_counter() - start)
