"""Simulation on directed graphs (row i of the adjacency: whom agent i hears) against the stacked closed loop."""

from dataclasses import replace

import networkx as nx
import numpy as np
import pytest

import dpdesign as dp
from dpdesign.examples import example1, example2
from dpdesign.analysis.simulation import simulate
from dpdesign.model.switching import as_switching_network


def _digraph(edges):
    G = nx.DiGraph()
    G.add_weighted_edges_from(edges)
    return dp.as_network(G)


# i hears j along the edge j -> i; weight 3 puts Example 1's K inside its stability disc
UNBALANCED = _digraph([(0, 1, 3.0), (1, 2, 3.0), (2, 3, 3.0), (3, 4, 3.0), (4, 0, 3.0), (0, 2, 4.5)])
CHAIN = _digraph([(i, i + 1, 3.0) for i in range(4)])  # a leader and a defective Laplacian


def _design(net, *, c=None):
    ex = example1()
    base = dp.analyze(ex.A, ex.B, ex.C, nx.complete_graph(net.N), K=ex.K, L=ex.L, g=0.93, c=1.2, m=ex.m, alpha=ex.alpha)
    return replace(base, network=net, c=np.full(net.N, 1.2) if c is None else np.full(net.N, c))


def closed_loop(design, adj):
    """The stacked matrix of (x, xhat) for one graph, built from the protocol equations."""
    A, B, C, K, L = (np.asarray(M, float) for M in (design.system.A, design.system.B, design.system.C, design.K, design.L))
    N = adj.shape[0]
    lap = np.diag(adj.sum(axis=1)) - adj
    I, BK = np.eye(N), B @ K
    return np.vstack([np.hstack([np.kron(I, A), -np.kron(lap, BK)]),
                      np.hstack([np.kron(I, L @ C), np.kron(I, A - L @ C) - np.kron(lap, BK)])])


@pytest.mark.parametrize("net", [UNBALANCED, CHAIN], ids=["unbalanced", "chain"])
def test_noise_free_run_is_the_kronecker_recursion(net):
    d = _design(net, c=0.0)
    N, n, steps = net.N, 2, 40
    x0 = np.random.default_rng(2).standard_normal((N, n))
    sim = simulate(d, steps=steps, trials=2, rng=0, x0=x0)
    M = closed_loop(d, net.adjacency.toarray())
    z = np.concatenate([x0.ravel(), np.zeros(N * n)])
    for k in range(steps + 1):
        scale = max(1.0, np.max(np.abs(z)))
        assert np.allclose(sim.x[k, :, 0], z[: N * n].reshape(N, n), atol=1e-10 * scale), k
        assert np.allclose(sim.xhat[k, :, 1], z[N * n:].reshape(N, n), atol=1e-10 * scale), k
        z = M @ z
    # row i lists i's in-neighbours: in the chain agent 0 hears nobody and keeps its open-loop state
    if net is CHAIN:
        assert np.allclose(sim.x[:, 0, 0], x0[0] * np.diag(d.system.A) ** np.arange(steps + 1)[:, None])


def test_noisy_digraph_run_is_the_kronecker_recursion_with_its_noise():
    d = _design(UNBALANCED)
    N, n, steps = UNBALANCED.N, 2, 25
    sim = simulate(d, steps=steps, trials=3, rng=4)
    M = closed_loop(d, UNBALANCED.adjacency.toarray())
    BK = d.system.B @ d.K
    H = np.vstack([np.kron(UNBALANCED.adjacency.toarray(), BK)] * 2)
    for t in range(3):
        z = np.concatenate([sim.x[0, :, t].ravel(), np.zeros(N * n)])
        for k in range(steps):
            eta = (sim.theta[k, :, t] - sim.xhat[k, :, t]).ravel()
            z = M @ z + H @ eta
            assert np.allclose(sim.x[k + 1, :, t], z[: N * n].reshape(N, n), rtol=1e-9, atol=1e-9)


def test_switching_digraphs_follow_the_active_closed_loop():
    other = _digraph([(1, 0, 3.0), (2, 1, 3.0), (3, 2, 3.0), (4, 3, 3.0), (0, 4, 3.0)])  # the reversed cycle
    sw = as_switching_network([UNBALANCED, CHAIN, other])
    d = _design(UNBALANCED, c=0.0)
    seq = np.random.default_rng(3).integers(0, 3, size=(4, 30))
    x0 = np.random.default_rng(5).standard_normal((5, 2))
    sim = simulate(d, steps=30, trials=4, rng=0, x0=x0, switching=(sw, seq))
    Ms = [closed_loop(d, net.adjacency.toarray()) for net in sw.graphs]
    for t in range(4):
        z = np.concatenate([x0.ravel(), np.zeros(10)])
        for k in range(30):
            z = Ms[seq[t, k]] @ z
            assert np.allclose(sim.x[k + 1, :, t], z[:10].reshape(5, 2), rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("observer", ["full", "reduced"])
def test_statistics_mode_on_a_digraph_keeps_the_disagreement(observer):
    """record="stats" removes a common trajectory each step (any graph: equal estimates send u = 0)."""
    if observer == "full":
        d = _design(UNBALANCED)
    else:
        ex = example2()
        base = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha,
                          observer="reduced", T=ex.T)
        N = base.network.N
        G = nx.DiGraph(dp.as_network(ex.graph).adjacency.toarray().T)  # edge j -> i for a_ij > 0
        u, v = next(iter(G.edges))
        G.remove_edge(u, v)  # one link heard one way only: no longer symmetric
        net = dp.as_network(G)
        assert net.directed
        d = replace(base, network=net)
        assert N == net.N
    full = simulate(d, steps=40, trials=5, rng=6)
    stats = simulate(d, steps=40, trials=5, rng=6, record="stats")
    x = full.x
    dev = np.sum((x - x.mean(axis=1, keepdims=True)) ** 2, axis=(1, 3))
    assert np.allclose(stats.consensus_trials, dev, rtol=1e-7, atol=1e-12)
    assert np.allclose(stats.observer_trials, full.observer_trials, rtol=1e-7, atol=1e-12)


