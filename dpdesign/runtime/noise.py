"""The noise an agent adds to its broadcast: the simulator's stream, or secure noise that keeps the certificate.

:class:`SimulationNoise` draws the variates :func:`dpdesign.simulate` draws for trial 0, so a
fleet reproduces a simulation to rounding.  It is a seeded pseudo-random stream (anyone with
the seed replays the noise) and a textbook floating-point sampler, whose pattern of
representable outputs leaks (Mironov, CCS 2012): a run with it has no deployed privacy
guarantee, and :attr:`~dpdesign.runtime.fleet.FleetRun.epsilon_i` says so (infinite).

:class:`SecureNoise` samples with OpenDP's Laplace mechanism, which draws from the
operating system's entropy (nothing to seed, nothing to replay) and samples exactly: the
clipped estimate is rounded to the grid ``2^k`` and a discrete Laplace multiple of the
grid is added (Canonne, Kamath and Steinke 2020).  The rounding moves an output by at most
one grid step per component, so step k costs at most ``n 2^k(k) / b_i(k)`` beyond the
design's accounting (eq. (3): ``b_i(k) = c_i g_i^k``); OpenDP's own privacy map charges
exactly that.  The grid of step k is the largest power of two below
``fraction * epsilon_i * b_i(k) / (n * H)``, so the total charge over the H steps broadcast
stays below ``fraction * epsilon_i``.  The broadcasts end at the horizon H, the first step at
which some agent's grid is finer than the float spacing of values up to ``2 * bound``: past
it a float could no longer carry a grid point (H is the largest horizon consistent with
sharing the charge over H steps, at most the run's).  From H on nobody broadcasts or
couples: the agreement reached at H is what the fleet has, and the plants run open loop
(a neutrally stable A keeps the disagreement, an unstable one lets it grow).  The horizon is public (computed from the
design alone), so stopping there reveals nothing.

References
----------
Zong et al., eq. (3).  Mironov, "On significance of the least significant bits for
differential privacy", CCS 2012.  Canonne, Kamath and Steinke, "The discrete Gaussian for
differential privacy", NeurIPS 2020.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dpdesign.analysis.simulation.noise import NoiseStream
from dpdesign.core.errors import DpdesignInputError, explain
from dpdesign.core.validation import require_module

__all__ = ["Schedule", "SecureNoise", "SimulationNoise", "grid_exponents", "secure_horizon", "shared_grids", "simulator_variates"]

# Mantissa bits of a float64 (with the implicit one): multiples of 2^e below 2^E are exact iff e >= E - 53.
_MANTISSA = 53


@dataclass(frozen=True)
class Schedule:
    """What a noise source needs to know of one agent and its fleet (all of it public)."""

    i: int
    N: int
    n: int
    c: np.ndarray
    g: np.ndarray
    epsilon_i: np.ndarray
    start: int = 0  # the design's first noisy step (Design.noise_start): no noise before it

    def scales(self, k: int) -> np.ndarray:
        """``b_j(k) = c_j g_j^k`` of every agent j from the schedule's start on, 0 before (row k of ``Design.noise_scale``)."""
        return self.c * self.g**k if k >= self.start else np.zeros_like(self.c)


def simulator_variates(stream: NoiseStream) -> np.ndarray:
    """The next step's standard Laplace variates of trial 0 from the simulator's stream, laid out (N, n).

    The one place the runtime reads :mod:`dpdesign.analysis.simulation.noise`: a fleet drawing
    through it draws what ``simulate(..., trials=1)`` draws, whatever sampler that module uses.
    """
    return stream.next()[:, 0, :]


@dataclass(frozen=True)
class SimulationNoise:
    """The simulator's noise for trial 0 of ``simulate(..., rng=...)``, from the entropy it derives from ``rng``.

    Reproducible and replayable: for tests and rehearsals, never for deployment.
    """

    entropy: int

    def for_agent(self, schedule: Schedule) -> _SimulationSampler:
        """A fresh sampler for one agent (each agent keeps its own position in the stream)."""
        return _SimulationSampler(schedule, NoiseStream(self.entropy, schedule.N, schedule.n, 1, 0, 1))


class _SimulationSampler:
    certified = False
    horizon: int | None = None
    charge = 0.0

    def __init__(self, schedule: Schedule, stream: NoiseStream):
        self._schedule, self._stream = schedule, stream

    def theta(self, k: int, xhat: np.ndarray) -> np.ndarray:
        # drawn once per step, in step order: the stream's position is the step's
        eta = simulator_variates(self._stream)[self._schedule.i].copy()
        eta *= self._schedule.scales(k)[self._schedule.i]
        eta += xhat
        return eta


def grid_exponents(schedule: Schedule, steps: int, fraction: float, share: int | None = None) -> np.ndarray:
    """(steps, N) exponents e of the grids ``2^e``: the largest with ``n 2^e / b_j(k) <= fraction eps_j / share``.

    ``share`` (default ``steps``) is the number of steps the charge is shared over.
    """
    share = steps if share is None else share
    out = np.empty((steps, schedule.N), dtype=np.int64)
    for k in range(steps):
        if k < schedule.start:  # a noiseless step broadcasts its (data-independent) estimate as it is: no grid, no charge
            out[k] = np.iinfo(np.int64).max
            continue
        target = fraction * schedule.epsilon_i * schedule.scales(k) / (schedule.n * share)
        for j, t in enumerate(target):
            # frexp: t = m 2^e with m in [0.5, 1), so 2^(e - 1) <= t exactly
            out[k, j] = math.frexp(float(t))[1] - 1 if t > 0 else np.iinfo(np.int64).min
    return out


