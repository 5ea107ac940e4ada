"""Privacy-aware joint synthesis of K, L (or Lbar) and the noise decay (``method="auto"``).

The paper picks K for consensus and L for the observer separately.  Privacy, however,
is charged on the estimate-difference dynamics ``M_d = A - LC - d BK`` of every
distinct degree d, which neither choice controls: with a Riccati K and a placed L,
``M_d`` is often unstable for the largest degrees and no noise decay g < 1 gives a
finite epsilon.  This module searches, for each consensus gain candidate (Riccati,
LMI, and for full order the LMI gain that also stabilises ``A - L0 C - d BK`` for the
placed L0; all certified on [lambda_2, lambda_N]), over observer gains from the convex
program :class:`~dpdesign.synthesis.lmi.PrivacyObserverProgram` at a range of target
rates, solves the sound budget for each, and keeps the pair whose convergence rate
``max(rho consensus, rho observer, max g_i)`` is smallest.  For the full-order observer one
alternation follows: K is refitted to the winner's L (consensus and ``A - LC - d BK`` with one
Lyapunov matrix) and the observer search runs again for it.  When no pair comes out of
the convex programs (their common Lyapunov matrices are conservative), a Nelder-Mead
search on the largest spectral radius over the actual spectrum and degrees is the last
resort (small graphs, whose whole spectrum is known).

Speed.  The programs are compiled once per shape (:mod:`dpdesign.synthesis.lmi`) and
only re-solved.  A pair is charged only as far as it can still beat the best rate found
so far (the incumbent): its rate is at least ``max(rho consensus, rho observer)`` and at
least ``max(rho(M_d), alpha)``, all cheap eigenvalues, and it beats the incumbent only
if the budget is met at ``g = incumbent``, one accountant evaluation; a pair that
cannot is recorded as skipped.  The target-rate grid is scanned upward and stops once
those floors pass the incumbent (the observer radius follows the target).  The
inner loop charges the cheap sound bound :data:`SEARCH_BOUND`; the winner is re-solved
with the accountant's default bound.

The programs only propose gains.  Every candidate is re-evaluated from its matrices
(spectral radii, the sound accountant, the budget), and :func:`dpdesign.design_gains`
re-certifies the one it returns from scratch.

References
----------
Zong et al., the consensus theorems (full and reduced order), the mean-square rate
theorem, the privacy theorems for both observers and their budget corollaries.
"""

from __future__ import annotations

import inspect
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, replace
from enum import Enum
from functools import cached_property, lru_cache
from typing import Any

import numpy as np
import scipy.optimize

from dpdesign.privacy.dynamics import GainPrivacy, gain_privacy
from dpdesign.budget.fixed import noise_schedule, tight_design_epsilon
from dpdesign.core.errors import (
    BudgetInfeasibleError, InfeasibleDesignError, NotConsensusableError, SolverFailedError, explain,
)
from dpdesign.core.linalg import ALMOST_ONE, spectral_radius
from dpdesign.model.network.graph import Network
from dpdesign.privacy.neighbouring import Neighbouring
from dpdesign.privacy.dynamics import full_order_dynamics, reduced_order_dynamics
from dpdesign.model.system import System
from dpdesign.synthesis.certificates import as_points
from dpdesign.synthesis.consensus import (
    ConsensusGain, consensus_gain, lmi_consensus_gain, given_consensus_gain, privacy_aware_consensus_gain,
)
from dpdesign.synthesis.lmi import PrivacyObserverProgram
from dpdesign.synthesis.observer import ObserverGain, observer_gain

__all__ = ["Attempt", "AttemptOutcome", "Candidate", "JointSearch", "privacy_aware_search", "RATE_GRID", "SEARCH_BOUND"]

#: Target rates tried for the observer program between max(alpha, rho consensus) and this bound.
RATE_CEILING = 0.995
#: Coarse target rates; the best one's neighbourhood then gets REFINE_POINTS more.
RATE_GRID = 8
REFINE_POINTS = 4
#: Nelder-Mead fallback: restarts (each from the last best point) and evaluations per run.
NONSMOOTH_RESTARTS = 3
NONSMOOTH_EVALUATIONS = 3000
#: Relative bisection width for g during the search (the rate it ranks by is then high by at most
#: this much); the winner is re-solved to machine precision.
SEARCH_XTOL = 1e-5
#: The sound accountant's bound charged inside the search (cheap); the winner gets the default one.
SEARCH_BOUND = "triangle"


