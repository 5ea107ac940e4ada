"""Closed-loop Monte Carlo simulation of a Design, with its own code path.

The simulator reads only the gains, the schedule and the graph from a Design and runs
the protocol as an agent would: plant, observer from measured outputs (full order
``obser``, or reduced order ``obser2`` with ``ybar(k) = y(k+1) - A22 y(k) - B2 u(k)``),
broadcasts ``theta_i = xhat_i + eta_i`` and the control ``u_i = K sum_j a_ij (theta_j -
xhat_i)``.  Arrays are laid out (agents, trials, dim) so one sparse product with the
adjacency couples all agents of all trials; there is no Python loop over agents or
trials in the time loop.

References
----------
Zong et al., eqs. (``mainagent``), (``lap``), (``control``), (``obser``), (``obser2``), (``u2``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .validation import as_rng

__all__ = ["Simulation", "simulate", "protocol_matrices", "ProtocolMatrices", "agent_noise", "estimate", "observer_step"]


@dataclass(frozen=True, eq=False)
class ProtocolMatrices:
    """The matrices the agents run, in the coordinates the protocol uses (xbar for reduced)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    K: np.ndarray
    L: np.ndarray
    reduced: bool
    p: int  # estimated dimension (n for full order, n - q for reduced)


def protocol_matrices(design) -> ProtocolMatrices:
    """Full order: (A, B, C, K, L) as designed.  Reduced: the plant in ``xbar = T x``, C = [0 I]."""
    sys_ = design.system
    if design.observer == "full":
        return ProtocolMatrices(sys_.A, sys_.B, sys_.C, design.K, design.L, False, sys_.n)
    co = design.coordinates
    Cbar = np.hstack([np.zeros((co.q, co.p)), np.eye(co.q)])
    return ProtocolMatrices(co.Abar, co.Bbar, Cbar, design.K, design.L, True, co.p)


def agent_noise(design, steps: int, trials: int, rng) -> np.ndarray:
    """Laplace noise (steps, N, trials, n) with ``b_i(k) = c_i g_i^k``; one independent stream per agent.

    The streams come from ``SeedSequence.spawn`` of one seed drawn from ``rng``, so the
    run is reproducible from a single argument and agent i's noise does not depend on N.
    """
    gen = as_rng(rng)
    N, n = design.network.N, design.system.n
    seed = np.random.SeedSequence(int(gen.integers(2**63)))
    out = np.empty((steps, N, trials, n))
    for i, child in enumerate(seed.spawn(N)):
        out[:, i] = np.random.default_rng(child).laplace(0.0, 1.0, size=(steps, trials, n))
    k = np.arange(steps, dtype=float)
    scale = design.c[None, :] * design.g[None, :] ** k[:, None]  # (steps, N)
    out *= scale[:, :, None, None]
    return out


@dataclass(frozen=True, eq=False)
class Simulation:
    """Result of :func:`simulate`.

    Attributes
    ----------
    x : (steps + 1, N, trials, n) plant states (in xbar = T x for the reduced observer),
        or None when ``record="stats"``.
    xhat : (steps + 1, N, trials, n) estimates ``[x1hat; y]`` / ``xhat``, or None.
    theta : (steps, N, trials, n) broadcasts, or None.
    consensus_ms : (steps + 1,) mean over trials of ``sum_i ||x_i - mean_j x_j||^2``.
    observer_ms : (steps + 1,) mean over trials of ``sum_i ||x_i - xhat_i||^2``.
    consensus_final : (trials,) ``sum_i ||x_i - mean x||^2`` at the last step, per run.
    consensus_trials : (steps + 1, trials) the same quantity at every step.
    """

    x: np.ndarray | None
    xhat: np.ndarray | None
    theta: np.ndarray | None
    consensus_ms: np.ndarray
    observer_ms: np.ndarray
    consensus_final: np.ndarray
    consensus_trials: np.ndarray


def estimate(P: ProtocolMatrices, x1hat: np.ndarray, y: np.ndarray) -> np.ndarray:
    """What an agent broadcasts before noise: ``xhat`` (full) or ``[x1hat; y]`` (reduced, eq. ``addlap2``)."""
    return np.concatenate([x1hat, y], axis=-1) if P.reduced else x1hat


def observer_step(P: ProtocolMatrices, x1hat: np.ndarray, y: np.ndarray, y_next: np.ndarray, u: np.ndarray) -> np.ndarray:
    """One observer update from measured outputs (row-vector layout, any leading axes).

    Full order (``obser``): ``xhat+ = A xhat + B u + L (y - C xhat)``.  Reduced order
    (``obser2``): ``x1hat+ = A11 x1hat + A12 y + B1 u + Lbar (ybar - A21 x1hat)`` with
    ``ybar = y(k+1) - A22 y(k) - B2 u(k)`` formed from the measurements.
    """
    At, Bt, Lt = P.A.T, P.B.T, P.L.T
    if not P.reduced:
        return x1hat @ At + u @ Bt + (y - x1hat @ P.C.T) @ Lt
    p = P.p
    ybar = y_next - y @ At[p:, p:] - u @ Bt[:, p:]
    return x1hat @ At[:p, :p] + y @ At[p:, :p] + u @ Bt[:, :p] + (ybar - x1hat @ At[:p, p:]) @ Lt


