"""Consensus under arbitrary switching: certificates against vectorised random-switching simulations.

The simulations use the full (N n) x (N n) Kronecker closed loops ``I (x) A - L_l (x) BK``
of each graph, not the per-eigenvalue or reduced matrices of the code.  Disagreement
coordinates are re-projected after every step (linearity: the agreement component
never feeds back into them) and renormalised (the ratio V(k+1)/V(k) is scale-free),
so 200 steps neither underflow nor cancel.
"""

import networkx as nx
import numpy as np
import pytest

from dpdesign.core.errors import NotConsensusableError
from dpdesign.model.switching import as_switching_network
from dpdesign.synthesis import SwitchingConsensus, switching_consensus_certificate, switching_consensus_gain
from dpdesign.synthesis.switched import reduced_laplacian

TRIALS, STEPS = 2000, 200
A2 = np.array([[1.2, 0.3], [0.0, 0.9]])
B2 = np.array([[1.0], [0.5]])


def _kron_loops(A, B, K, sw) -> np.ndarray:
    return np.stack([np.kron(np.eye(sw.N), A) - np.kron(g.laplacian.toarray(), B @ K) for g in sw.graphs])


def _worst_ratio(loops, project, lift, weight, seq) -> float:
    """max over trials and steps of V(k+1)/V(k), V(z) = z' weight z, z(k+1) = project M_sigma lift z(k)."""
    rng = np.random.default_rng(7)
    z = rng.standard_normal((seq.shape[0], project.shape[0]))
    steps = np.einsum("ij,ljk,km->lim", project, loops, lift)  # the exact step in z-coordinates, per graph
    V = np.einsum("ti,ij,tj->t", z, weight, z)
    worst = 0.0
    for k in range(seq.shape[1]):
        z = np.einsum("tij,tj->ti", steps[seq[:, k]], z)
        Vn = np.einsum("ti,ij,tj->t", z, weight, z)
        worst = max(worst, float(np.max(Vn / V)))
        scale = np.sqrt(Vn)
        z, V = z / scale[:, None], np.ones_like(Vn)
    return worst


def _undirected_set():
    return as_switching_network([nx.cycle_graph(6), nx.circulant_graph(6, [1, 2]), nx.wheel_graph(6), nx.complete_bipartite_graph(3, 3)])


def _directed_set():
    G1 = nx.DiGraph([(0, 1), (1, 2), (2, 3), (3, 0), (0, 2)])
    G2 = nx.DiGraph([(1, 0), (2, 1), (3, 2), (0, 3), (1, 3)])
    G3 = nx.Graph([(0, 1), (1, 2), (2, 3)])
    return as_switching_network([G1, G2, G3])


@pytest.mark.parametrize("method", ["riccati", "lmi"])
def test_undirected_switching_contracts_at_the_certified_rate(method):
    sw = _undirected_set()
    A, B = np.array([[1.1, 0.2], [0.0, 0.8]]), B2
    gain = switching_consensus_gain(A, B, sw, method=method)
    cert = gain.switching
    assert isinstance(cert, SwitchingConsensus) and cert.proven and cert.method == "common-lyapunov"
    assert gain.proven and gain.certified_radius == cert.radius < 1
    N, n = sw.N, A.shape[0]
    Pi = np.kron(np.eye(N) - np.ones((N, N)) / N, np.eye(n))
    weight = np.kron(np.eye(N), cert.lyapunov)
    seq = sw.sequence(STEPS, rng=3, trials=TRIALS)
    ratio = _worst_ratio(_kron_loops(A, B, gain.K, sw), Pi, Pi, Pi @ weight @ Pi, seq)
    assert ratio <= cert.radius**2 + 1e-9
    assert cert.periodic_lower_bound <= cert.radius + 1e-12
    # The per-graph radii are the Kronecker closed loops' rates on the disagreement subspace.
    for rad, M in zip(cert.per_graph_radius, _kron_loops(A, B, gain.K, sw)):
        assert rad == pytest.approx(np.max(np.abs(np.linalg.eigvals(Pi @ M @ Pi))), rel=1e-8)


@pytest.mark.parametrize("method", ["riccati", "lmi"])
def test_directed_switching_contracts_at_the_network_certificate_rate(method):
    sw = _directed_set()
    gain = switching_consensus_gain(A2, B2, sw, method=method)
    cert = gain.switching
    assert cert.proven and cert.method == "network-lyapunov", cert.proof
    N, n = sw.N, A2.shape[0]
    Q = np.kron(np.hstack([np.eye(N - 1), -np.ones((N - 1, 1))]), np.eye(n))
    R = np.kron(np.vstack([np.eye(N - 1), np.zeros((1, N - 1))]), np.eye(n))  # Q R = I: lift with x_N = 0
    seq = sw.sequence(STEPS, rng=4, trials=TRIALS)
    ratio = _worst_ratio(_kron_loops(A2, B2, gain.K, sw), Q, R, cert.lyapunov, seq)
    assert ratio <= cert.radius**2 + 1e-9
    assert max(cert.per_graph_radius) <= cert.periodic_lower_bound + 1e-12 <= cert.radius + 1e-12