class AttemptOutcome(Enum):
    """What became of one (K, L) pair the search tried."""

    MET_BUDGET = "met the budget"
    OBSERVER_UNSTABLE = "observer unstable"
    DIFFERENCE_UNSTABLE = "estimate-difference dynamics unstable"
    BUDGET_UNREACHABLE = "budget unreachable with g < 1"
    LMI_INFEASIBLE = "observer LMI infeasible"
    SOLVER_FAILED = "solver failed"
    NO_CONSENSUS_GAIN = "no consensus gain"
    SKIPPED = "skipped (cannot beat the best rate)"


@dataclass(frozen=True)
class Attempt:
    """One (K, L) pair the search evaluated, and what became of it.

    Attributes
    ----------
    consensus, observer : labels of K (its method) and of L.
    outcome : what happened.
    rate : the pair's rate when the budget was met, else nan.
    detail : the numbers behind the outcome (a radius, the solver's message, ...).
    epsilon_at_one : the sound epsilon as g_i -> 1 (only for BUDGET_UNREACHABLE; else nan).
    """

    consensus: str
    observer: str
    outcome: AttemptOutcome
    rate: float = float("nan")
    detail: str = ""
    epsilon_at_one: float = float("nan")

    @property
    def reason(self) -> str:
        """Empty when the budget was met, else the outcome and its numbers."""
        if self.outcome is AttemptOutcome.MET_BUDGET:
            return ""
        return f"{self.outcome.value}: {self.detail}" if self.detail else self.outcome.value


@dataclass(frozen=True, eq=False)
class Candidate:
    """A pair that meets the budget: gains, noise schedule and its rate."""

    consensus: ConsensusGain
    observer: ObserverGain
    g: np.ndarray
    c: np.ndarray
    rate: float
    label: str
    privacy: GainPrivacy
    floor: np.ndarray

    def refined(self, problem: "_Problem") -> "Candidate":
        """The same gains with g_i solved to machine precision under the accountant's default bound."""
        g, c = noise_schedule(self.privacy, problem.observer, problem.accountant, problem.c, problem.eps_star,
                              problem.neighbouring, self.floor)
        return replace(self, g=g, c=c, rate=_rate(self.consensus, self.observer, g))


@dataclass(frozen=True, eq=False)
class JointSearch:
    """Result of :func:`privacy_aware_search`: feasible candidates (best first) and every attempt."""

    candidates: tuple[Candidate, ...]
    attempts: tuple[Attempt, ...]

    def counts(self) -> dict[AttemptOutcome, int]:
        """Number of attempts per outcome (outcomes that occurred, in the enum's order)."""
        seen = Counter(a.outcome for a in self.attempts)
        return {o: seen[o] for o in AttemptOutcome if seen[o]}

    def summary(self) -> str:
        """A short multi-line text: pairs tried, counts per outcome, the winner, the best rate per K."""
        lines = [f"auto: {len(self.attempts)} (K, L) pairs tried"]
        lines.append("  " + ", ".join(f"{n} {o.value}" for o, n in self.counts().items()))
        if self.candidates:
            best = self.candidates[0]
            lines.append(f"  best: K {best.consensus.method}, L {best.label.split(', L ', 1)[-1]}, rate {best.rate:.4f}")
        for method in dict.fromkeys(a.consensus for a in self.attempts):
            mine = [a for a in self.attempts if a.consensus == method]
            good = [a for a in mine if a.outcome is AttemptOutcome.MET_BUDGET]
            if good:
                top = min(good, key=lambda a: a.rate)
                lines.append(f"  K {method}: best rate {top.rate:.4f} (L {top.observer})")
            elif all(a.outcome is AttemptOutcome.SKIPPED for a in mine):
                lines.append(f"  K {method}: {AttemptOutcome.SKIPPED.value}")
            else:
                common = Counter(a.outcome for a in mine if a.outcome is not AttemptOutcome.SKIPPED).most_common(1)[0][0]
                lines.append(f"  K {method}: no pair met the budget (mostly {common.value})")
        return "\n".join(lines)


@lru_cache(maxsize=None)
def _accepts_bound(function: Callable) -> bool:
    try:
        return "bound" in inspect.signature(function).parameters
    except (TypeError, ValueError):
        return False


