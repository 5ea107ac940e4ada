"""The simulator's Laplace noise: one PCG64 stream, each variate at a fixed position.

All Laplace variates of a run come from one PCG64 stream seeded from ``rng``; the variate
of (step k, trial t, agent i, coordinate d) sits at position
``((k * trials + t) * N + i) * n + d`` of that stream.  A chunk of trials jumps to its
positions (``PCG64.advance``), so the result is bit-identical whatever the chunking and
the executor.  Each variate uses exactly one uniform double (a symmetric inverse-CDF
transform, never rejected), which is what makes the positions exact.  This layout
replaced one stream per agent (drawn all at once, (steps, N, trials, n) in memory):
for the same ``rng`` the noise, hence every trajectory, differs from dpdesign 0.1.0's.

References
----------
Zong et al., eq. (3) (the Laplace noise ``eta_i(k)`` of scale ``c_i g_i^k``).
"""

from __future__ import annotations

import numpy as np

__all__ = ["NoiseStream", "laplace_in_place"]

# 0.5 - 2^-54: shifts the uniforms j 2^-53 onto the symmetric grid (j + 1/2) 2^-53 - 1/2.
_HALF_MINUS = 0.5 - 2.0**-54


def laplace_in_place(u: np.ndarray) -> np.ndarray:
    """Standard Laplace variates from uniforms ``u = j 2^-53`` (one each, never rejected).

    ``w = u - 1/2 + 2^-54`` takes the values ``(j + 1/2) 2^-53 - 1/2``, symmetric about 0 and
    never 0 or +-1/2, so ``sign(w) * -log(1 - 2|w|)`` is finite; every step is exact
    except the logarithm.
    """
    u -= _HALF_MINUS
    mag = np.abs(u)
    mag *= -2.0
    np.log1p(mag, out=mag)
    return np.copysign(mag, u, out=mag)


class NoiseStream:
    """The Laplace variates of trials [t0, t1) of a run, one step at a time."""

    def __init__(self, entropy: int, N: int, n: int, trials: int, t0: int, t1: int):
        self._bits = np.random.PCG64(np.random.SeedSequence(entropy))
        self._gen = np.random.Generator(self._bits)
        self._shape = (t1 - t0, N, n)
        self._skip = (trials - (t1 - t0)) * N * n
        if t0:
            self._bits.advance(t0 * N * n)

    def next(self) -> np.ndarray:
        """Standard Laplace variates of the next step, laid out (N, t1 - t0, n) (C order)."""
        Tc, N, n = self._shape
        drawn = laplace_in_place(self._gen.random(self._shape))
        if self._skip:
            self._bits.advance(self._skip)
        # Transposing (trials, agents) with each agent's n coordinates as one opaque item is
        # an order of magnitude faster than numpy's strided float transpose for small n.
        items = drawn.view(np.dtype((np.void, 8 * n))).reshape(Tc, N)
        return np.ascontiguousarray(items.T).view(np.float64).reshape(N, Tc, n)
