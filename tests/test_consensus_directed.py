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

import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.signal import place_poles

import dpdesign
from dpdesign.core.errors import NotConsensusableError
from dpdesign.model.network import Network, as_network
from dpdesign.synthesis.certificates import consensus_radius
from dpdesign.synthesis.consensus import (
    consensus_gain, given_consensus_gain, lmi_consensus_gain, privacy_aware_consensus_gain,
)
from dpdesign.synthesis.coupling import riccati_threshold
from dpdesign.synthesis.riccati import critical_gamma, riccati_interval

from .strategies import pairs


def _ring_with_chords(N: int = 7) -> nx.DiGraph:
    G = nx.DiGraph()
    G.add_edges_from([(i, (i + 1) % N) for i in range(N)] + [(0, 3), (2, 5), (4, 1)])
    return G


def _unbalanced(rng) -> nx.DiGraph:
    G = nx.DiGraph()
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


# --------------------------------------------------------------------------- designed gains



def _one_unstable_pair(rng, n=3, r=2, unstable=1.1):
    """A random (A, B) with one unstable mode (gamma* = 1 - 1/1.1^2 ~ 0.17)."""
    V = rng.standard_normal((n, n)) + 2 * np.eye(n)
    A = V @ np.diag([unstable, 0.5, -0.3][:n]) @ np.linalg.inv(V)
    return A, rng.standard_normal((n, r))


def _independent_eigs(net):
    eig = np.linalg.eigvals(net.laplacian.toarray())
    return eig[np.argsort(np.abs(eig))[1:]]


GRAPHS = {"ring-chords": lambda rng: _ring_with_chords(), "unbalanced": _unbalanced, "tree": lambda rng: _tree()}


@pytest.mark.parametrize("graph", sorted(GRAPHS))
@pytest.mark.parametrize("method", ["riccati", "lmi", "auto"])
def test_designed_gain_stabilises_the_kronecker_disagreement(rng, graph, method):
    net = as_network(GRAPHS[graph](rng))
    A, B = _one_unstable_pair(rng)
    gain = consensus_gain(A, B, net, method=method)
    K = gain.K
    assert gain.proven
    kron = kron_disagreement_radius(A, B, K, net)
    assert kron < 1
    eig = _independent_eigs(net)
    expected = max(np.max(np.abs(np.linalg.eigvals(A - lam * B @ K))) for lam in eig)
    # The tree's Laplacian is defective (a Jordan block at 1) and an LMI gain can make A - BK nearly
    # nilpotent: computed eigenvalues of such matrices move by ~eps^(1/k), so compare absolutely there.
    tol = dict(abs=5e-3) if graph == "tree" else dict(rel=1e-8)
    assert gain.radius == pytest.approx(expected, **tol)
    assert kron == pytest.approx(expected, **tol)
    P, rc = gain.lyapunov, gain.certified_radius
    assert rc < 1
    for lam in eig:
        Acl = A - lam * B @ K
        assert np.max(np.linalg.eigvalsh(Acl.conj().T @ P @ Acl - (rc**2 + 1e-9) * P)) <= 1e-9 * np.max(np.linalg.eigvalsh(P))
    if gain.method == "riccati":
        # s lambda in the disc |1 - sigma| <= sqrt(1 - gamma) at every eigenvalue (the Riccati proof's hypothesis).
        assert np.all(np.abs(1 - gain.s * eig) <= np.sqrt(1 - gain.gamma) + 1e-9)
        lo, hi = gain.s_interval
        assert lo <= gain.s <= hi


def test_riccati_interval_matches_the_disc_by_brute_force(rng):
    pts = rng.uniform(0.5, 3, 5) + 1j * rng.uniform(-1, 1, 5)
    for gamma in (0.05, 0.2, 0.4):
        s = np.linspace(1e-4, 3, 30001)
        inside = np.all(np.abs(1 - s[:, None] * pts[None]) <= np.sqrt(1 - gamma), axis=1)
        got = riccati_interval(gamma, pts)
        if not inside.any():
            assert got is None
            continue
        assert got[0] == pytest.approx(s[inside].min(), abs=2e-4)
        assert got[1] == pytest.approx(s[inside].max(), abs=2e-4)
    # The threshold is the largest gamma with a nonempty interval.
    top = riccati_threshold(pts)
    assert riccati_interval(top * (1 - 1e-9), pts) is not None
    assert riccati_interval(top * (1 + 1e-6), pts) is None