# --------------------------------------------------------------------------- the spectrum figure


def test_spectrum_figure_draws_the_complex_eigenvalues_and_the_region_polygon():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dpdesign import plots

    d = _design(UNBALANCED)
    fig, ax = plt.subplots()
    try:
        plots.plot_spectrum(d, ax=ax)
        lines = {ln.get_gid(): ln for ln in ax.get_lines() if ln.get_gid()}  # the legend is per graph: lines are named by gid
        eig = next(ln for label, ln in lines.items() if "eigenvalues" in label)
        drawn = np.asarray(eig.get_xdata()) + 1j * np.asarray(eig.get_ydata())
        want = UNBALANCED.eigenvalues[1:]
        assert drawn.size == np.unique(np.round(want, 12)).size
        assert all(np.min(np.abs(drawn - w)) < 1e-9 for w in want)  # every eigenvalue, complex ones included
        poly = next(ln for label, ln in lines.items() if "region" in label)
        z = np.asarray(poly.get_xdata()) + 1j * np.asarray(poly.get_ydata())
        assert z[0] == z[-1] and set(np.round(z[:-1], 12)) == set(np.round(UNBALANCED.region, 12))
        assert any("rho(A - lambda BK) = 1" in t.get_text() for t in ax.get_legend().get_texts())
        # the region must lie inside the drawn stability boundary: rho < 1 at every vertex
        BK = d.system.B @ d.K
        assert max(np.max(np.abs(np.linalg.eigvals(d.system.A - v * BK))) for v in UNBALANCED.region) < 1
    finally:
        plt.close(fig)
    with pytest.raises(dp.DpdesignInputError, match="design"):
        plots.plot_spectrum("graph")


# --------------------------------------------------------------------------- random digraphs and switching


from hypothesis import given  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@st.composite
def digraph_sets(draw):
    """2-3 random weighted digraphs over N agents, each with a directed spanning tree from agent 0."""
    N = draw(st.integers(3, 7))
    count = draw(st.integers(1, 3))
    graphs = []
    for _ in range(count):
        G = nx.DiGraph()
        G.add_nodes_from(range(N))
        for child in range(1, N):  # a tree: every agent hears an earlier one
            G.add_edge(draw(st.integers(0, child - 1)), child, weight=draw(st.floats(0.2, 2.0)))
        for _ in range(draw(st.integers(0, N))):
            u, v = draw(st.integers(0, N - 1)), draw(st.integers(0, N - 1))
            if u != v:
                G.add_edge(u, v, weight=draw(st.floats(0.2, 2.0)))
        graphs.append(G)
    seed = draw(st.integers(0, 2**31))
    return N, graphs, seed


@given(digraph_sets())
def test_random_switching_digraphs_equal_the_kronecker_products(case):
    N, graphs, seed = case
    rng = np.random.default_rng(seed)
    sw = as_switching_network(graphs)
    ex = example1()
    base = dp.analyze(ex.A, ex.B, ex.C, nx.complete_graph(N), K=ex.K, L=ex.L, g=0.93, c=1.2, m=ex.m, alpha=ex.alpha)
    d = replace(base, K=rng.uniform(-0.3, 0.3, (2, 2)), L=rng.uniform(-0.5, 0.5, (2, 1)), c=np.zeros(N))
    steps, trials = 12, 3
    seq = rng.integers(0, sw.count, size=(trials, steps))
    x0 = rng.standard_normal((N, 2))
    sim = simulate(d, steps=steps, trials=trials, rng=0, x0=x0, switching=(sw, seq))
    Ms = [closed_loop(d, net.adjacency.toarray()) for net in sw.graphs]
    for t in range(trials):
        z = np.concatenate([x0.ravel(), np.zeros(2 * N)])
        for k in range(steps):
            z = Ms[seq[t, k]] @ z
            assert np.allclose(sim.x[k + 1, :, t], z[: 2 * N].reshape(N, 2), rtol=1e-9, atol=1e-9)
