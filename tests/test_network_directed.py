"""The proven spectral region of directed Laplacians, against independent computations.

References: closed-form circulant spectra, exact characteristic polynomials (rational
arithmetic, squarefree part, then simple roots), in-degrees of trees, eigenvalues of a
balanced similar matrix (Jordan-like rings), the stationary distribution of the Markov
chain ``P = D^-1 A`` by power iteration, and scipy's sparse eigensolver for large graphs.
"""

from __future__ import annotations

from fractions import Fraction

import networkx as nx
import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from hypothesis import assume, given
from hypothesis import strategies as st

import dpdesign as dp
from dpdesign.model.network import as_network
from dpdesign.model.network import graph as graph_module
from dpdesign.model.network.directed import directed_spectrum
from dpdesign.model.network.polygon import MAX_REGION_VERTICES, convex_hull

# ---------------------------------------------------------------- polygon helpers

def _edges(region: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return region, np.roll(region, -1) - region


def _signed_distances(region: np.ndarray, z: np.ndarray) -> np.ndarray:
    """(len(z), edges) signed distances to the edge lines, >= 0 inside a counterclockwise polygon."""
    start, edge = _edges(region)
    rel = np.asarray(z)[:, None] - start[None, :]
    return (edge.real * rel.imag - edge.imag * rel.real) / np.abs(edge)


def _holds(net, z: np.ndarray, tol: float = 1e-12) -> bool:
    """Every point of z lies in the convex hull of the region's vertices (up to tol of the scale).

    A point outside the hull is cut off by a hull edge, whose line supports all vertices;
    every vertex pair at least 1e-7 of the scale apart is tried (a shorter pair's direction
    is rounding noise; such edges only occur at the ends of thin regions).
    """
    reg = net.region
    scale = float(np.max(np.abs(reg)))
    z = np.atleast_1d(np.asarray(z, complex))
    i, j = np.triu_indices(len(reg), 1)
    keep = np.abs(reg[j] - reg[i]) >= 1e-7 * scale
    i, j = i[keep], j[keep]
    for sign in (1, -1):
        n = sign * -1j * (reg[j] - reg[i]) / np.abs(reg[j] - reg[i])
        level = np.real(np.conj(n) * reg[i])
        supports = np.all(np.real(np.conj(n)[:, None] * reg[None, :]) <= level[:, None] + 1e-12 * scale, axis=1)
        gaps = np.real(np.conj(n[supports])[:, None] * z[None, :]) - level[supports][:, None]
        if np.any(gaps > tol * scale):
            return False
    return True


def _distance_to_hull(points: np.ndarray, z: complex) -> float:
    """Distance from z to the convex hull of points (0 inside)."""
    hull = convex_hull(np.asarray(points, complex))
    if len(hull) < 3:
        a, b = hull[0], hull[-1]
        t = 0.0 if a == b else float(np.clip(np.real((z - a) * np.conj(b - a)) / abs(b - a) ** 2, 0, 1))
        return float(abs(z - (a + t * (b - a))))
    if np.all(_signed_distances(hull, [z]) >= 0):
        return 0.0
    start, edge = _edges(hull)
    t = np.clip(np.real((z - start) * np.conj(edge)) / np.abs(edge) ** 2, 0, 1)
    return float(np.min(np.abs(z - (start + t * edge))))


def _check_region(net) -> None:
    """Convex, counterclockwise, closed under conjugation, no repeated vertices, <= 32, excludes 0, attributes agree."""
    reg = net.region
    assert 3 <= len(reg) <= MAX_REGION_VERTICES
    assert len(np.unique(reg)) == len(reg)
    _, edge = _edges(reg)
    turn = edge.real * np.roll(edge, -1).imag - edge.imag * np.roll(edge, -1).real
    # convex up to rounding: no vertex lies more than 1e-13 of the scale inside its neighbours' chord
    scale = float(np.max(np.abs(reg)))
    assert np.all(turn >= -1e-13 * scale * np.maximum(np.abs(edge), np.abs(np.roll(edge, -1)))), "not convex"
    assert np.sum(edge.real * np.roll(edge, -1).imag - edge.imag * np.roll(edge, -1).real) > 0  # counterclockwise
    assert np.allclose(np.sort_complex(reg), np.sort_complex(reg.conj()), rtol=0, atol=1e-12 * np.max(np.abs(reg)))
    assert net.lambda_2 == pytest.approx(reg.real.min()) and net.lambda_2 > 0
    assert net.lambda_N == pytest.approx(np.abs(reg).max())
    assert np.array_equal(net.region_vertices, reg[reg.imag >= 0])
    assert not net.spectrum_exact and net.directed


def _tight_min_real(net, reference: np.ndarray, *, exact: bool) -> None:
    """The region's least real part against a reference spectrum, within the certificate's own slack.

    The region is cut by ``Re z >= min over blocks of (min Re(points) - radius) - rounding``
    (``DirectedSpectrum.disc_radius`` and ``.rounding``), the points of an eigenvector- or
    singleton-certified block being its computed eigenvalues; so it lies at most
    ``disc_radius + |computed - reference| + rounding`` below the reference's least real part.
    An exact reference is also a sound bound (the region holds it) and lies within the disc
    radius of the computed value (Bauer-Fike: an isolated disc holds one exact eigenvalue).
    A few ulps of the scale cover the subtractions here.
    """
    spec = directed_spectrum(net.adjacency, net.degrees, dense_limit=graph_module.DENSE_SPECTRUM_LIMIT)
    assert spec.lambda_2 == net.lambda_2 and spec.disc_radius is not None
    ref_min = float(np.min(np.real(reference)))
    computed_min = float(np.min(net.eigenvalues[1:].real))
    gap = abs(computed_min - ref_min)
    ulps = 8 * np.finfo(float).eps * net.lambda_N
    if exact:
        assert net.lambda_2 <= ref_min + ulps
        assert gap <= spec.disc_radius + ulps
    else:
        assert net.lambda_2 <= ref_min + gap + ulps
    assert ref_min - net.lambda_2 <= spec.disc_radius + gap + spec.rounding + ulps


def _corner_slack(net) -> float:
    """How far a vertex of a thin region (a segment of real eigenvalues: gaps of pi/2) lies from the segment."""
    spec = directed_spectrum(net.adjacency, net.degrees, dense_limit=graph_module.DENSE_SPECTRUM_LIMIT)
    return np.sqrt(2) * (spec.disc_radius + spec.rounding) + 8 * np.finfo(float).eps * net.lambda_N


def _match(computed: np.ndarray, reference: np.ndarray, tol: float) -> None:
    """Same multiset up to tol (greedy nearest matching)."""
    left = list(np.asarray(computed, complex))
    for z in reference:
        k = int(np.argmin(np.abs(np.array(left) - z)))
        assert abs(left[k] - z) <= tol, (z, left[k])
        left.pop(k)
    assert not left


# ---------------------------------------------------------------- exact characteristic polynomials

def _charpoly(L: np.ndarray) -> list[Fraction]:
    """det(zI - L), highest degree first, by Faddeev-LeVerrier in exact rational arithmetic."""
    n = len(L)
    A = [[Fraction(x).limit_denominator(10**9) for x in row] for row in L]
    coeffs = [Fraction(1)]
    M = [[Fraction(0)] * n for _ in range(n)]
    for k in range(1, n + 1):
        M = [[sum(A[i][t] * M[t][j] for t in range(n)) + (coeffs[-1] if i == j else 0) for j in range(n)] for i in range(n)]
        trace = sum(sum(A[i][t] * M[t][i] for t in range(n)) for i in range(n))
        coeffs.append(-trace / k)
    return coeffs


def _divmod(p: list[Fraction], q: list[Fraction]) -> tuple[list[Fraction], list[Fraction]]:
    p, out = list(p), []
    while len(p) >= len(q):
        c = p[0] / q[0]
        out.append(c)
        p = [a - c * b for a, b in zip(p, q + [Fraction(0)] * (len(p) - len(q)))][1:]
    while p and p[0] == 0:
        p = p[1:]
    return out, p


def _simple_roots(p: list[Fraction]) -> np.ndarray:
    """The distinct roots of p: the roots of p / gcd(p, p') (all simple), polished by Newton's method."""
    n = len(p) - 1
    a, b = p, [c * (n - i) for i, c in enumerate(p[:-1])]
    while b:
        a, b = b, _divmod(a, b)[1]
    squarefree = _divmod(p, a)[0]
    poly = np.array([float(c) for c in squarefree])
    dpoly = np.polyder(poly)
    roots = np.roots(poly).astype(complex)
    for _ in range(5):
        roots = roots - np.polyval(poly, roots) / np.polyval(dpoly, roots)
    return roots


def _exact_nonzero_eigenvalues(L: np.ndarray) -> np.ndarray:
    roots = _simple_roots(_charpoly(L))
    return roots[np.abs(roots) > 1e-9]


# ---------------------------------------------------------------- tests

def _circulant(N: int, weights: dict[int, float]) -> nx.DiGraph:
    G = nx.DiGraph()
    for i in range(N):
        for k, w in weights.items():
            G.add_edge((i - k) % N, i, weight=w)  # i hears i - k
    return G


def test_circulant_closed_form_and_tight_region():
    N, weights = 40, {1: 1.0, 2: 0.5, 7: 0.25}
    net = as_network(_circulant(N, weights))
    w = np.exp(2j * np.pi / N)
    closed = np.array([sum(a * (1 - w ** (j * k)) for k, a in weights.items()) for j in range(N)])
    _match(net.eigenvalues, closed, 1e-10)
    assert net.eigenvalues[0] == 0
    _check_region(net)
    assert _holds(net, closed[1:])
    # tight: every vertex of the region within 1% of the scale of the closed-form hull (a 32-gon circumscribes it)
    scale = float(np.max(np.abs(closed)))
    assert max(_distance_to_hull(closed[1:], z) for z in net.region) <= 0.01 * scale
    assert "well-conditioned" in net.spectrum_proof


def test_small_circulant_region_hugs_the_hull():
    N, weights = 9, {1: 2.0, 4: 1.0}
    net = as_network(_circulant(N, weights))
    w = np.exp(2j * np.pi / N)
    closed = np.array([sum(a * (1 - w ** (j * k)) for k, a in weights.items()) for j in range(1, N)])
    assert _holds(net, closed)
    assert max(_distance_to_hull(closed, z) for z in net.region) <= 1e-6 * np.max(np.abs(closed))


def test_weighted_unbalanced_digraph_against_exact_characteristic_polynomial():
    A = np.array([[0, 3, 0, 0, 1, 0],
                  [1, 0, 0, 2, 0, 0],
                  [0, 4, 0, 0, 0, 1],
                  [0, 0, 1, 0, 0, 0],
                  [0, 0, 0, 2, 0, 3],
                  [2, 0, 0, 0, 1, 0]], float)
    L = np.diag(A.sum(1)) - A
    assert not np.allclose(L @ L.T, L.T @ L)  # non-normal
    net = as_network(A)
    exact = _exact_nonzero_eigenvalues(L)
    assert len(exact) == 5
    _match(net.eigenvalues[1:], exact, 1e-9)
    _check_region(net)
    assert _holds(net, exact)
    _tight_min_real(net, exact, exact=True)


@pytest.mark.parametrize("N", [50, 200])
def test_directed_path_eigenvalues_are_the_in_degrees(N, rng):
    weights = rng.uniform(0.5, 3.0, N - 1)
    G = nx.DiGraph()
    G.add_weighted_edges_from((i, i + 1, w) for i, w in enumerate(weights))
    net = as_network(G)
    assert np.array_equal(np.sort(net.eigenvalues.real), np.sort(np.r_[0.0, weights]))
    assert np.all(net.eigenvalues.imag == 0)
    _check_region(net)
    assert _holds(net, weights)
    _tight_min_real(net, weights, exact=True)  # a tree's eigenvalues are its in-degrees, exactly
    assert net.lambda_N <= weights.max() + _corner_slack(net)
    assert net.left_vector[0] == 1 and np.all(net.left_vector[1:] == 0)


def test_shuffled_unit_path_is_a_jordan_block_yet_exact(rng):
    N = 50
    order = rng.permutation(N)
    G = nx.DiGraph()
    G.add_nodes_from(range(N))
    G.add_edges_from((int(order[i]), int(order[i + 1])) for i in range(N - 1))
    net = as_network(G)
    L = net.laplacian.toarray()
    # L - I restricted to the nonzero part is nilpotent of index N - 1: one Jordan block at 1
    assert np.linalg.matrix_rank(np.linalg.matrix_power(L - np.eye(N), N - 2)) == 2
    assert np.linalg.matrix_rank(np.linalg.matrix_power(L - np.eye(N), N - 1)) == 1
    assert np.all(net.eigenvalues[1:] == 1)
    assert _holds(net, [1.0]) and np.max(np.abs(net.region - 1)) <= _corner_slack(net)


def test_random_tree_eigenvalues_exact(rng):
    N = 120
    parent = [int(rng.integers(0, i)) for i in range(1, N)]
    w = rng.uniform(0.2, 2.0, N - 1)
    G = nx.DiGraph()
    G.add_weighted_edges_from((p, i + 1, float(wi)) for i, (p, wi) in enumerate(zip(parent, w)))
    net = as_network(G)
    assert np.array_equal(np.sort(net.eigenvalues.real), np.sort(np.r_[0.0, w]))
    _check_region(net)
    assert _holds(net, w)


def _several_components() -> tuple[nx.DiGraph, list[int]]:
    G = nx.DiGraph()
    G.add_weighted_edges_from([(0, 1, 1.0), (1, 2, 2.0), (2, 0, 0.5), (1, 0, 1.5)])        # root component {0, 1, 2}
    G.add_weighted_edges_from([(3, 4, 1.0), (4, 5, 1.0), (5, 6, 3.0), (6, 3, 1.0), (2, 3, 0.7)])  # downstream cycle
    G.add_weighted_edges_from([(6, 7, 2.0), (7, 8, 0.3), (0, 8, 1.0)])                     # singletons
    G.add_weighted_edges_from([(8, 9, 1.0), (9, 10, 1.0), (10, 9, 2.0), (5, 10, 0.4)])     # a component downstream of both
    return G, [0, 1, 2]


def test_several_components_against_the_dense_eigenvalues():
    G, root = _several_components()
    net = as_network(G)
    L = net.laplacian.toarray()
    exact = _exact_nonzero_eigenvalues(L)
    dense = np.linalg.eigvals(L)
    _match(net.eigenvalues, dense, 1e-9)
    _check_region(net)
    assert _holds(net, exact) and _holds(net, dense[np.abs(dense) > 1e-9])
    assert np.all(net.left_vector[3:] == 0) and np.all(net.left_vector[root] > 0)
    assert np.abs(net.left_vector @ L).max() < 1e-15
    assert "singleton" in net.spectrum_proof


@st.composite
def spanning_tree_digraphs(draw) -> np.ndarray:
    """A weighted digraph with a directed spanning tree: drawn parents (edges parent -> child), extra drawn edges."""
    N = draw(st.integers(2, 7))
    A = np.zeros((N, N))
    for i in range(1, N):
        A[i, draw(st.integers(0, i - 1))] = draw(st.integers(1, 3))
    for _ in range(draw(st.integers(0, 2 * N))):
        i, j = draw(st.integers(0, N - 1)), draw(st.integers(0, N - 1))
        if i != j:
            A[i, j] = draw(st.integers(1, 4))
    perm = np.array(draw(st.permutations(range(N))))
    return A[np.ix_(perm, perm)]


@given(spanning_tree_digraphs())
def test_random_digraphs_region_holds_the_exact_eigenvalues(A):
    net = as_network(A)
    assume(net.directed)
    _check_region(net)
    exact = _exact_nonzero_eigenvalues(net.laplacian.toarray())
    assert _holds(net, exact, tol=1e-9)
    assert net.eigenvalues[0] == 0 and len(net.eigenvalues) == len(A)
    r = net.left_vector
    assert np.all(r >= 0) and np.isclose(r.sum(), 1)
    assert np.abs(r @ net.laplacian.toarray()).max() <= 1e-13 * np.abs(A).max()


@pytest.mark.parametrize("N, p, seed", [(15, 0.3, 1), (60, 0.08, 2), (150, 0.03, 3)])
def test_random_weighted_digraphs_tight_against_the_transpose(N, p, seed):
    rng = np.random.default_rng(seed)
    A = (rng.random((N, N)) < p) * rng.uniform(0.1, 3.0, (N, N))
    np.fill_diagonal(A, 0)
    A[np.arange(1, N), rng.integers(0, np.arange(1, N))] += 1.0  # a random spanning tree rooted at 0
    net = as_network(A)
    L = net.laplacian.toarray()
    ref = np.linalg.eigvals(L.T)  # a separate eigensolve (the transpose is reduced to Hessenberg form differently)
    ref = ref[np.abs(ref) > 1e-9]
    _check_region(net)
    assert _holds(net, ref, tol=1e-9)
    _tight_min_real(net, ref, exact=False)
    assert net.lambda_N == pytest.approx(np.abs(ref).max(), rel=1e-2)
    r = net.left_vector
    assert np.abs(r @ L).max() <= 1e-14 * np.abs(A).sum(axis=1).max()


def _weak_ring(N: int, eps: float) -> np.ndarray:
    A = np.zeros((N, N))
    A[np.arange(1, N), np.arange(N - 1)] = 1.0  # i hears i - 1
    A[0, N - 1] = eps
    return A


def _balanced_eigenvalues(L: np.ndarray, N: int, eps: float) -> np.ndarray:
    """Eigenvalues of S L S^-1 with S = diag(s^i), s = eps^(1/N): every ring weight becomes eps^(1/N) (near normal)."""
    S = eps ** (np.arange(N) / N)
    return np.linalg.eigvals((S[:, None] * L) / S[None, :])


@pytest.mark.parametrize("N, eps", [(40, 1e-14), (200, 1e-30)])
def test_jordan_like_root_block(N, eps):
    """A ring with one weak link: eigenvalues on a circle of radius ~eps^(1/(N-1)) around 1, eigenvectors ill-conditioned."""
    net = as_network(_weak_ring(N, eps))
    L = net.laplacian.toarray()
    assert np.linalg.cond(np.linalg.eig(L)[1]) > 1e10
    ref = _balanced_eigenvalues(L, N, eps)
    ref = ref[np.abs(ref) > 1e-6]
    assert len(ref) == N - 1
    _check_region(net)
    assert _holds(net, ref, tol=1e-9)
    if N == 40:  # Osborne's balancing makes the block nearly normal: a tight region
        assert "well-conditioned" in net.spectrum_proof
        _tight_min_real(net, ref, exact=False)
    else:  # balancing does not converge in its budget: the weighted numerical range, loose but proven
        assert "ill-conditioned" in net.spectrum_proof and "Re z >=" in net.spectrum_proof


@pytest.mark.parametrize("N, eps", [(40, 1e-14), (200, 1e-30)])
def test_jordan_like_grounded_block(N, eps):
    A = np.zeros((N + 1, N + 1))
    A[1:, 1:] = _weak_ring(N, eps)
    A[1, 0] = 1.0  # the ring hears agent 0, the root
    net = as_network(A)
    L = net.laplacian.toarray()
    ref = _balanced_eigenvalues(L[1:, 1:], N, eps)
    _check_region(net)
    assert _holds(net, ref, tol=1e-9)
    assert net.left_vector[0] == 1
    assert ("well-conditioned" if N == 40 else "ill-conditioned") in net.spectrum_proof


def test_left_vector_is_the_stationary_distribution(rng):
    N = 30
    G = nx.DiGraph()
    G.add_weighted_edges_from((i, (i + 1) % N, 1.0) for i in range(N))
    for _ in range(60):
        i, j = rng.integers(0, N, 2)
        if i != j:
            G.add_edge(int(i), int(j), weight=float(rng.uniform(0.1, 5)))
    net = as_network(G)
    A = net.adjacency.toarray()
    d = A.sum(1)
    P = A / d[:, None]  # the chain moves from i to the agents i hears
    pi = np.full(N, 1 / N)
    for _ in range(20000):
        pi = (pi + pi @ P) / 2
    r = pi / d
    assert np.allclose(net.left_vector, r / r.sum(), rtol=1e-10, atol=0)
    assert np.abs(net.left_vector @ net.laplacian.toarray()).max() < 1e-15


def _random_digraph(N: int, k: int, seed: int) -> sp.csr_array:
    rng = np.random.default_rng(seed)
    rows, cols = np.repeat(np.arange(N), k), rng.integers(0, N, k * N)
    keep = rows != cols
    A = sp.csr_array((rng.uniform(0.5, 2.0, keep.sum()), (rows[keep], cols[keep])), shape=(N, N))
    ring = sp.csr_array((np.ones(N), ((np.arange(N) + 1) % N, np.arange(N))), shape=(N, N))
    return sp.csr_array(A + ring)


def test_large_strongly_connected_digraph_against_sparse_eigensolver():
    net = as_network(_random_digraph(3000, 4, 3))
    assert net.eigenvalues is None
    _check_region(net)
    lap = sp.csc_array(net.laplacian)
    small = spla.eigs(lap, k=6, which="SR", return_eigenvectors=False, tol=1e-10)
    large = spla.eigs(lap, k=6, which="LM", return_eigenvectors=False, tol=1e-10)
    small = small[np.abs(small) > 1e-8]
    assert _holds(net, np.r_[small, large], tol=1e-9)
    assert net.lambda_2 > 0.5 * small.real.min()  # not vacuous
    assert "probability" in net.spectrum_proof
    assert np.abs(net.left_vector @ net.laplacian).max() < 1e-15


def test_sparse_path_with_several_components_against_dense(monkeypatch):
    monkeypatch.setattr(graph_module, "DENSE_SPECTRUM_LIMIT", 20)
    root = _random_digraph(150, 3, 5).toarray()
    N = 150 + 40 + 10
    A = np.zeros((N, N))
    A[:150, :150] = root
    A[150:190, 150:190] = _random_digraph(40, 2, 6).toarray()  # a downstream component
    A[150, 3] = 1.0
    A[190, 160] = 2.0                                            # a chain of singletons
    A[np.arange(191, N), np.arange(190, N - 1)] = np.linspace(0.5, 3, N - 191)
    net = as_network(A)
    assert net.eigenvalues is None
    dense = np.linalg.eigvals(net.laplacian.toarray())
    _check_region(net)
    assert _holds(net, dense[np.abs(dense) > 1e-9], tol=1e-9)
    assert np.all(net.left_vector[150:] == 0) and np.abs(net.left_vector @ net.laplacian).max() < 1e-15
    assert "downstream" in net.spectrum_proof and "singleton" in net.spectrum_proof


def test_no_spanning_tree_names_the_unreached_agents():
    G = nx.DiGraph([(0, 1), (1, 2), (0, 2), (3, 4)])
    with pytest.raises(dp.GraphError, match="spanning tree") as err:
        as_network(G)
    assert "cannot reach agents 3, 4" in str(err.value)


def test_large_slowly_mixing_digraph_is_refused_with_a_reason(monkeypatch):
    monkeypatch.setattr(graph_module, "DENSE_SPECTRUM_LIMIT", 100)
    ring = nx.DiGraph([(i, (i + 1) % 600) for i in range(600)])  # Re(lambda_2) = 1 - cos(2 pi / 600) ~ 5e-5
    with pytest.raises(dp.GraphError, match="Lanczos") as err:
        as_network(ring)
    assert "mixes faster" in str(err.value)
    monkeypatch.setattr(graph_module, "DENSE_SPECTRUM_LIMIT", 2000)
    net = as_network(ring)  # the dense proof: a circulant, exact up to rounding
    assert 0 < net.lambda_2 <= 1 - np.cos(2 * np.pi / 600) < net.lambda_2 + 1e-9  # widened by 1e-10 of the scale


@pytest.mark.parametrize("chords", [[(0, 2), (3, 5), (1, 4)], [(0, 2), (2, 4), (3, 0)], [(0, 3), (1, 3), (4, 1)]])
def test_nearly_defective_double_eigenvalue_keeps_a_tight_region(chords):
    """Rings with chords whose in-degree 2 is a multiple, Jordan-like eigenvalue (eigenvector condition ~1e8).

    The Cholesky certificate of sigma_min(T) squares that condition and fails; the SVD one keeps the
    eigenvector discs (radius ~1e-6 to ~1e-5, depending on the LAPACK build's eigenvectors), so the
    region stays tight within its own disc radius instead of falling back to a loose numerical range
    (min Re 0.79 against 1.23 for the first ring).
    """
    G = nx.DiGraph([(i, (i + 1) % 6) for i in range(6)] + chords)
    net = as_network(G)
    L = np.diag(net.degrees) - net.adjacency.toarray()
    assert np.linalg.cond(np.linalg.eig(L)[1]) > 1e6  # nearly defective indeed
    exact = _exact_nonzero_eigenvalues(L)  # the distinct roots, the double one once
    _check_region(net)
    assert _holds(net, exact)
    assert "well-conditioned" in net.spectrum_proof
    _tight_min_real(net, exact, exact=True)
