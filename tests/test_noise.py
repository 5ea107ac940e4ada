"""The simulator's Laplace sampler: its distribution and its chunk-independent streams."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy import stats

from dpdesign.analysis.simulation.noise import (
    NoiseStream,
    block_trials,
    laplace_from_streams,
)


def test_sampler_is_standard_laplace_on_a_million_variates():
    x = laplace_from_streams(12345, 10**6)
    assert stats.kstest(x, stats.laplace.cdf).pvalue > 1e-3
    # the magnitude is Exp(1) and independent of the sign: both halves have the same law
    pos, neg = x[x > 0], -x[x < 0]
    assert stats.ks_2samp(pos, neg).pvalue > 1e-3
    assert abs(pos.size / x.size - 0.5) < 4 * 0.5 / np.sqrt(x.size)


def test_stream_variates_are_laplace_and_independent_across_agents_and_steps():
    # 10^6 variates drawn through the stream (several blocks of trials), in the simulator's layout
    s = NoiseStream(7, 50, 2, 5000, 0, 5000)
    a, b = s.next(), s.next()
    assert stats.kstest(a.ravel(), stats.laplace.cdf).pvalue > 1e-3
    assert abs(np.corrcoef(a[0].ravel(), a[1].ravel())[0, 1]) < 5 / np.sqrt(a[0].size)
    assert abs(np.corrcoef(a.ravel(), b.ravel())[0, 1]) < 5 / np.sqrt(a.size)


@pytest.mark.parametrize("N, n, trials", [(3, 2, 5000), (700, 3, 40), (5000, 1, 7)])
def test_a_chunk_draws_exactly_its_trials_of_the_whole_run(N, n, trials):
    b = block_trials(N, n, trials)
    whole = NoiseStream(3, N, n, trials, 0, trials)
    ref = [whole.next() for _ in range(3)]
    # edges on, just before and just after block boundaries, and single-trial chunks
    cuts = sorted({0, trials, 1, b, b - 1, b + 1, trials - 1, trials // 2} & set(range(trials + 1)))
    for t0, t1 in itertools.pairwise(cuts):
        part = NoiseStream(3, N, n, trials, t0, t1)
        for k in range(3):
            assert np.array_equal(part.next(), ref[k][:, t0:t1]), (t0, t1, k)


def test_other_entropy_other_noise():
    a = NoiseStream(1, 4, 2, 10, 0, 10).next()
    b = NoiseStream(2, 4, 2, 10, 0, 10).next()
    assert not np.array_equal(a, b)


@pytest.mark.parametrize("N, n, trials", [(2000, 2, 50), (700, 3, 40), (16, 1, 300)])
def test_joined_sign_words_are_the_per_block_sign_bytes(N, n, trials):
    # whole blocks of a multiple of 8 variates take their sign bytes in one copy: the same variates
    joined, per_block = NoiseStream(5, N, n, trials, 0, trials), NoiseStream(5, N, n, trials, 0, trials)
    assert joined._joined
    per_block._joined = False
    for _ in range(3):
        assert np.array_equal(joined.next(), per_block.next())


# --------------------------------------------------------------------------- Gaussian noise


def test_gaussian_sampler_is_standard_normal_on_a_million_variates():
    from dpdesign.analysis.simulation.gaussian_noise import normal_from_streams

    x = normal_from_streams(12345, 10**6)
    assert stats.kstest(x, stats.norm.cdf).pvalue > 1e-3
    assert abs(np.mean(x)) < 5 / np.sqrt(x.size) and abs(np.var(x) - 1.0) < 5 * np.sqrt(2.0 / x.size)


def test_gaussian_stream_variates_are_normal_and_independent_across_agents_and_steps():
    from dpdesign.analysis.simulation.gaussian_noise import GaussianNoiseStream

    s = GaussianNoiseStream(7, 50, 2, 5000, 0, 5000)
    a, b = s.next(), s.next()
    assert stats.kstest(a.ravel(), stats.norm.cdf).pvalue > 1e-3
    assert abs(np.corrcoef(a[0].ravel(), a[1].ravel())[0, 1]) < 5 / np.sqrt(a[0].size)
    assert abs(np.corrcoef(a.ravel(), b.ravel())[0, 1]) < 5 / np.sqrt(a.size)


@pytest.mark.parametrize("N, n, trials", [(3, 2, 5000), (700, 3, 40), (5000, 1, 7)])
def test_a_gaussian_chunk_draws_exactly_its_trials_of_the_whole_run(N, n, trials):
    from dpdesign.analysis.simulation.gaussian_noise import GaussianNoiseStream

    b = block_trials(N, n, trials)
    whole = GaussianNoiseStream(3, N, n, trials, 0, trials)
    ref = [whole.next() for _ in range(3)]
    cuts = sorted({0, trials, 1, b, b - 1, b + 1, trials - 1, trials // 2} & set(range(trials + 1)))
    for t0, t1 in itertools.pairwise(cuts):
        part = GaussianNoiseStream(3, N, n, trials, t0, t1)
        for k in range(3):
            assert np.array_equal(part.next(), ref[k][:, t0:t1]), (t0, t1, k)


def test_gaussian_streams_are_the_laplace_block_streams():
    # block j of both mechanisms is the same PCG64 stream: its first normals are standard_normal of that seed
    from dpdesign.analysis.simulation.gaussian_noise import GaussianNoiseStream
    from dpdesign.analysis.simulation.noise import block_stream

    N, n, trials = 700, 3, 40
    b = block_trials(N, n, trials)
    first = GaussianNoiseStream(11, N, n, trials, 0, trials).next_trials()
    for j in range(-(-trials // b)):
        width = min(b, trials - j * b)
        expect = block_stream(11, j).standard_normal((width, N, n))
        assert np.array_equal(first[j * b : j * b + width], expect)


def test_gaussian_steps_drawn_ahead_are_the_steps_drawn_in_place():
    from dpdesign.analysis.simulation.gaussian_noise import GaussianNoiseStream

    ahead, in_place = GaussianNoiseStream(9, 2000, 2, 50, 0, 50), GaussianNoiseStream(9, 2000, 2, 50, 0, 50)
    assert ahead._ahead
    in_place._ahead = False
    for _ in range(4):
        assert np.array_equal(ahead.next(), in_place.next())
