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

The programs only propose gains.  Every candidate is re-evaluated from its matrices
(spectral radii, the sound accountant, the budget), and :func:`dpdesign.design_gains`
re-certifies the one it returns from scratch.

References
----------
Zong et al., Theorems ``consen1``, ``mscr1``, ``DP1``, ``DP2``, ``CDP1``, ``CDP2``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property
from typing import Any

import numpy as np
import scipy.optimize

from .budget import GainPrivacy, gain_privacy, noise_schedule, tight_design_epsilon
from .errors import BudgetInfeasibleError, InfeasibleDesignError, NotConsensusableError, SolverFailedError, explain
from .linalg import ALMOST_ONE, spectral_radius
from .network import Network
from .privacy import Adjacency, full_order_dynamics, reduced_order_dynamics
from .system import System
from .synthesis.consensus import ConsensusGain, consensus_gain, consensus_radius, given_consensus_gain, privacy_aware_consensus_gain
from .synthesis.lmi import PrivacyObserverProgram
from .synthesis.observer import ObserverGain, observer_gain

__all__ = ["Attempt", "Candidate", "JointSearch", "privacy_aware_search", "RATE_GRID"]

#: Target rates tried for the observer program between max(alpha, rho consensus) and this bound.
RATE_CEILING = 0.995
#: Coarse target rates; the best one's neighbourhood then gets REFINE_POINTS more.
RATE_GRID = 8
REFINE_POINTS = 4
#: Nelder-Mead fallback: restarts (each from the last best point) and evaluations per run.
NONSMOOTH_RESTARTS = 3
NONSMOOTH_EVALUATIONS = 3000
#: Relative bisection width for g during the search; the winner is re-solved to machine precision.
SEARCH_XTOL = 1e-7


@dataclass(frozen=True)
class Attempt:
    """One (K, L) pair the search evaluated, and what became of it.

    ``rate`` is nan and ``reason`` says why when the pair gave no design;
    ``epsilon_at_one`` is the sound epsilon as g_i -> 1 (inf when some M_d is unstable).
    """

    consensus: str
    observer: str
    rate: float
    reason: str
    epsilon_at_one: float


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
        """The same gains with g_i solved to machine precision (the search stops at SEARCH_XTOL)."""
        g, c = noise_schedule(self.privacy, problem.observer, problem.accountant, problem.c, problem.eps_star,
                              problem.adjacency, self.floor)
        return replace(self, g=g, c=c, rate=_rate(self.consensus, self.observer, g))


@dataclass(frozen=True, eq=False)
class JointSearch:
    """Result of :func:`privacy_aware_search`: feasible candidates (best first) and every attempt."""

    candidates: tuple[Candidate, ...]
    attempts: tuple[Attempt, ...]

    def summary(self) -> str:
        """What was tried and what won: one line overall, then the best rate per consensus gain."""
        ok = [a for a in self.attempts if np.isfinite(a.rate)]
        head = f"auto: {len(self.attempts)} (K, L) pairs tried, {len(ok)} met the budget"
        if self.candidates:
            head += f"; best K {self.candidates[0].label.split('K ', 1)[1]} with rate {self.candidates[0].rate:.4f}"
        per_k = []
        for method in dict.fromkeys(a.consensus for a in self.attempts):
            mine = [a for a in self.attempts if a.consensus == method]
            good = [a for a in mine if np.isfinite(a.rate)]
            if good:
                best = min(good, key=lambda a: a.rate)
                per_k.append(f"K {method}: best rate {best.rate:.4f} (L {best.observer})")
            else:
                per_k.append(f"K {method}: {mine[-1].reason.split(':')[0] if mine[-1].reason else 'no pair met the budget'}")
        return head + "; " + "; ".join(per_k)


def _rate(cons: ConsensusGain, obs: ObserverGain, g: np.ndarray) -> float:
    """Convergence rate of Theorem ``mscr1``: ``max(rho consensus, rho observer, max g_i)``."""
    return float(max(cons.radius, obs.radius, np.max(g)))


def _skipped(cons: ConsensusGain) -> Attempt:
    """The rate is at least the consensus radius, so this K cannot beat a pair already found."""
    return Attempt(cons.method, "-", float("nan"), f"skipped: consensus radius {cons.radius:.4g} >= best rate", float("inf"))