def test_stable_graphs_whose_switching_diverges_are_refused():
    # Two weighted directed chains (trees): each I - L has eigenvalues 1 - d_i, all inside the unit disc...
    W1, W2 = np.zeros((3, 3)), np.zeros((3, 3))
    W1[2, 0], W1[1, 2] = 1.9, 0.8  # 0 -> 2 -> 1
    W2[2, 1], W2[0, 2] = 1.7, 1.2  # 1 -> 2 -> 0
    sw = as_switching_network([W1, W2])
    one = np.eye(1)
    cert = switching_consensus_certificate(one, one, one, sw)
    for W in (W1, W2):
        L = np.diag(W.sum(1)) - W
        assert np.max(np.abs(np.linalg.eigvals(np.eye(2) - reduced_laplacian(L)))) < 1
    # ...but alternating them diverges: an independent simulation of the full system.
    loops = [np.eye(3) - (np.diag(W.sum(1)) - W) for W in (W1, W2)]
    x = np.array([1.0, 0.0, -1.0])
    for k in range(60):
        x = loops[k % 2] @ x
    assert np.ptp(x) > 1e10
    assert not cert.proven and np.isnan(cert.radius) and cert.lyapunov is None
    assert cert.worst_graph_radius < 1 <= cert.periodic_lower_bound
    assert "switching defeats consensus" in cert.proof
    assert cert.periodic_lower_bound == pytest.approx(np.max(np.abs(np.linalg.eigvals(loops[1] @ loops[0])))**0.5, rel=1e-9)


def test_the_undirected_certificate_accepts_a_given_gain_and_its_p():
    sw = _undirected_set()
    K = np.array([[0.3]])
    cert = switching_consensus_certificate(np.array([[1.0]]), np.array([[1.0]]), K, sw)
    lam = np.concatenate([np.linalg.eigvalsh(g.laplacian.toarray())[1:] for g in sw.graphs])
    assert cert.proven and cert.radius == pytest.approx(np.max(np.abs(1 - 0.3 * lam)), rel=1e-6)


def test_a_large_directed_set_is_not_claimed():
    ring = nx.DiGraph([(i, (i + 1) % 400) for i in range(400)] + [(i, (i + 2) % 400) for i in range(400)])
    sw = as_switching_network([ring, nx.cycle_graph(400)])
    K = np.array([[0.3]])
    cert = switching_consensus_certificate(np.array([[0.5]]), np.array([[1.0]]), K, sw)
    assert not cert.proven and "not proven" in cert.proof


def test_product_certificate_bounds_every_switched_product():
    from dpdesign.synthesis.switched import _product_certificate
    M1 = np.array([[0.5, 0.8], [0.0, 0.5]])
    D = np.diag([1.0, -1.0])
    mats = [M1, D @ M1 @ D]
    assert np.linalg.norm(M1, 2) > 1  # the identity is no one-step Lyapunov matrix
    rho, P, k = _product_certificate(mats, [np.eye(2)])
    assert k == 2 and rho < 1
    # Brute force: every product of k factors has 2-norm <= rho^k, and random signals obey
    # ||Pi_t|| <= C rho^t with C = max_(j < k) max ||Pi_j|| rho^-j (the extremal norm's constant).
    for a in mats:
        for b in mats:
            assert np.linalg.norm(a @ b, 2) <= rho**2 * (1 + 1e-12)
    C = max(1.0, max(np.linalg.norm(M, 2) for M in mats) / rho)
    seq = np.random.default_rng(0).integers(0, 2, (500, 40))
    prods = np.broadcast_to(np.eye(2), (500, 2, 2)).copy()
    stack = np.stack(mats)
    for t in range(40):
        prods = stack[seq[:, t]] @ prods
        assert np.max(np.linalg.norm(prods, 2, axis=(1, 2))) <= C * rho ** (t + 1) * (1 + 1e-9)


def test_a_single_directed_graph_is_certified_by_its_own_stein_matrix():
    ring = nx.DiGraph([(i, (i + 1) % 5) for i in range(5)] + [(0, 2)])
    sw = as_switching_network([ring])
    K = np.array([[0.4]])
    cert = switching_consensus_certificate(np.array([[1.0]]), np.array([[1.0]]), K, sw)
    lam = np.linalg.eigvals(sw.graphs[0].laplacian.toarray())
    lam = lam[np.abs(lam) > 1e-9]
    assert cert.proven and cert.radius < 1
    assert cert.periodic_lower_bound == pytest.approx(np.max(np.abs(1 - 0.4 * lam)), rel=1e-9)


def test_switching_design_refusals_name_the_numbers():
    sw = as_switching_network([nx.path_graph(8), nx.complete_graph(8)])
    A, B = np.array([[1.5]]), np.array([[1.0]])
    with pytest.raises(NotConsensusableError) as info:
        switching_consensus_gain(A, B, sw, method="riccati")
    msg = str(info.value)
    assert "gamma* = 0.555556" in msg and "method='lmi'" in msg
    with pytest.raises(NotConsensusableError) as info:
        switching_consensus_gain(A, B, sw, method="lmi")
    assert "infeasible LMI" in str(info.value) and "max |lambda| = 8" in str(info.value)


@pytest.mark.parametrize("K, match", [(np.array([[np.nan]]), "finite"), (np.ones((2, 2)), "shapes"), ("x", "numeric")])
def test_bad_gains_are_refused_with_an_explanation(K, match):
    from dpdesign.core.errors import DpdesignInputError
    with pytest.raises(DpdesignInputError, match=match):
        switching_consensus_certificate(np.eye(1), np.eye(1), K, _undirected_set())
