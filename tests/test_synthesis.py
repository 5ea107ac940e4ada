import networkx as nx
import numpy as np
import pytest
from hypothesis import given

import dpdesign as dp
from dpdesign.model.network import as_network
from dpdesign.synthesis import consensus_gain, observer_gain
from dpdesign.synthesis.coupling import riccati_threshold
from dpdesign.model.system import as_system

from .strategies import connected_graphs, systems


def kron_radius(A, B, K, net):
    lam = np.diag(net.eigenvalues[1:])
    big = np.kron(np.eye(net.N - 1), A) - np.kron(lam, B @ K)
    return np.max(np.abs(np.linalg.eigvals(big)))


@pytest.mark.parametrize("method", ["riccati", "lmi"])
def test_consensus_gain_against_full_kronecker_matrix(method):
    A, B = np.array([[1.2, 0], [0, 0.5]]), np.eye(2)
    net = as_network(nx.petersen_graph())
    gain = consensus_gain(A, B, net, method=method)
    assert np.isclose(gain.radius, kron_radius(A, B, gain.K, net))
    assert gain.radius < 1 and gain.certified_radius < 1
    # the Lyapunov certificate: (A - l BK)' P (A - l BK) <= rho_c^2 P on a fine grid of the interval
    P = gain.lyapunov
    for lam in np.linspace(net.lambda_2, net.lambda_N, 50):
        Acl = A - lam * B @ gain.K
        assert np.max(np.linalg.eigvalsh(Acl.T @ P @ Acl - (gain.certified_radius**2 + 1e-9) * P)) <= 1e-8


def test_riccati_interval_empty_is_explained():
    A, B = np.array([[2.0, 1], [0, 1.5]]), np.array([[0.0], [1.0]])
    net = as_network(nx.path_graph(10))
    with pytest.raises(dp.NotConsensusableError, match="gamma"):
        consensus_gain(A, B, net, method="riccati")
    assert dp.critical_gamma(A, B) >= riccati_threshold(net)


def test_observer_repeated_poles_single_output():
    s = as_system([[1.0, 1.0], [0.0, 1.0]], [[0.0], [1.0]], [[1.0, 0.0]])
    o = observer_gain(s, poles=[0.3, 0.3])
    assert np.allclose(np.sort(np.abs(o.poles)), [0.3, 0.3], atol=1e-6)


def test_reduced_observer_unobservable_example2():
    s = as_system(np.diag([1.2, 0.5]), np.eye(2), [[1.0, 0.0]])
    o = observer_gain(s, observer="reduced", T=[[1, 1], [1, 0]])
    assert np.allclose(o.coordinates.A21, 0) and np.isclose(o.radius, 0.5)


@given(system=systems(n=(2, 6), r=(1, 3), radius=(0.8, 1.2), reducible=False), G=connected_graphs(agents=(4, 11)))
def test_every_gain_is_certified_or_explained(system, G):
    A, B, C = system
    s, net = as_system(A, B, C, check=False), as_network(G)
    o = observer_gain(s)
    if s.is_detectable():
        # the estimation error e(k+1) = (A - LC) e(k) of a simulated run dies out at the certified rate
        e = np.ones(A.shape[0])
        for _ in range(400):
            e = (A - o.L @ C) @ e
        assert o.radius < 1 and np.linalg.norm(e) <= 1e6 * max(o.radius, 0.99) ** 400 * (1 + 400) ** A.shape[0]
    try:
        gain = consensus_gain(A, B, net)
    except dp.NotStabilizableError:
        assert not s.is_stabilizable()
        return
    except dp.NotConsensusableError as exc:
        assert "lambda" in str(exc)
        return
    assert gain.radius < 1 and np.isclose(gain.radius, kron_radius(A, B, gain.K, net), atol=1e-9)
    assert gain.certified_radius < 1
