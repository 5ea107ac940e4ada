import networkx as nx
import numpy as np
import pytest
import scipy.sparse as sp

import dpdesign as dp
from dpdesign.network import _extreme_eigenvalues, as_network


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
        (nx.DiGraph([(0, 1), (1, 0)]), "undirected"),
        ([[0, 1], [0, 0]], "symmetric"),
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


def test_sparse_extremes_match_dense(rng):
    G = nx.connected_watts_strogatz_graph(400, 6, 0.2, seed=3)
    dense = np.linalg.eigvalsh(nx.laplacian_matrix(G).toarray().astype(float))
    lap = sp.csr_array(nx.laplacian_matrix(G).astype(float))
    l2, ln = _extreme_eigenvalues(lap)
    assert l2 <= dense[1] + 1e-9 and dense[1] - l2 < 1e-5
    assert ln >= dense[-1] - 1e-9 and ln - dense[-1] < 1e-5
