"""The named conditions that certify a fixed-graph design, each citing the paper's result by number.

References
----------
Zong et al., Theorems 1 and 4 (full order), 6 and 9 (reduced order), Corollaries 1 and 5 (full order), 6 and 10
(reduced order): each condition cites the result of the design's own observer.
"""

from __future__ import annotations
from types import MappingProxyType
from typing import Mapping
import numpy as np
from dpdesign.privacy.dynamics import GainPrivacy
from dpdesign.privacy.switching_rates import SwitchingPrivacy
from dpdesign.synthesis.switched import SwitchingConsensus
from dpdesign.design.result import Condition, condition, EPS_SLACK
from dpdesign.model.network.graph import Network
from dpdesign.core.citations import for_observer
from dpdesign.synthesis.consensus import ConsensusGain
from dpdesign.synthesis.observer import ObserverGain



def fixed_conditions(network: Network, cons: ConsensusGain, obs: ObserverGain, priv: GainPrivacy, g: np.ndarray, c: np.ndarray,
                eps_sound: np.ndarray, eps_paper: np.ndarray, accountant: str, eps_star: float | None,
                alpha: float) -> tuple[Condition, ...]:
    full = obs.observer == "full"
    cite = _citer(obs.observer)
    exact = network.spectrum_exact
    where = _region_name(network)
    sampled = "" if exact else (" at the computed eigenvalues" if network.eigenvalues is not None else f" sampled on {where}")
    conds = [
        condition("observer: rho(A - LC)" if full else "observer: rho(A11 - Lbar A21)", obs.radius, 1.0,
              cite("Theorem", 1)),
        condition("consensus: rho(I (x) A - Lambda (x) BK)" + sampled, cons.radius, 1.0, cite("Theorem", 1)),
    ]
    if cons.lyapunov is not None:
        conds.append(condition(f"consensus certificate: Lyapunov radius on {where}", cons.certified_radius, 1.0,
                           "Lyapunov (convex in lambda)"))
    elif not exact:
        # Without the whole (proven) spectrum, radii at sample points prove nothing between them.
        conds.append(condition(f"consensus certificate on {where}: none (not proven)", float("inf"), 1.0,
                           "Lyapunov (convex in lambda)"))
    conds.append(condition("noise decays: max g_i", float(np.max(g)), 1.0, cite("Corollary", 1)))
    rho_m = priv.norms.radius()[priv.idx]
    sound, paper = accountant != "paper", accountant == "paper"
    conds.append(condition("sound accountant domain: max_i (max(rho(M_i), alpha) - g_i)", float(np.max(np.maximum(rho_m, alpha) - g)), 0.0,
                       "dpdesign sound accountant", required=sound))
    lname = "l_i = ||A - LC - d_i BK||_1" if full else "v_i = ||A11 - d_i B1 K1||_1"
    lvals = priv.paper_l[priv.idx]
    conds.append(condition(f"paper: max_i ({lname} - g_i)", float(np.max(lvals - g)), 0.0, cite("Corollary", 5),
                       required=paper))
    if full:
        conds.append(condition(f"paper: alpha - min_i {lname.split(' =')[0]}", float(alpha - np.min(lvals)), 0.0, cite("Corollary", 5) + " (l_i > alpha)",
                           required=False))
    conds.append(condition("noise amplitudes finite: max_i c_i", float(np.max(c)) if np.all(np.isfinite(c)) else float("inf"),
                       float("inf"), "noise schedule b_i(k) = c_i g_i^k"))
    claim = eps_sound if sound else eps_paper
    conds.append(condition(f"claimed epsilon finite: max_i epsilon_i ({accountant})", _max_or_nan(claim), float("inf"), cite("Theorem", 4)))
    with np.errstate(divide="ignore", invalid="ignore"):
        # a Gaussian claim can be exactly 0 (delta(0; mu) <= delta for a tiny mu): 0 / 0 is a claim met, not a NaN
        ratio = _max_or_nan(np.where((eps_sound == 0) & (claim == 0), 1.0, eps_sound / claim))
    conds.append(condition("no adjacent pair beats the claim: max_i sound epsilon_i / claimed epsilon_i", ratio, 1.0 + EPS_SLACK,
                       "dpdesign sound accountant", strict=False))
    if eps_star is not None:
        conds.append(condition(f"privacy: epsilon ({accountant}) <= eps_star", _max_or_nan(claim), eps_star * (1 + EPS_SLACK), cite("Theorem", 4),
                           strict=False))
    return tuple(conds)


