"""design_gains and analyze on directed and switching topologies, checked against independent computations.

* consensus: the disagreement dynamics ``I (x) A - Lbar (x) BK`` built here from the
  reduced Laplacian (``Q L = Lbar Q``, ``Q = [I, -1]``), not from per-eigenvalue code;
* switching: the noise-free protocol (plants and observers) simulated here under
  thousands of random switches;
* privacy: adversarial pairs (:mod:`dpdesign.analysis.pairs`) along fixed, periodic and random
  degree sequences never lose more than the claim.
"""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest

import dpdesign as dp
from dpdesign.examples import example1
from dpdesign.analysis.pairs import agent_classes, search_worst_pair

EX = example1()
OPTS = dict(m=EX.m, alpha=EX.alpha)


def _ring_with_chords(N: int = 6) -> nx.DiGraph:
    G = nx.DiGraph()
    G.add_edges_from([(i, (i + 1) % N) for i in range(N)] + [(0, 3), (2, 5)])
    return G


def _cycle_family() -> list[nx.Graph]:
    """Three undirected 6-agent graphs: a cycle, with one chord, with two chords."""
    c6 = nx.cycle_graph(6)
    one, two = c6.copy(), c6.copy()
    one.add_edge(0, 3)
    two.add_edges_from([(1, 4), (2, 5)])
    return [c6, one, two]


def _reduced_laplacian(adj: np.ndarray) -> np.ndarray:
    lap = np.diag(adj.sum(axis=1)) - adj
    N = lap.shape[0]
    Q = np.hstack([np.eye(N - 1), -np.ones((N - 1, 1))])
    return Q @ lap @ np.vstack([np.eye(N - 1), np.zeros((1, N - 1))])


def _disagreement_radius(A: np.ndarray, BK: np.ndarray, adj: np.ndarray) -> float:
    Lbar = _reduced_laplacian(adj)
    M = np.kron(np.eye(Lbar.shape[0]), A) - np.kron(Lbar, BK)
    return float(np.max(np.abs(np.linalg.eigvals(M))))


@pytest.fixture(scope="module")
def directed_design() -> dp.Design:
    return dp.design_gains(EX.A, EX.B, EX.C, _ring_with_chords(), 5.0, c=1.2, **OPTS)


@pytest.fixture(scope="module")
def switching_design() -> dp.Design:
    return dp.design_gains(EX.A, EX.B, EX.C, _cycle_family(), 5.0, c=1.2, **OPTS)


def test_directed_design_reaches_consensus_by_the_kronecker_loop(directed_design):
    d = directed_design
    assert d.certified and d.network.directed
    adj = d.network.adjacency.toarray()
    radius = _disagreement_radius(EX.A, EX.B @ d.K, adj)
    assert radius < 1
    # the design's radius is the max over the eigenvalues it computed: the same number
    assert radius == pytest.approx(d.consensus.radius, rel=1e-6)
    # in-degrees of the convention (row i = whom i hears)
    assert np.allclose(d.network.degrees, adj.sum(axis=1)) and d.network.degrees.tolist() == [1, 1, 1, 2, 1, 2]  # 0 -> 3 and 2 -> 5: agents 3 and 5 hear two


def test_directed_design_no_pair_beats_the_claim(directed_design, rng):
    d = directed_design
    for cls in agent_classes(d):
        agent = cls[0]
        found = search_worst_pair(d, agent, rng=rng, candidates=16)
        assert found.loss <= d.epsilon_i[agent] * (1 + 1e-9)
        # and the claim is tight: within 2% of a real pair
        assert found.loss >= 0.98 * d.epsilon_i[agent]


def test_directed_design_round_trips_through_a_record(directed_design):
    again = dp.load_design(directed_design.to_dict())
    assert again.network.directed and again.certified
    assert np.array_equal(again.network.adjacency.toarray(), directed_design.network.adjacency.toarray())
    assert again.epsilon == pytest.approx(directed_design.epsilon, rel=1e-12)


