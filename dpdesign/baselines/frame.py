"""The common frame of first-order private consensus: one linear family, one accountant, one simulator.

Every Laplace baseline of :mod:`dpdesign.baselines` is an instance of

    xi_i(k) = theta_i(k) + eta_i(k),               eta_i(k) ~ Lap(b_i(k))
    theta_i(k+1) = theta_i(k) - h(k) sum_j a_ij (xi_i(k) - xi_j(k)) + s_i(k) eta_i(k)

(scalar states, an undirected weighted graph).  Agent i broadcasts ``xi_i``; ``s_i`` says how
much of its own noise enters its state (``s_i = h d_i``: the agent uses its own state
noiselessly and its neighbours' noisy messages; ``s_i = 1``: the noise stays in the state).

Privacy of the initial state (two datasets differ in one agent's initial state by at most
``m``).  With every message ``xi`` fixed, the other agents' states are the same under both
datasets, and agent i's noise must absorb the whole difference: ``d eta_i(k) = -d theta_i(k)``,
so ``d theta_i(k+1) = (1 - s_i(k)) d theta_i(k)`` and the log-likelihood ratio of the whole
transcript is at most (and approaches)::

    epsilon_i = m sum_k prod_{t<k} |1 - s_i(t)| / b_i(k),

the exact epsilon of the protocol (the Laplace ratio is attained on a set of positive
probability for every finite horizon).  A step with ``b_i(k) = 0`` while the difference is
nonzero costs ``inf``.

Accuracy.  Summing the update over agents cancels the coupling (``a_ij = a_ji``), so the
network average moves only by the state noise, ``avg(k+1) = avg(k) + (1/n) sum_i s_i(k)
eta_i(k)``, and where the agents agree it is the limit of the average:

    Var(theta_inf) = (1/n^2) sum_i sum_k s_i(k)^2 2 b_i(k)^2.

The figure of merit ``F = Var n epsilon^2 / (2 m^2)`` is 1 at Nozari et al.'s optimum (a
one-shot perturbation, ``s_i = 1`` and noise only at k = 0), and no member of the family goes
below it.  With ``P(k) = prod_{t<k} |1 - s_i(t)|`` (which must tend to 0, or the noise grows
without bound), ``1 = sum_k (P(k) - P(k+1)) <= sum_k P(k) |s_i(k)| <= (sum_k P(k)/b_i(k))
(sum_k s_i(k)^2 b_i(k)^2)^(1/2)`` (Cauchy-Schwarz, then ``||.||_2 <= ||.||_1``), so
``sum_k s_i(k)^2 b_i(k)^2 >= m^2 / epsilon_i^2`` and ``F >= (1/n) sum_i epsilon^2 /
epsilon_i^2 >= 1``.

References
----------
Nozari, Tallapragada, Cortes, "Differentially private average consensus: obstructions,
trade-offs, and optimal algorithm design", Automatica 81 (2017) 221-231 (arXiv:1512.09039),
Algorithm 1 (the family above, with ``b_i(k) = c_i q_i^k``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from dpdesign.core.errors import DpdesignInputError, explain
from dpdesign.core.validation import as_rng, integer
from dpdesign.model.network.graph import Network

__all__ = ["FirstOrderRun", "prefix_retention", "sound_epsilon", "geometric_sound_epsilon", "simulate_first_order", "laplace",
           "figure_of_merit"]


@dataclass(frozen=True)
class FirstOrderRun:
    """Trials of a first-order protocol.

    Attributes
    ----------
    x0 : (N,) initial states (common to every trial).
    final : (trials, N) states after the last step.
    average : (steps + 1, trials) network average at every step.
    disagreement : (steps + 1,) mean over trials of ``(1/N) sum_i (theta_i - avg)^2``.
    """

    x0: np.ndarray
    final: np.ndarray
    average: np.ndarray
    disagreement: np.ndarray

    @property
    def offset(self) -> np.ndarray:
        """(trials,) the final average minus the exact average of the initial states."""
        return self.average[-1] - float(np.mean(self.x0))

    @property
    def empirical_variance(self) -> float:
        """Sample mean square of :attr:`offset` (the exact value is the protocol's ``agreement_variance``)."""
        return float(np.mean(self.offset**2))

    @property
    def empirical_rate(self) -> float:
        """Per-step decay of the root mean-square disagreement, fitted on its second half (0 if it vanished)."""
        d = self.disagreement
        above = np.flatnonzero(d > 1e-24 * max(float(d.max()), 1e-300))  # above the floor of rounding
        if above.size < 4:
            return 0.0
        keep = above[above.size // 2:]
        slope = np.polyfit(keep, np.log(d[keep]), 1)[0]
        return float(np.exp(slope / 2.0))


def prefix_retention(s: np.ndarray) -> np.ndarray:
    """``P[k, i] = prod_{t<k} |1 - s_i(t)|`` for k = 0..K from ``s`` of shape (K, N) (``P[0] = 1``)."""
    s = np.atleast_2d(np.asarray(s, dtype=float))
    factors = np.abs(1.0 - s)
    return np.vstack([np.ones((1, s.shape[1])), np.cumprod(factors, axis=0)])


def sound_epsilon(retention: np.ndarray, scales: np.ndarray, m: float, tail: np.ndarray) -> np.ndarray:
    """``m sum_k retention[k] / scales[k]`` over the rows given, plus a proven bound ``tail`` on the rest.

    Parameters
    ----------
    retention : (K, N) ``prod_{t<k} |1 - s_i(t)|``.
    scales : (K, N) Laplace scales ``b_i(k)`` (0 where the step is noiseless).
    m : the initial-state sensitivity (``||x_i(0) - x'_i(0)||_1 <= m``).
    tail : (N,) an upper bound on ``m sum_{k >= K} retention[k] / b_i(k)`` (the caller proves it).

    Returns
    -------
    (N,) epsilon_i: a step with no noise and a nonzero difference costs ``inf``; a step
    whose difference is exactly zero costs nothing, whatever its noise.
    """
    retention = np.asarray(retention, dtype=float)
    scales = np.asarray(scales, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = np.where(retention == 0.0, 0.0, m * retention / scales)
    return np.sum(terms, axis=0) + np.asarray(tail, dtype=float)


def figure_of_merit(variance: float, n: int, epsilon: float, m: float) -> float:
    """``F = Var n epsilon^2 / (2 m^2)``: 1 at the one-shot optimum, never below it in the Laplace family."""
    if variance == 0.0:
        return 0.0  # the exact average: no error, and (for any noise) no finite epsilon
    if not np.isfinite(epsilon):
        return float("inf")
    return float(variance * n * epsilon**2 / (2.0 * m**2))


def laplace(gen: np.random.Generator, scale: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """Laplace(0, scale) draws as a difference of two unit exponentials (exact; ``scale = 0`` gives 0)."""
    return (gen.standard_exponential(shape) - gen.standard_exponential(shape)) * scale


def check_run_args(steps: int, trials: int, x0: np.ndarray | None, n: int) -> tuple[int, int, np.ndarray]:
    """Validated ``steps``, ``trials`` and initial states (default: ``0, 1/(N-1), ..., 1``)."""
    steps = integer("steps", steps, minimum=1, maximum=100_000)
    trials = integer("trials", trials, minimum=1, maximum=10_000_000)
    if x0 is None:
        return steps, trials, np.linspace(0.0, 1.0, n)
    x = np.asarray(x0, dtype=float)
    if x.shape != (n,) or not np.all(np.isfinite(x)):
        raise DpdesignInputError(explain("x0", f"{n} finite initial states", f"shape {x.shape}",
                                         f"Pass x0 as a length-{n} list of numbers, or None."))
    return steps, trials, x


def simulate_first_order(network: Network, step: np.ndarray, s: np.ndarray, scales: np.ndarray, *, steps: int,
                         trials: int, rng=None, x0=None) -> FirstOrderRun:
    """Run the frame's update for ``steps`` steps, vectorised over trials and agents.

    Parameters
    ----------
    network : the validated graph.
    step : (steps,) coupling step ``h(k)``.
    s : (steps, N) own-noise gains ``s_i(k)``.
    scales : (steps, N) Laplace scales ``b_i(k)``.
    steps, trials, rng, x0 : horizon, independent runs, seed, initial states (default ``linspace(0, 1, N)``).
    """
    n = network.N
    steps, trials, x = check_run_args(steps, trials, x0, n)
    gen = as_rng(rng)
    lap = sp.csr_array(network.laplacian)
    theta = np.tile(x, (trials, 1))
    average = np.empty((steps + 1, trials))
    disagreement = np.empty(steps + 1)
    for k in range(steps):
        average[k] = theta.mean(axis=1)
        disagreement[k] = np.mean((theta - average[k][:, None]) ** 2)
        eta = laplace(gen, scales[k], (trials, n))
        xi = theta + eta
        theta = theta - step[k] * (lap @ xi.T).T + s[k] * eta
    average[steps] = theta.mean(axis=1)
    disagreement[steps] = np.mean((theta - average[steps][:, None]) ** 2)
    return FirstOrderRun(x0=x, final=theta, average=average, disagreement=disagreement)


def geometric_sound_epsilon(r: np.ndarray, c: np.ndarray, q: np.ndarray, m: float, *, horizon: int = 200) -> np.ndarray:
    """The frame's epsilon for constant ``|1 - s_i| = r_i`` and ``b_i(k) = c_i q_i^k``: a sum over ``horizon`` steps and its tail.

    Beyond the horizon the terms ``m r^k / (c q^k)`` fall by exactly ``rho = r / q`` per step, so
    the tail is ``term(horizon) / (1 - rho)`` (``inf`` if ``rho >= 1``); ``q = 0`` is the one-shot
    schedule (noise at k = 0 only), finite only when ``r = 0``.
    """
    r, c, q = (np.asarray(v, dtype=float) for v in (r, c, q))
    k = np.arange(horizon)[:, None]
    retention = r[None, :] ** k
    scales = c[None, :] * q[None, :] ** k
    with np.errstate(divide="ignore", invalid="ignore"):
        rho = np.where(r == 0.0, 0.0, r / q)
        last = np.where(r == 0.0, 0.0, m * (r / np.where(q > 0, q, 1.0)) ** horizon / c)
        tail = np.where(rho < 1.0, last / (1.0 - np.where(rho < 1.0, rho, 0.0)), np.inf)
    tail = np.where(r == 0.0, 0.0, np.where(q == 0.0, np.inf, tail))
    return sound_epsilon(retention, scales, m, tail)
