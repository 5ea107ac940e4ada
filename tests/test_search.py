"""The privacy-aware joint search (method="auto", dpdesign.design.search); the trade-off tools are tested in test_tradeoff.py."""

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import dpdesign as dp
from dpdesign.bench import random_case
from dpdesign.examples import example1, example2
from dpdesign.synthesis.lmi import PrivacyObserverProgram
from dpdesign.analysis.pairs import worst_pair

from .strategies import connected_graphs, systems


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


#: The benchmark class, drawn entry by entry so that a failure shrinks to a small system and graph.
SMALL_CASES = st.tuples(systems(n=(2, 4), r=(1, 2), radius=(0.9, 1.15)), connected_graphs(agents=(8, 12)))


def _pair_loss(A, B, C, K, L, degree, c, g, m, alpha, steps=3000):
    """Privacy loss of adjacent pairs, simulated: dy(s) = m alpha^s e_j, the worst output j.

    beta(k+1) = M beta(k) + L dy(k), M = A - LC - d BK, loss = sum_k ||beta(k)||_1 / (c g^k),
    run on the scaled state beta(k) / g^k (all outputs j at once).  Every pair's loss is a
    lower bound on a sound epsilon.
    """
    M = (A - L @ C - degree * B @ K) / g
    scaled, loss = np.zeros((A.shape[0], C.shape[0])), np.zeros(C.shape[0])
    for k in range(steps):
        loss += np.abs(scaled).sum(axis=0) / c
        scaled = M @ scaled + L * (m * (alpha / g) ** k / g)
    return float(loss.max())


def _triangle_epsilon(A, B, C, K, L, degree, c, g, m, alpha, terms=3000):
    """The triangle bound summed directly: (m / (c (g - alpha))) sum_t ||M^t L||_1 g^-t (full order)."""
    M = (A - L @ C - degree * B @ K) / g
    total, power = 0.0, L.copy()
    for _ in range(terms):
        total += np.abs(power).sum(axis=0).max()
        power = M @ power
    return m / (c * (g - alpha)) * total


#: Per property: how many drawn cases were designed ("certified") and refused in the current run.
OUTCOMES: dict[str, dict[str, int]] = {}


def _count(test: str, outcome: str) -> None:
    OUTCOMES.setdefault(test, {}).setdefault(outcome, 0)
    OUTCOMES[test][outcome] += 1


def _run_with_floor(prop, floor: int) -> None:
    """Run the hypothesis property ``prop``; at least ``floor`` of its draws must not have returned early."""
    OUTCOMES.pop(prop.__name__, None)
    prop()
    counts = OUTCOMES.get(prop.__name__, {})
    print(f"{prop.__name__}: {counts}")
    assert counts.get("certified", 0) >= floor, counts


@settings(max_examples=6, derandomize=True, database=None)
@given(case=SMALL_CASES)
def auto_designs_are_certified_from_scratch(case):
    """Every auto design holds up against independent checks: radii from numpy eigenvalues of the
    matrices, and a simulated adjacent pair's loss <= epsilon_i <= the triangle bound summed directly."""
    (A, B, C), G = case
    try:
        d = dp.design_gains(A, B, C, G, 5.0, c=10.0)
    except (dp.InfeasibleDesignError, dp.NotStabilizableError, dp.NotDetectableError):
        _count("auto_designs_are_certified_from_scratch", "refused")
        return  # some random systems have no design; the benchmark measures how many
    _count("auto_designs_are_certified_from_scratch", "certified")
    assert d.certified
    observer = _spectral_radius(A - d.L @ C)
    consensus = _brute_consensus_radius(A, B, d.K, G)
    assert observer < 1 and consensus < 1
    degrees = np.array([deg for _, deg in sorted(G.degree())], dtype=float)
    # Each agent's noise decays slower than its estimate-difference dynamics M_i = A - LC - d_i BK.
    assert all(_spectral_radius(A - d.L @ C - k * B @ d.K) < g for k, g in zip(degrees, d.g))
    # The rate of the mean-square rate theorem, from the independent radii.
    assert d.rate == pytest.approx(max(consensus, observer, float(np.max(d.g))), abs=1e-9)
    agent = int(np.argmax(degrees))
    args = (A, B, C, d.K, d.L, degrees[agent], 10.0, float(d.g[agent]), 1.0, 0.5)
    assert _pair_loss(*args) <= d.epsilon_i[agent] * (1 + 1e-9)
    assert d.epsilon_i[agent] <= _triangle_epsilon(*args) * (1 + 1e-6)
    assert np.max(d.epsilon_i) <= 5.0 * (1 + 1e-9)


