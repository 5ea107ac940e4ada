"""Streaming simulation: checks at the door, memory independent of the horizon, chunk and executor invariance."""

import tracemalloc
from dataclasses import replace
from concurrent.futures import ThreadPoolExecutor

import networkx as nx
import numpy as np
import pytest
from scipy import stats

import dpdesign as dp
from dpdesign.analysis.simulation import memory_needed, simulate
from dpdesign.examples import example1, example2


@pytest.fixture(scope="module")
def design():
    ex = example1()
    return dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha)


@pytest.fixture(scope="module")
def reduced():
    ex = example2()
    return dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha, observer="reduced", T=ex.T)


@pytest.fixture(scope="module")
def sparse_design():
    ex = example1()  # lambda_2 of a random 6-regular graph (~1.5) is above the 1.11 the paper's K needs
    return dp.analyze(ex.A, ex.B, ex.C, nx.random_regular_graph(6, 1000, seed=2), K=ex.K, L=ex.L, g=0.92, c=1.2, m=ex.m, alpha=ex.alpha)


@pytest.mark.parametrize("kwargs, argument", [
    ({"steps": -1}, "steps"), ({"steps": 0}, "steps"), ({"steps": 2.5}, "steps"), ({"steps": True}, "steps"),
    ({"trials": 0}, "trials"), ({"rng": "garbage"}, "rng"), ({"rng": -3}, "rng"), ({"record": "bogus"}, "record"),
    ({"x0": np.zeros((3, 2))}, "x0"), ({"x0": np.full((10, 2), np.nan)}, "x0"), ({"x0": "abc"}, "x0"),
    ({"outputs": np.zeros((4, 10, 1))}, "outputs"), ({"outputs": np.full((11, 10, 1), np.inf)}, "outputs"),
    ({"max_memory": -1}, "max_memory"), ({"max_memory": 100.0}, "max_memory"), ({"chunks": 0}, "chunks"),
    ({"agents": [10]}, "agents"), ({"agents": [0.5]}, "agents"), ({"output_offset": 5}, "output_offset"),
    ({"executor": "pool"}, "executor"),
])
def test_bad_arguments_are_named(design, kwargs, argument):
    with pytest.raises(dp.DpdesignInputError, match=argument) as info:
        simulate(design, **{"steps": 10, "trials": 3, **kwargs})
    assert "expected" in str(info.value) and "found" in str(info.value)


def test_design_type_is_checked():
    for bad in ({}, None, "design"):
        with pytest.raises(dp.DpdesignInputError, match="design: expected a Design"):
            simulate(bad, steps=3, trials=2)


@pytest.mark.parametrize("record", ["all", "stats"])
def test_a_horizon_that_cannot_fit_is_refused_with_its_size(design, record):
    with pytest.raises(dp.DpdesignInputError, match="GiB needed"):
        simulate(design, steps=10**9, trials=100, record=record)


@pytest.mark.parametrize("record", ["all", "stats"])
def test_memory_estimate_matches_the_arrays_a_run_keeps(design, record):
    N, n, trials, steps = design.network.N, design.system.n, 300, 30
    kept = memory_needed(N, n, trials, steps, record=record)[1]
    sim = simulate(design, steps=steps, trials=trials, rng=0, record=record)
    arrays = [sim.consensus_trials, sim.observer_trials] + ([sim.x, sim.xhat, sim.theta] if record == "all" else [])
    held = sum(a.nbytes for a in arrays)
    # x and xhat hold steps + 1 states, theta only steps broadcasts: the estimate counts steps + 1 for all three
    assert held <= kept <= held + 8 * N * trials * n


@pytest.mark.parametrize("which", ["design", "sparse_design"])
def test_working_set_estimate_bounds_the_traced_peak(request, which):
    d = request.getfixturevalue(which)
    N, n = d.network.N, d.system.n
    trials, steps = (3000, 30) if N < 100 else (30, 10)
    per_trial, kept = memory_needed(N, n, trials, steps)
    simulate(d, steps=2, trials=2, rng=0, record="stats")  # first-call allocations out of the measurement
    tracemalloc.start()
    simulate(d, steps=steps, trials=trials, rng=0, record="stats", chunks=1)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    # one chunk of all the trials: its working set plus the statistics, and not so generous that runs are split needlessly
    assert 0.4 * per_trial * trials <= peak <= per_trial * trials + kept, (peak, per_trial * trials, kept)


