"""The simulator's noise: one PCG64 stream per block of trials, each at its own seed, drawn by the design's mechanism.

Samplers.  The design's :class:`~dpdesign.privacy.mechanism.Mechanism` draws its standard
variates (:meth:`~dpdesign.privacy.mechanism.Mechanism.standard_sample`, defined in
:mod:`dpdesign.core.sampling`); this module never asks which mechanism it is.  Laplace: ``s * E`` with ``E`` a standard exponential from
numpy's ziggurat (``Generator.standard_exponential``, an exact method: its rejections and
tail make the output exactly exponential up to the rounding of doubles) and ``s`` the top
bit of one raw random byte (``|X|`` of a Laplace(0, 1) variable is Exp(1), its sign fair and
independent of it); about 1.5 to 3.5 times faster per variate than ``Generator.laplace``
(one logarithm per variate).  Gaussian: ``Generator.standard_normal`` (the ziggurat, again
exact), drawn straight into the stream's buffer; it replaced one uniform double through the
inverse CDF (``ndtri``), about three times slower.  See ``benchmarks/bench_noise.py``.

Streams.  A ziggurat draw consumes a variable number of raw values, so no variate has a
fixed position in one stream any more.  Instead the trials of a run are cut into blocks of
``b`` consecutive trials, ``b`` fixed by the run alone (:func:`block_trials`: about
``2^12`` variates per step, at most ``trials``).  Block ``j`` has its own PCG64 stream,
seeded by ``SeedSequence(entropy, spawn_key=(j,))`` (the ``j``-th child of
``SeedSequence(entropy).spawn``), and yields, step after step, the ``N * b * n``
exponentials of that step laid out (trial, agent, coordinate) and then their
``N * b * n`` sign bytes.  A chunk of trials [t0, t1) opens the blocks that cover it and
keeps its own trials of them (a block cut by a chunk edge is drawn whole by both chunks,
at most two blocks per chunk and step); it never draws a block outside its range, so the result is
bit-identical whatever the chunking and the executor (for a given numpy version; numpy
does not promise the ziggurat's stream across versions).  This layout replaced one
stream with each variate at a fixed position (one uniform double through the inverse
CDF): for the same ``rng`` the noise, hence every trajectory, differs from before.

References
----------
Zong et al., eq. (3) (the Laplace noise ``eta_i(k)`` of scale ``c_i g_i^k``).
"""

from __future__ import annotations

import itertools
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # numpy only at run time: an agent program imports this module without the privacy layer
    from dpdesign.privacy.mechanism import Mechanism

__all__ = ["PREFETCH_VARIATES", "Block", "BlockLayout", "NoiseStream", "PrefetchedStream", "block_stream", "block_trials", "variates_from_streams"]

# Variates per block and step: large enough that the per-call overhead of numpy is a few
# percent of the sampling, small enough that a chunk edge inside a block wastes little.
_BLOCK_VARIATES = 2**12


