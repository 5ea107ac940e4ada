"""The simulator's Gaussian noise, for designs with ``noise="gaussian"``: the block streams of the Laplace noise.

Sampler.  A standard normal variate comes from numpy's ziggurat
(``Generator.standard_normal``, an exact method: its rejections and tails make the output
exactly normal up to the rounding of doubles), drawn straight into the simulator's buffer.
It replaced one uniform double through the inverse CDF (``ndtri``), about three times
slower per variate; for the same ``rng`` the noise, hence every trajectory of a Gaussian
design, differs from before.

Streams.  Exactly the layout of :mod:`dpdesign.analysis.simulation.noise`: the trials of a
run are cut into blocks of :func:`~dpdesign.analysis.simulation.noise.block_trials`
trials, block ``j`` draws from its own PCG64 stream ``SeedSequence(entropy,
spawn_key=(j,))``, step after step, the ``N * b * n`` normals of that step laid out
(trial, agent, coordinate).  A chunk opens only the blocks that cover its trials and
draws a block cut by its edge whole, so the result is bit-identical whatever the chunking
and the executor (for a given numpy version; numpy does not promise the ziggurat's
stream across versions).

References
----------
Zong et al., eq. (3) (the noise ``eta_i(k)``, here normal of standard deviation ``c_i g_i^k``).
"""

from __future__ import annotations

import threading

import numpy as np

from dpdesign.analysis.simulation.noise import BlockLayout, block_stream

__all__ = ["GaussianNoiseStream", "normal_from_streams"]

#: Steps of at least this many variates are drawn one step ahead in a helper thread (below, a thread costs more than it saves).
_AHEAD_VARIATES = 1 << 16


class GaussianNoiseStream:
    """The standard normal variates of trials [t0, t1) of a run, one step at a time (the blocks of ``NoiseStream``).

    Steps of at least ``_AHEAD_VARIATES`` variates are drawn one step ahead by a helper thread
    (the ziggurat releases the GIL), while the simulator works on the current one: the same
    draws in the same order, so the same variates, only sooner.
    """

    def __init__(self, entropy: int, N: int, n: int, trials: int, t0: int, t1: int):
        self._layout = BlockLayout(entropy, N, n, trials, t0, t1)
        self._shape = (t1 - t0, N, n)
        self._scratch = {width: np.empty((width, N, n)) for width in self._layout.cut_widths()}
        self._ahead = (t1 - t0) * N * n >= _AHEAD_VARIATES
        self._buffer = np.empty(self._shape) if self._ahead else None
        self._worker: threading.Thread | None = None

    def next_trials(self, out: np.ndarray | None = None) -> np.ndarray:
        """Standard normal variates of the next step, laid out (t1 - t0, N, n) (C order): as drawn, untransposed.

        ``out``: an optional C-ordered float array of that shape to draw into (and return).
        """
        out = np.empty(self._shape) if out is None else out
        if not self._ahead:
            return self._fill(out)
        if self._worker is None:
            self._fill(self._buffer)
        else:
            self._worker.join()
        np.copyto(out, self._buffer)
        # the next step's draws continue every block's stream where this step's stopped
        self._worker = threading.Thread(target=self._fill, args=(self._buffer,), daemon=True)
        self._worker.start()
        return out

    def _fill(self, out: np.ndarray) -> np.ndarray:
        """Draw one step of every block into ``out`` (trials of the chunk only)."""
        for block in self._layout.blocks:
            if block.whole:  # trial-major slices of a whole block are contiguous: drawn in place
                block.gen.standard_normal(out=out[block.out_lo : block.out_hi])
            else:  # cut by the chunk's edge: drawn whole, so the block's stream stays in step
                buf = self._scratch[block.width]
                block.gen.standard_normal(out=buf)
                out[block.out_lo : block.out_hi] = buf[block.lo : block.hi]
        return out

    def next(self) -> np.ndarray:
        """Standard normal variates of the next step, laid out (N, t1 - t0, n) (C order)."""
        return np.ascontiguousarray(self.next_trials().transpose(1, 0, 2))


def normal_from_streams(entropy: int, size: int) -> np.ndarray:
    """``size`` standard normal variates of one block stream (``entropy``, block 0): the sampler alone."""
    return block_stream(entropy, 0).standard_normal(size)
