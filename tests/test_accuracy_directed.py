"""Accuracy on digraphs and switching graphs: the r-weighted agreement against independent computations.

The references are the exact second moments of the whole stacked closed loop (plant and
observer states of every agent, Kronecker form), noise-free runs whose agreement value is
known in closed form, and Monte Carlo runs of :func:`dpdesign.simulate`.
"""

import json
import re
from dataclasses import replace

import networkx as nx
import numpy as np
import pytest

import dpdesign as dp
from dpdesign.design.api import accuracy
from dpdesign.model.agreement import _directed_cost, _directed_ms, disagreement_cost, disagreement_ms
from dpdesign.examples import example1
from dpdesign.analysis.simulation import simulate
from dpdesign.model.switching import as_switching_network

I2 = np.eye(2)


def _digraph(edges):
    G = nx.DiGraph()
    G.add_weighted_edges_from(edges)
    return dp.as_network(G)


# an unbalanced digraph (a chord on a directed cycle): r is not uniform
UNBALANCED = [(0, 1, 1.0), (1, 2, 1.0), (2, 3, 1.0), (3, 4, 1.0), (4, 0, 1.0), (0, 2, 1.5)]
# a directed chain 0 -> 1 -> 2 -> 3 -> 4: a Jordan block (defective Laplacian), r = e_0
CHAIN = [(i, i + 1, 1.0) for i in range(4)]


def _integrator(net, *, c=1.0, g=0.9):
    """x(k+1) = x(k) + u(k), full state measured, K = 0.3 I, L = 0.5 I, on the given graph."""
    base = dp.analyze(I2, I2, I2, nx.complete_graph(net.N), K=0.3 * I2, L=0.5 * I2, g=g, c=1.0, m=1.0, alpha=0.5)
    design = replace(base, network=net, c=np.broadcast_to(np.asarray(c, float), (net.N,)).copy())
    lam = net.eigenvalues[1:]
    assert np.max(np.abs(1 - 0.3 * lam)) < 1  # every disagreement mode I - 0.3 lambda I is stable
    return design


def _example(net):
    """Example 1's plant and gains (A = diag(1.2, 0.5), unstable) on a digraph with edge weight 3."""
    ex = example1()
    base = dp.analyze(ex.A, ex.B, ex.C, nx.complete_graph(net.N), K=ex.K, L=ex.L, g=0.93, c=1.2, m=ex.m, alpha=ex.alpha)
    lam = net.eigenvalues[1:]
    BK = ex.B @ ex.K
    assert max(np.max(np.abs(np.linalg.eigvals(ex.A - l * BK))) for l in lam) < 1
    return replace(base, network=net, c=np.linspace(1.0, 1.5, net.N), g=np.linspace(0.9, 0.95, net.N))


def kron_moments(design, steps):
    """E||r' x(k)||^2 and E sum_i ||x_i - mean x||^2 from x0 = 0 by the stacked covariance recursion."""
    net = design.network
    A, B, C, K, L = (np.asarray(M, float) for M in (design.system.A, design.system.B, design.system.C, design.K, design.L))
    N, n = net.N, A.shape[0]
    adj = net.adjacency.toarray()
    lap = np.diag(adj.sum(axis=1)) - adj
    BK = B @ K
    I = np.eye(N)
    top = np.hstack([np.kron(I, A), -np.kron(lap, BK)])
    bottom = np.hstack([np.kron(I, L @ C), np.kron(I, A - L @ C) - np.kron(lap, BK)])
    M = np.vstack([top, bottom])
    H = np.vstack([np.kron(adj, BK), np.kron(adj, BK)])  # the noise enters plant and observer through B u
    r = np.asarray(net.left_vector, float)
    Er = np.hstack([np.kron(r[None], np.eye(n)), np.zeros((n, N * n))])
    Pi = np.hstack([np.kron(I - np.ones((N, N)) / N, np.eye(n)), np.zeros((N * n, N * n))])
    S = np.zeros((2 * N * n, 2 * N * n))
    agree, dis = np.zeros(steps + 1), np.zeros(steps + 1)
    for k in range(steps):
        var = np.repeat(2.0 * design.noise_scale(k + 1)[k] ** 2, n)  # the schedule the design runs
        S = M @ S @ M.T + (H * var) @ H.T
        agree[k + 1] = np.trace(Er @ S @ Er.T)
        dis[k + 1] = np.trace(Pi @ S @ Pi.T)
    return agree, dis