def test_riccati_threshold_of_real_points_is_the_remarks_closed_form():
    assert riccati_threshold(np.array([1.0, 2.0, 5.0])) == pytest.approx(4 * 5 / 36, rel=1e-12)
    assert riccati_interval(0.3, 1.0, 5.0) == riccati_interval(0.3, np.array([1.0, 5.0]))
    # The undirected interval is the remark's, bit for bit.
    assert riccati_interval(0.77, 0.382, 3.7) is None
    for gamma, l2, lN in ((0.3, 1.0, 5.0), (0.2, 0.382, 1.7), (0.01, 1e-3, 0.3)):
        root = np.sqrt(1.0 - gamma)
        assert riccati_interval(gamma, l2, lN) == ((1.0 - root) / l2, (1.0 + root) / lN)


def test_no_coupling_fits_a_wide_region_and_the_error_names_the_numbers():
    # Directed 5-ring: eigenvalues 1 - exp(2 pi i k / 5), the widest at |arg| = 54 deg, cos^2 = 0.345.
    net = as_network(nx.DiGraph([(i, (i + 1) % 5) for i in range(5)]))
    A, B = np.array([[1.336, 0.0], [0.0, 0.2]]), np.array([[1.0], [1.0]])
    crit = critical_gamma(A, B)
    assert crit == pytest.approx(1 - 1 / 1.336**2)
    assert crit > riccati_threshold(net)
    with pytest.raises(NotConsensusableError) as info:
        consensus_gain(A, B, net, method="riccati")
    msg = str(info.value)
    assert "54 deg" in msg and "cos^2 = 0.345" in msg and f"{crit:.6g}" in msg and "method='lmi'" in msg


def test_privacy_aware_gain_on_a_digraph_keeps_every_degree_stable(rng):
    net = as_network(_unbalanced(rng))
    A, B = _one_unstable_pair(rng)
    C = rng.standard_normal((1, 3))
    # An observer error matrix A - LC with a placed L (any Schur-stable matrix serves the test).
    L = place_poles(A.T, C.T, [0.1, 0.2, 0.3]).gain_matrix.T
    gain = privacy_aware_consensus_gain(A, B, net, A - L @ C)
    assert gain.proven and kron_disagreement_radius(A, B, gain.K, net) < 1
    for d in net.distinct_degrees:
        assert np.max(np.abs(np.linalg.eigvals(A - L @ C - d * B @ gain.K))) < 1


def _large_leader_follower(N: int, rng) -> Network:
    """Agent i >= 1 hears agent 0 and agent i-1: L is lower triangular, its eigenvalues are the degrees.

    The region is a rectangle around [min d, max d] (Im within +-0.05): proven, since the
    spectrum is exactly the degrees; eigenvalues are left out (the large-graph path).
    """
    i = np.arange(1, N)
    w0, w1 = rng.uniform(0.8, 1.2, N - 1), rng.uniform(0.8, 1.2, N - 1)
    rows = np.concatenate([i, i[1:]])
    cols = np.concatenate([np.zeros(N - 1, int), i[1:] - 1])
    data = np.concatenate([w0, w1[1:]])
    adj = sp.csr_array((data, (rows, cols)), shape=(N, N))
    adj.sum_duplicates()
    deg = np.asarray(adj.sum(axis=1)).ravel()
    distinct, index = np.unique(deg, return_inverse=True)
    lo, hi = float(deg[1:].min()), float(deg[1:].max())
    region = np.array([hi + 0.05j, lo + 0.05j, lo - 0.05j, hi - 0.05j])
    left = np.zeros(N)
    left[0] = 1.0
    return Network(adj, deg, distinct, index, None, lo, float(np.abs(region).max()), False,
                   "test: lower-triangular Laplacian", True, region, left)


