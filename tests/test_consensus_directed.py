"""Consensus gains on directed graphs, checked against the full Kronecker closed loop.

For a digraph with a directed spanning tree, the disagreement ``x - 1 (r' (x) I) x``
evolves by ``I (x) A - L (x) BK`` restricted to the complement of ``1 (x) R^n``; its
spectral radius is computed here from the (N n) x (N n) matrix through the reduced
Laplacian ``Lbar`` (``Q L = Lbar Q``, ``Q = [I_(N-1), -1]``), independent of the
per-eigenvalue code.
"""

import networkx as nx
import numpy as np
import pytest

import dpdesign
from dpdesign.network import as_network
from dpdesign.synthesis.consensus import consensus_radius, given_consensus_gain, lmi_consensus_gain, lyapunov_radius


def _ring_with_chords(N: int = 7) -> nx.DiGraph:
    G = nx.DiGraph()
    G.add_edges_from([(i, (i + 1) % N) for i in range(N)] + [(0, 3), (2, 5), (4, 1)])
    return G


def _unbalanced(rng) -> nx.DiGraph:
    G = nx.DiGraph()
    N = 6
    edges = [(0, 1), (1, 2), (2, 3), (3, 4), (4, 5), (5, 0), (0, 2), (3, 1), (5, 2)]
    G.add_weighted_edges_from([(j, i, float(w)) for (j, i), w in zip(edges, rng.uniform(0.3, 2.5, len(edges)))])
    return G


def _tree() -> nx.DiGraph:
    return nx.DiGraph([(0, 1), (0, 2), (1, 3), (1, 4), (2, 5)])


def _reduced_laplacian(net) -> np.ndarray:
    L = net.laplacian.toarray()
    N = L.shape[0]
    Q = np.hstack([np.eye(N - 1), -np.ones((N - 1, 1))])
    # Q L = Lbar Q; Q has the right inverse [I; 0] since Q [I; 0] = I and L 1 = 0.
    Lbar = Q @ L @ np.vstack([np.eye(N - 1), np.zeros((1, N - 1))])
    assert np.allclose(Q @ L, Lbar @ Q)
    return Lbar


def kron_disagreement_radius(A, B, K, net) -> float:
    """rho of the disagreement dynamics (I (x) A - Lbar (x) BK) from the full Kronecker matrix."""
    Lbar = _reduced_laplacian(net)
    M = np.kron(np.eye(Lbar.shape[0]), A) - np.kron(Lbar, B @ K)
    return float(np.max(np.abs(np.linalg.eigvals(M))))


def _pair(rng, n=3, r=1):
    A = rng.standard_normal((n, n))
    A *= 1.15 / np.max(np.abs(np.linalg.eigvals(A)))
    return A, rng.standard_normal((n, r))


def test_given_gain_on_a_digraph_is_proven_by_its_certificate_only(rng):
    net = as_network(_ring_with_chords())
    A, B = np.array([[1.2, 0.0], [0.0, 0.5]]), np.eye(2)
    K = lmi_consensus_gain(A, B, net).K
    gain = given_consensus_gain(A, B, K, net)
    assert not net.spectrum_exact
    assert gain.proven and gain.lyapunov is not None and gain.certified_radius < 1
    eig = np.linalg.eigvals(net.laplacian.toarray())
    eig = eig[np.abs(eig) > 1e-9]
    expected = max(np.max(np.abs(np.linalg.eigvals(A - lam * B @ K))) for lam in eig)
    assert gain.radius == pytest.approx(expected, rel=1e-9)
    assert gain.radius == pytest.approx(kron_disagreement_radius(A, B, K, net), rel=1e-7)
    P, rc = gain.lyapunov, gain.certified_radius
    for lam in eig:
        Acl = A - lam * B @ K
        assert np.max(np.linalg.eigvalsh(Acl.conj().T @ P @ Acl - (rc**2 + 1e-9) * P)) <= 0


def test_a_gain_unstable_at_one_complex_eigenvalue_is_not_proven():
    net = as_network(_ring_with_chords())
    A, B = np.array([[1.0]]), np.array([[1.0]])
    eig = net.consensus_eigenvalues
    # k = 2 Re(l)/|l|^2 puts |1 - k l| = 1 exactly at l: pick the eigenvalue that fails first.
    k = float(np.min(2 * eig.real / np.abs(eig) ** 2)) * 1.05
    assert consensus_radius(A, B, np.array([[k]]), eig) > 1
    gain = given_consensus_gain(A, B, np.array([[k]]), net)
    assert not gain.proven


def test_analyze_accepts_a_digraph():
    A, B, C = np.array([[1.2, 0.0], [0.0, 0.5]]), np.eye(2), np.array([[1.0, 0.0]])
    G = _ring_with_chords()
    K = lmi_consensus_gain(A, B, as_network(G)).K
    d = dpdesign.analyze(A, B, C, G, K=K, L=np.array([[0.5], [0.45]]), g=0.9, c=1.0)
    assert d.consensus.proven
    assert d.consensus.radius < 1