@pytest.mark.parametrize("edges", [UNBALANCED, CHAIN], ids=["unbalanced", "chain"])
def test_noise_free_agreement_is_the_left_vector_average(edges):
    """x(k+1) = x(k) + u: r' x is invariant (r' L = 0, estimates cancel) and every agent reaches r' x(0)."""
    net = _digraph(edges)
    d = _integrator(net, c=0.0)
    x0 = np.random.default_rng(1).standard_normal((net.N, 2))
    sim = simulate(d, steps=200, trials=2, rng=0, x0=x0)
    r = net.left_vector
    assert not np.allclose(r, 1 / net.N) or edges is not UNBALANCED
    average = np.einsum("i,kitd->ktd", r, sim.x)
    assert np.allclose(average, (r @ x0)[None, None], atol=1e-12)
    assert np.allclose(sim.x[-1], (r @ x0)[None, None], atol=1e-9)
    if edges is UNBALANCED:  # the plain mean is not what they agree on
        assert np.max(np.abs(sim.x[0].mean(axis=0) - r @ x0)) > 1e-3


@pytest.mark.parametrize("edges", [UNBALANCED, CHAIN], ids=["unbalanced", "chain"])
@pytest.mark.parametrize("plant", ["integrator", "example1"])
def test_accuracy_on_digraphs_equals_the_stacked_closed_loop(edges, plant):
    weight = 1.0 if plant == "integrator" else 3.0
    net = _digraph([(i, j, weight * w) for i, j, w in edges])
    d = _integrator(net) if plant == "integrator" else _example(net)
    steps = 40
    acc = accuracy(d, steps=steps)
    agree, dis = kron_moments(d, steps)
    assert np.allclose(acc.weights, net.left_vector)
    assert np.allclose(acc.agreement_msd, agree, rtol=1e-9, atol=1e-12)
    # the stacked reference carries the unstable agreement (1.2^k) and subtracts it: 1e-8 relative noise
    assert np.allclose(acc.disagreement_ms, dis, rtol=1e-6, atol=1e-12)


def test_directed_disagreement_cost_is_the_sum_of_its_steps():
    net = _digraph(UNBALANCED)
    d = _integrator(net)
    G = d.K.copy()
    ms = disagreement_ms(I2, G, net, d.c, d.g, 800)
    assert disagreement_cost(I2, G, net, d.c, d.g) == pytest.approx(ms.sum(), rel=1e-9)


def test_the_directed_formula_agrees_with_the_modes_on_undirected_graphs():
    ex = example1()
    net = dp.as_network(nx.petersen_graph())
    G = ex.B @ ex.K
    c, g = np.linspace(1, 2, 10), np.linspace(0.9, 0.95, 10)
    eye = np.eye(2)
    assert np.allclose(_directed_ms(ex.A, G, net, c, g, 30, eye), disagreement_ms(ex.A, G, net, c, g, 30), rtol=1e-10)
    assert _directed_cost(ex.A, G, net, c, g, eye) == pytest.approx(disagreement_cost(ex.A, G, net, c, g), rel=1e-9)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # the accountant's own overflow on A = I
def test_large_digraphs_skip_the_disagreement_and_say_why():
    G = nx.DiGraph()
    G.add_weighted_edges_from([(i, (i + 1) % 80, 1.0) for i in range(80)] + [(0, 5, 1.0)])
    net = dp.as_network(G)
    d = _integrator(net)
    acc = accuracy(d, steps=5)
    assert acc.disagreement_ms is None and acc.disagreement_cost is None
    with pytest.raises(dp.DpdesignInputError, match="disagreement of a directed graph"):
        disagreement_ms(I2, d.K, net, d.c, d.g, 5)


def test_digraph_accuracy_matches_a_noise_only_simulation():
    net = _digraph([(i, j, 3.0 * w) for i, j, w in UNBALANCED])
    d = _example(net)
    steps, trials = 30, 4000
    acc = accuracy(d, steps=steps)
    sim = simulate(d, steps=steps, trials=trials, rng=3, x0=np.zeros((net.N, 2)))
    sq = np.sum(np.einsum("i,kitd->ktd", net.left_vector, sim.x) ** 2, axis=-1)
    for k in (10, 30):
        se = sq[k].std(ddof=1) / np.sqrt(trials)
        assert abs(sq[k].mean() - acc.agreement_msd[k]) < 4 * se


def test_verify_measures_the_weighted_agreement_on_a_digraph():
    from dpdesign.analysis.verification.checks import accuracy_check

    net = _digraph([(i, j, 3.0 * w) for i, j, w in UNBALANCED])
    d = _example(net)
    check = accuracy_check(d, 60, 400, np.random.default_rng(5))
    assert check.trials >= 50 and check.holds, check


# --------------------------------------------------------------------------- switching