def block_trials(N: int, n: int, trials: int) -> int:
    """Trials per noise block of a run of ``trials`` trials of N agents with n states."""
    return int(min(trials, max(1, -(-_BLOCK_VARIATES // (N * n)))))


def block_stream(entropy: int, j: int) -> np.random.Generator:
    """The PCG64 generator of block ``j`` of a run: ``SeedSequence(entropy, spawn_key=(j,))``."""
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(entropy, spawn_key=(j,))))


@dataclass
class Block:
    """One noise block a chunk opens: its stream, its width, its trials [lo, hi) in the block, where they land [out_lo, out_hi)."""

    gen: np.random.Generator
    width: int
    lo: int
    hi: int
    out_lo: int
    out_hi: int

    @property
    def whole(self) -> bool:
        """True if the chunk keeps every trial of the block."""
        return self.hi - self.lo == self.width


class BlockLayout:
    """The blocks that cover trials [t0, t1) of a run."""

    def __init__(self, entropy: int, N: int, n: int, trials: int, t0: int, t1: int):
        b = block_trials(N, n, trials)
        self.blocks: list[Block] = []
        for j in range(t0 // b, max(t0, t1 - 1) // b + 1):
            lo, hi = j * b, min((j + 1) * b, trials)
            a, c = max(lo, t0), min(hi, t1)
            self.blocks.append(Block(block_stream(entropy, j), hi - lo, a - lo, c - lo, a - t0, c - t0))

    def cut_widths(self) -> set[int]:
        """Widths of the blocks the chunk's edges cut (each needs a scratch buffer of its width)."""
        return {blk.width for blk in self.blocks if not blk.whole}


class NoiseStream:
    """The standard variates of a mechanism for trials [t0, t1) of a run, one step at a time.

    Parameters
    ----------
    sampler : callable ``(Generator, out) -> None``
        The design's mechanism's ``standard_sample``
        (:meth:`~dpdesign.privacy.mechanism.Mechanism.standard_sample`): it draws each block's step.
    entropy : int
        The run's noise entropy (block j's stream is ``SeedSequence(entropy, spawn_key=(j,))``).
    N, n, trials : int
        Agents, states per agent and trials of the whole run.
    t0, t1 : int
        The trials this stream yields, ``0 <= t0 < t1 <= trials``.

    Examples
    --------
    >>> from dpdesign.privacy.mechanism import Gaussian
    >>> whole = NoiseStream(Gaussian(1e-6).standard_sample, 7, 3, 2, 4, 0, 4).next_trials()
    >>> part = NoiseStream(Gaussian(1e-6).standard_sample, 7, 3, 2, 4, 1, 3).next_trials()
    >>> bool(np.array_equal(part, whole[1:3]))  # a chunk's trials, whatever the chunking
    True
    """

    def __init__(self, sampler: Callable[[np.random.Generator, np.ndarray], None], entropy: int, N: int, n: int,
                 trials: int, t0: int, t1: int):
        self._sample = sampler
        self._blocks = BlockLayout(entropy, N, n, trials, t0, t1).blocks
        self._shape = (t1 - t0, N, n)
        # a block cut by the chunk's edge is drawn whole into scratch (its stream must stay in step);
        # one buffer per cut block, so two threads drawing the two edges never share one
        self._scratch = {j: np.empty((blk.width, N, n)) for j, blk in enumerate(self._blocks) if not blk.whole}

    def draw_blocks(self, out: np.ndarray, claim: Callable[[], int]) -> None:
        """Draw this step's blocks into ``out`` (t1 - t0, N, n), each block whose index ``claim()`` hands out.

        ``claim`` returns the next block index not yet taken (any index past the last one ends the
        call), so two threads sharing one ``claim`` draw each block once.  Each block is its own
        stream, drawn once per step, so which thread draws it changes no variate.
        """
        while (j := claim()) < len(self._blocks):
            blk = self._blocks[j]
            if blk.whole:  # trial-major slices of a whole block are contiguous: drawn in place
                self._sample(blk.gen, out[blk.out_lo : blk.out_hi])
            else:
                buf = self._scratch[j]
                self._sample(blk.gen, buf)
                out[blk.out_lo : blk.out_hi] = buf[blk.lo : blk.hi]

    def next_trials(self, out: np.ndarray | None = None) -> np.ndarray:
        """Standard variates of the next step, laid out (t1 - t0, N, n) (C order): as drawn, untransposed.

        ``out``: an optional C-ordered float array of that shape to draw into (and return).
        """
        out = np.empty(self._shape) if out is None else out
        self.draw_blocks(out, itertools.count().__next__)
        return out

    def next(self) -> np.ndarray:
        """Standard variates of the next step, laid out (N, t1 - t0, n) (C order)."""
        Tc, N, n = self._shape
        drawn = self.next_trials()
        # Transposing (trials, agents) with each agent's n coordinates as one opaque item is
        # an order of magnitude faster than numpy's strided float transpose for small n.
        items = drawn.view(np.dtype((np.void, 8 * n))).reshape(Tc, N)
        return np.ascontiguousarray(items.T).view(np.float64).reshape(N, Tc, n)


#: Variates per step from which the fused loop draws the next step on a second thread.
PREFETCH_VARIATES = 1 << 17


class _Claims:
    """Hands out 0, 1, 2, ... once each to whichever thread asks (a lock: free-threaded Python has no GIL to lean on)."""

    def __init__(self) -> None:
        self._next, self._lock = 0, threading.Lock()

    def __call__(self) -> int:
        with self._lock:
            j, self._next = self._next, self._next + 1
        return j if j % 2 else j


class PrefetchedStream:
    """A :class:`NoiseStream` whose next step is drawn on a worker thread while the caller uses this one.

    numpy's samplers and the simulator's array operations release the GIL, so on two cores the
    draw of step k + 1 overlaps the dynamics of step k.  When the caller asks for step k + 1 before
    the worker has drawn all of it, the caller draws the blocks the worker has not started, beside
    it: the sampler, not the loop, is the longer of the two for Gaussian noise, so both cores
    share it.  Each block is its own stream, drawn once per step and in step order (step k + 2 is
    handed to the worker only once step k + 1 is whole), so the variates (and every result) are
    bit-identical to drawing in line.  Two buffers alternate: the one returned stays untouched
    until the next call.

    Parameters
    ----------
    stream : NoiseStream
        The stream to draw from.
    shape : tuple of int
        ``(t1 - t0, N, n)``, the shape of one step.
    steps : int
        How many steps will be asked for (no draw beyond them).

    Examples
    --------
    >>> from dpdesign.privacy.mechanism import Laplace
    >>> plain = NoiseStream(Laplace().standard_sample, 3, 4, 2, 5, 0, 5)
    >>> ahead = PrefetchedStream(NoiseStream(Laplace().standard_sample, 3, 4, 2, 5, 0, 5), (5, 4, 2), 3)
    >>> all(bool(np.array_equal(plain.next_trials(), ahead.next_trials())) for _ in range(3))
    True
    >>> ahead.close()
    """

    def __init__(self, stream: NoiseStream, shape: tuple[int, int, int], steps: int):
        from concurrent.futures import ThreadPoolExecutor

        self._stream, self._left = stream, int(steps)
        self._buffers = (np.empty(shape), np.empty(shape))
        self._turn = 0
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="dpdesign-noise")
        self._pending = self._submit() if self._left > 0 else None

    def _submit(self):
        self._left -= 1
        buf, claims = self._buffers[self._turn], _Claims()
        return buf, claims, self._pool.submit(self._stream.draw_blocks, buf, claims)

    def next_trials(self, out: np.ndarray | None = None) -> np.ndarray:
        """The next step's variates, (t1 - t0, N, n); copied into ``out`` when one is given."""
        if self._pending is None:
            raise RuntimeError("PrefetchedStream: more steps asked for than it was opened with")
        drawn, claims, worker = self._pending
        self._stream.draw_blocks(drawn, claims)  # the blocks the worker has not reached yet
        worker.result()  # and the one it is drawing
        self._turn ^= 1
        self._pending = self._submit() if self._left > 0 else None
        if out is not None:
            np.copyto(out, drawn)
            return out
        return drawn

    def close(self) -> None:
        """Wait for a draw in flight and stop the worker thread."""
        self._pool.shutdown(wait=True)


def variates_from_streams(mechanism: Mechanism, entropy: int, size: int) -> np.ndarray:
    """``size`` standard variates of ``mechanism`` from one block stream (``entropy``, block 0): the sampler alone.

    Examples
    --------
    >>> from dpdesign.privacy.mechanism import LAPLACE
    >>> x = variates_from_streams(LAPLACE, 1, 10_000)
    >>> x.shape, bool(abs(x.mean()) < 0.1)
    ((10000,), True)
    """
    out = np.empty(size)
    mechanism.standard_sample(block_stream(entropy, 0), out)
    return out