def test_auto_designs_are_certified_from_scratch():
    """Floor: 4 of the 6 derandomized cases are designed (5 today)."""
    _run_with_floor(auto_designs_are_certified_from_scratch, 4)


@settings(max_examples=4, derandomize=True, database=None)
@given(case=SMALL_CASES)
def auto_reduced_order_designs_hold_against_pairs(case):
    """Reduced order: independent radii in xbar coordinates, and no adjacent pair beats the claim."""
    (A, B, C), G = case
    try:
        d = dp.design_gains(A, B, C, G, 5.0, c=10.0, observer="reduced")
    except (dp.InfeasibleDesignError, dp.NotStabilizableError, dp.NotDetectableError):  # the draw has no design
        _count("auto_reduced_order_designs_hold_against_pairs", "refused")
        return
    _count("auto_reduced_order_designs_hold_against_pairs", "certified")
    co = d.coordinates
    assert d.certified
    assert _spectral_radius(co.A11 - d.L @ co.A21) < 1
    assert _brute_consensus_radius(co.Abar, co.Bbar, d.K, G) == pytest.approx(d.rate_parts["consensus"], abs=1e-9)
    agent = int(np.argmax(d.epsilon_i))
    loss, _ = worst_pair(d, agent, rng=0, candidates=64, sweeps=1)
    assert loss <= d.epsilon_i[agent] * (1 + 1e-9)


@pytest.mark.slow
def test_auto_reduced_order_designs_hold_against_pairs():
    """Floor: 3 of the 4 derandomized cases are designed (4 today)."""
    _run_with_floor(auto_reduced_order_designs_hold_against_pairs, 3)


@pytest.mark.slow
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


@pytest.mark.slow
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
    """Given K and L: the noise schedule alone is designed, and meets the budget by independent sums."""
    ex = example1()
    d = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 5.0, c=1.0, m=ex.m, alpha=ex.alpha, K=ex.K, L=ex.L)
    assert np.array_equal(d.K, ex.K) and np.array_equal(d.L, ex.L) and d.certified
    degrees = dict(ex.graph.degree())
    for agent in {min(degrees, key=degrees.get), max(degrees, key=degrees.get)}:
        args = (ex.A, ex.B, ex.C, ex.K, ex.L, float(degrees[agent]), 1.0, float(d.g[agent]), ex.m, ex.alpha)
        assert _pair_loss(*args) <= d.epsilon_i[agent] * (1 + 1e-9)
        assert d.epsilon_i[agent] <= _triangle_epsilon(*args) * (1 + 1e-6)
        assert d.epsilon_i[agent] <= 5.0 * (1 + 1e-9)


@pytest.mark.parametrize("method", ["auto", "riccati"])
def test_given_gains_without_stability_rejected(method):
    ex = example1()
    with pytest.raises(dp.InfeasibleDesignError, match="K: expected rho"):
        dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 3.0, K=np.zeros((2, 2)), method=method)
    with pytest.raises(dp.InfeasibleDesignError, match="L: expected an observer gain"):
        dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 3.0, L=np.zeros((2, 1)), method=method)