def _noise_free_protocol(d: dp.Design, adjs: np.ndarray, sequences: np.ndarray, x0: np.ndarray) -> np.ndarray:
    """Disagreement ``sum_i ||x_i - mean x||^2`` of the noiseless protocol, one run per switching sequence.

    Written from the protocol's equations: ``u_i = K sum_j a_ij(k) (xhat_j - xhat_i)``,
    ``x+ = A x + B u``, ``xhat+ = A xhat + B u + L (C x - C xhat)``.
    """
    A, B, C, K, L = EX.A, EX.B, EX.C, d.K, d.L
    S, steps = sequences.shape
    x = np.repeat(x0[None], S, axis=0)
    xh = np.zeros_like(x)
    out = np.empty((steps + 1, S))
    for k in range(steps + 1):
        out[k] = np.sum((x - x.mean(axis=1, keepdims=True)) ** 2, axis=(1, 2))
        if k == steps:
            break
        a = adjs[sequences[:, k]]  # (S, N, N)
        coupling = a @ xh - a.sum(axis=2)[..., None] * xh
        u = coupling @ K.T
        x, xh = x @ A.T + u @ B.T, xh @ A.T + u @ B.T + (x - xh) @ C.T @ L.T
    return out


def test_switching_design_reaches_consensus_under_thousands_of_random_switches(switching_design, rng):
    d = switching_design
    assert d.certified and d.switching and d.consensus.switching.proven
    adjs = np.stack([net.adjacency.toarray() for net in d.network.graphs])
    steps = 120
    sequences = rng.integers(0, len(adjs), size=(1500, steps))
    dis = _noise_free_protocol(d, adjs, sequences, rng.normal(size=(6, 2)))
    assert np.all(np.isfinite(dis))
    # every run contracts, at the certified worst-case rate up to a constant (squares: rate^2 per step)
    ratio = dis[-1] / dis[0]
    assert np.all(ratio < 1e-6)
    assert np.all(dis[-1] <= 1e6 * dis[0] * (d.rate ** 2) ** (steps - 40))


def test_switching_design_no_pair_beats_the_claim_along_fixed_periodic_and_random_signals(switching_design, rng):
    d = switching_design
    table = d.network.degree_table
    signals = [np.array([l]) for l in range(table.shape[0])]  # fixed graphs
    signals += [np.array([0, 1]), np.array([2, 0, 1]), np.array([1, 1, 2])]  # periodic
    signals += [rng.integers(0, table.shape[0], size=40) for _ in range(3)]  # random (then repeated)
    for agent in (0, 1):
        for signal in signals:
            found = search_worst_pair(d, agent, rng=rng, candidates=8, sequence=signal)
            assert found.loss <= d.epsilon_i[agent] * (1 + 1e-9), (agent, signal.tolist(), found.loss)


def test_switching_analyze_reproduces_the_design_and_round_trips(switching_design):
    d = switching_design
    again = dp.analyze(EX.A, EX.B, EX.C, d.network, K=d.K, L=d.L, g=d.g, c=d.c, **OPTS)
    assert again.certified and again.epsilon == pytest.approx(d.epsilon, rel=1e-9)
    back = dp.load_design(d.to_dict())
    assert back.switching and back.network.count == 3 and back.epsilon == pytest.approx(d.epsilon, rel=1e-9)


def test_switching_with_one_graph_prices_like_the_fixed_graph():
    """A switching set of one graph is that graph: the switching accountant equals the fixed one."""
    fixed = dp.design_gains(EX.A, EX.B, EX.C, nx.cycle_graph(6), 5.0, c=1.2, method="lmi", **OPTS)
    one = dp.analyze(EX.A, EX.B, EX.C, [nx.cycle_graph(6)], K=fixed.K, L=fixed.L, g=fixed.g, c=fixed.c, **OPTS)
    assert one.switching and one.certified
    assert np.allclose(one.epsilon_i, fixed.epsilon_i, rtol=1e-6)


