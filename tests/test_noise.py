"""The simulator's samplers (asked of the design's mechanism): their distributions and their chunk-independent streams."""

from __future__ import annotations

import itertools
import pickle

import numpy as np
import pytest
from scipy import stats

import dpdesign as dp
from dpdesign.analysis.simulation import simulate
from dpdesign.analysis.simulation import api
from dpdesign.analysis.simulation.chunk import run_chunk
from dpdesign.analysis.simulation.noise import NoiseStream, PrefetchedStream, block_stream, block_trials, variates_from_streams
from dpdesign.analysis.simulation.streams import open_noise_stream
from dpdesign.core.errors import DpdesignInputError
from dpdesign.examples import example1
from dpdesign.privacy.mechanism import LAPLACE, Gaussian

GAUSSIAN = Gaussian(1e-6)
LAWS = {"laplace": (LAPLACE, stats.laplace.cdf), "gaussian": (GAUSSIAN, stats.norm.cdf)}


def test_laplace_sampler_is_standard_laplace_on_a_million_variates():
    x = variates_from_streams(LAPLACE, 12345, 10**6)
    assert stats.kstest(x, stats.laplace.cdf).pvalue > 1e-3
    # the magnitude is Exp(1) and independent of the sign: both halves have the same law
    pos, neg = x[x > 0], -x[x < 0]
    assert stats.ks_2samp(pos, neg).pvalue > 1e-3
    assert abs(pos.size / x.size - 0.5) < 4 * 0.5 / np.sqrt(x.size)


def test_gaussian_sampler_is_standard_normal_on_a_million_variates():
    x = variates_from_streams(GAUSSIAN, 12345, 10**6)
    assert stats.kstest(x, stats.norm.cdf).pvalue > 1e-3
    assert abs(np.mean(x)) < 5 / np.sqrt(x.size) and abs(np.var(x) - 1.0) < 5 * np.sqrt(2.0 / x.size)


@pytest.mark.parametrize("law", sorted(LAWS))
def test_stream_variates_follow_the_law_and_are_independent_across_agents_and_steps(law):
    # 10^6 variates drawn through the stream (several blocks of trials), in the simulator's layout
    mechanism, cdf = LAWS[law]
    s = NoiseStream(mechanism.standard_sample, 7, 50, 2, 5000, 0, 5000)
    a, b = s.next(), s.next()
    assert stats.kstest(a.ravel(), cdf).pvalue > 1e-3
    assert abs(np.corrcoef(a[0].ravel(), a[1].ravel())[0, 1]) < 5 / np.sqrt(a[0].size)
    assert abs(np.corrcoef(a.ravel(), b.ravel())[0, 1]) < 5 / np.sqrt(a.size)