def _citer(observer: str):
    """``cite(kind, n)``: the full-order result ``n`` or its reduced-order twin, for this observer."""
    return lambda kind, number: for_observer(kind, number, observer)


def _region_name(network: Network) -> str:
    """Where consensus certificates are checked: the interval, or the directed graph's proven polygon."""
    if network.directed:
        return f"the spectral region ({len(network.region)}-gon holding every eigenvalue)"
    return "[lambda_2, lambda_N]"


def _max_or_nan(x: np.ndarray) -> float:
    """``max(x)``, but NaN if any entry is NaN (so a NaN never passes a ``<=`` test)."""
    x = np.asarray(x, dtype=float)
    return float("nan") if np.any(np.isnan(x)) else float(np.max(x))


def fixed_rate_parts(cons: ConsensusGain, obs: ObserverGain, g: np.ndarray) -> Mapping[str, float]:
    return MappingProxyType({"consensus": float(cons.radius), "observer": float(obs.radius), "noise": float(np.max(g))})


def switching_conditions(cert: SwitchingConsensus, obs: ObserverGain, priv: SwitchingPrivacy, g: np.ndarray,
                         c: np.ndarray, eps: np.ndarray, eps_star: float | None, alpha: float) -> tuple[Condition, ...]:
    """The named certificates of a switching design, from the gains to the claim.

    Parameters
    ----------
    cert : the consensus gain's certificate for arbitrary switching
        (:class:`~dpdesign.synthesis.switched.SwitchingConsensus`).
    obs : the observer gain.
    priv : the accounting inputs the epsilon was priced with.
    g, c : the noise schedule; eps : the sound epsilon_i for every switching signal.
    eps_star : the budget, or None.
    alpha : the output envelope's decay.

    Returns
    -------
    tuple of Condition
        Ordered so that the first failing one is the cause of the others.
    """
    full = obs.observer == "full"
    cite = _citer(obs.observer)
    per_graph = float(np.max(cert.per_graph_radius))
    # the paper's privacy theorem is for one fixed graph; every signal is dpdesign's switching accountant
    privacy = ("dpdesign switching accountant (every switching sequence), extending "
               + cite("Theorem", 4))
    conds = [
        condition("observer: rho(A - LC)" if full else "observer: rho(A11 - Lbar A21)", obs.radius, 1.0,
             cite("Theorem", 1)),
        condition("consensus, every graph: max_l rho(I (x) A - Lambda_l (x) BK)", per_graph, 1.0, cite("Theorem", 1)),
        condition(f"consensus under arbitrary switching: Lyapunov contraction ({cert.method})", cert.radius if cert.proven else float("inf"),
             1.0, "dpdesign switching certificate (common Lyapunov function)"),
        condition("noise decays: max g_i", float(np.max(g)), 1.0, cite("Corollary", 1)),
        # an agent whose degree never changes is priced by the fixed accountant: g_i > rho(F(d_i)) suffices
        condition("switching accountant domain: max_i (max(rate_i, alpha) - g_i) (rate_i: common Lyapunov, or rho(F) at a fixed degree)",
             float(np.max(np.maximum(priv.rate_domain, alpha) - g)), 0.0, "dpdesign switching accountant"),
        condition("noise amplitudes finite: max_i c_i", float(np.max(c)) if np.all(np.isfinite(c)) else float("inf"), float("inf"),
             "noise schedule b_i(k) = c_i g_i^k"),
        condition("claimed epsilon finite: max_i epsilon_i (sound for every switching sequence)",
             float(np.max(eps)) if not np.any(np.isnan(eps)) else float("nan"), float("inf"), privacy),
    ]
    if eps_star is not None:
        conds.append(condition("privacy: epsilon (every switching sequence) <= eps_star", float(np.max(eps)), eps_star * (1 + 1e-9),
                          privacy, strict=False))
    return tuple(conds)


def switching_rate_parts(cert: SwitchingConsensus, obs: ObserverGain, g: np.ndarray) -> Mapping[str, float]:
    """Consensus contraction of the switching certificate (inf when none is proven: no rate is), observer radius,
    slowest noise decay."""
    consensus = float(cert.radius) if cert.proven and np.isfinite(cert.radius) else float("inf")
    return MappingProxyType({"consensus": consensus, "observer": float(obs.radius), "noise": float(np.max(g))})