def _remove_agreement(P: ProtocolMatrices, x: np.ndarray, y: np.ndarray, x1hat: np.ndarray, Ct: np.ndarray):
    """Subtract the network average of the states (and the matching observer states).

    "Every agent at xbar(k) with an exact estimate and no noise" solves the closed loop
    (its inputs are zero), so by superposition subtracting it leaves every disagreement
    and every estimation error unchanged.  It keeps them above the rounding level: with
    an unstable A the average grows like rho(A)^k and, unremoved, the disagreement became
    a difference of numbers that large (seen: a floor rising from 1e-20 at k = 65 with
    rho(A) = 1.2, and from 5e-6 at k = 270 with rho(A) = 1.09).
    """
    mean = x.mean(axis=0, keepdims=True)
    # x1hat estimates xbar1 (reduced order) or x (full order): its exact value is the mean's first p entries
    return x - mean, y - mean @ Ct, x1hat - mean[..., : P.p]


def simulate(design, *, steps: int = 100, trials: int = 100, rng=None, x0: np.ndarray | None = None,
             record: str = "all", output_offset=None, outputs: np.ndarray | None = None, progress: bool = False) -> Simulation:
    """Simulate the closed loop of ``design``.

    Parameters
    ----------
    steps, trials : horizon and number of Monte Carlo runs.
    rng : None, int or Generator (reproducible noise and initial states).
    x0 : optional (N, n) initial states (xbar coordinates for reduced); default N(0, I).
        The observers start at zero (``xhat(0) = 0``, ``x1hat(0) = 0``).
    record : "all" returns the arrays; "stats" keeps only running statistics (for
        large networks whose arrays would not fit in memory) and, when the plant closes the
        loop, removes the agreement trajectory each step, which changes no statistic in
        exact arithmetic and keeps them above the rounding level for unstable A.
    output_offset : optional callable ``k -> (N, q)`` added to the *measured* outputs.
    outputs : optional (steps + 1, N, q) exogenous output trajectory: the mechanism
        (observers, controllers, noise) runs on these data instead of the plant's
        outputs, which is the setting of the privacy definition (y is the database).
    progress : show a tqdm bar over the time steps.
    """
    P = protocol_matrices(design)
    gen = as_rng(rng)
    N, n = design.network.N, P.A.shape[0]
    # A dense product is faster than a sparse one for small graphs; large graphs stay sparse.
    adj = design.network.adjacency.toarray() if N <= 256 else design.network.adjacency
    deg = design.network.degrees[:, None, None]
    x = np.empty((N, trials, n))
    x[:] = gen.standard_normal((N, 1, n)) if x0 is None else np.asarray(x0, float)[:, None, :]
    x1hat = np.zeros((N, trials, P.p))
    noise = agent_noise(design, steps, trials, gen)
    keep = record == "all"
    xs = np.empty((steps + 1, N, trials, n)) if keep else None
    hs = np.empty((steps + 1, N, trials, n)) if keep else None
    ths = np.empty((steps, N, trials, n)) if keep else None
    cons = np.empty((steps + 1, trials))
    obs = np.empty(steps + 1)
    At, Bt, Ct, Kt = P.A.T, P.B.T, P.C.T, P.K.T

    def measured(xk: np.ndarray, k: int) -> np.ndarray:
        y = xk @ Ct if outputs is None else np.broadcast_to(np.asarray(outputs[k], float)[:, None, :], (N, trials, Ct.shape[1]))
        return y if output_offset is None else y + np.asarray(output_offset(k), float)[:, None, :]

    # With only statistics kept and the plant closing the loop, the agreement trajectory can be
    # removed each step (see _remove_agreement); exogenous outputs pin the absolute states.
    recentre = not keep and outputs is None and output_offset is None
    steps_iter = range(steps + 1)
    if progress:
        from tqdm.auto import tqdm

        steps_iter = tqdm(steps_iter, desc="simulate", unit="step", leave=False)
    y = measured(x, 0)
    for k in steps_iter:
        xhat = estimate(P, x1hat, y)
        dev = x - x.mean(axis=0, keepdims=True)
        cons[k] = np.einsum("itd,itd->t", dev, dev)
        err = x - xhat
        obs[k] = np.einsum("itd,itd->", err, err) / trials
        if keep:
            xs[k], hs[k] = x, xhat
        if k == steps:
            break
        theta = xhat + noise[k]
        if keep:
            ths[k] = theta
        u = ((adj @ theta.reshape(N, -1)).reshape(N, trials, n) - deg * xhat) @ Kt
        x_next = x @ At + u @ Bt
        y_next = measured(x_next, k + 1)
        x1hat = observer_step(P, x1hat, y, y_next, u)
        x, y = x_next, y_next
        if recentre:
            x, y, x1hat = _remove_agreement(P, x, y, x1hat, Ct)
    return Simulation(xs, hs, ths, cons.mean(axis=1), obs, cons[-1], cons)