@pytest.mark.parametrize("observer", ["full", "reduced"])
def test_the_fallback_objective_is_the_largest_closed_loop_radius(observer, rng):
    """The objective Nelder-Mead minimises, against each radius from its own whole matrix.

    Consensus: the N n x N n closed loop on the disagreement subspace; the observer error;
    and ``A - LC - d BK`` (full) or ``A11 - Lbar A21 - d (B1 - Lbar B2) K1`` (reduced) at every
    degree of the graph, agent by agent.
    """
    from dpdesign.design.search import _Problem, _radii_objective
    from dpdesign.model.network.graph import as_network
    from dpdesign.model.system import as_system
    from dpdesign.privacy.neighbouring import Neighbouring

    for _ in range(4):
        A, B, C, G = random_case(rng)
        system, network = as_system(A, B, C), as_network(G)
        problem = _Problem(system, network, observer, None, 3.0, None, Neighbouring(1.0, 0.5), "tight")
        n, q, r = A.shape[0], C.shape[0], B.shape[1]
        pair = (A, B) if observer == "full" else (problem.coordinates.Abar, problem.coordinates.Bbar)
        K = 0.3 * rng.standard_normal((r, n))
        L = 0.3 * rng.standard_normal((n, q) if observer == "full" else (n - q, q))
        objective = _radii_objective(problem, pair, K.shape, L.shape)
        degrees = np.array([d for _, d in G.degree()], dtype=float)
        if observer == "full":
            err = A - L @ C
            diffs = [err - d * B @ K for d in degrees]
        else:
            co = problem.coordinates
            err = co.A11 - L @ co.A21
            diffs = [err - d * (co.B1 - L @ co.B2) @ K[:, : co.p] for d in degrees]
        expected = max(_brute_consensus_radius(*pair, K, G), _spectral_radius(err), *map(_spectral_radius, diffs))
        assert objective(np.concatenate([K.ravel(), L.ravel()])) == pytest.approx(expected, rel=1e-9, abs=1e-12)


@pytest.mark.slow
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


@pytest.mark.slow
def test_no_design_error_names_what_failed():
    """A case with no stable estimate-difference dynamics: the error names the matrices and the fixes."""
    A, B, C, G = random_case(np.random.default_rng([0, 53]))
    with pytest.raises(dp.InfeasibleDesignError) as info:
        dp.design_gains(A, B, C, G, 5.0, c=10.0)
    text = str(info.value)
    assert "rho(M_d)" in text and "pairs tried" in text and "analyze()" in text


# --------------------------------------------------------------------------- outcomes, failures, bounds


class _FakePanic(BaseException):
    """Stands in for pyo3_runtime.PanicException (a BaseException)."""


def _unconsensusable():
    """gamma* = 0.75 above the star graph's Riccati threshold 0.31, and no K serves lambda = 1 and 11."""
    A, B, C = np.diag([2.0, 0.5]), np.array([[1.0], [1.0]]), np.array([[1.0, 1.0]])
    return A, B, C, nx.star_graph(10)


def test_solver_failure_is_not_reported_as_infeasible(monkeypatch):
    """Clarabel panics: the attempts say SOLVER_FAILED and the error advises rescaling, not a method auto already tried."""
    import clarabel  # solve_conic imports it on each solve, so the patched class is the one called

    class Solver:
        def __init__(self, *args, **kwargs):
            raise _FakePanic("panicked")

    monkeypatch.setattr(clarabel, "DefaultSolver", Solver)
    A, B, C, G = _unconsensusable()
    with pytest.raises(dp.NotConsensusableError) as info:
        dp.design_gains(A, B, C, G, 5.0, c=10.0)
    text = str(info.value)
    assert "solver failed" in text and "rescale" in text
    assert "method='lmi'" not in text and "'auto'" not in text


def test_infeasible_consensus_error_does_not_send_auto_back_to_itself():
    A, B, C, G = _unconsensusable()
    with pytest.raises(dp.NotConsensusableError) as info:
        dp.design_gains(A, B, C, G, 5.0, c=10.0)
    text = str(info.value)
    assert "no consensus gain" in text and "better-connected graph" in text
    assert "method='lmi'" not in text and "'auto'" not in text


def _search(case, **kw):
    from dpdesign.model.network import as_network
    from dpdesign.privacy import Neighbouring
    from dpdesign.design.search import privacy_aware_search
    from dpdesign.model.system import as_system

    A, B, C, G = case
    s, net = as_system(A, B, C), as_network(G)
    return privacy_aware_search(s, net, observer="full", T=None, eps_star=5.0, c=np.full(net.N, 10.0),
                                neighbouring=Neighbouring(m=1.0, alpha=0.5), accountant="tight", consensus_pair=(s.A, s.B), **kw)