def _bound_kw(bound: str, function: Callable | None = None) -> dict[str, str]:
    """``{"bound": bound}`` if ``function`` (default: :func:`~dpdesign.budget.noise_schedule`) takes a
    ``bound`` keyword (the sound accountant's vertex or triangle bound), else {}: the search runs
    with budget modules from before and after that keyword."""
    return {"bound": bound} if _accepts_bound(noise_schedule if function is None else function) else {}


def _rate(cons: ConsensusGain, obs: ObserverGain, g: np.ndarray) -> float:
    """Convergence rate of the mean-square rate theorem: ``max(rho consensus, rho observer, max g_i)``."""
    return float(max(cons.radius, obs.radius, np.max(g)))


def _skipped_gain(cons: ConsensusGain) -> Attempt:
    """The rate is at least the consensus radius, so this K cannot beat a pair already found."""
    return Attempt(cons.method, "-", AttemptOutcome.SKIPPED, detail=f"consensus radius {cons.radius:.4g} >= best rate")


@dataclass(frozen=True)
class _Problem:
    system: System
    network: Network
    observer: str
    T: Any
    eps_star: float
    c: np.ndarray | None
    neighbouring: Neighbouring
    accountant: str

    @cached_property
    def coordinates(self):
        """Reduced-order coordinates (computed once; the fallback evaluates thousands of gains)."""
        return self.system.reduced(self.T)

    def observer_of(self, L: np.ndarray) -> ObserverGain:
        """The ObserverGain of L (what observer_gain returns for a given L, with the cached coordinates)."""
        if self.observer == "full":
            err, coords = self.system.A - L @ self.system.C, None
        else:
            coords = self.coordinates
            err = coords.A11 - L @ coords.A21
        return ObserverGain(L, self.observer, spectral_radius(err), np.linalg.eigvals(err), coords)

    def difference_radii(self, K: np.ndarray, L: np.ndarray) -> np.ndarray:
        """``rho(M_d)`` per distinct degree (the estimate-difference dynamics the accountant charges)."""
        degrees = self.network.distinct_degrees
        if self.observer == "full":
            s = self.system
            return spectral_radius(full_order_dynamics(s.A, s.B, s.C, K, L, degrees).F)
        return spectral_radius(reduced_order_dynamics(self.coordinates, K, L, degrees).F)


@dataclass(frozen=True, eq=False)
class _Evaluation:
    """A candidate (or None), a lower bound on the pair's rate (inf: no design at all), and whether
    the bound is a radius floor (``max(rho consensus, rho observer, rho(M_d), alpha)``, which rises
    with the observer program's target rate) that already reaches the best rate."""

    candidate: Candidate | None
    bound: float
    floor_reached: bool = False


def _consensus_candidates(problem: _Problem, Ac: np.ndarray, Bc: np.ndarray, K: ConsensusGain | None,
                          attempts: list[Attempt]) -> list[ConsensusGain]:
    """The Riccati and LMI gains (or the given K); the privacy-aware LMI gains come later (:func:`_privacy_gain`)."""
    if K is not None:
        return [K]
    found: list[ConsensusGain] = []

    def lmi() -> ConsensusGain:
        # The Riccati gain's certificate is feasible for the consensus LMI: start its bisection there.
        upper = min((g.certified_radius for g in found if np.isfinite(g.certified_radius)), default=None)
        return lmi_consensus_gain(Ac, Bc, problem.network, upper=upper)

    designs = [("riccati", lambda: consensus_gain(Ac, Bc, problem.network, method="riccati")), ("lmi", lmi)]
    for method, design in designs:
        try:
            gain = design()
        except NotConsensusableError as exc:
            attempts.append(Attempt(method, "-", AttemptOutcome.NO_CONSENSUS_GAIN, detail=_without_fix(str(exc))))
            continue
        except SolverFailedError as exc:
            attempts.append(Attempt(method, "-", AttemptOutcome.SOLVER_FAILED, detail=_without_fix(str(exc))))
            continue
        if gain.radius < 1:
            found.append(gain)
        else:
            attempts.append(Attempt(method, "-", AttemptOutcome.NO_CONSENSUS_GAIN, detail=f"consensus radius {gain.radius:.4g} >= 1"))
    return found


