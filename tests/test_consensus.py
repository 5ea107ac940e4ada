"""Consensus gains (dpdesign.synthesis.consensus): certificates on the whole interval, input checks, scale."""

from dataclasses import replace

import networkx as nx
import numpy as np
import pytest

import dpdesign as dp
from dpdesign.examples import example1
from dpdesign.model.network import as_network
from dpdesign.synthesis.consensus import consensus_gain, given_consensus_gain
from dpdesign.synthesis.coupling import riccati_threshold


def _rho(M):
    return float(np.max(np.abs(np.linalg.eigvals(M))))


def _large(network):
    """The same graph seen as a large one: only lambda_2 and lambda_N known (as for N > 2000)."""
    return replace(network, eigenvalues=None)


def test_riccati_threshold_is_scale_free():
    """Weights of 1e200 overflowed 4 l2 lN / (l2 + lN)^2; the threshold depends only on l2 / lN."""
    G = nx.petersen_graph()
    lap = nx.laplacian_matrix(G).toarray().astype(float)
    ev = np.linalg.eigvalsh(lap)
    expected = 4 * ev[1] * ev[-1] / (ev[1] + ev[-1]) ** 2
    big = as_network(1e200 * nx.to_numpy_array(G))
    assert riccati_threshold(big) == pytest.approx(expected, rel=1e-9)
    assert riccati_threshold(as_network(G)) == pytest.approx(expected, rel=1e-12)


def test_given_gain_on_a_large_graph_is_proven_on_the_whole_interval():
    """No full spectrum: a given K gets a Lyapunov certificate on [l2, lN], checked on a dense numpy sample."""
    ex = example1()
    net = _large(as_network(ex.graph))
    gain = given_consensus_gain(ex.A, ex.B, ex.K, net)
    assert gain.proven and gain.lyapunov is not None and gain.certified_radius < 1
    lams = np.linspace(net.lambda_2, net.lambda_N, 2001)
    sampled = max(_rho(ex.A - lam * ex.B @ ex.K) for lam in lams)
    assert sampled <= gain.certified_radius + 1e-12


def test_unstable_given_gain_is_not_proven():
    ex = example1()
    net = _large(as_network(ex.graph))
    gain = given_consensus_gain(ex.A, ex.B, 10 * ex.K, net)
    assert gain.radius >= 1 and not gain.proven


def test_proven_with_the_whole_spectrum_means_every_mode_is_stable():
    ex = example1()
    net = as_network(ex.graph)
    gain = given_consensus_gain(ex.A, ex.B, ex.K, net)
    lap_eigs = np.linalg.eigvalsh(nx.laplacian_matrix(ex.graph).toarray().astype(float))[1:]
    assert gain.proven == (max(_rho(ex.A - lam * ex.B @ ex.K) for lam in lap_eigs) < 1)


def test_designed_gains_on_a_large_graph_carry_their_certificate():
    ex = example1()
    net = _large(as_network(ex.graph))
    for method in ("riccati", "lmi"):
        gain = consensus_gain(ex.A, ex.B, net, method=method)
        assert gain.proven
        lams = np.linspace(net.lambda_2, net.lambda_N, 501)
        assert max(_rho(ex.A - lam * ex.B @ gain.K) for lam in lams) <= gain.certified_radius + 1e-12


@pytest.mark.parametrize("P, match", [
    (np.array([[2.0, 0.5], [0.0, 2.0]]), "symmetric"),
    (np.array([[1.0, 0.0], [0.0, -1.0]]), "positive definite"),
    (np.array([[1.0, 2.0], [2.0, 1.0]]), "positive definite"),
])
def test_user_lyapunov_checked_at_the_door(P, match):
    ex = example1()
    with pytest.raises(dp.DpdesignInputError, match=match):
        dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=0.9, c=1.0, lyapunov=P)


def test_user_lyapunov_accepted_within_tolerance():
    """A P symmetric up to rounding is used; its certified radius matches the generalised eigenvalues."""
    ex = example1()
    net = as_network(ex.graph)
    P = np.array([[3.0, 0.2], [0.2, 1.0]])
    skew = P + np.array([[0.0, 1e-13], [0.0, 0.0]])
    gain = given_consensus_gain(ex.A, ex.B, ex.K, net, skew)
    worst = 0.0
    for lam in (net.lambda_2, net.lambda_N):
        M = ex.A - lam * ex.B @ ex.K
        worst = max(worst, float(np.max(np.linalg.eigvals(np.linalg.solve(P, M.T @ P @ M)).real)))
    assert gain.certified_radius == pytest.approx(np.sqrt(worst), rel=1e-9)