def shared_grids(schedule: Schedule, steps: int, fraction: float, bound: float) -> tuple[np.ndarray, int]:
    """The grids' exponents and the horizon H when the charge is shared over the H steps broadcast.

    Sharing over fewer steps coarsens every grid, which moves the horizon later, so the
    largest H whose grids reach step H is the fixed point (found by bisection; H = 0 when no
    step is representable).
    """
    def horizon(share: int) -> int:
        return secure_horizon(grid_exponents(schedule, steps, fraction, share), bound)

    lo, hi = 0, steps  # horizon(share) >= share holds at lo (trivially) and is tested at hi
    if horizon(steps) >= steps:
        lo = steps
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if horizon(mid) >= mid else (lo, mid)
    share = max(lo, 1)
    exponents = grid_exponents(schedule, steps, fraction, share)
    return exponents, min(secure_horizon(exponents, bound), share) if lo else 0


def secure_horizon(exponents: np.ndarray, bound: float) -> int:
    """The first step at which some agent's grid is finer than the float spacing of values up to ``2 bound``."""
    top = math.frexp(2.0 * bound)[1]  # 2 bound < 2^top
    fine = np.any(exponents < top - _MANTISSA, axis=1)
    return int(np.argmax(fine)) if np.any(fine) else exponents.shape[0]


@dataclass(frozen=True)
class SecureNoise:
    """OpenDP's Laplace sampler from operating-system entropy, on a grid that costs at most ``fraction`` of epsilon_i.

    Parameters
    ----------
    steps : the run's number of steps (the grid shares the charge out over them).
    fraction : the most the grid may add to each epsilon_i, relative (default 0.1%).
    bound : a public bound on the estimates' entries; each estimate is clipped to
        ``[-bound, bound]`` before the mechanism (1-Lipschitz, so no sensitivity grows) and
        the horizon is where the grid becomes finer than floats near ``2 bound`` resolve.
    """

    steps: int
    fraction: float = 1e-3
    bound: float = 2.0**20

    def __post_init__(self):
        require_module("opendp", "fleet", "noise", "secure noise")
        if not (0 < self.fraction < 1):
            raise DpdesignInputError(explain("fraction", "a number in (0, 1)", repr(self.fraction), "Pass e.g. fraction=1e-3."))
        if not (0 < self.bound < 2.0**1000):
            raise DpdesignInputError(explain("bound", "a finite number > 0", repr(self.bound), "Pass e.g. bound=2**20."))

    def for_agent(self, schedule: Schedule) -> _SecureSampler:
        """The sampler of one agent: its grids, the fleet's horizon and its charge."""
        if not np.all(np.isfinite(schedule.epsilon_i)) or np.any(schedule.epsilon_i <= 0):
            raise DpdesignInputError(explain("design", "a design with finite, positive epsilon_i (secure noise prices its grid from them)",
                                             f"epsilon_i = {schedule.epsilon_i}", "Design for a finite budget, e.g. design_gains(..., eps_star=5)."))
        exponents, horizon = shared_grids(schedule, self.steps, self.fraction, self.bound)
        if horizon == 0:
            raise DpdesignInputError(explain("bound", "a bound whose floats resolve the first step's grid",
                                             f"bound = {self.bound:g}, no step representable",
                                             "Pass a smaller bound or a larger fraction."))
        return _SecureSampler(schedule, exponents[:, schedule.i], horizon, self.bound)


class _SecureSampler:
    certified = True

    def __init__(self, schedule: Schedule, exponents: np.ndarray, horizon: int, bound: float):
        self._schedule, self._exponents, self.horizon, self._bound = schedule, exponents, horizon, bound
        noisy = np.arange(schedule.start, horizon)
        b = np.array([schedule.scales(k)[schedule.i] for k in noisy])
        self.charge = float(np.sum(schedule.n * np.exp2(exponents[noisy].astype(float)) / b)) if noisy.size else 0.0

    def theta(self, k: int, xhat: np.ndarray) -> np.ndarray:
        if k < self._schedule.start:  # no noise where no neighbouring pair moves the broadcast (xhat_i(0) is data-independent)
            return np.array(xhat, dtype=float)
        import opendp.prelude as odp

        odp.enable_features("contrib")
        n = self._schedule.n
        space = odp.vector_domain(odp.atom_domain(T=float, nan=False), size=n), odp.l1_distance(T=float)
        mechanism = odp.m.make_laplace(*space, scale=float(self._schedule.scales(k)[self._schedule.i]), k=int(self._exponents[k]))
        clipped = np.clip(np.asarray(xhat, float), -self._bound, self._bound)
        return np.array(mechanism([float(v) for v in clipped]), dtype=float)