@pytest.mark.parametrize("options, match", [
    (dict(accountant="paper"), "one fixed graph"),
    (dict(method="paper"), "one fixed graph"),
    (dict(objective="accuracy", c=None), "depends on the switching signal"),
])
def test_switching_refuses_what_it_cannot_certify(options, match):
    kwargs = {"c": 1.2, **OPTS, **options}
    with pytest.raises(dp.DpdesignInputError, match=match):
        dp.design_gains(EX.A, EX.B, EX.C, _cycle_family(), 5.0, **kwargs)


def test_switching_set_names_the_graph_without_a_spanning_tree():
    broken = nx.DiGraph([(0, 1), (1, 2), (3, 4), (4, 5), (5, 3)])
    with pytest.raises(dp.GraphError, match=r"graph 1 of the switching set.*cannot reach agents"):
        dp.design_gains(EX.A, EX.B, EX.C, [nx.cycle_graph(6), broken], 5.0, c=1.2, **OPTS)


def test_switching_set_of_different_sizes_is_refused():
    with pytest.raises(dp.GraphError, match="same agents"):
        dp.as_switching_network([nx.cycle_graph(6), nx.cycle_graph(5)])


def test_report_names_the_topology(directed_design, switching_design):
    assert "directed (edge j -> i: i hears j)" in directed_design.report()
    text = switching_design.report()
    assert "switching among 3 graphs" in text and "eps (any signal)" in text


@pytest.mark.slow
def test_directed_switching_set_gets_a_gentler_gain_when_the_designed_one_switches_badly():
    """Two 3-agent digraphs whose per-eigenvalue gains grow under alternation (rho^(1/2) = 1.045 for (0, 1)).

    The search then tries shares of the gain; a gentler one is proven by a network Lyapunov function.
    Checked here from the reduced disagreement loops I (x) A - Lbar_l (x) BK themselves: every product
    of up to 6 factors has rho^(1/p) below the certified contraction.
    """
    A1 = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    A2 = np.array([[0.0, 0.0, 3.0], [3.0, 0.0, 0.3], [0.0, 0.0, 0.0]])
    one = np.eye(1)
    d = dp.design_gains(one, one, one, [A1, A2], 1.0, c=None)
    assert d.certified and d.consensus.switching.proven
    loops = [np.kron(np.eye(2), one) - np.kron(_reduced_laplacian(a), one @ d.K) for a in (A1, A2)]
    worst = 0.0
    for p in range(1, 7):
        for word in np.ndindex(*(2,) * p):
            prod = np.eye(2)
            for l in word:
                prod = loops[l] @ prod
            worst = max(worst, float(np.max(np.abs(np.linalg.eigvals(prod)))) ** (1 / p))
    assert worst <= d.consensus.switching.radius + 1e-12 < 1


def test_switching_budget_refusal_names_the_least_amplitude_that_designs():
    import re

    A, B, C = [[0.9, 0.2], [0, 1.02]], [[0], [1]], [[1, 0]]
    graphs = [nx.cycle_graph(8), nx.star_graph(7), nx.path_graph(8)]
    opts = {"m": 1.0, "alpha": 0.5}
    with pytest.raises(dp.BudgetInfeasibleError) as info:
        dp.design_gains(A, B, C, graphs, 5.0, c=2.0, **opts)
    message = str(info.value)
    least = float(re.search(r"Raise c to at least ([0-9.]+)", message).group(1))
    assert 2.0 < least <= 3.5  # c = 3.5 designs (rate 0.991), so the least c is at most that
    # the named c is enough (it is rounded up) and a percent less is not: it is the least over the pairs tried
    assert dp.design_gains(A, B, C, graphs, 5.0, c=least, **opts).certified
    with pytest.raises(dp.BudgetInfeasibleError, match="Raise c to at least"):
        dp.design_gains(A, B, C, graphs, 5.0, c=0.99 * least, **opts)
