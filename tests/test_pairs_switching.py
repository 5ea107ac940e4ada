"""Pair losses and the worst-pair search with time-varying degrees, against a naive simulation written here."""

import dataclasses

import networkx as nx
import numpy as np
import pytest

import dpdesign as dp
from dpdesign.core.errors import DpdesignInputError
from dpdesign.examples import example1
from dpdesign.model.network import as_network
from dpdesign.analysis.pairs import impulse_response, pair_loss, pair_losses, search_worst_pair, worst_pair
from dpdesign.model.switching import as_switching_network


def full_design(g=0.9):
    A = np.array([[0.9, 0.3, 0.0], [-0.2, 0.7, 0.25], [0.1, 0.0, 0.8]])
    B = np.array([[0.0], [0.4], [1.0]])
    C = np.array([[1.0, 0.0, 0.5]])
    K = np.array([[0.05, 0.1, 0.12]])
    L = np.array([[0.3], [0.1], [0.2]])
    return dp.analyze(A, B, C, nx.path_graph(4), K=K, L=L, g=g, c=1.3, m=0.8, alpha=0.5)


def reduced_design(g=0.85):
    A = np.array([[0.8, 0.2, 0.1], [0.1, 0.9, 0.0], [0.3, -0.2, 0.7]])
    B = np.array([[0.2], [1.0], [0.5]])
    C = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    K = np.array([[0.05, 0.08, 0.04]])
    L = np.array([[0.1, 0.05]])
    return dp.analyze(A, B, C, nx.path_graph(4), K=K, L=L, T=np.eye(3), g=g, c=1.0, m=1.0, alpha=0.4, observer="reduced")


def naive_full(d, agent, dy, degs, steps=2500):
    """x(k+1) = (A - LC - d(k) BK) x(k) + L dy(k), loss sum_k ||x(k)||_1 / (c g^k), one step at a time."""
    A, B, C, K, L = d.system.A, d.system.B, d.system.C, d.K, d.L
    g, c = float(d.g[agent]), float(d.c[agent])
    x, total = np.zeros(A.shape[0]), 0.0
    for k in range(steps):
        total += np.abs(x).sum() / (c * g**k)
        u = dy[k] if k < len(dy) else np.zeros(C.shape[0])
        x = (A - L @ C - degs[k % len(degs)] * B @ K) @ x + L @ u
    return total


def naive_reduced(d, agent, dy, degs, steps=2500):
    """The reduced-order difference dynamics of the privacy module: x+ = F(d) x + G(d) dy(k) + E dy(k+1), beta = [x; dy]."""
    from dpdesign.privacy import reduced_order_dynamics

    dyn = reduced_order_dynamics(d.coordinates, d.K, d.L, np.asarray(degs, float))
    g, c = float(d.g[agent]), float(d.c[agent])
    q = dyn.G.shape[2]
    pad = np.zeros((steps + 2, q))
    pad[: len(dy)] = dy
    x, total = np.zeros(dyn.F.shape[1]), 0.0
    for k in range(steps):
        total += (np.abs(x).sum() + np.abs(pad[k]).sum()) / (c * g**k)
        j = k % len(degs)
        x = dyn.F[j] @ x + dyn.G[j] @ pad[k] + dyn.E[j] @ pad[k + 1]
    return total


@pytest.mark.parametrize("degs", [[1.0], [2.0, 1.0], [1.0, 3.0, 2.0], [3.0, 3.0, 1.0, 2.0, 1.0]])
def test_full_order_losses_match_naive_simulation(rng, degs):
    d = full_design()
    dy = rng.normal(size=(3, 17, 1))
    got = pair_losses(d, 1, dy, degrees=degs)
    want = [naive_full(d, 1, dy[r], degs) for r in range(3)]
    np.testing.assert_allclose(got, want, rtol=1e-10)


@pytest.mark.parametrize("degs", [[1.0], [2.0, 1.0], [1.0, 3.0, 2.0]])
def test_reduced_order_losses_match_naive_simulation(rng, degs):
    d = reduced_design()
    dy = rng.normal(size=(2, 9, 2))
    got = pair_losses(d, 0, dy, degrees=degs)
    want = [naive_reduced(d, 0, dy[r], degs) for r in range(2)]
    np.testing.assert_allclose(got, want, rtol=1e-10)


def test_constant_degrees_equal_fixed_losses(rng):
    for d in (full_design(), reduced_design()):
        dy = rng.normal(size=(4, 12, d.system.q))
        for agent in range(d.network.N):
            fixed = pair_losses(d, agent, dy)
            np.testing.assert_allclose(pair_losses(d, agent, dy, degrees=[d.network.degrees[agent]]), fixed, rtol=1e-13)
            # a constant sequence written with period 3 is the same signal
            np.testing.assert_allclose(pair_losses(d, agent, dy, degrees=[d.network.degrees[agent]] * 3), fixed, rtol=1e-11)


def test_bound_brackets_the_loss(rng):
    d = full_design(g=0.97)
    dy = rng.normal(size=(2, 5, 1))
    loss, upper = pair_losses(d, 0, dy, with_bound=True, degrees=[1.0, 3.0])
    assert np.all(loss <= upper) and np.all(upper <= loss * (1 + 1e-10))


