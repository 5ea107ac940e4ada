"""Consensus gains K: the Riccati design of the paper's remark, and an LMI design.

Both come with a certificate: a Lyapunov matrix P and a radius ``rho_c`` with
``(A - lambda B K)' P (A - lambda B K) <= rho_c^2 P`` at ``lambda_2`` and
``lambda_N``.  The left side is convex in lambda, so the bound holds on the whole
interval, which is what lets large graphs use only their two extreme eigenvalues.

References
----------
Zong et al., Theorem ``mscr1`` and the remark after it; Hengster-Movric, You, Lewis,
Xie, Automatica 2013.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..errors import NotConsensusableError, SolverFailedError, explain
from ..linalg import spectral_radius
from ..network import Network
from .lmi import MARGIN_TOL, consensus_program
from .riccati import critical_gamma, mare_gain, riccati_interval, solve_mare

__all__ = ["ConsensusGain", "consensus_gain", "privacy_aware_consensus_gain", "consensus_radius", "lyapunov_radius", "riccati_threshold", "INTERVAL_GRID"]

#: Points on [lambda_2, lambda_N] used for the rate when the full spectrum is unknown.
INTERVAL_GRID = 64


@dataclass(frozen=True, eq=False)
class ConsensusGain:
    """A consensus gain and its certificate.

    Attributes
    ----------
    K : (r, n) gain.
    method : "riccati", "lmi" or "given".
    radius : ``rho(I (x) A - Lambda (x) BK)`` over the known spectrum (Theorem ``mscr1``).
    lyapunov : P > 0 of the certificate, or None for a given K without one.
    certified_radius : ``rho_c`` of the certificate on [lambda_2, lambda_N] (< 1 certifies).
    gamma, s, s_interval : the Riccati parameters (None for other methods).
    """

    K: np.ndarray
    method: str
    radius: float
    lyapunov: np.ndarray | None
    certified_radius: float
    gamma: float | None = None
    s: float | None = None
    s_interval: tuple[float, float] | None = None


def _spectrum(network: Network) -> np.ndarray:
    if network.eigenvalues is not None:
        return network.consensus_eigenvalues
    return np.linspace(network.lambda_2, network.lambda_N, INTERVAL_GRID)


def consensus_radius(A: np.ndarray, B: np.ndarray, K: np.ndarray, lambdas: np.ndarray) -> float:
    """``max_lambda rho(A - lambda B K)``, i.e. ``rho(I (x) A - Lambda (x) BK)`` for Lambda = diag(lambdas)."""
    BK = B @ K
    stack = A[None] - np.asarray(lambdas, dtype=float)[:, None, None] * BK[None]
    return float(np.max(spectral_radius(stack)))


def lyapunov_radius(A: np.ndarray, B: np.ndarray, K: np.ndarray, P: np.ndarray, ends: tuple[float, float]) -> float:
    """Smallest ``rho_c`` with ``(A - lambda BK)' P (A - lambda BK) <= rho_c^2 P`` at both ends."""
    worst = 0.0
    for lam in ends:
        Acl = A - lam * B @ K
        worst = max(worst, float(np.max(sla.eigvalsh(Acl.T @ P @ Acl, P))))
    return float(np.sqrt(max(worst, 0.0)))


def riccati_threshold(network: Network) -> float:
    """``4 lambda_2 lambda_N / (lambda_2 + lambda_N)^2``: the Riccati design needs gamma* below it."""
    l2, ln = network.lambda_2, network.lambda_N
    return 4 * l2 * ln / (l2 + ln) ** 2


def _riccati(A: np.ndarray, B: np.ndarray, network: Network) -> ConsensusGain:
    crit = critical_gamma(A, B)
    top = riccati_threshold(network)
    if crit >= top:
        raise NotConsensusableError(
            explain("(A, B, graph)", f"gamma* < 4 l2 lN/(l2 + lN)^2 = {top:.6g} for the Riccati design",
                    f"gamma* = {crit:.6g} (lambda_2 = {network.lambda_2:.4g}, lambda_N = {network.lambda_N:.4g})",
                    "Use method='lmi' (or 'auto'), or a better-connected graph (larger lambda_2/lambda_N).")
        )
    lambdas = _spectrum(network)
    best = None
    for gamma in crit + (top - crit) * np.linspace(0.05, 1.0, 12):
        P = solve_mare(A, B, min(gamma, 1.0))
        F = mare_gain(A, B, P)
        interval = riccati_interval(gamma, network.lambda_2, network.lambda_N)
        if interval is None:
            continue
        for s in np.linspace(*interval, 25):
            rad = consensus_radius(A, B, s * F, lambdas)
            if best is None or rad < best[0]:
                best = (rad, gamma, s, interval, P, F)
    rad, gamma, s, interval, P, F = best
    K = s * F
    ends = (network.lambda_2, network.lambda_N)
    return ConsensusGain(K, "riccati", rad, P, lyapunov_radius(A, B, K, P, ends), gamma, s, interval)