def _lmi_floor(gains: list[ConsensusGain], attempts: list[Attempt]) -> float | None:
    """A radius below the privacy-aware LMIs' optimum (the consensus LMI's), or None when the consensus LMI is infeasible.

    Those programs are the consensus LMI with one more family of constraints.
    """
    if any(a.consensus == "lmi" and a.outcome is AttemptOutcome.NO_CONSENSUS_GAIN for a in attempts):
        return None
    return next((g.infeasible_below for g in gains if g.method == "lmi"), 0.0)


def _privacy_gain(problem: _Problem, consensus_pair: tuple[np.ndarray, np.ndarray], L: np.ndarray, method: str,
                  attempts: list[Attempt], cutoff: float, lower: float | None) -> ConsensusGain | None:
    """The LMI gain that also stabilises ``A - LC - d BK``, or None (recorded) when there is none or it cannot beat ``cutoff``.

    ``lower`` is :func:`_lmi_floor`: None skips the program (a superset of an infeasible one).
    """
    if lower is None:
        attempts.append(Attempt(method, "-", AttemptOutcome.NO_CONSENSUS_GAIN, detail="the consensus LMI alone is infeasible"))
        return None
    s = problem.system
    try:
        gain = privacy_aware_consensus_gain(*consensus_pair, problem.network, s.A - L @ s.C, lower=lower)
    except NotConsensusableError as exc:
        attempts.append(Attempt(method, "-", AttemptOutcome.NO_CONSENSUS_GAIN, detail=_without_fix(str(exc))))
        return None
    except SolverFailedError as exc:
        attempts.append(Attempt(method, "-", AttemptOutcome.SOLVER_FAILED, detail=_without_fix(str(exc))))
        return None
    gain = replace(gain, method=method)
    if gain.radius >= 1:
        attempts.append(Attempt(method, "-", AttemptOutcome.NO_CONSENSUS_GAIN, detail=f"consensus radius {gain.radius:.4g} >= 1"))
        return None
    if gain.radius >= cutoff:
        attempts.append(_skipped_gain(gain))
        return None
    return gain


def _without_fix(message: str) -> str:
    """The "argument: expected ...; found ..." part of an :func:`~dpdesign.core.errors.explain` message.

    The fix of a single route's error ("use method='lmi' (or 'auto')") is wrong advice
    once auto has tried every route, so auto's own error gives its own.
    """
    return message.split(". ", 1)[0][:200]


def _no_consensus(attempts: list[Attempt]) -> NotConsensusableError:
    """No consensus gain from any route: what each route found, and advice that does not send the user back to auto."""
    routes = [a for a in attempts if a.outcome in (AttemptOutcome.NO_CONSENSUS_GAIN, AttemptOutcome.SOLVER_FAILED)
              or a.consensus == "nonsmooth"]
    found = " | ".join(f"{a.consensus}: {a.outcome.value} ({a.detail})" for a in routes)[:600]
    if any(a.outcome is AttemptOutcome.SOLVER_FAILED for a in routes):
        fix = ("The LMI solver failed, which proves nothing: rescale A and B (entries of order 1), or pass your own K "
               "(and L) through design_gains(K=...) or analyze().")
    else:
        fix = ("Use a better-connected graph (lambda_N / lambda_2 closer to 1) or more inputs, or pass your own K "
               "through design_gains(K=...) or analyze().")
    return NotConsensusableError(
        explain("(A, B, graph)", "a consensus gain with rho(A - lambda BK) < 1 from the Riccati design, the consensus LMIs "
                "or the Nelder-Mead fallback", found or "none", fix))


def _family(problem: _Problem, K: np.ndarray) -> PrivacyObserverProgram:
    """The observer program of one K: ``F(d) = (A0 - d A1) - L (C0 - d C1)``."""
    degrees = problem.network.distinct_degrees
    ends = (float(degrees.min()), float(degrees.max()))
    s = problem.system
    if problem.observer == "full":
        return PrivacyObserverProgram(s.A, s.B @ K, s.C, np.zeros_like(s.C), ends)
    co = problem.coordinates
    K1 = K[:, : co.p]
    return PrivacyObserverProgram(co.A11, co.B1 @ K1, co.A21, co.B2 @ K1, ends)


