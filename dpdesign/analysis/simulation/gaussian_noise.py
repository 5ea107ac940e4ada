"""The simulator's Gaussian noise, for designs with ``noise="gaussian"``: the same stream layout as the Laplace noise.

The variate of (step k, trial t, agent i, coordinate d) sits at the same position of one
PCG64 stream as in :mod:`dpdesign.analysis.simulation.noise` and uses exactly one uniform
double, turned into a standard normal variate by the inverse CDF on the symmetric grid
``(j + 1/2) 2^-53`` (never 0 or 1, so every variate is finite): runs are bit-identical
whatever the chunking and the executor, as for Laplace noise.
"""

from __future__ import annotations

import numpy as np
from scipy.special import ndtri

__all__ = ["GaussianNoiseStream", "normal_in_place"]

#: 2^-54: shifts the uniforms j 2^-53 onto the grid (j + 1/2) 2^-53, symmetric about 1/2.
_HALF_STEP = 2.0**-54


def normal_in_place(u: np.ndarray) -> np.ndarray:
    """Standard normal variates from uniforms ``u = j 2^-53`` (one each, never rejected)."""
    u += _HALF_STEP
    return ndtri(u, out=u)


class GaussianNoiseStream:
    """The standard normal variates of trials [t0, t1) of a run, one step at a time (the layout of ``NoiseStream``)."""

    def __init__(self, entropy: int, N: int, n: int, trials: int, t0: int, t1: int):
        self._bits = np.random.PCG64(np.random.SeedSequence(entropy))
        self._gen = np.random.Generator(self._bits)
        self._shape = (t1 - t0, N, n)
        self._skip = (trials - (t1 - t0)) * N * n
        if t0:
            self._bits.advance(t0 * N * n)

    def next_trials(self, out: np.ndarray | None = None) -> np.ndarray:
        """Standard normal variates of the next step, laid out (t1 - t0, N, n) (C order): as drawn, untransposed.

        ``out``: an optional C-ordered float array of that shape to draw into (and return).
        """
        drawn = normal_in_place(self._gen.random(self._shape, out=out))
        if self._skip:
            self._bits.advance(self._skip)
        return drawn

    def next(self) -> np.ndarray:
        """Standard normal variates of the next step, laid out (N, t1 - t0, n) (C order)."""
        return np.ascontiguousarray(self.next_trials().transpose(1, 0, 2))