def test_search_with_degrees_is_a_real_pair_and_beats_fixed_starts():
    d = full_design()
    degs = np.array([3.0, 1.0])
    found = search_worst_pair(d, 0, rng=0, degrees=degs)
    assert found.loss == pytest.approx(naive_full(d, 0, found.dy, degs), rel=1e-9)
    assert np.array_equal(found.degrees, degs)
    # the constant-degree search through degrees= is the fixed search
    fixed = search_worst_pair(d, 0, rng=0)
    same = search_worst_pair(d, 0, rng=0, degrees=[d.network.degrees[0]])
    assert same.loss == pytest.approx(fixed.loss, rel=1e-12)
    loss, dy = worst_pair(d, 0, rng=0, degrees=degs)
    assert loss == pytest.approx(found.loss, rel=1e-12)


def test_search_with_onset_shifts_the_phase():
    d = dataclasses.replace(full_design(), max_onset=3)
    degs = np.array([1.0, 3.0])
    found = search_worst_pair(d, 0, rng=0, degrees=degs)
    assert found.onset == 3 and np.all(found.dy[:3] == 0)
    assert found.loss == pytest.approx(naive_full(d, 0, found.dy, degs), rel=1e-9)


def test_impulse_response_phases_match_simulation():
    d = full_design()
    degs = np.array([1.0, 3.0, 2.0])
    resp = impulse_response(d, 0, degrees=degs, steps=40)
    assert resp.period == 3
    for phase in range(3):
        # an impulse e_0 at step s = 3 + phase (phase s % 3) seen t steps later, scaled by g^-t
        s = 3 + phase
        dy = np.zeros((s + 1, 1))
        dy[s, 0] = 1.0
        A, B, C, K, L = d.system.A, d.system.B, d.system.C, d.K, d.L
        x = np.zeros(3)
        states = []
        for k in range(s + 40):
            if k >= s:
                states.append(x.copy())
            u = dy[k] if k < len(dy) else np.zeros(1)
            x = (A - L @ C - degs[k % 3] * B @ K) @ x + L @ u
        want = np.array(states)[:40] / d.g[0] ** np.arange(40)[:, None]
        np.testing.assert_allclose(resp.lag_at(s)[:, :, 0], want, rtol=1e-10, atol=1e-14)


def test_sequence_reads_the_degree_table():
    d = full_design()
    sw = as_switching_network([nx.path_graph(4), nx.star_graph(3)])
    dsw = dataclasses.replace(d, network=sw)
    dy = np.array([[0.5], [-0.25]])
    # agent 0: degree 1 in the path, 3 in the star
    assert pair_loss(dsw, 0, dy, sequence=[1, 0]) == pytest.approx(naive_full(d, 0, dy, [3.0, 1.0]), rel=1e-10)
    assert pair_loss(dsw, 0, dy, degrees=[3.0, 1.0]) == pytest.approx(pair_loss(dsw, 0, dy, sequence=[1, 0]), rel=1e-14)
    with pytest.raises(DpdesignInputError, match="degrees"):
        pair_loss(dsw, 0, dy)  # a switching design needs the signal
    with pytest.raises(DpdesignInputError, match="sequence"):
        pair_loss(dsw, 0, dy, sequence=[2])
    with pytest.raises(DpdesignInputError, match="sequence"):
        pair_loss(d, 0, dy, sequence=[0])  # a fixed design has no degree table


@pytest.mark.parametrize("bad", [[], [-1.0], [np.nan], [[1.0, 2.0]], "abc"])
def test_bad_degrees_are_refused(bad):
    with pytest.raises(DpdesignInputError, match="degrees"):
        pair_loss(full_design(), 0, [[0.1]], degrees=bad)


def test_directed_fixed_graph_uses_in_degree(rng):
    """A fixed digraph: the pair losses are those of the constant in-degree (weights of the edges into the agent)."""
    ex = example1()
    d = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha)
    G = nx.DiGraph()
    G.add_weighted_edges_from([(0, 1, 1.0), (1, 2, 1.0), (2, 0, 1.0), (0, 2, 2.0)] + [(i, i + 1, 1.0) for i in range(2, 9)])
    net = as_network(G)
    dd = dataclasses.replace(d, network=net)
    dy = rng.normal(size=(2, 6, d.system.q))
    indeg = np.array([G.in_degree(i, weight="weight") for i in range(10)], float)  # edge j -> i: i hears j
    for agent in (0, 2, 9):
        assert net.degrees[agent] == pytest.approx(indeg[agent])
        got = pair_losses(dd, agent, dy)
        want = [naive_full(d, agent, dy[r], [indeg[agent]]) for r in range(2)]
        np.testing.assert_allclose(got, want, rtol=1e-10)


def test_agent_classes_on_switching_graphs():
    from dpdesign.analysis.pairs import agent_classes

    d = full_design()
    assert agent_classes(d) == [(0, 3), (1, 2)]  # path of 4: degrees 1, 2, 2, 1
    sw = as_switching_network([nx.path_graph(4), nx.star_graph(3)])  # star: 3, 1, 1, 1
    assert agent_classes(dataclasses.replace(d, network=sw)) == [(0,), (1, 2), (3,)]


def test_long_periods_price_exactly(rng):
    """A period of 4096 steps (a finite signal then held) matches the naive simulation."""
    d = full_design()
    degs = np.full(4096, 2.0)
    degs[:7] = [1.0, 3.0, 3.0, 1.0, 2.0, 3.0, 1.0]
    dy = rng.normal(size=(1, 7, 1))
    got = pair_losses(d, 0, dy, degrees=degs)
    assert got[0] == pytest.approx(naive_full(d, 0, dy[0], degs, steps=3000), rel=1e-10)
    with pytest.raises(DpdesignInputError, match="period"):
        search_worst_pair(d, 0, degrees=degs)