def _evaluate(problem: _Problem, cons: ConsensusGain, L: np.ndarray, label: str, attempts: list[Attempt],
              incumbent: float = np.inf) -> _Evaluation:
    """Certify (K, L) from its matrices and solve the budget, stopping as soon as it cannot beat ``incumbent``."""
    def fail(outcome: AttemptOutcome, detail: str, bound: float = np.inf, at_one: float = float("nan"),
             floor_reached: bool = False) -> _Evaluation:
        attempts.append(Attempt(cons.method, label, outcome, detail=detail, epsilon_at_one=at_one))
        return _Evaluation(None, bound, floor_reached)

    obs = problem.observer_of(L)
    if obs.radius >= 1:
        return fail(AttemptOutcome.OBSERVER_UNSTABLE, f"observer radius {obs.radius:.4g} >= 1")
    floor_value = max(cons.radius, obs.radius)
    if floor_value >= incumbent:
        return fail(AttemptOutcome.SKIPPED, f"max(rho consensus, rho observer) = {floor_value:.4g} >= best rate {incumbent:.4g}",
                    floor_value, floor_reached=True)
    rho_m = float(np.max(problem.difference_radii(cons.K, L)))
    if rho_m >= 1:
        return fail(AttemptOutcome.DIFFERENCE_UNSTABLE, f"rho(M_d) = {rho_m:.4g} >= 1 for some degree d")
    # g_i > max(rho(M_i), alpha) under either accountant (the paper's l_i >= rho(M_i)).
    bound = max(floor_value, rho_m, problem.neighbouring.alpha)
    if bound >= incumbent:
        return fail(AttemptOutcome.SKIPPED, f"rate floor {bound:.4g} >= best rate {incumbent:.4g}", bound, floor_reached=True)
    priv = gain_privacy(problem.system, problem.network, cons.K, obs)
    if np.isfinite(incumbent) and problem.c is not None and problem.accountant == "tight":
        # epsilon_i falls with g: if g = incumbent misses the budget, every g_i that meets it is slower.
        at_best = tight_design_epsilon(priv, problem.c, np.full(problem.network.N, incumbent), problem.neighbouring,
                                       **_bound_kw(SEARCH_BOUND, tight_design_epsilon))
        if np.any(at_best > problem.eps_star):
            return fail(AttemptOutcome.SKIPPED, f"epsilon {float(np.max(at_best)):.4g} > eps_star at g = best rate {incumbent:.4g}",
                        incumbent)
    floor = np.full(problem.network.N, floor_value)
    try:
        g, c = noise_schedule(priv, problem.observer, problem.accountant, problem.c, problem.eps_star, problem.neighbouring, floor,
                              xtol=SEARCH_XTOL, **_bound_kw(SEARCH_BOUND))
    except BudgetInfeasibleError as exc:
        c_probe = problem.c if problem.c is not None else np.ones(problem.network.N)
        at_one = float(np.max(tight_design_epsilon(priv, c_probe, np.full(c_probe.shape, ALMOST_ONE), problem.neighbouring,
                                                   **_bound_kw(SEARCH_BOUND, tight_design_epsilon))))
        return fail(AttemptOutcome.BUDGET_UNREACHABLE, str(exc)[:160], at_one=at_one)
    rate = _rate(cons, obs, g)
    attempts.append(Attempt(cons.method, label, AttemptOutcome.MET_BUDGET, rate=rate))
    return _Evaluation(Candidate(cons, obs, g, c, rate, f"K {cons.method}, L {label}", priv, floor), rate)


def _best_rate(found: list[Candidate], incumbent: float) -> float:
    return min([incumbent, *(cd.rate for cd in found)])