def _lmi(A: np.ndarray, B: np.ndarray, network: Network, extra: tuple = (), method: str = "lmi") -> ConsensusGain:
    ends = np.array([network.lambda_2, network.lambda_N])
    program = consensus_program(A, B, ends, extra)
    hi = 1.0 - 1e-6
    if program.margin(hi, what="consensus LMI") <= MARGIN_TOL:
        raise NotConsensusableError(
            explain("(A, B, graph)", "a common Lyapunov matrix for A - lambda B K at lambda_2 and lambda_N",
                    f"an infeasible LMI (lambda_2 = {network.lambda_2:.4g}, lambda_N = {network.lambda_N:.4g}, "
                    f"max |eig A| = {spectral_radius(A):.4g})",
                    "Unstable modes of A shrink the set of graphs a single K can serve: "
                    "use a graph with lambda_N/lambda_2 closer to 1, or more inputs.")
        )
    lo = 0.0
    for _ in range(18):
        mid = (lo + hi) / 2
        if program.margin(mid, what="consensus LMI") > MARGIN_TOL:
            hi = mid
        else:
            lo = mid
    program.margin(hi, what="consensus LMI")
    Q, W = program.variables["Q"].value, program.variables["W"].value
    if Q is None or W is None:
        raise SolverFailedError(explain("consensus LMI", "a solution", "no variable values", "Rescale A and B."))
    Q = (Q + Q.T) / 2
    K = np.linalg.solve(Q.T, W.T).T
    P = np.linalg.inv(Q)
    P = (P + P.T) / 2
    rad = consensus_radius(A, B, K, _spectrum(network))
    return ConsensusGain(K, method, rad, P, lyapunov_radius(A, B, K, P, tuple(ends)))


def privacy_aware_consensus_gain(A: np.ndarray, B: np.ndarray, network: Network, observer_error: np.ndarray) -> ConsensusGain:
    """LMI consensus gain that also keeps ``observer_error - d BK`` stable at every degree d.

    ``observer_error`` is ``A - LC`` of a fixed observer gain; the extra family makes the
    estimate-difference dynamics of Theorem ``DP1`` stable, which a consensus-only K
    often does not (method ``"lmi-privacy"``).
    """
    degrees = network.distinct_degrees
    extra = ((observer_error, np.array([degrees.min(), degrees.max()])),)
    return _lmi(A, B, network, extra, method="lmi-privacy")


def consensus_gain(A: np.ndarray, B: np.ndarray, network: Network, *, method: str = "auto") -> ConsensusGain:
    """Design K so that ``rho(I (x) A - Lambda (x) BK) < 1`` (Theorem ``consen1``).

    Parameters
    ----------
    method : "riccati", "lmi" or "auto"
        "auto" tries the Riccati design and falls back on the LMI when the Riccati
        interval is empty; it returns the smaller radius when both succeed.
    """
    if method == "riccati":
        return _riccati(A, B, network)
    if method == "lmi":
        return _lmi(A, B, network)
    candidates, errors = [], []
    for design in (_riccati, _lmi):
        try:
            candidates.append(design(A, B, network))
        except (NotConsensusableError, SolverFailedError) as exc:
            errors.append(str(exc))
    if not candidates:
        raise NotConsensusableError(" | ".join(errors))
    return min(candidates, key=lambda g: g.radius)


def given_consensus_gain(A: np.ndarray, B: np.ndarray, K: np.ndarray, network: Network,
                         lyapunov: np.ndarray | None = None) -> ConsensusGain:
    """Wrap a user's K with its spectral radius, and check the user's Lyapunov matrix if one is given."""
    rad = consensus_radius(A, B, K, _spectrum(network))
    if lyapunov is None:
        return ConsensusGain(K, "given", rad, None, float("nan"))
    P = np.asarray(lyapunov, dtype=float)
    return ConsensusGain(K, "given", rad, P, lyapunov_radius(A, B, K, P, (network.lambda_2, network.lambda_N)))
