"""Verdicts that hold at any trial count: the accuracy interval, the rate check's small-sample and Jordan allowances.

The accuracy interval is checked against brute-force sampling of the quadratic forms it is
built for (Laplace variates, the heaviest case of its moment bound); the rate check's
allowance for a defective directed Laplacian against the Jordan structure of closed-form
Laplacians; and the designs of the protocol-shape matrix against their false-alarm rate.
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import dpdesign as dp
from dpdesign.analysis.verification.checks import ACCURACY_FALSE_ALARM, accuracy_interval
from dpdesign.analysis.verification.claims import _jordan_sizes
from dpdesign.analysis.verification.fit import expanded_quantiles


def _laplace_quadratic(rng: np.random.Generator, Phi: np.ndarray, size: tuple[int, ...]) -> np.ndarray:
    """Samples of ``||Phi xi||^2`` with xi standard Laplace scaled to unit variance."""
    xi = rng.laplace(0.0, 1.0 / np.sqrt(2.0), size + (Phi.shape[1],))
    return np.sum((xi @ Phi.T) ** 2, axis=-1)


@pytest.mark.parametrize("runs", [10, 20, 40, 80])
def test_accuracy_interval_false_alarm_on_the_heaviest_tail(runs):
    """S = xi^2 (one Laplace variate: Var S = (2 + kappa) (E S)^2, the bound's equality case): at most 5% outside."""
    rng = np.random.default_rng(runs)
    Phi = np.array([[1.0]])
    means = _laplace_quadratic(rng, Phi, (20_000, runs)).mean(axis=1)
    lo, hi = accuracy_interval(np.array([1.0]), runs, 3.0, 1.0)
    outside = float(np.mean((means < lo[0]) | (means > hi[0])))
    assert outside <= ACCURACY_FALSE_ALARM, outside


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 3), variates=st.integers(1, 30))
def test_accuracy_interval_false_alarm_on_random_forms(seed, n, variates):
    """Three checkpoints of random ||Phi xi||^2 with their exact means tr(Phi Phi'): at most 5% of verdicts fail."""
    rng = np.random.default_rng(seed)
    Phis = [rng.standard_normal((n, variates)) * rng.uniform(0.1, 10) for _ in range(3)]
    runs = int(rng.integers(10, 100))
    exact = np.array([np.trace(P @ P.T) for P in Phis])
    lo, hi = accuracy_interval(exact, runs, 3.0, 1.0)
    means = np.stack([_laplace_quadratic(rng, P, (4000, runs)).mean(axis=1) for P in Phis])
    fails = np.any((means < lo[:, None]) | (means > hi[:, None]), axis=0)
    assert float(np.mean(fails)) <= ACCURACY_FALSE_ALARM


def test_accuracy_interval_catches_a_factor_two_at_2000_runs():
    """Power: with 2000 runs a prediction off by a factor 2 either way lies outside the interval of the truth's mean."""
    rng = np.random.default_rng(3)
    mean = float(_laplace_quadratic(rng, np.eye(2)[:, :1], (1, 2000)).mean())  # E = 1
    for wrong in (2.0, 0.5):
        lo, hi = accuracy_interval(np.array([wrong]), 2000, 3.0, 1.0)
        assert not lo[0] <= mean <= hi[0], wrong


def test_expanded_percentiles_widen_small_samples():
    """The expanded interval of 10 runs reaches beyond the plain 2.5% percentiles; at 10^6 runs it is the plain one."""
    boots = np.random.default_rng(0).standard_normal(100_000)
    lo10, hi10 = expanded_quantiles(boots, 10)
    plain = np.quantile(boots, [0.025, 0.975])
    assert lo10 < plain[0] - 0.3 and hi10 > plain[1] + 0.3
    np.testing.assert_allclose(expanded_quantiles(boots, 10**6), plain, atol=0.01)


def test_jordan_sizes_of_closed_form_laplacians():
    """A directed path of N agents has one Jordan block of size N - 1 at 1; a directed cycle and a complete graph none."""
    for N in (3, 4, 5):
        lap = np.eye(N) - np.eye(N, k=-1)
        lap[0, 0] = 0.0  # L = D - A: agent 0 hears no one, agent i hears i - 1
        sizes = _jordan_sizes(lap)
        assert len(sizes) == 1 and abs(sizes[0][0] - 1) < 1e-4 and sizes[0][1] == N - 1, (N, sizes)
    cycle = np.eye(5) - np.roll(np.eye(5), 1, axis=1)
    assert _jordan_sizes(cycle) == []
    complete = 5 * np.eye(5) - np.ones((5, 5))  # eigenvalue 5 four times, diagonalisable
    assert _jordan_sizes(complete) == []


def test_defective_directed_design_passes_its_rate_check():
    """The matrix's reduced n = 3 design on a digraph whose Laplacian has a triple eigenvalue 1 (a Jordan chain):

    its fitted rate (about 0.577 over k = 30..60) is above the certified 0.5586 with the old allowance
    (factor 1.024) at every trial count; with the chained radii the verdict holds.
    """
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    from tests.test_protocol_matrix import SLICE, slice_draw

    key = ("reduced", 2, "directed")
    A, B, C, graph = slice_draw(*key, SLICE[key])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        d = dp.design_gains(A, B, C, graph, 8.0, observer="reduced", method="riccati", c=None, m=0.5, alpha=0.4)
    report = dp.verify(d, trials=40, rng=0, audit_trials=0, search_agents=1)
    c = report.consensus
    assert c.rate_holds and c.holds, report.report()
    assert c.empirical_rate > d.rate * 1.024 + 1e-3  # the transient the old allowance missed is really there


def test_one_laplacian_decomposition_per_verify(monkeypatch):
    """verify of an undirected design decomposes its Laplacian once (the accuracy's disagreement and its cost share it)."""
    import dpdesign.model.agreement as agreement
    from dpdesign.examples import example1

    ex = example1()
    d = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha)
    calls = []
    real = agreement._laplacian_modes
    monkeypatch.setattr(agreement, "_laplacian_modes", lambda net: calls.append(net) or real(net))
    agreement._MODES.pop(d.network, None)
    report = dp.verify(d, trials=10, steps=30, rng=0, audit_trials=0, search_agents=1)
    assert report.accuracy is not None and dp.accuracy(d).disagreement_cost is not None
    assert len(calls) == 1
    lam, W = agreement._modes(d.network)
    np.testing.assert_allclose(np.sort(lam), np.sort(np.linalg.eigvalsh(d.network.laplacian.toarray()))[1:], atol=1e-12)


@pytest.mark.slow
def test_false_alarm_rate_across_the_protocol_matrix():
    """Certified designs of the matrix's fast slice (and the heavy-tailed reduced c = 50 case) at trials 10, 20, 40, 80,
    two seeds each: every check's failures stay within what a 5% false-alarm rate allows (binomial 99.9% quantile)."""
    from scipy import stats

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    from benchmarks.bench_false_alarms import CHECKS, designs, verdicts

    cases = designs()
    assert len(cases) >= 10  # the floor: the matrix's slice is certified
    fails = dict.fromkeys(CHECKS, 0)
    count = 0
    for trials in (10, 20, 40, 80):
        for _, d in cases:
            for seed in (100, 101):
                for check, failed in verdicts(d, trials, seed, 0).items():
                    fails[check] += failed
                count += 1
    allowed = int(stats.binom.ppf(0.999, count, ACCURACY_FALSE_ALARM))
    assert all(v <= allowed for v in fails.values()), (fails, count, allowed)


def test_rounding_residue_in_a_gain_is_no_structure():
    """A gain with entries of 1e-20 beside 0.2 has the block structure of its clean twin (the paper's one-row K)."""
    from dpdesign.examples import example1
    from dpdesign.model.protocol import protocol_matrices, step_blocks

    ex = example1()
    clean = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha)
    residue = np.asarray(ex.K, float) + np.where(np.asarray(ex.K) == 0, 3e-18 * np.max(np.abs(ex.K)) / 0.3, 0.0)
    noisy = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=residue, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha)
    a, b = step_blocks(protocol_matrices(clean)), step_blocks(protocol_matrices(noisy))
    assert (a.r, a.read.tolist()) == (b.r, b.read.tolist()) == (1, [0])
    sa = dp.simulate(clean, steps=20, trials=6, rng=3, record="stats")
    sb = dp.simulate(noisy, steps=20, trials=6, rng=3, record="stats")
    np.testing.assert_allclose(sb.consensus_ms, sa.consensus_ms, rtol=1e-12)