def _observer_search(problem: _Problem, cons: ConsensusGain, first: np.ndarray, attempts: list[Attempt],
                     first_label: str = "placed", incumbent: float = np.inf) -> list[Candidate]:
    """A first L (the placed one), then the privacy-aware program on a grid of target rates, refined around the best.

    The grid is scanned upward and stops once a pair's rate floor passes the best rate
    (``incumbent`` or better): the observer radius follows the target.  Targets at or
    below one the program proved infeasible are not solved again (its feasible set
    grows with the target).
    """
    found: list[Candidate] = []
    got = _evaluate(problem, cons, first, first_label, attempts, incumbent)
    found.extend([] if got.candidate is None else [got.candidate])
    low = max(problem.neighbouring.alpha, cons.radius) + 1e-3
    if low >= RATE_CEILING or low >= _best_rate(found, incumbent):
        return found
    program = _family(problem, cons.K)
    infeasible = [-np.inf]

    def trial(r: float) -> _Evaluation:
        label = f"lmi r={r:.4f}"
        if r <= infeasible[0]:
            attempts.append(Attempt(cons.method, label, AttemptOutcome.LMI_INFEASIBLE, detail=f"implied by r={infeasible[0]:.4f}"))
            return _Evaluation(None, np.inf)
        try:
            L = program.gain(r)
        except SolverFailedError as exc:
            attempts.append(Attempt(cons.method, label, AttemptOutcome.SOLVER_FAILED, detail=str(exc)[:160]))
            return _Evaluation(None, np.inf)
        if L is None:
            infeasible[0] = max(infeasible[0], r)
            attempts.append(Attempt(cons.method, label, AttemptOutcome.LMI_INFEASIBLE, detail="Clarabel: infeasible"))
            return _Evaluation(None, np.inf)
        ev = _evaluate(problem, cons, L, label, attempts, _best_rate(found, incumbent))
        found.extend([] if ev.candidate is None else [ev.candidate])
        return ev

    grid = np.linspace(low, RATE_CEILING, RATE_GRID)
    values = np.full(grid.size, np.inf)
    for k, r in enumerate(grid):
        ev = trial(float(r))
        # A skipped pair's rate floor ranks it for the refinement: its neighbours may still win.
        values[k] = ev.bound
        if ev.floor_reached:
            break
    k = int(np.argmin(values))
    if np.isfinite(values[k]):
        # The rate is not unimodal in the target, so refine on a finer local grid, not by bisection.
        lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
        for r in np.linspace(lo, hi, REFINE_POINTS + 2)[1:-1]:
            if not np.any(np.isclose(r, grid)) and trial(float(r)).floor_reached:
                break  # upward, as in the scan: the floors only rise from here
    return found


def privacy_aware_search(system: System, network: Network, *, observer: str, T: Any, eps_star: float,
                         c: np.ndarray | None, neighbouring: Neighbouring, accountant: str, consensus_pair: tuple[np.ndarray, np.ndarray],
                         K: ConsensusGain | None = None, L: np.ndarray | None = None, poles: Any = None) -> JointSearch:
    """Search consensus and observer gains for the fastest certified rate under the budget.

    Parameters
    ----------
    system, network : the validated model.
    observer : "full" or "reduced".
    T : reduced-order transform (None: computed).
    eps_star, c, neighbouring, accountant : the budget problem (c None: least c_i at the fastest rate).
    consensus_pair : (A, B) in the coordinates K acts on (``(Abar, Bbar)`` for reduced order).
    K : a consensus gain to keep, or None to try the Riccati and LMI designs.
    L : an observer gain to keep, or None to search.
    poles : observer poles for the placed candidate.

    Returns
    -------
    JointSearch
        Candidates sorted by rate (ties: smaller largest c_i), and every attempt.

    Raises
    ------
    NotConsensusableError
        No route gives a consensus gain (what each found; advice that does not name auto).
    BudgetInfeasibleError, InfeasibleDesignError
        No pair meets the budget; the message names the closest pair and what would fix it.

    References
    ----------
    Zong et al., the consensus and mean-square rate theorems, and the privacy theorems
    (the dynamics the accountant charges); the observer program is a common-Lyapunov LMI
    with an observability-Gramian bound (Boyd, El Ghaoui, Feron, Balakrishnan, *Linear
    Matrix Inequalities in System and Control Theory*, SIAM 1994, ch. 5 and 6).
    """
    problem = _Problem(system, network, observer, T, eps_star, c, neighbouring, accountant)
    attempts: list[Attempt] = []
    found: list[Candidate] = []
    L0 = L if L is not None else observer_gain(system, observer=observer, poles=poles, T=T).L
    gains = _consensus_candidates(problem, *consensus_pair, K, attempts)
    lower = _lmi_floor(gains, attempts)

    def search(cons: ConsensusGain, first: np.ndarray, first_label: str = "placed") -> None:
        best = _best_rate(found, np.inf)
        if cons.radius >= best:
            attempts.append(_skipped_gain(cons))
        elif L is not None:
            got = _evaluate(problem, cons, L, "given", attempts, best)
            found.extend([] if got.candidate is None else [got.candidate])
        else:
            found.extend(_observer_search(problem, cons, first, attempts, first_label=first_label, incumbent=best))

    for cons in sorted(gains, key=lambda k: k.radius):
        search(cons, L0)
    if K is None and observer == "full":
        # Only worth its bisection if it can beat the best rate so far.
        extra = _privacy_gain(problem, consensus_pair, L0, "lmi-privacy", attempts, _best_rate(found, np.inf), lower)
        if extra is not None:
            gains.append(extra)
            search(extra, L0)
    if not found and K is None and L is None:
        starts = [g.K for g in gains] or [np.zeros((consensus_pair[1].shape[1], consensus_pair[0].shape[0]))]
        found.extend(_nonsmooth_fallback(problem, consensus_pair, starts, L0, attempts))
    if not found:
        raise _no_consensus(attempts) if not gains else _no_design(problem, attempts)
    if K is None and L is None and observer == "full":
        found.extend(_refit_round(problem, consensus_pair, min(found, key=lambda cd: cd.rate), attempts, lower))
    found.sort(key=lambda cd: (cd.rate, float(np.max(cd.c))))
    return JointSearch((found[0].refined(problem), *found[1:]), tuple(attempts))


