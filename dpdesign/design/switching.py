"""Designs for switching topologies: gains and noise certified for every switching signal.

The paper covers one fixed undirected graph.  Here the graph active at step k is any of
``G_1 .. G_s`` (undirected or directed), chosen by an arbitrary signal.  A design is
certified when

* one Lyapunov function proves consensus under arbitrary switching
  (:func:`dpdesign.synthesis.switching_consensus_certificate`);
* each agent's noise decay g_i exceeds a proven bound on the joint spectral radius of
  its estimate-difference dynamics ``A - LC - d_i(G_l) BK`` over the graphs; and
* its epsilon_i is sound for every switching sequence
  (:func:`dpdesign.privacy.switching_epsilon`), within the budget.

:func:`design_switching` searches a few gain pairs (Riccati and LMI consensus gains;
placed and privacy-aware observers over the degree interval of all graphs) and keeps the
certified pair with the fastest rate.  The noise is Laplace (pure epsilon-DP, the switching
accountant :mod:`dpdesign.privacy.switching`) or Gaussian ((epsilon, delta)-DP, the switching
Gaussian accountant :mod:`dpdesign.privacy.gaussian_switching`): :class:`SwitchingNoise` says
which and prices with it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from dpdesign.core.errors import BudgetInfeasibleError, DpdesignError, InfeasibleDesignError, NotConsensusableError, SolverFailedError, explain
from dpdesign.core.linalg import ALMOST_ONE
from dpdesign.privacy.neighbouring import Neighbouring
from dpdesign.budget.gaussian import gaussian_switching_schedule, gaussian_target
from dpdesign.budget.switching import switching_noise_schedule
from dpdesign.privacy.gaussian import gaussian_epsilon
from dpdesign.privacy.gaussian_switching import gaussian_switching_mu
from dpdesign.privacy.switching import switching_epsilon
from dpdesign.privacy.switching_rates import SwitchingPrivacy, switching_privacy
from dpdesign.model.switching import SwitchingNetwork
from dpdesign.synthesis.consensus import ConsensusGain, given_consensus_gain
from dpdesign.synthesis.observer import ObserverGain, observer_gain
from dpdesign.synthesis.switched import switching_consensus_certificate, switching_consensus_gain
from dpdesign.synthesis.certificates import checked_lyapunov
from dpdesign.synthesis.lmi import PrivacyObserverProgram, lyapunov_program
from dpdesign.model.system import System

__all__ = ["LAPLACE", "SwitchingCandidate", "SwitchingNoise", "analyze_switching", "design_switching", "priced"]

#: Target observer rates the privacy-aware observer LMI is solved at (over all graphs' degrees).
OBSERVER_TARGETS = (0.6, 0.75, 0.85, 0.92, 0.97)


@dataclass(frozen=True, eq=False)
class SwitchingCandidate:
    """One certified-or-not gain pair of the switching search.

    Attributes
    ----------
    consensus, observer : the gains.
    certificate : the switching-consensus certificate of K.
    privacy : the switching accounting inputs of (K, L).
    g, c : the noise schedule meeting the budget.
    rate : ``max(consensus contraction, observer radius, max g_i)``.
    label : how the pair was made.
    accountings : (Stein, LMI) accountings of (K, L) when the search computed both (the
        winner), so that :func:`priced` need not compute them again; () otherwise.
    """

    consensus: ConsensusGain
    observer: ObserverGain
    certificate: Any
    privacy: SwitchingPrivacy
    g: np.ndarray
    c: np.ndarray
    rate: float
    label: str
    accountings: tuple = ()


@dataclass(frozen=True)
class SwitchingNoise:
    """The noise a switching design is priced under, and its loss: epsilon_i (Laplace) or the sensitivity mu_i (Gaussian).

    Both losses are ``U_i(g_i) / c_i`` with a unit loss decreasing in g, so every solve and
    refusal of the search reads the budget as ``loss <= target``.

    Attributes
    ----------
    noise : "laplace" or "gaussian".
    delta : the Gaussian design's delta (None for Laplace).
    runs : runs on the same data the budget covers (Gaussian: sensitivity ``mu sqrt(runs)``).
    """

    noise: str = "laplace"
    delta: float | None = None
    runs: int = 1

    @property
    def gaussian(self) -> bool:
        return self.noise == "gaussian"

    def loss(self, priv: SwitchingPrivacy, c: np.ndarray, g: np.ndarray, neighbouring: Neighbouring) -> np.ndarray:
        """Sound epsilon_i (Laplace) or mu_i (Gaussian) for every switching signal."""
        if self.gaussian:
            return gaussian_switching_mu(priv, c, g, neighbouring)
        return switching_epsilon(priv, c, g, neighbouring)

    def target(self, eps_star: float) -> float:
        """The largest loss meeting eps_star: eps_star itself, or the per-run mu of (eps_star, delta) over ``runs``."""
        return gaussian_target(eps_star, self.delta, self.runs) if self.gaussian else float(eps_star)

    def epsilon(self, loss: np.ndarray) -> np.ndarray:
        """Per agent, the one-run epsilon of a loss (the Gaussian mechanism's at delta)."""
        if self.gaussian:
            return np.asarray(gaussian_epsilon(self.delta, np.asarray(loss, dtype=float)), dtype=float).reshape(np.shape(loss))
        return np.asarray(loss, dtype=float)

    def reach(self, loss: float) -> float:
        """The least eps_star a largest loss ``loss`` meets (over ``runs`` runs for Gaussian noise)."""
        return float(gaussian_epsilon(self.delta, loss * np.sqrt(self.runs))) if self.gaussian else float(loss)

    def schedule(self, priv: SwitchingPrivacy, c, eps_star: float, neighbouring: Neighbouring, floor: np.ndarray):
        """g_i (and c_i when c is None) meeting the budget for every signal."""
        if self.gaussian:
            return gaussian_switching_schedule(priv, c, eps_star, self.delta, neighbouring, floor, runs=self.runs)
        return switching_noise_schedule(priv, c, eps_star, neighbouring, floor)


#: Laplace noise over one run: the switching accountant's setting.
LAPLACE = SwitchingNoise()


def _degree_ends(switching: SwitchingNetwork) -> tuple[float, float]:
    table = switching.degree_table
    return float(table.min()), float(table.max())


def _observer_program(system: System, K: np.ndarray, obs: ObserverGain, ends: tuple[float, float]) -> PrivacyObserverProgram:
    """The privacy-aware observer LMI over every degree any graph gives (a common P proves the joint rate)."""
    if obs.observer == "full":
        return PrivacyObserverProgram(system.A, system.B @ K, system.C, np.zeros_like(system.C), ends)
    co = obs.coordinates
    K1 = K[:, : co.p]
    return PrivacyObserverProgram(co.A11, co.B1 @ K1, co.A21, co.B2 @ K1, ends)


def _observers(system: System, K: np.ndarray, placed: ObserverGain, switching: SwitchingNetwork, T: Any,
               given_L: bool) -> list[tuple[ObserverGain, str]]:
    """The placed (or given) observer, then the privacy-aware LMI's gains at a few target rates."""
    out = [(placed, "given" if given_L else "placed")]
    if given_L:
        return out
    program = _observer_program(system, K, placed, _degree_ends(switching))
    for rate in OBSERVER_TARGETS:
        try:
            L = program.gain(rate)
        except SolverFailedError:
            continue
        if L is None:
            continue
        obs = observer_gain(system, observer=placed.observer, L=L, T=T)
        if obs.radius < 1:
            out.append((obs, f"lmi r={rate:g}"))
    return out


def _candidate(system, switching, cons, cert, obs, label, c, eps_star, neighbouring, *, priv: SwitchingPrivacy | None = None,
               why: list | None = None, noise: SwitchingNoise = LAPLACE) -> SwitchingCandidate | None:
    """The certified noise schedule of one gain pair, or None (then the reason is appended to ``why``).

    ``priv`` is the pair's accounting when already computed (default: the Stein-certified one).
    """
    if priv is None:
        priv = switching_privacy(system, switching.degree_table, cons.K, obs)
    floor = np.full(switching.N, max(cert.radius, obs.radius))
    slowest = float(np.max(np.maximum(priv.rate_lyapunov, neighbouring.alpha)))
    reason = None
    if slowest >= ALMOST_ONE or np.any(floor >= 1):
        reason = InfeasibleDesignError(explain(
            "(K, L)", "difference dynamics and consensus contracting below 1 under every switching signal",
            f"max_i max(common Lyapunov rate_i, alpha) = {slowest:.6g}, consensus/observer floor {float(floor[0]):.6g}",
            "Use gains whose A - LC - d BK are jointly stable over each agent's degrees, or a smaller alpha."))
    else:
        try:
            g, c = noise.schedule(priv, c, eps_star, neighbouring, floor)
        except DpdesignError as exc:
            reason = exc
        else:
            if not (np.all(np.isfinite(g)) and np.all(np.isfinite(c))):
                reason = InfeasibleDesignError(explain("(g, c)", "a finite noise schedule", "non-finite g_i or c_i",
                                                       "Raise eps_star or c."))
    if reason is not None:
        if why is not None:
            why.append((label, reason, priv if _budget_only(reason, slowest, floor) else None))
        return None
    rate = float(max(cert.radius, obs.radius, np.max(g)))
    return SwitchingCandidate(cons, obs, cert, priv, g, c, rate, label)


def _budget_only(reason: Exception, slowest: float, floor: np.ndarray) -> bool:
    """Whether a pair failed on the budget alone (its dynamics contract; more noise or budget would do)."""
    return isinstance(reason, BudgetInfeasibleError) and slowest < ALMOST_ONE and not np.any(floor >= 1)


def _round(x: float, up: bool) -> float:
    """``x`` to 4 significant digits, rounded up (a least value) or down (a largest value)."""
    scale = 10.0 ** (np.floor(np.log10(abs(x))) - 3)
    return float((np.ceil if up else np.floor)(x / scale * (1 - 1e-12 if up else 1 + 1e-12)) * scale)


def _budget_fix(switching: SwitchingNetwork, tried: list, c: np.ndarray, eps_star: float,
                neighbouring: Neighbouring, noise: SwitchingNoise = LAPLACE) -> InfeasibleDesignError | None:
    """The refusal naming the least c (or largest m, or least eps_star) that works with some pair tried, or None.

    The loss (epsilon, or the Gaussian sensitivity mu) is proportional to m / c and
    decreasing in g, so a pair that contracts meets the budget exactly when its largest loss at
    ``g -> 1`` is at most the target; the factor it misses by is ``s = max_i loss_i(g -> 1) /
    target``, and the least s over the pairs gives the fix (the least eps_star is the one whose
    target is that loss).
    """
    best = None
    target = noise.target(eps_star)
    for label, _, priv in tried:
        if priv is None:
            continue
        loss = noise.loss(priv, c, np.full(switching.N, ALMOST_ONE), neighbouring)
        factor = float(np.max(loss)) / target
        if np.isfinite(factor) and (best is None or factor < best[0]):
            best = (factor, label)
    if best is None:
        return None
    factor, label = best
    reach = noise.reach(target * factor)
    common = np.ptp(c) == 0
    amplitude = (f"Raise c to at least {_round(float(c[0]) * factor, True):.4g}" if common else
                 f"Raise every c_i by a factor of at least {_round(factor, True):.4g}")
    return BudgetInfeasibleError(explain(
        "eps_star", "a budget reachable with noise decay g_i < 1 for every switching signal by one of the gain pairs "
        "with proven switching consensus",
        f"even g_i -> 1 misses {eps_star:g}" + (f" at delta = {noise.delta:g}" if noise.gaussian else "")
        + f" with each of the {len(tried)} pairs tried (the closest, {label}, reaches {reach:.4g})",
        f"{amplitude}; or lower m below {_round(neighbouring.m / factor, False):.4g}; or raise eps_star above "
        f"{_round(reach, True):.4g} (the least change over all pairs tried; then {label} is certified)."))


def design_switching(system: System, switching: SwitchingNetwork, consensus_pair: tuple[np.ndarray, np.ndarray], *,
                     eps_star: float, c: np.ndarray | None, neighbouring: Neighbouring, method: str, observer: ObserverGain,
                     T: Any, K: np.ndarray | None = None, given_L: bool = False,
                     noise: SwitchingNoise = LAPLACE) -> list[SwitchingCandidate]:
    """Gain pairs certified for arbitrary switching, fastest rate first (empty when none is).

    Parameters
    ----------
    system : the plant.
    switching : the graphs.
    consensus_pair : (A, B) K acts on (``(Abar, Bbar)`` for the reduced observer).
    eps_star : budget; c : amplitudes or None (free).
    neighbouring : the neighbouring relation.
    method : "auto" (Riccati and LMI), "riccati" or "lmi".
    observer : the placed (or given) observer gain; ``given_L`` keeps it as the only one.
    T : reduced-order transform.
    K : a given consensus gain, or None.
    noise : the noise and its accountant (default Laplace); Gaussian prices (eps_star, delta) over its runs.

    Returns
    -------
    list of SwitchingCandidate

    Raises
    ------
    NotConsensusableError
        No K with a proven switching-consensus certificate, with the reasons.
    BudgetInfeasibleError, InfeasibleDesignError
        Consensus is proven but no gain pair's noise meets eps_star: the least c (or the
        largest m, or the least eps_star) with which some pair tried is certified; when no
        pair's dynamics contract, the first pair's reason.
    """
    Ac, Bc = consensus_pair
    gains, reasons = [], []
    if K is not None:
        gains.append(_given(Ac, Bc, K, switching))
    else:
        for kind in (("riccati", "lmi") if method == "auto" else (method,)):
            try:
                gains.append(switching_consensus_gain(Ac, Bc, switching, method=kind))
            except (NotConsensusableError, SolverFailedError) as exc:
                reasons.append(f"{kind}: {exc}")
    if K is None and switching.directed:
        gains = _with_smaller_gains(Ac, Bc, gains, switching)
    found, budget, proven = [], [], 0
    for cons in gains:
        cert = cons.switching
        if not cert.proven:
            reasons.append(f"{cons.method}: switching consensus not proven ({cert.proof})")
            continue
        proven += 1
        for obs, label in _observers(system, cons.K, observer, switching, T, given_L):
            cand = _candidate(system, switching, cons, cert, obs, f"K {cons.method}, L {label}", c, eps_star, neighbouring, why=budget,
                              noise=noise)
            if cand is not None:
                found.append(cand)
    if not proven:
        raise NotConsensusableError(
            explain("(A, B, graphs)", "a consensus gain proven for arbitrary switching among the graphs",
                    " | ".join(r.rstrip(". ") for r in reasons) or "none",
                    "Pass a gentler K of your own (design_gains(..., K=...) certifies it), use fewer or better-connected "
                    "graphs, or more inputs." + (f" Gains scaled by {', '.join(f'{t:g}' for t in GAIN_SHARES)} were tried too."
                                                  if switching.directed and K is None else "")))
    if not found:
        # consensus is proven: the budget is what fails.  Name the least c, m or eps_star that some
        # pair would meet (as fixed-graph refusals do); only when no pair contracts, the first reason.
        fix = None if c is None else _budget_fix(switching, budget, np.asarray(c, dtype=float), eps_star, neighbouring, noise)
        if fix is not None:
            raise fix from None
        label, exc, _ = budget[0]
        raise type(exc)(f"{exc} (the first of {len(budget)} gain pairs with proven switching consensus: {label})") from None
    found.sort(key=lambda cand: cand.rate)
    if found:
        # The common-Lyapunov LMI lowers the certified joint rate by a few percent but costs seconds a
        # pair: spend it on the winner of the (Stein-certified) search only.
        best = found[0]
        lmi = switching_privacy(system, switching.degree_table, best.consensus.K, best.observer, lyapunov_program=lyapunov_program)
        both = (best.privacy, lmi)
        found[0] = replace(best, accountings=both)
        sharper = _candidate(system, switching, best.consensus, best.certificate, best.observer, best.label + " (LMI rate)", c,
                             eps_star, neighbouring, priv=lmi, noise=noise)
        if sharper is not None and sharper.rate <= best.rate:
            found.insert(0, replace(sharper, accountings=both))
    return found


#: Shares of an unproven gain tried when some graph is directed (a gentler coupling often switches safely).
GAIN_SHARES = (0.6, 0.35, 0.2, 0.1)


def _with_smaller_gains(Ac: np.ndarray, Bc: np.ndarray, gains: list[ConsensusGain], switching: SwitchingNetwork) -> list[ConsensusGain]:
    """Each gain whose switching consensus is not proven, followed by its scaled copies ``t K`` that are.

    The per-eigenvalue designs place ``s lambda`` or ``A - lambda BK`` well inside the unit disc
    graph by graph; on directed sets the products of the graphs' loops can still grow (the
    alternation of two stable digraph loops), and a smaller coupling often removes that growth
    while every graph stays stable (then the network certificate proves it).
    """
    out = []
    for cons in gains:
        out.append(cons)
        if cons.switching.proven:
            continue
        for share in GAIN_SHARES:
            scaled = _given(Ac, Bc, share * cons.K, switching)
            if scaled.switching.proven:
                out.append(replace(scaled, method=f"{cons.method} x {share:g}"))
                break
    return out


def _given(Ac: np.ndarray, Bc: np.ndarray, K: np.ndarray, switching: SwitchingNetwork,
           lyapunov: np.ndarray | None = None) -> ConsensusGain:
    """A given K on switching graphs: its worst graph's radius, and its switching certificate (``proven`` = for every signal)."""
    if lyapunov is not None:
        # a user's P is checked as on one fixed graph (it was silently skipped when not P > 0)
        lyapunov = checked_lyapunov(lyapunov)
    worst = max((given_consensus_gain(Ac, Bc, K, net) for net in switching.graphs), key=lambda gain: gain.radius)
    cert = switching_consensus_certificate(Ac, Bc, K, switching, lyapunov=lyapunov)
    return replace(worst, method="given", proven=bool(cert.proven), switching=cert,
                   lyapunov=cert.lyapunov if cert.lyapunov is not None and cert.lyapunov.shape == Ac.shape else worst.lyapunov)




def analyze_switching(system: System, switching: SwitchingNetwork, consensus_pair: tuple[np.ndarray, np.ndarray], K: np.ndarray,
                      obs: ObserverGain, g: np.ndarray, c: np.ndarray, neighbouring: Neighbouring,
                      lyapunov: np.ndarray | None = None,
                      noise: SwitchingNoise = LAPLACE) -> tuple[ConsensusGain, Any, SwitchingPrivacy, np.ndarray]:
    """Certificate, accounting inputs and sound epsilon of given gains and noise on switching graphs.

    Parameters
    ----------
    system : the agents' model.
    switching : the graphs.
    consensus_pair : (A, B) that K acts on.
    K, obs : the gains.
    g, c : the noise schedule.
    neighbouring : the neighbouring relation.
    lyapunov : a P to check as the switching consensus certificate, or None.
    noise : the noise and its accountant (default Laplace).

    Returns
    -------
    (ConsensusGain, SwitchingConsensus, SwitchingPrivacy, ndarray)
        The gain with its certificate attached, the certificate, the accounting and the loss:
        epsilon_i (Laplace) or mu_i (Gaussian).
    """
    Ac, Bc = consensus_pair
    cons = _given(Ac, Bc, K, switching, lyapunov)
    cert = cons.switching
    priv, loss = priced(system, switching, K, obs, g, c, neighbouring, noise=noise)
    return cons, cert, priv, loss


def priced(system: System, switching: SwitchingNetwork, K: np.ndarray, obs: ObserverGain, g: np.ndarray, c: np.ndarray,
           neighbouring: Neighbouring, accountings: tuple = (), *, noise: SwitchingNoise = LAPLACE) -> tuple[SwitchingPrivacy, np.ndarray]:
    """The accounting of (K, L) at (g, c), and its sound loss: per class the better of the Stein and LMI certificates.

    Each class's bound is self-contained (its own P, lift and rate), so mixing classes of the two
    accountings is sound; the LMI's lower rate does not always give the smaller epsilon (its P
    can have a larger c2), hence the comparison.  design_gains and analyze both price through
    here, so analyze (and load_design) reproduces a design's epsilon.

    Parameters
    ----------
    system : the agents' model.
    switching : the graphs.
    K, obs : the gains.
    g, c : the noise schedule.
    neighbouring : the neighbouring relation.
    accountings : (Stein, LMI) accountings of (K, L) already computed, or () to compute them.
    noise : the noise whose loss is compared (epsilon_i for Laplace, mu_i for Gaussian).

    Returns
    -------
    (SwitchingPrivacy, ndarray)
        The accounting (per class the sharper certificate) and the sound loss.
    """
    if accountings:
        stein, lmi = accountings
    else:
        table = switching.degree_table
        stein = switching_privacy(system, table, K, obs)
        lmi = switching_privacy(system, table, K, obs, lyapunov_program=lyapunov_program)
    eps_s, eps_l = noise.loss(stein, c, g, neighbouring), noise.loss(lmi, c, g, neighbouring)
    if not np.array_equal(stein.class_of, lmi.class_of):
        return stein, eps_s
    classes, eps = [], eps_s.copy()
    for ci, (cs, cl) in enumerate(zip(stein.classes, lmi.classes)):
        rows = stein.class_of == ci
        better = bool(np.max(eps_l[rows]) < np.max(eps_s[rows]))
        classes.append(cl if better else cs)
        if better:
            eps[rows] = eps_l[rows]
    return replace(stein, classes=tuple(classes)), eps


