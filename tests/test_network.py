import networkx as nx
import numpy as np
import pytest
import scipy.sparse as sp

import dpdesign as dp
from dpdesign.model.network import as_network, spectral_bounds
from dpdesign.model.network import graph as graph_module
from dpdesign.model.network.lanczos import kw_epsilon, kw_steps


def test_petersen_spectrum_closed_form():
    net = as_network(nx.petersen_graph())
    assert np.isclose(net.lambda_2, 2) and np.isclose(net.lambda_N, 5)
    assert np.allclose(net.distinct_degrees, [3])


def test_weighted_adjacency_matrix():
    W = np.array([[0, 2.0, 0], [2.0, 0, 0.5], [0, 0.5, 0]])
    net = as_network(W)
    assert np.allclose(net.degrees, [2, 2.5, 0.5])
    assert np.allclose(net.eigenvalues, np.linalg.eigvalsh(np.diag(W.sum(1)) - W))


@pytest.mark.parametrize(
    "graph, match",
    [
        (nx.DiGraph([(0, 1), (2, 1)]), "spanning tree"),
        ([[0, 0, 0], [1, 0, 1], [0, 0, 0]], "cannot reach agent 2[.]"),
        ([[1, 1], [1, 0]], "self-loops"),
        ([[0, -1], [-1, 0]], "nonnegative"),
        ([[0, 1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 1], [0, 0, 1, 0]], "connected"),
        ([[0]], "at least 2"),
        ("ring", "networkx graph or a numeric"),
    ],
)
def test_bad_graphs(graph, match):
    with pytest.raises(dp.GraphError, match=match):
        as_network(graph)


def test_a_budget_passed_as_the_graph_is_named_for_what_it_is():
    """design_gains(A, B, C, 5.0, G): the error says a number came where the graph goes, and the argument order."""
    with pytest.raises(dp.GraphError) as err:
        dp.design_gains(np.eye(2), np.eye(2), np.eye(2), 5.0, nx.petersen_graph())
    assert "found the number 5.0" in str(err.value) and "design_gains(A, B, C, graph, eps_star" in str(err.value)
    with pytest.raises(dp.GraphError, match="DiGraph, an N x N adjacency array, or a list of them for a switching"):
        as_network("petersen")


def _adjacency(G):
    return sp.csr_array(nx.to_scipy_sparse_array(G, format="csr", dtype=float))


@pytest.mark.parametrize("G", [nx.connected_watts_strogatz_graph(400, 6, 0.2, seed=3), nx.random_regular_graph(4, 300, seed=1),
                               nx.barbell_graph(30, 5), nx.path_graph(60)])
def test_sparse_bounds_hold_against_the_dense_spectrum(G):
    adj = _adjacency(G)
    deg = adj.sum(axis=1)
    dense = np.linalg.eigvalsh(nx.laplacian_matrix(G).toarray().astype(float))
    b = spectral_bounds(adj, deg)
    assert 0 < b.lambda_2_lower <= dense[1] <= b.lambda_2_estimate + 1e-9
    assert b.lambda_N_upper >= dense[-1]
    assert "Gershgorin" in b.proof and "lambda_2 >=" in b.proof


def test_weighted_bounds_hold(rng):
    G = nx.random_regular_graph(5, 200, seed=4)
    for u, v in G.edges:
        G[u][v]["weight"] = float(rng.uniform(0.1, 3.0))
    adj = _adjacency(G)
    dense = np.linalg.eigvalsh((sp.diags_array(adj.sum(axis=1)) - adj).toarray())
    b = spectral_bounds(adj, adj.sum(axis=1))
    assert b.lambda_2_lower <= dense[1] and b.lambda_N_upper >= dense[-1]


def test_kuczynski_wozniakowski_epsilon_meets_its_probability():
    # the failure probability 1.648 sqrt(N) exp(-sqrt(eps)(2k - 1)) at the eps returned (k - 1 steps) is <= delta
    for N, k, delta in ((10**4, 100, 1e-9), (10**6, 400, 1e-6)):
        eps = kw_epsilon(N, k, delta)
        assert 1.648 * np.sqrt(N) * np.exp(-np.sqrt(eps) * (2 * k - 1)) <= delta


def test_large_graph_records_a_proof_without_warnings(monkeypatch):
    import warnings

    monkeypatch.setattr(graph_module, "DENSE_SPECTRUM_LIMIT", 100)
    G = nx.random_regular_graph(6, 500, seed=2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        net = as_network(G)
    dense = np.linalg.eigvalsh(nx.laplacian_matrix(G).toarray().astype(float))
    assert not net.spectrum_exact and net.eigenvalues is None
    assert net.lambda_2 <= dense[1] and net.lambda_N >= dense[-1]
    assert "probability" in net.spectrum_proof
    assert as_network(nx.petersen_graph()).spectrum_exact


def test_network_arrays_are_read_only():
    net = as_network(nx.petersen_graph())
    for arr in (net.degrees, net.distinct_degrees, net.degree_index, net.eigenvalues,
                net.adjacency.data, net.adjacency.indices, net.adjacency.indptr):
        with pytest.raises(ValueError):
            arr[0] = 7


def test_user_sparse_matrix_stays_writable():
    W = sp.csr_array(nx.to_scipy_sparse_array(nx.cycle_graph(5), format="csr", dtype=float))
    as_network(W)
    W.data[0] = 1.0  # the network keeps its own copy


def test_networkx_conversion_matches_networkx():
    G = nx.MultiGraph([(0, 1), (0, 1), (1, 2), (2, 3)])
    G.add_edge(3, 0, weight=2.5)
    H = nx.relabel_nodes(G, {0: "a", 1: "b", 2: "c", 3: "d"})
    for graph in (G, H):
        expected = nx.to_scipy_sparse_array(graph, weight="weight", dtype=float).toarray()
        assert np.array_equal(as_network(graph).adjacency.toarray(), expected)


def testkw_steps_invertskw_epsilon():
    for N, eps in ((10**4, 0.01), (10**6, 1e-4)):
        k = int(np.ceil(kw_steps(N, eps, 1e-9)))
        assert kw_epsilon(N, k, 1e-9) <= eps < kw_epsilon(N, k - 1, 1e-9)


def test_hopeless_certificate_stops_early_on_mohar():
    G = nx.path_graph(3000)  # lambda_2 ~ 1e-6 against sigma = 4: no randomised bound within the step cap
    b = spectral_bounds(_adjacency(G), _adjacency(G).sum(axis=1))
    import re

    assert "Mohar" in b.proof and int(re.search(r"after (\d+) steps", b.proof).group(1)) < 1500
    assert 0 < b.lambda_2_lower <= 2 - 2 * np.cos(np.pi / 3000)