def _radii_objective(problem: _Problem, consensus_pair: tuple[np.ndarray, np.ndarray], shape_K: tuple[int, int],
                     shape_L: tuple[int, int]):
    """``z = [K, L]`` (flattened) -> ``max`` of the consensus, observer and estimate-difference spectral radii.

    That is ``max(rho(A - lambda BK) over the Laplacian spectrum, rho(observer error),
    rho(M_d) over the distinct degrees)``, the quantity the fallback minimises.  Nelder-Mead
    evaluates it thousands of times, so the matrices (the same expressions as
    :func:`~dpdesign.synthesis.certificates.consensus_radius` and the difference dynamics of
    :mod:`dpdesign.privacy.dynamics`) are stacked into one eigenvalue call per matrix size:
    three separate calls and the whole difference dynamics cost 19% more on the fallback's
    random systems, with the same values to the bit.
    """
    Ac, Bc = consensus_pair
    lambdas = as_points(problem.network.consensus_eigenvalues)[:, None, None]  # as consensus_radius reads them
    degrees = np.asarray(problem.network.distinct_degrees, dtype=float)[:, None, None]
    size = int(np.prod(shape_K))
    s = problem.system
    if problem.observer == "full":
        def worst(z: np.ndarray) -> float:
            K, L = z[:size].reshape(shape_K), z[size:].reshape(shape_L)
            err = s.A - L @ s.C
            stack = np.concatenate([Ac[None] - lambdas * (Bc @ K)[None], err[None], err[None] - degrees * (s.B @ K)[None]])
            return float(np.max(spectral_radius(stack)))
        return worst
    co = problem.coordinates
    p = co.p

    def worst_reduced(z: np.ndarray) -> float:
        K, L = z[:size].reshape(shape_K), z[size:].reshape(shape_L)
        err = co.A11 - L @ co.A21
        Bl = co.B1 - L @ co.B2
        small = np.concatenate([err[None], err[None] - degrees * (Bl @ K[:, :p])[None]])
        return float(max(np.max(spectral_radius(Ac[None] - lambdas * (Bc @ K)[None])), np.max(spectral_radius(small))))
    return worst_reduced