def _switching_moments(design, steps):
    """E||r' x||^2 under iid uniform switching: the stacked second moment averaged over the graphs each step."""
    sw = design.network
    A, B, C, K, L = (np.asarray(M, float) for M in (design.system.A, design.system.B, design.system.C, design.K, design.L))
    N, n = sw.N, A.shape[0]
    BK, I = B @ K, np.eye(N)
    Ms, Hs = [], []
    for net in sw.graphs:
        adj = net.adjacency.toarray()
        lap = np.diag(adj.sum(axis=1)) - adj
        Ms.append(np.vstack([np.hstack([np.kron(I, A), -np.kron(lap, BK)]),
                             np.hstack([np.kron(I, L @ C), np.kron(I, A - L @ C) - np.kron(lap, BK)])]))
        Hs.append(np.vstack([np.kron(adj, BK), np.kron(adj, BK)]))
    r = np.asarray(sw.graphs[0].left_vector, float)
    Er = np.hstack([np.kron(r[None], np.eye(n)), np.zeros((n, N * n))])
    S = np.zeros((2 * N * n, 2 * N * n))
    out = np.zeros(steps + 1)
    for k in range(steps):
        var = np.repeat(2.0 * design.noise_scale(k + 1)[k] ** 2, n)  # the schedule the design runs
        # sigma(k) is independent of the state at k and of the noise: the moment averages over it
        S = sum(M @ S @ M.T + (H * var) @ H.T for M, H in zip(Ms, Hs)) / len(Ms)
        out[k + 1] = np.trace(Er @ S @ Er.T)
    return out


def test_switching_with_a_common_left_vector_equals_the_averaged_moments():
    ex = example1()
    sw = as_switching_network([nx.petersen_graph(), nx.complete_graph(10), nx.circulant_graph(10, [1, 2])])
    base = dp.analyze(ex.A, ex.B, ex.C, nx.petersen_graph(), K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha)
    d = replace(base, network=sw)
    acc = accuracy(d, steps=25)
    assert acc.disagreement_ms is None
    assert np.allclose(acc.agreement_msd, _switching_moments(d, 25), rtol=1e-9)
    # a Markov chain started in its stationary distribution has the same marginal: same numbers
    P = np.array([[0.5, 0.25, 0.25], [0.25, 0.5, 0.25], [0.25, 0.25, 0.5]])
    chain = replace(base, network=as_switching_network(list(sw.graphs), transition=P))
    assert np.allclose(accuracy(chain, steps=25).agreement_msd, acc.agreement_msd, rtol=1e-12)


@pytest.mark.parametrize("kind, match", [("signal", "given signal"), ("left", "left vectors that differ"),
                                         ("chain", "out of stationarity")])
def test_switching_whose_agreement_depends_on_the_sequence_is_refused(kind, match):
    ex = example1()
    base = dp.analyze(ex.A, ex.B, ex.C, nx.petersen_graph(), K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha)
    graphs = [nx.petersen_graph(), nx.complete_graph(10)]
    if kind == "signal":
        sw = as_switching_network(graphs, signal=[0, 1])
    elif kind == "chain":
        sw = as_switching_network(graphs, transition=[[0.9, 0.1], [0.1, 0.9]], initial=[1.0, 0.0])
    else:
        chord = nx.DiGraph(nx.complete_graph(10))
        chord.remove_edge(3, 0)
        sw = as_switching_network([nx.complete_graph(10), chord])
    with pytest.raises(dp.DpdesignInputError, match=match) as info:
        accuracy(replace(base, network=sw))
    assert "simulate" in str(info.value)
    if kind == "chain":  # the named start works: it is the chain's stationary law, here the uniform one
        initial = json.loads(re.search(r"initial=(\[[^\]]*\])", str(info.value)).group(1))
        assert initial == pytest.approx([0.5, 0.5], abs=1e-6)
        started = as_switching_network(graphs, transition=[[0.9, 0.1], [0.1, 0.9]], initial=initial)
        uniform = as_switching_network(graphs)
        np.testing.assert_allclose(accuracy(replace(base, network=started), steps=20).agreement_msd,
                                   accuracy(replace(base, network=uniform), steps=20).agreement_msd, rtol=1e-9)


def test_an_analyzed_digraph_design_matches_the_stacked_closed_loop_and_verifies():
    """dpdesign.analyze on a networkx DiGraph (complex spectrum): accuracy exact, verify's r-weighted check holds."""
    ex = example1()
    G = nx.DiGraph()
    G.add_weighted_edges_from([(i, j, 3.0 * w) for i, j, w in UNBALANCED])
    d = dp.analyze(ex.A, ex.B, ex.C, G, K=ex.K, L=ex.L, g=0.95, c=1.2, m=ex.m, alpha=ex.alpha)
    assert d.network.directed and d.consensus.proven
    acc = accuracy(d, steps=30)
    agree, dis = kron_moments(d, 30)
    assert np.allclose(acc.agreement_msd, agree, rtol=1e-9)
    assert np.allclose(acc.disagreement_ms, dis, rtol=1e-6)
    report = dp.verify(d, trials=100, steps=150, rng=0, audit_trials=0, search_agents=1)
    assert report.consensus.holds and report.accuracy.trials >= 50 and report.accuracy.holds