@dataclass(frozen=True)
class _Problem:
    system: System
    network: Network
    observer: str
    T: Any
    eps_star: float
    c: np.ndarray | None
    adjacency: Adjacency
    accountant: str

    @cached_property
    def coordinates(self):
        """Reduced-order coordinates (computed once; the fallback evaluates thousands of gains)."""
        return self.system.reduced(self.T)


def _consensus_candidates(problem: _Problem, Ac: np.ndarray, Bc: np.ndarray, K: ConsensusGain | None,
                          L0: np.ndarray, attempts: list[Attempt]) -> list[ConsensusGain]:
    """Riccati and LMI gains, and (full order) the LMI gain that also stabilises A - L0 C - d BK (L0 placed or given)."""
    if K is not None:
        return [K]
    designs = [("riccati", lambda: consensus_gain(Ac, Bc, problem.network, method="riccati")),
               ("lmi", lambda: consensus_gain(Ac, Bc, problem.network, method="lmi"))]
    if problem.observer == "full":
        s = problem.system
        designs.append(("lmi-privacy", lambda: privacy_aware_consensus_gain(Ac, Bc, problem.network, s.A - L0 @ s.C)))
    found, errors = [], []
    for method, design in designs:
        try:
            gain = design()
        except (NotConsensusableError, SolverFailedError) as exc:
            errors.append(str(exc))
            attempts.append(Attempt(method, "-", float("nan"), f"no consensus gain: {str(exc)[:120]}", float("inf")))
            continue
        if gain.radius < 1:
            found.append(gain)
    if not found:
        raise NotConsensusableError(" | ".join(errors[:2]) or "no consensus gain with radius < 1")
    return found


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


def _evaluate(problem: _Problem, cons: ConsensusGain, L: np.ndarray, label: str,
              attempts: list[Attempt]) -> Candidate | None:
    """Certify (K, L) from its matrices and solve the budget; None (with a recorded reason) if it fails."""
    obs = observer_gain(problem.system, observer=problem.observer, L=L, T=problem.T)
    if obs.radius >= 1:
        attempts.append(Attempt(cons.method, label, float("nan"), f"observer radius {obs.radius:.4g} >= 1", float("inf")))
        return None
    priv = gain_privacy(problem.system, problem.network, cons.K, obs)
    rho_m = float(np.max(priv.norms.radius()))
    if rho_m >= 1:
        attempts.append(Attempt(cons.method, label, float("nan"), f"rho(M_d) = {rho_m:.4g} >= 1 for some degree", float("inf")))
        return None
    floor = np.full(problem.network.N, max(cons.radius, obs.radius))
    try:
        g, c = noise_schedule(priv, problem.observer, problem.accountant, problem.c, problem.eps_star, problem.adjacency, floor,
                              xtol=SEARCH_XTOL)
    except BudgetInfeasibleError as exc:
        c_probe = problem.c if problem.c is not None else np.ones(problem.network.N)
        at_one = float(np.max(tight_design_epsilon(priv, c_probe, np.full(c_probe.shape, ALMOST_ONE), problem.adjacency)))
        attempts.append(Attempt(cons.method, label, float("nan"), f"budget: {str(exc)[:120]}", at_one))
        return None
    rate = _rate(cons, obs, g)
    attempts.append(Attempt(cons.method, label, rate, "", float("nan")))
    return Candidate(cons, obs, g, c, rate, f"K {cons.method}, L {label}", priv, floor)


def _observer_search(problem: _Problem, cons: ConsensusGain, first: np.ndarray, attempts: list[Attempt],
                     first_label: str = "placed") -> list[Candidate]:
    """A first L (the placed one), then the privacy-aware program on a grid of target rates, refined around the best."""
    found: list[Candidate] = []
    cand = _evaluate(problem, cons, first, first_label, attempts)
    if cand is not None:
        found.append(cand)
    program = _family(problem, cons.K)
    low = max(problem.adjacency.alpha, cons.radius) + 1e-3
    if low >= RATE_CEILING:
        return found

    def trial(r: float) -> float:
        L = program.gain(r)
        if L is None:
            attempts.append(Attempt(cons.method, f"lmi r={r:.4f}", float("nan"), "observer LMI infeasible", float("inf")))
            return np.inf
        got = _evaluate(problem, cons, L, f"lmi r={r:.4f}", attempts)
        if got is None:
            return np.inf
        found.append(got)
        return got.rate

    grid = np.linspace(low, RATE_CEILING, RATE_GRID)
    values = [trial(r) for r in grid]
    k = int(np.argmin(values))
    if np.isfinite(values[k]):
        # The rate is not unimodal in the target, so refine on a finer local grid, not by bisection.
        lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
        for r in np.linspace(lo, hi, REFINE_POINTS + 2)[1:-1]:
            if not np.any(np.isclose(r, grid)):
                trial(float(r))
    return found