def test_lmi_certificate_on_a_large_digraph_with_only_its_region(rng):
    net = _large_leader_follower(2500, rng)
    A, B = _one_unstable_pair(rng)
    gain = consensus_gain(A, B, net, method="lmi")
    assert gain.proven and gain.certified_radius < 1
    P, rc = gain.lyapunov, gain.certified_radius
    for lam in np.unique(np.round(net.degrees[1:], 3)):  # the exact eigenvalues (rounded: a sample of them)
        Acl = A - lam * B @ gain.K
        assert np.max(np.linalg.eigvalsh(Acl.T @ P @ Acl - (rc**2 + 1e-9) * P)) <= 0
    ric = consensus_gain(A, B, net, method="riccati")
    assert ric.proven and np.all(np.abs(1 - ric.s * net.region) <= np.sqrt(1 - ric.gamma) + 1e-12)


# --------------------------------------------------------------------------- property: any proven design is stable



@st.composite
def digraphs(draw, agents=(3, 6)):
    """A digraph with a directed spanning tree: random parents (j -> i, j < i) plus drawn weighted extra edges."""
    N = draw(st.integers(*agents))
    G = nx.DiGraph()
    G.add_nodes_from(range(N))
    for i in range(1, N):
        G.add_edge(draw(st.integers(0, i - 1)), i, weight=draw(st.floats(0.3, 2.0)))
    for j, i in draw(st.lists(st.tuples(st.integers(0, N - 1), st.integers(0, N - 1)), max_size=N)):
        if i != j:
            G.add_edge(j, i, weight=draw(st.floats(0.3, 2.0)))
    return G


@settings(max_examples=8)
@given(pair=pairs(n=(2, 3), r=(1, 2), radius=(1.02, 1.2)), graph=digraphs())
def test_every_proven_directed_design_stabilises_the_kronecker_loop(pair, graph):
    A, B = pair
    net = as_network(graph)
    try:
        gain = consensus_gain(A, B, net, method="auto")
    except dpdesign.core.errors.DpdesignError:  # unstabilisable or not consensusable: explained refusals
        return
    if gain.proven:
        assert kron_disagreement_radius(A, B, gain.K, net) < 1 + 1e-6
        # The certificate bounds the closed loop at every computed eigenvalue.
        for lam in _independent_eigs(net):
            Acl = A - lam * B @ gain.K
            assert np.max(np.abs(np.linalg.eigvals(Acl))) <= gain.certified_radius + 1e-6


def test_critical_gamma_of_a_nearly_single_input_pair_terminates():
    # Its second input column is 1e-7: the Riccati iteration disagreed with the LMI bracket and
    # explaining the failure recomputed gamma* inside gamma*'s own computation, forever.
    from dpdesign.synthesis.riccati import solve_mare
    A = np.array([[-0.02123877, -0.02948169, -0.32741863], [0.0, 0.94302564, 1.01508387], [-0.60873053, -0.32741863, 0.98145679]])
    B = np.array([[1.89721847, -1e-15], [0.240173548, 1.1920929e-07], [1.40830159, 0.0]])
    crit = critical_gamma(A, B)
    unstable = np.abs(np.linalg.eigvals(A))
    unstable = unstable[unstable >= 1]
    # An extra input only helps: gamma* lies between Sinopoli's lower bound and the first input's closed form.
    assert 1 - 1 / unstable.max() ** 2 - 1e-12 <= crit <= 1 - 1 / np.prod(unstable) ** 2 + 1e-9
    assert np.all(np.linalg.eigvalsh(solve_mare(A, B, 0.5)) > 0)
    net = as_network(_ring_with_chords())
    try:
        gain = consensus_gain(A, B, net, method="riccati")
    except NotConsensusableError:
        return  # a numerical gamma* the Riccati iteration cannot reach is refused, not looped on
    assert gain.proven and kron_disagreement_radius(A, B, gain.K, net) < 1