def test_stats_memory_does_not_grow_with_steps(sparse_design):
    peaks = []
    for steps in (100, 1000):
        tracemalloc.start()
        simulate(sparse_design, steps=steps, trials=2, rng=0, record="stats")
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
    # all noise up front would be (1000, 1000, 2, 2) floats = 32 MB at 1000 steps
    assert peaks[1] < 1.2 * peaks[0], peaks
    assert peaks[1] < 5e6


@pytest.mark.parametrize("record", ["all", "stats"])
@pytest.mark.parametrize("which", ["design", "reduced", "sparse_design"])
def test_chunks_and_executors_give_identical_results(request, which, record):
    d = request.getfixturevalue(which)
    ref = simulate(d, steps=20, trials=23, rng=4, record=record)
    runs = [simulate(d, steps=20, trials=23, rng=4, record=record, chunks=c) for c in (2, 7, 23)]
    with ThreadPoolExecutor(2) as pool:
        runs.append(simulate(d, steps=20, trials=23, rng=4, record=record, executor=pool))
    per_trial = memory_needed(d.network.N, d.system.n, 23, 20)[0]
    runs.append(simulate(d, steps=20, trials=23, rng=4, record=record, max_memory=5 * per_trial))
    assert runs[-1].chunks == 5
    for run in runs:
        for field in ("consensus_trials", "observer_trials", "consensus_ms", "observer_ms", "consensus_final", "x", "xhat", "theta"):
            a, b = getattr(ref, field), getattr(run, field)
            assert (a is None and b is None) or np.array_equal(a, b), field


def test_same_seed_same_run_other_seed_other_run(design):
    a, b, c = (simulate(design, steps=10, trials=5, rng=r, record="stats") for r in (1, 1, 2))
    assert np.array_equal(a.consensus_trials, b.consensus_trials)
    assert not np.array_equal(a.consensus_trials, c.consensus_trials)


def test_broadcast_noise_is_laplace_with_the_schedule(design):
    # theta - xhat of agent i at step k must be Laplace(0, c_i g_i^k) (eq. (3)), whatever the layout; the default
    # schedule (full order) sends xhat_i(0) as it is, the paper's adds Laplace(0, c_i) at k = 0 too
    sim = simulate(design, steps=4, trials=3000, rng=9)
    paper = simulate(replace(design, schedule="paper"), steps=4, trials=3000, rng=9)
    assert design.schedule == "private_start" and np.all(sim.theta[0] == sim.xhat[0])
    for run, k, i in ((paper, 0, 0), (sim, 3, 7), (paper, 3, 7)):
        sample = (run.theta[k, i] - run.xhat[k, i]).ravel()
        scale = design.c[i] * design.g[i] ** k
        assert stats.kstest(sample, stats.laplace(scale=scale).cdf).pvalue > 1e-3
    other = (sim.theta[2, 1] - sim.xhat[2, 1]).ravel() / (design.c[1] * design.g[1] ** 2)
    assert abs(np.corrcoef(other, (sim.theta[2, 0] - sim.xhat[2, 0]).ravel())[0, 1]) < 0.1  # independent agents


def test_recording_a_few_agents_matches_the_full_record(design):
    full = simulate(design, steps=6, trials=4, rng=3)
    few = simulate(design, steps=6, trials=4, rng=3, agents=[2, 5])
    assert np.array_equal(few.theta, full.theta[:, [2, 5]]) and np.array_equal(few.x, full.x[:, [2, 5]])
    assert np.array_equal(few.consensus_trials, full.consensus_trials)


def test_progress_bar_changes_nothing(design):
    a = simulate(design, steps=5, trials=3, rng=2, record="stats", progress=True, chunks=2)
    b = simulate(design, steps=5, trials=3, rng=2, record="stats")
    assert np.array_equal(a.consensus_trials, b.consensus_trials)