@pytest.mark.parametrize("law", sorted(LAWS))
@pytest.mark.parametrize("N, n, trials", [(3, 2, 5000), (700, 3, 40), (5000, 1, 7)])
def test_a_chunk_draws_exactly_its_trials_of_the_whole_run(law, N, n, trials):
    mechanism = LAWS[law][0]
    b = block_trials(N, n, trials)
    whole = NoiseStream(mechanism.standard_sample, 3, N, n, trials, 0, trials)
    ref = [whole.next() for _ in range(3)]
    # edges on, just before and just after block boundaries, and single-trial chunks
    cuts = sorted({0, trials, 1, b, b - 1, b + 1, trials - 1, trials // 2} & set(range(trials + 1)))
    for t0, t1 in itertools.pairwise(cuts):
        part = NoiseStream(mechanism.standard_sample, 3, N, n, trials, t0, t1)
        for k in range(3):
            assert np.array_equal(part.next(), ref[k][:, t0:t1]), (t0, t1, k)


@pytest.mark.parametrize("law", sorted(LAWS))
def test_a_step_drawn_by_two_threads_is_the_stream_drawn_in_line(law):
    # chunk [150, 1290) of 1400 trials: 1 cut block at each edge, whole ones between (N = 20, n = 2: 103 trials a block)
    import threading
    import time

    mechanism = LAWS[law][0]
    drawers: set[int] = set()

    def slow(gen: np.random.Generator, out: np.ndarray) -> None:
        drawers.add(threading.get_ident())
        time.sleep(2e-4)  # long enough that the caller reaches the step while the worker is still inside it
        mechanism.standard_sample(gen, out)

    args = (9, 20, 2, 1400, 150, 1290)
    plain = NoiseStream(mechanism.standard_sample, *args)
    shared = PrefetchedStream(NoiseStream(slow, *args), (1140, 20, 2), 4)
    try:
        for _ in range(4):
            assert np.array_equal(shared.next_trials(), plain.next_trials())
    finally:
        shared.close()
    assert len(drawers) == 2  # the caller drew some blocks itself, beside the worker


def test_other_entropy_other_noise():
    a = NoiseStream(LAPLACE.standard_sample, 1, 4, 2, 10, 0, 10).next()
    b = NoiseStream(LAPLACE.standard_sample, 2, 4, 2, 10, 0, 10).next()
    assert not np.array_equal(a, b)


def _first_step_of_block(law: str, gen: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    """Block j's first step from its PCG64 stream, written from the layout: normals; or exponentials, then one sign byte each."""
    if law == "gaussian":
        return gen.standard_normal(shape)
    magnitude = gen.standard_exponential(shape)
    size = magnitude.size
    sign_bytes = np.frombuffer(gen.bit_generator.random_raw(-(-size // 8)).tobytes(), np.int8)[:size]
    return np.where(sign_bytes.reshape(shape) < 0, -magnitude, magnitude)


@pytest.mark.parametrize("law", sorted(LAWS))
def test_block_j_is_its_own_pcg64_stream_in_the_stated_layout(law):
    N, n, trials = 700, 3, 40
    b = block_trials(N, n, trials)
    first = NoiseStream(LAWS[law][0].standard_sample, 11, N, n, trials, 0, trials).next_trials()
    for j in range(-(-trials // b)):
        width = min(b, trials - j * b)
        expect = _first_step_of_block(law, block_stream(11, j), (width, N, n))
        assert np.array_equal(first[j * b : j * b + width], expect)


def test_a_mechanism_name_opens_the_stream_of_that_mechanism():
    # the runtime's records carry the name; it must open exactly the design's stream
    for name, mechanism in (("laplace", LAPLACE), ("gaussian", GAUSSIAN)):
        by_name = open_noise_stream(name, 5, 6, 2, 9, 0, 9).next()
        assert np.array_equal(by_name, open_noise_stream(mechanism, 5, 6, 2, 9, 0, 9).next())
    with pytest.raises(DpdesignInputError, match="mechanism"):
        open_noise_stream("cauchy", 5, 6, 2, 9, 0, 9)


@pytest.fixture(scope="module", params=sorted(LAWS))
def noisy_design(request):
    ex = example1()
    kw = {"K": ex.K, "L": ex.L, "g": ex.g, "c": ex.c, "m": ex.m, "alpha": ex.alpha}
    extra = {"noise": "gaussian", "delta": 1e-6} if request.param == "gaussian" else {}
    return dp.analyze(ex.A, ex.B, ex.C, ex.graph, **kw, **extra)


def test_a_chunk_carries_the_design_mechanism_through_pickling(noisy_design, monkeypatch):
    # process and cluster executors send chunks to workers by pickle: the mechanism must survive it
    captured = []
    run_jobs = api._run_jobs

    def keep(jobs, *args):
        captured.extend(jobs)
        return run_jobs(jobs, *args)

    monkeypatch.setattr(api, "_run_jobs", keep)
    simulate(noisy_design, steps=4, trials=3, rng=1, record="stats")
    job = captured[0]
    copy = pickle.loads(pickle.dumps(job))
    assert job.mechanism == copy.mechanism == noisy_design.mechanism
    a, b = run_chunk(job), run_chunk(copy)
    assert np.array_equal(a.cons, b.cons) and np.array_equal(a.obs, b.obs)


def test_chunks_and_executors_draw_the_same_noise_for_either_mechanism(noisy_design):
    # bit-identical whatever the chunking and the executor
    from concurrent.futures import ThreadPoolExecutor

    for record in ("all", "stats"):
        ref = simulate(noisy_design, steps=15, trials=23, rng=4, record=record, chunks=1)
        runs = [simulate(noisy_design, steps=15, trials=23, rng=4, record=record, chunks=c) for c in (2, 7, 23)]
        with ThreadPoolExecutor(2) as pool:
            runs.append(simulate(noisy_design, steps=15, trials=23, rng=4, record=record, executor=pool))
        for run in runs:
            for field in ("consensus_trials", "observer_trials", "x", "xhat", "theta"):
                a, b = getattr(ref, field), getattr(run, field)
                assert (a is None and b is None) or np.array_equal(a, b), (record, field)


def test_the_name_table_holds_each_mechanism_own_sampler():
    # a record's name must open exactly the stream of the mechanism of that name
    from dpdesign.core.sampling import STANDARD_SAMPLERS
    from dpdesign.privacy.mechanism import MECHANISMS

    assert sorted(STANDARD_SAMPLERS) == sorted(MECHANISMS)
    for mechanism in (LAPLACE, GAUSSIAN):
        assert STANDARD_SAMPLERS[mechanism.name] is mechanism.standard_sample


def test_opening_a_stream_by_name_imports_no_privacy_code():
    # an agent program replaying the simulator's noise starts without the privacy layer (scipy)
    import subprocess
    import sys

    code = ("import sys; from dpdesign.analysis.simulation.streams import open_noise_stream; "
            "open_noise_stream('gaussian', 1, 3, 2, 1, 0, 1).next(); "
            "print(sorted(m for m in sys.modules if m.startswith(('dpdesign.privacy', 'scipy'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout
