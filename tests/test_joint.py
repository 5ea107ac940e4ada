"""The privacy-aware joint synthesis (method="auto") (issue 4); the trade-off tools are tested in test_tradeoff.py."""

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import dpdesign as dp
from dpdesign.bench import random_case
from dpdesign.examples import example1, example2
from dpdesign.synthesis.lmi import PrivacyObserverProgram
from dpdesign.verify import worst_pair


def _spectral_radius(M):
    return float(np.max(np.abs(np.linalg.eigvals(M))))


def _brute_consensus_radius(A, B, K, graph):
    """rho of I (x) A - Lap (x) BK on the disagreement subspace, from the whole N n x N n matrix."""
    Lap = nx.laplacian_matrix(graph).toarray().astype(float)
    N, n = Lap.shape[0], A.shape[0]
    big = np.kron(np.eye(N), A) - np.kron(Lap, B @ K)
    # Project out the agreement directions 1 (x) e_j: the rest is the disagreement dynamics.
    U = np.linalg.svd(np.ones((N, 1)))[0][:, 1:]
    Pr = np.kron(U, np.eye(n))
    return _spectral_radius(Pr.T @ big @ Pr)


def _small_case(seed):
    rng = np.random.default_rng(seed)
    return random_case(rng, n_range=(2, 4), agents_range=(8, 12))


@settings(max_examples=6)
@given(seed=st.integers(0, 2**32 - 1))
def test_auto_designs_are_certified_from_scratch(seed):
    """Every auto design holds up against independent checks of its matrices."""
    A, B, C, G = _small_case(seed)
    try:
        d = dp.design_gains(A, B, C, G, 5.0, c=10.0)
    except dp.InfeasibleDesignError:
        return  # some random systems have no design; the benchmark measures how many
    assert d.certified
    assert _spectral_radius(A - d.L @ C) < 1
    assert _brute_consensus_radius(A, B, d.K, G) == pytest.approx(d.rate_parts["consensus"], abs=1e-9)
    degrees = np.array([deg for _, deg in G.degree()], dtype=float)
    assert max(_spectral_radius(A - d.L @ C - k * B @ d.K) for k in set(degrees)) < np.min(d.g)
    assert d.epsilon <= 5.0 * (1 + 1e-9)
    assert d.rate == max(d.rate_parts.values())


@settings(max_examples=4)
@given(seed=st.integers(0, 2**32 - 1))
def test_auto_reduced_order_designs_hold_against_pairs(seed):
    """Reduced order: independent radii in xbar coordinates, and no adjacent pair beats the claim."""
    A, B, C, G = _small_case(seed)
    try:
        d = dp.design_gains(A, B, C, G, 5.0, c=10.0, observer="reduced")
    except dp.InfeasibleDesignError:
        return
    co = d.coordinates
    assert d.certified
    assert _spectral_radius(co.A11 - d.L @ co.A21) < 1
    assert _brute_consensus_radius(co.Abar, co.Bbar, d.K, G) == pytest.approx(d.rate_parts["consensus"], abs=1e-9)
    agent = int(np.argmax(d.epsilon_i))
    loss, _ = worst_pair(d, agent, rng=0, candidates=64, sweeps=1)
    assert loss <= d.epsilon_i[agent] * (1 + 1e-9)


def test_auto_never_slower_than_riccati_recipe(rng):
    """The Riccati K with the placed L is one of auto's candidates."""
    for _ in range(3):
        A, B, C, G = random_case(rng, n_range=(2, 3), agents_range=(8, 10))
        try:
            ric = dp.design_gains(A, B, C, G, 5.0, c=10.0, method="riccati")
        except dp.InfeasibleDesignError:
            continue
        auto = dp.design_gains(A, B, C, G, 5.0, c=10.0)
        assert auto.rate <= ric.rate * (1 + 1e-6)


