"""The simulator's Laplace noise: one PCG64 stream per block of trials, each at its own seed.

Sampler.  A standard Laplace variate is ``s * E`` with ``E`` a standard exponential and
``s`` an independent fair sign: ``|X|`` of a Laplace(0, 1) variable is Exp(1) and its sign
is independent of it and fair.  ``E`` comes from numpy's ziggurat
(``Generator.standard_exponential``, an exact method: its rejections and tail make the
output exactly exponential up to the rounding of doubles) and ``s`` from the top bit of
one raw random byte, applied by ``copysign``.  Per variate this is about 1.5 to 3.5 times
faster than ``Generator.laplace`` (one logarithm per variate), see
``benchmarks/bench_noise.py``.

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

from dataclasses import dataclass

import numpy as np

__all__ = ["Block", "BlockLayout", "NoiseStream", "block_stream", "block_trials", "laplace_from_streams"]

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
    """The blocks that cover trials [t0, t1) of a run (shared by the Laplace and the Gaussian streams)."""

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


def _draw(gen: np.random.Generator, out: np.ndarray, signs: np.ndarray) -> None:
    """One step of one block: exponentials into ``out``, their sign bytes into ``signs``."""
    gen.standard_exponential(out=out)
    raw = gen.bit_generator.random_raw(-(-signs.size // 8))
    signs[...] = raw.view(np.int8)[: signs.size].reshape(signs.shape)


class NoiseStream:
    """The standard Laplace variates of trials [t0, t1) of a run, one step at a time."""

    def __init__(self, entropy: int, N: int, n: int, trials: int, t0: int, t1: int):
        self._shape = (t1 - t0, N, n)
        # per block: its stream, its width, its trials [a, c) within the block, and where they land
        self._blocks = [(blk.gen, blk.width, blk.lo, blk.hi, blk.out_lo, blk.out_hi)
                        for blk in BlockLayout(entropy, N, n, trials, t0, t1).blocks]
        # a block cut by the chunk's edge is drawn whole into scratch (its stream must stay in step)
        self._scratch = {blk[1]: (np.empty((blk[1], N, n)), np.empty((blk[1], N, n), np.int8))
                         for blk in self._blocks if blk[3] - blk[2] < blk[1]}
        # whole blocks of a multiple of 8 variates: their raw sign words are the sign bytes, joined in one copy
        self._joined = not self._scratch and all(width * N * n % 8 == 0 for _, width, *_ in self._blocks)

    def next_parts(self, out: np.ndarray, signs: np.ndarray) -> None:
        """The next step's variates as magnitudes into ``out`` and sign bytes into ``signs`` ((t1 - t0, N, n), C order).

        ``copysign(out, signs)`` is :meth:`next_trials`; a caller that needs some
        coordinates only signs those.
        """
        if self._joined:
            words = []
            for gen, width, _, _, oa, oc in self._blocks:
                gen.standard_exponential(out=out[oa:oc])
                words.append(gen.bit_generator.random_raw(width * out[0].size // 8))
            np.concatenate(words, out=signs.reshape(-1).view(np.uint64))
            return
        for gen, width, a, c, oa, oc in self._blocks:
            if c - a == width:  # a whole block: drawn in place (trial-major slices are contiguous)
                _draw(gen, out[oa:oc], signs[oa:oc])
            else:
                buf, sbuf = self._scratch[width]
                _draw(gen, buf, sbuf)
                out[oa:oc], signs[oa:oc] = buf[a:c], sbuf[a:c]

    def next_trials(self, out: np.ndarray | None = None) -> np.ndarray:
        """Standard Laplace variates of the next step, laid out (t1 - t0, N, n) (C order): as drawn, untransposed.

        ``out``: an optional C-ordered float array of that shape to draw into (and return).
        """
        out = np.empty(self._shape) if out is None else out
        signs = np.empty(self._shape, np.int8)
        self.next_parts(out, signs)
        # the sign of a uniformly random byte is a fair coin, independent of the exponential
        return np.copysign(out, signs, out=out)

    def next(self) -> np.ndarray:
        """Standard Laplace variates of the next step, laid out (N, t1 - t0, n) (C order)."""
        Tc, N, n = self._shape
        out = self.next_trials()
        # Transposing (trials, agents) with each agent's n coordinates as one opaque item is
        # an order of magnitude faster than numpy's strided float transpose for small n.
        items = out.view(np.dtype((np.void, 8 * n))).reshape(Tc, N)
        return np.ascontiguousarray(items.T).view(np.float64).reshape(N, Tc, n)


def laplace_from_streams(entropy: int, size: int) -> np.ndarray:
    """``size`` standard Laplace variates of one block stream (``entropy``, block 0): the sampler alone."""
    out = np.empty(size)
    signs = np.empty(size, np.int8)
    _draw(block_stream(entropy, 0), out, signs)
    return np.copysign(out, signs, out=out)