def privacy_aware_search(system: System, network: Network, *, observer: str, T: Any, eps_star: float,
                         c: np.ndarray | None, adjacency: Adjacency, accountant: str, consensus_pair: tuple[np.ndarray, np.ndarray],
                         K: ConsensusGain | None = None, L: np.ndarray | None = None, poles: Any = None) -> JointSearch:
    """Search consensus and observer gains for the fastest certified rate under the budget.

    Parameters
    ----------
    system, network : the validated model.
    observer : "full" or "reduced".
    T : reduced-order transform (None: computed).
    eps_star, c, adjacency, accountant : the budget problem (c None: least c_i at the fastest rate).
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
        Neither consensus design exists (the messages of both).
    BudgetInfeasibleError, InfeasibleDesignError
        No pair meets the budget; the message names the closest pair and what would fix it.

    References
    ----------
    Zong et al., Theorems ``consen1``, ``mscr1`` (rate), ``DP1`` / ``DP2`` (the dynamics
    the accountant charges); the observer program is a common-Lyapunov LMI with an
    observability-Gramian bound (Boyd, El Ghaoui, Feron, Balakrishnan, *Linear Matrix
    Inequalities in System and Control Theory*, SIAM 1994, ch. 5 and 6).
    """
    problem = _Problem(system, network, observer, T, eps_star, c, adjacency, accountant)
    attempts: list[Attempt] = []
    found: list[Candidate] = []
    L0 = L if L is not None else observer_gain(system, observer=observer, poles=poles, T=T).L
    no_consensus: NotConsensusableError | None = None
    try:
        gains = _consensus_candidates(problem, *consensus_pair, K, L0, attempts)
    except NotConsensusableError as exc:
        gains, no_consensus = [], exc
    for cons in sorted(gains, key=lambda k: k.radius):
        if found and cons.radius >= min(cd.rate for cd in found):
            attempts.append(_skipped(cons))
            continue
        if L is not None:
            cand = _evaluate(problem, cons, L, "given", attempts)
            found.extend([] if cand is None else [cand])
        else:
            found.extend(_observer_search(problem, cons, L0, attempts))
    if not found and K is None and L is None:
        starts = [g.K for g in gains] or [np.zeros((consensus_pair[1].shape[1], consensus_pair[0].shape[0]))]
        found.extend(_nonsmooth_fallback(problem, consensus_pair, starts, L0, attempts))
    if not found:
        raise no_consensus if no_consensus is not None else _no_design(problem, attempts)
    if K is None and L is None and observer == "full":
        found.extend(_refit_round(problem, consensus_pair, min(found, key=lambda cd: cd.rate), attempts))
    found.sort(key=lambda cd: (cd.rate, float(np.max(cd.c))))
    return JointSearch((found[0].refined(problem), *found[1:]), tuple(attempts))


def _difference_radii(problem: _Problem, consensus_pair: tuple[np.ndarray, np.ndarray], K: np.ndarray, L: np.ndarray) -> float:
    """``max`` of the consensus, observer and estimate-difference spectral radii of (K, L)."""
    s, degrees = problem.system, problem.network.distinct_degrees
    if problem.observer == "full":
        err, F = s.A - L @ s.C, full_order_dynamics(s.A, s.B, s.C, K, L, degrees).F
    else:
        co = problem.coordinates
        err, F = co.A11 - L @ co.A21, reduced_order_dynamics(co, K, L, degrees).F
    radii = (consensus_radius(*consensus_pair, K, problem.network.consensus_eigenvalues),
             spectral_radius(err), float(np.max(spectral_radius(F))))
    return float(max(radii))