def test_auto_designs_where_the_recipe_cannot():
    """A random system whose Riccati K and placed L leave A - LC - d BK unstable for the largest degrees."""
    A, B, C, G = random_case(np.random.default_rng([0, 0]))
    with pytest.raises(dp.BudgetInfeasibleError):
        dp.design_gains(A, B, C, G, 5.0, c=10.0, method="riccati")
    d = dp.design_gains(A, B, C, G, 5.0, c=10.0)
    assert d.certified and d.rate < 1
    # The sound claim survives the adversarial pair search on the worst-degree agent.
    agent = int(np.argmax(d.epsilon_i))
    loss, _ = worst_pair(d, agent, rng=0)
    assert loss <= d.epsilon_i[agent] * (1 + 1e-9)


def test_auto_reduced_order_example2_not_slower_than_paper():
    ex = example2()
    auto = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 5.0, observer="reduced", T=ex.T, c=10.0, m=ex.m, alpha=ex.alpha)
    paper = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 5.0, observer="reduced", T=ex.T, c=10.0, m=ex.m, alpha=ex.alpha,
                            method="riccati")
    assert auto.certified
    assert auto.rate <= paper.rate * (1 + 1e-6)
    coords = auto.coordinates
    assert _spectral_radius(coords.A11 - auto.L @ coords.A21) < 1


def test_auto_keeps_given_gains():
    ex = example1()
    d = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 5.0, c=1.0, m=ex.m, alpha=ex.alpha, K=ex.K, L=ex.L)
    assert np.array_equal(d.K, ex.K) and np.array_equal(d.L, ex.L)
    assert d.certified


@pytest.mark.parametrize("method", ["auto", "riccati"])
def test_given_gains_without_stability_rejected(method):
    ex = example1()
    with pytest.raises(dp.InfeasibleDesignError, match="K: expected rho"):
        dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 3.0, K=np.zeros((2, 2)), method=method)
    with pytest.raises(dp.InfeasibleDesignError, match="L: expected an observer gain"):
        dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 3.0, L=np.zeros((2, 1)), method=method)


def test_nonsmooth_fallback_designs_what_the_lmis_cannot():
    """Common Lyapunov matrices are conservative: here only the Nelder-Mead fallback finds a pair."""
    A, B, C, G = random_case(np.random.default_rng([1, 77]))
    d = dp.design_gains(A, B, C, G, 5.0, c=10.0)
    assert d.certified and d.consensus.method in ("nonsmooth", "lmi-privacy-refit")
    brute = _brute_consensus_radius(A, B, d.K, G)
    assert brute == pytest.approx(d.rate_parts["consensus"], abs=1e-9) and brute < 1
    agent = int(np.argmax(d.epsilon_i))
    loss, _ = worst_pair(d, agent, rng=0, candidates=64, sweeps=1)
    assert loss <= d.epsilon_i[agent] * (1 + 1e-9)


def test_no_design_error_names_what_failed():
    """A case with no stable estimate-difference dynamics: the error names the matrices and the fixes."""
    A, B, C, G = random_case(np.random.default_rng([0, 53]))
    with pytest.raises(dp.InfeasibleDesignError) as info:
        dp.design_gains(A, B, C, G, 5.0, c=10.0)
    text = str(info.value)
    assert "rho(M_d)" in text and "pairs tried" in text and "analyze()" in text


@settings(max_examples=10)
@given(seed=st.integers(0, 2**32 - 1))
def test_privacy_observer_program_certificate(seed):
    """rho(F(d)) < r on the whole degree interval and rho(F(0)) < r whenever the LMI returns L."""
    gen = np.random.default_rng(seed)
    n, q = int(gen.integers(2, 5)), 1
    A = gen.standard_normal((n, n))
    A *= 1.05 / _spectral_radius(A)
    B, C = gen.standard_normal((n, 1)), gen.standard_normal((q, n))
    K = 0.05 * gen.standard_normal((1, n))
    lo, hi = 2.0, 6.0
    prog = PrivacyObserverProgram(A, B @ K, C, np.zeros_like(C), (lo, hi))
    r = 0.95
    L = prog.gain(r)
    if L is None:
        return
    for d in np.concatenate([[0.0], np.linspace(lo, hi, 9)]):
        assert _spectral_radius(A - d * B @ K - L @ C) < r + 1e-6