def test_summary_is_short_lines_with_counts_per_outcome():
    from dpdesign.design.search import AttemptOutcome

    result = _search(random_case(np.random.default_rng([0, 1])))
    text = result.summary()
    lines = text.splitlines()
    assert 3 <= len(lines) <= 12 and max(map(len, lines)) < 160
    for outcome in AttemptOutcome:
        n = sum(a.outcome is outcome for a in result.attempts)
        assert (f"{n} {outcome.value}" in lines[1]) == (n > 0)
    met = [a for a in result.attempts if a.outcome is AttemptOutcome.MET_BUDGET]
    assert all(np.isfinite(a.rate) and a.reason == "" for a in met)
    assert all(np.isnan(a.rate) and a.reason for a in result.attempts if a.outcome is not AttemptOutcome.MET_BUDGET)
    assert lines[2].startswith("  best: ") and f"rate {result.candidates[0].rate:.4f}" in lines[2]


def test_the_searchs_cheap_bound_is_the_summed_triangle_bound_and_never_below_the_default():
    """The bound the search charges (SEARCH_BOUND, the triangle bound) against the series summed
    directly here, and the default (vertex) bound of the winner between a simulated pair and it."""
    from dpdesign.budget.fixed import tight_design_epsilon
    from dpdesign.design.search import SEARCH_BOUND
    from dpdesign.privacy import Neighbouring
    from dpdesign.privacy.dynamics import gain_privacy

    ex = example1()
    d = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 5.0, c=1.2, m=ex.m, alpha=ex.alpha, method="riccati")
    priv = gain_privacy(d.system, d.network, d.K, d.observer_gain)
    neighbouring = Neighbouring(m=ex.m, alpha=ex.alpha)
    cheap = tight_design_epsilon(priv, d.c, d.g, neighbouring, bound=SEARCH_BOUND)
    default = tight_design_epsilon(priv, d.c, d.g, neighbouring)
    np.testing.assert_allclose(default, d.epsilon_i, rtol=1e-12)
    for agent in range(d.network.N):
        args = (ex.A, ex.B, ex.C, d.K, d.L, float(d.network.degrees[agent]), float(d.c[agent]), float(d.g[agent]), ex.m, ex.alpha)
        assert cheap[agent] == pytest.approx(_triangle_epsilon(*args), rel=1e-6)
        assert _pair_loss(*args) <= default[agent] * (1 + 1e-9)
        assert default[agent] <= cheap[agent] * (1 + 1e-12)


def test_search_charges_the_cheap_bound_and_the_winner_the_default(monkeypatch):
    """Inner budget solves get bound=SEARCH_BOUND; the refined winner is solved without (the default bound)."""
    import dpdesign.design.search as search

    calls = []
    real = search.noise_schedule

    def recording(*args, bound=None, **kwargs):
        calls.append(bound)
        return real(*args, **kwargs)

    monkeypatch.setattr(search, "noise_schedule", recording)
    result = _search(random_case(np.random.default_rng([0, 1])))
    assert result.candidates
    assert calls[-1] is None  # the refined winner
    assert calls[:-1] and set(calls[:-1]) == {search.SEARCH_BOUND}


@settings(max_examples=10, derandomize=True, database=None)
@given(seed=st.integers(0, 2**32 - 1))
def privacy_observer_program_certificate(seed):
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
        _count("privacy_observer_program_certificate", "refused")
        return
    _count("privacy_observer_program_certificate", "certified")
    for d in np.concatenate([[0.0], np.linspace(lo, hi, 9)]):
        assert _spectral_radius(A - d * B @ K - L @ C) < r + 1e-6


def test_privacy_observer_program_certificate():
    """Floor: the LMI returns L for 7 of the 10 derandomized systems (9 today)."""
    _run_with_floor(privacy_observer_program_certificate, 7)