def _nonsmooth_fallback(problem: _Problem, consensus_pair: tuple[np.ndarray, np.ndarray], starts: list[np.ndarray],
                        L0: np.ndarray, attempts: list[Attempt]) -> list[Candidate]:
    """Last resort when no LMI-based pair works: Nelder-Mead on the largest spectral radius.

    The common Lyapunov matrices behind the programs are conservative; the radii over the
    actual spectrum and degrees need not be.  Minimising ``max(rho consensus, rho observer,
    max_d rho(M_d))`` over the entries of (K, L) from the best start recovered 10 of the
    13 random systems (of 200) the LMI search could not design.  It needs the whole
    Laplacian spectrum, since the result has no Lyapunov certificate on [lambda_2, lambda_N].
    """
    if problem.network.eigenvalues is None:
        return []
    shape_K, shape_L = starts[0].shape, L0.shape

    def worst(z: np.ndarray) -> float:
        return _difference_radii(problem, consensus_pair, z[: starts[0].size].reshape(shape_K), z[starts[0].size :].reshape(shape_L))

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
        attempts.append(Attempt("nonsmooth", "nonsmooth", float("nan"), f"rho(M_d) = {value:.4g} >= 1 at best (Nelder-Mead)", float("inf")))
        return []
    K, L = z[: starts[0].size].reshape(shape_K), z[starts[0].size :].reshape(shape_L)
    cons = replace(given_consensus_gain(*consensus_pair, K, problem.network), method="nonsmooth")
    cand = _evaluate(problem, cons, L, "nonsmooth", attempts)
    return [] if cand is None else [cand]


def _refit_round(problem: _Problem, consensus_pair: tuple[np.ndarray, np.ndarray], best: Candidate,
                 attempts: list[Attempt]) -> list[Candidate]:
    """One alternation: refit K for the best pair's L (consensus and A - LC - d BK), then search L again.

    Measured on 25 random systems: a faster rate in 9 of them (by up to 0.04), for about
    0.7 s more per design; further rounds rarely gained more.
    """
    s = problem.system
    try:
        refit = privacy_aware_consensus_gain(*consensus_pair, problem.network, s.A - best.observer.L @ s.C)
    except (NotConsensusableError, SolverFailedError) as exc:
        attempts.append(Attempt("lmi-privacy-refit", "-", float("nan"), f"no consensus gain: {str(exc)[:120]}", float("inf")))
        return []
    refit = replace(refit, method="lmi-privacy-refit")
    if refit.radius >= best.rate:
        attempts.append(_skipped(refit))
        return []
    return _observer_search(problem, refit, best.observer.L, attempts, first_label=f"of {best.label}")


def _no_design(problem: _Problem, attempts: list[Attempt]) -> InfeasibleDesignError:
    """The most useful error: the pair closest to the budget, with the c or eps_star that would do."""
    budget = [a for a in attempts if np.isfinite(a.epsilon_at_one)]
    if budget:
        best = min(budget, key=lambda a: a.epsilon_at_one)
        factor = best.epsilon_at_one / problem.eps_star
        c_now = 1.0 if problem.c is None else float(np.max(problem.c))
        return BudgetInfeasibleError(
            explain("eps_star", f"a (K, L) pair whose sound epsilon reaches eps_star = {problem.eps_star:g} with g_i < 1",
                    f"{len(attempts)} pairs tried; the closest (K {best.consensus}, L {best.observer}) still has "
                    f"epsilon {best.epsilon_at_one:.4g} as g_i -> 1 with c_i <= {c_now:.4g}",
                    f"Raise c above {c_now * factor:.4g} (epsilon is proportional to 1/c), "
                    f"lower m below {problem.adjacency.m / factor:.4g}, or raise eps_star above {best.epsilon_at_one:.4g}.")
        )
    reasons = sorted({a.reason.split(":")[0] if a.reason.startswith("no consensus") else a.reason.split(" for")[0]
                      for a in attempts if a.reason})
    return InfeasibleDesignError(
        explain("(A, B, C, graph)", "gains with rho(A - LC) < 1, consensus and stable estimate-difference dynamics "
                "rho(A - LC - d BK) < 1 at every degree d", f"{len(attempts)} pairs tried: " + "; ".join(reasons)[:300],
                "A graph with a narrower degree range (lambda_N / lambda_2 closer to 1), more inputs or outputs, "
                "or your own K and L through analyze().")
    )