def _nonsmooth_fallback(problem: _Problem, consensus_pair: tuple[np.ndarray, np.ndarray], starts: list[np.ndarray],
                        L0: np.ndarray, attempts: list[Attempt]) -> list[Candidate]:
    """Last resort when no LMI-based pair works: Nelder-Mead on the largest spectral radius.

    The common Lyapunov matrices behind the programs are conservative; the radii over the
    actual spectrum and degrees need not be.  Minimising ``max(rho consensus, rho observer,
    max_d rho(M_d))`` over the entries of (K, L) from the best start recovered 10 of the
    13 random systems (of 200) the LMI search could not design.  It needs the whole
    Laplacian spectrum, proven (undirected graphs of at most DENSE_SPECTRUM_LIMIT agents), since
    the result has no Lyapunov certificate on [lambda_2, lambda_N]; the computed eigenvalues of a
    directed graph are not a proof.
    """
    if not problem.network.spectrum_exact:
        return []
    shape_K, shape_L = starts[0].shape, L0.shape
    worst = _radii_objective(problem, consensus_pair, shape_K, shape_L)

    z = min((np.concatenate([K.ravel(), L0.ravel()]) for K in starts), key=worst)
    value = worst(z)
    for _ in range(NONSMOOTH_RESTARTS):
        res = scipy.optimize.minimize(worst, z, method="Nelder-Mead",
                                      options={"maxfev": NONSMOOTH_EVALUATIONS, "xatol": 1e-6, "fatol": 1e-8, "adaptive": True})
        if res.fun < value - 1e-6:
            z, value = res.x, float(res.fun)
        else:
            break
    if value >= 1:
        attempts.append(Attempt("nonsmooth", "nonsmooth", AttemptOutcome.DIFFERENCE_UNSTABLE,
                                detail=f"rho(M_d) = {value:.4g} >= 1 at best (Nelder-Mead)"))
        return []
    K, L = z[: starts[0].size].reshape(shape_K), z[starts[0].size :].reshape(shape_L)
    cons = replace(given_consensus_gain(*consensus_pair, K, problem.network), method="nonsmooth")
    got = _evaluate(problem, cons, L, "nonsmooth", attempts)
    return [] if got.candidate is None else [got.candidate]


def _refit_round(problem: _Problem, consensus_pair: tuple[np.ndarray, np.ndarray], best: Candidate,
                 attempts: list[Attempt], lower: float | None) -> list[Candidate]:
    """One alternation: refit K for the best pair's L (consensus and A - LC - d BK), then search L again.

    Measured on 25 random systems: a faster rate in 9 of them (by up to 0.04); further
    rounds rarely gained more.
    """
    refit = _privacy_gain(problem, consensus_pair, best.observer.L, "lmi-privacy-refit", attempts, best.rate, lower)
    if refit is None:
        return []
    return _observer_search(problem, refit, best.observer.L, attempts, first_label=f"of {best.label}", incumbent=best.rate)


def _no_design(problem: _Problem, attempts: list[Attempt]) -> InfeasibleDesignError:
    """The most useful error: the pair closest to the budget, with the c or eps_star that would do."""
    budget = [a for a in attempts if a.outcome is AttemptOutcome.BUDGET_UNREACHABLE and np.isfinite(a.epsilon_at_one)]
    if budget:
        best = min(budget, key=lambda a: a.epsilon_at_one)
        factor = best.epsilon_at_one / problem.eps_star
        c_now = 1.0 if problem.c is None else float(np.max(problem.c))
        return BudgetInfeasibleError(
            explain("eps_star", f"a (K, L) pair whose sound epsilon reaches eps_star = {problem.eps_star:g} with g_i < 1",
                    f"{len(attempts)} pairs tried; the closest (K {best.consensus}, L {best.observer}) still has "
                    f"epsilon {best.epsilon_at_one:.4g} as g_i -> 1 with c_i <= {c_now:.4g}",
                    f"Raise c above {c_now * factor:.4g} (epsilon is proportional to 1/c), "
                    f"lower m below {problem.neighbouring.m / factor:.4g}, or raise eps_star above {best.epsilon_at_one:.4g}.")
        )
    seen = Counter(a.outcome for a in attempts)
    found = "; ".join(f"{n} {o.value}" for o, n in seen.items())
    examples = {o: next(a.detail for a in attempts if a.outcome is o) for o in seen if o is not AttemptOutcome.SKIPPED}
    detail = "; ".join(f"{o.value}: {d}" for o, d in examples.items() if d)[:300]
    if seen[AttemptOutcome.SOLVER_FAILED] and not seen[AttemptOutcome.LMI_INFEASIBLE]:
        fix = ("The LMI solver failed rather than proving infeasibility: rescale A, B and C (entries near 1), "
               "or pass your own K and L through analyze().")
    else:
        fix = ("A graph with a narrower degree range (lambda_N / lambda_2 closer to 1), more inputs or outputs, "
               "or your own K and L through analyze().")
    return InfeasibleDesignError(
        explain("(A, B, C, graph)", "gains with rho(A - LC) < 1, consensus and stable estimate-difference dynamics "
                "rho(A - LC - d BK) < 1 at every degree d", f"{len(attempts)} pairs tried ({found}); {detail}", fix)
    )
