"""The communication graph: adjacency, degrees and the Laplacian spectrum.

Convention (undirected and directed alike): row i of the adjacency holds agent i's
in-neighbours, ``a_ij > 0`` when agent i receives agent j's broadcast (the edge
``j -> i``), ``d_i = sum_j a_ij`` is the (in-)degree and ``L = D - A``.

Privacy depends on an agent only through its degree ``d_i``; consensus depends on the
nonzero Laplacian eigenvalues (complex for directed graphs).  :class:`Network`
therefore keeps the distinct degrees and a proven region of the complex plane that
holds every nonzero eigenvalue: the interval ``[lambda_2, lambda_N]`` for undirected
graphs (for large ones only proven bounds, see :func:`spectral_bounds`), a convex
polygon for directed graphs.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import chain
from typing import Any

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csgraph
import scipy.sparse.linalg as spla
from scipy.linalg import cho_solve, eigvalsh_tridiagonal, matrix_balance

from dpdesign.core.errors import GraphError, explain

__all__ = ["Network", "as_network", "DENSE_SPECTRUM_LIMIT", "SpectrumBounds", "spectral_bounds"]

#: Graphs with at most this many agents get the full dense Laplacian spectrum.
DENSE_SPECTRUM_LIMIT = 2000


@dataclass(frozen=True, eq=False)
class Network:
    """A validated nonnegatively weighted graph of N >= 2 agents in which consensus is possible.

    Undirected graphs must be connected; directed graphs must have a directed spanning
    tree (one agent whose broadcasts reach every other agent).

    Attributes
    ----------
    adjacency : scipy.sparse.csr_array, (N, N), zero diagonal; ``a_ij`` is the weight with
        which agent i receives agent j (edge ``j -> i``).  Symmetric iff not ``directed``.
    degrees : (N,) weighted in-degrees ``d_i = sum_j a_ij`` (row sums).
    distinct_degrees : sorted distinct degrees; ``degree_index[i]`` maps agent i into it.
    eigenvalues : all Laplacian eigenvalues when N <= DENSE_SPECTRUM_LIMIT, else None;
        ``eigenvalues[0] = 0``.  Real and ascending for undirected graphs; complex, sorted
        by real part, for directed graphs (computed, not proven: see ``region``).
    lambda_2, lambda_N : undirected: the extreme nonzero Laplacian eigenvalues when
        ``spectrum_exact``, otherwise a proven lower bound of lambda_2 and upper bound of
        lambda_N (see :func:`spectral_bounds`).  Directed: a proven lower bound of the
        smallest real part and upper bound of the largest modulus of the nonzero
        eigenvalues (the extremes of ``region``).
    spectrum_exact : True when the whole spectrum was computed by a backward-stable
        symmetric eigensolver (small undirected graphs).  Always False for directed
        graphs, whose Laplacian eigenvalues can be ill-conditioned.
    spectrum_proof : how lambda_2 and lambda_N (and the region) were obtained or proven.
    directed : the adjacency is not symmetric.
    region : complex vertices of a convex polygon (counterclockwise, closed under
        conjugation, at most 32 vertices, all with ``Re > 0``) proven to hold every nonzero
        Laplacian eigenvalue (see :func:`directed_spectrum` for the proof);
        ``[lambda_2, lambda_N]`` (two real points) for undirected graphs.  Consensus
        certificates are checked at these vertices (the Lyapunov inequality is convex in lambda).
    left_vector : ``r >= 0`` with ``r' L = 0`` and ``sum r = 1`` (the weights of the
        agreement value; ``1/N`` for undirected graphs; for directed graphs exactly zero
        outside the root strongly connected component), or None when not computed.

    Every array (including the adjacency's data, indices and indptr) is read-only.
    """

    adjacency: sp.csr_array
    degrees: np.ndarray
    distinct_degrees: np.ndarray
    degree_index: np.ndarray
    eigenvalues: np.ndarray | None
    lambda_2: float
    lambda_N: float
    spectrum_exact: bool = True
    spectrum_proof: str = ""
    directed: bool = False
    region: np.ndarray | None = None
    left_vector: np.ndarray | None = None

    @property
    def N(self) -> int:
        """Number of agents."""
        return self.adjacency.shape[0]

    @property
    def laplacian(self) -> sp.csr_array:
        """The Laplacian ``L_G = D - A_G`` (sparse)."""
        return sp.csr_array(sp.diags_array(self.degrees) - self.adjacency)

    @property
    def consensus_eigenvalues(self) -> np.ndarray:
        """The nonzero Laplacian eigenvalues (all; complex for directed graphs), or the region's vertices."""
        if self.eigenvalues is not None:
            return np.unique(np.round(self.eigenvalues[1:], 12))
        if self.directed:
            return np.asarray(self.region)
        return np.array([self.lambda_2, self.lambda_N])

    @property
    def region_vertices(self) -> np.ndarray:
        """The region's vertices with ``Im >= 0`` (real data: a vertex's conjugate gives the conjugate inequality)."""
        reg = np.asarray(self.region)
        return reg[reg.imag >= 0] if np.iscomplexobj(reg) else reg


def _from_networkx(graph: Any) -> sp.csr_array:
    if graph.number_of_nodes() == 0:
        raise GraphError(explain("graph", "at least 2 agents", "an empty graph", "Add agents and edges."))
    # Built from the adjacency dicts directly (each undirected edge seen from both ends, which is
    # the symmetric CSR): networkx's to_scipy_sparse_array spends ~8 s on 10^5 agents.  A
    # directed edge j -> i puts a_ij in row i: row i lists i's predecessors (whom i hears).
    nodes = list(graph)
    N = len(nodes)
    position = None if nodes == list(range(N)) else {node: i for i, node in enumerate(nodes)}
    heard = graph._pred if graph.is_directed() else graph._adj
    rows = [heard[u] for u in nodes]
    multi = graph.is_multigraph()
    weight = (lambda e: sum(d.get("weight", 1) for d in e.values())) if multi else (lambda e: e.get("weight", 1))
    indptr = np.zeros(N + 1, dtype=np.intp)
    np.cumsum([len(r) for r in rows], out=indptr[1:])
    keys = chain.from_iterable(rows)
    indices = np.fromiter(keys if position is None else (position[v] for v in keys), dtype=np.intp, count=indptr[-1])
    try:
        data = np.fromiter((weight(e) for r in rows for e in r.values()), dtype=float, count=indptr[-1])
    except (TypeError, ValueError):
        raise GraphError(explain("graph", "numeric edge weights", "a non-numeric 'weight' attribute",
                                 "Set edge attribute 'weight' to numbers.")) from None
    adj = sp.csr_array((data, indices, indptr), shape=(N, N))
    adj.sort_indices()
    return adj


def _from_matrix(graph: Any) -> sp.csr_array:
    if sp.issparse(graph):
        mat = sp.csr_array(graph, dtype=float, copy=True)
    else:
        try:
            dense = np.array(graph, dtype=float)
        except (TypeError, ValueError):
            raise GraphError(explain("graph", "a networkx graph or a numeric adjacency matrix", f"{type(graph).__name__}",
                                     "Pass networkx.Graph or a symmetric N x N array.")) from None
        if dense.ndim != 2 or dense.shape[0] != dense.shape[1]:
            raise GraphError(explain("graph", "a square N x N adjacency matrix", f"shape {dense.shape}", "Pass a square matrix."))
        mat = sp.csr_array(dense)
    if mat.shape[0] != mat.shape[1]:
        raise GraphError(explain("graph", "a square N x N adjacency matrix", f"shape {mat.shape}", "Pass a square matrix."))
    return mat


def _check_adjacency(adj: sp.csr_array) -> None:
    n = adj.shape[0]
    if n < 2:
        raise GraphError(explain("graph", "at least 2 agents", f"{n} agent", "Consensus needs two or more agents."))
    data = adj.data
    if not np.all(np.isfinite(data)):
        raise GraphError(explain("graph", "finite edge weights", "NaN or inf weights", "Replace them by finite weights."))
    if np.any(data < 0):
        raise GraphError(explain("graph", "nonnegative edge weights", f"minimum weight {data.min():g}",
                                 "Use nonnegative weights (signed graphs are outside the paper's setting)."))
    diag = adj.diagonal()
    if np.any(diag != 0):
        i = int(np.flatnonzero(diag)[0])
        raise GraphError(explain("graph", "no self-loops", f"a_ii = {diag[i]:g} at agent {i}", "Remove self-loops; they do not change the Laplacian in the paper's model."))
    if _is_symmetric(adj):
        n_comp, labels = csgraph.connected_components(adj, directed=False)
        if n_comp > 1:
            sizes = np.bincount(labels)
            raise GraphError(explain("graph", "a connected graph", f"{n_comp} components of sizes {sorted(sizes.tolist(), reverse=True)[:5]}",
                                     "Add edges between the components; disconnected groups cannot agree."))
    else:
        _check_spanning_tree(adj)


def _is_symmetric(adj: sp.csr_array) -> bool:
    asym = abs(adj - adj.T)
    return not (asym.nnz and asym.max() > 1e-12 * max(1.0, abs(adj).max()))


def _reached_from(adj: sp.csr_array, roots: np.ndarray) -> np.ndarray:
    """Boolean mask of the agents that roots' broadcasts reach (along edges j -> i, i.e. a_ij > 0)."""
    # csgraph walks row -> column; a broadcast travels column j -> row i, so walk the transpose.
    _, pred = csgraph.breadth_first_order(sp.csr_array(adj.T), int(roots[0]), directed=True, return_predecessors=True)
    reached = pred != -9999
    reached[int(roots[0])] = True
    return reached


def _check_spanning_tree(adj: sp.csr_array) -> None:
    """A directed graph reaches consensus only with a directed spanning tree: one root SCC reaching all.

    The strongly connected components that hear nobody outside themselves are the
    condensation's sources; a spanning tree exists iff there is exactly one.
    """
    n_comp, labels = csgraph.connected_components(adj, directed=True, connection="strong")
    coo = adj.tocoo()
    external = labels[coo.row] != labels[coo.col]
    hears_outside = np.zeros(n_comp, bool)
    hears_outside[labels[coo.row[external]]] = True
    sources = np.flatnonzero(~hears_outside)
    if len(sources) == 1:
        return
    # Name the agents the best candidate root cannot reach (the source reaching the most agents).
    best = None
    for src in sources[:20]:
        reached = _reached_from(adj, np.flatnonzero(labels == src))
        if best is None or reached.sum() > best.sum():
            best = reached
    missed = np.flatnonzero(~best)
    shown = ", ".join(str(i) for i in missed[:10]) + (" ..." if len(missed) > 10 else "")
    raise GraphError(explain(
        "graph", "a directed spanning tree (one agent whose broadcasts reach every agent, edge j -> i: i hears j)",
        f"{len(sources)} groups that hear no one outside themselves; the best root reaches {int(best.sum())} of "
        f"{adj.shape[0]} agents and cannot reach agents {shown}",
        "Add an edge into each unreached group from the rest (a_ij > 0 with i unreached), or reverse edges "
        "that point the wrong way: row i of the adjacency lists the agents i receives from."))


#: Failure probability of the randomised certificate for lambda_2 on large graphs.
SPECTRUM_FAILURE_PROBABILITY = 1e-9
# Lanczos steps for the lambda_2 certificate: stop once the bound is within this share of the
# Ritz estimate, or after MAX_LANCZOS_STEPS matrix-vector products.
_TARGET_SHARE = 0.95
MAX_LANCZOS_STEPS = 1500


@dataclass(frozen=True)
class SpectrumBounds:
    """A proven interval ``[lambda_2_lower, lambda_N_upper]`` holding the nonzero Laplacian spectrum.

    Attributes
    ----------
    lambda_2_lower, lambda_N_upper : the bounds.
    lambda_2_estimate : a Ritz value, an upper bound of lambda_2 (how loose the lower bound is).
    proof : how each bound was proven.
    """

    lambda_2_lower: float
    lambda_N_upper: float
    lambda_2_estimate: float
    proof: str


def _upper_lambda_n(adj: sp.csr_array, degrees: np.ndarray) -> tuple[float, str]:
    """Gershgorin's bound on L and on its similar matrix D^-1 L D (deterministic).

    The rows of ``D^-1 L D`` have diagonal ``d_i`` and off-diagonal mass ``sum_j a_ij d_j / d_i``,
    so every eigenvalue is at most ``max_i (d_i + sum_j a_ij d_j / d_i)``; Gershgorin on L
    itself gives ``2 max_i d_i``.  A relative 1e-12 covers the rounding of the sums.
    """
    gersh = 2.0 * float(degrees.max())
    merris = float(np.max(degrees + (adj @ degrees) / degrees))
    bound = min(gersh, merris) * (1 + 1e-12)
    which = "Gershgorin on D^-1 L D: max_i (d_i + sum_j a_ij d_j / d_i)" if merris < gersh else "Gershgorin: 2 max_i d_i"
    return bound, which


def _mohar_lower(adj: sp.csr_array) -> tuple[float, str]:
    """Mohar's bound lambda_2 >= 4 / (N diam) for the unweighted graph, times the least weight.

    ``L_w >= w_min L_unweighted`` in the PSD order, and ``diam <= 2 ecc(0)`` from one
    breadth-first search; deterministic but loose (a safety net).
    """
    N = adj.shape[0]
    ecc = float(np.max(csgraph.shortest_path(adj, unweighted=True, indices=0)))
    w_min = float(adj.data.min())
    return w_min * 4.0 / (N * 2.0 * ecc), f"Mohar: lambda_2 >= 4 w_min / (N diam), diam <= 2 ecc(0) = {2 * ecc:g}"


def _kw_epsilon(N: int, steps: int, delta: float) -> float:
    """Relative error that k Lanczos steps miss with probability <= delta (Kuczynski-Wozniakowski).

    For a PSD matrix of order N and a start uniform on the sphere, after k steps
    ``P(theta_k < (1 - eps) lambda_max) <= 1.648 sqrt(N) exp(-sqrt(eps) (2k - 1))``
    (SIAM J. Matrix Anal. Appl. 13, 1992, Thm 4.2).  Solved for eps, with k - 1 for k as margin.
    """
    root = np.log(1.648 * np.sqrt(N) / delta) / (2 * (steps - 1) - 1)
    return float(min(1.0, root**2))


def _kw_steps(N: int, eps: float, delta: float) -> float:
    """Fewest Lanczos steps k with ``_kw_epsilon(N, k, delta) <= eps`` (inf when eps <= 0)."""
    if eps <= 0:
        return float("inf")
    return (np.log(1.648 * np.sqrt(N) / delta) / np.sqrt(eps) + 1) / 2 + 1


def _lanczos_top(apply: Any, project: Any, N: int, sigma: float, *, rng_seed: int, delta: float,
                 max_steps: int) -> tuple[float, float, int]:
    """Lanczos on the PSD operator ``w = project(apply(q))`` over a subspace; bound of ``sigma - lambda_max``.

    ``apply(q)`` is ``sigma q - M q`` and ``project`` the orthogonal projection onto the
    subspace (of dimension about N) on which it is PSD.  Returns the top Ritz value theta,
    the randomised lower bound ``sigma - theta / (1 - eps)`` of ``lambda_min(M)`` on the
    subspace (Kuczynski-Wozniakowski, failure probability ``delta``; -inf if none) and the
    number of steps.  Stops once the bound is within ``_TARGET_SHARE`` of the Ritz
    estimate, or when no positive bound is reachable within ``max_steps``.
    """
    q = project(np.random.default_rng(rng_seed).standard_normal(N))
    q /= np.sqrt(np.sum(q * q))
    q_prev = np.zeros(N)
    alphas, betas = [], []
    beta, theta, lower, steps = 0.0, 0.0, -np.inf, 0
    for steps in range(1, max_steps + 1):
        w = project(apply(q))
        a = float(np.sum(q * w))  # not BLAS: its threads spin on a loaded machine (25 ms per dot seen)
        w -= a * q + beta * q_prev
        alphas.append(a)
        beta = float(np.sqrt(np.sum(w * w)))
        invariant = beta <= 1e-12 * sigma
        if steps >= 8 and (steps % 25 == 0 or invariant or steps == max_steps):
            theta = float(eigvalsh_tridiagonal(np.array(alphas), np.array(betas), select="i",
                                               select_range=(steps - 1, steps - 1))[0])
            eps = _kw_epsilon(N, steps, delta)
            lower = sigma - theta / (1 - eps) if eps < 1 else -np.inf
            if invariant or lower >= _TARGET_SHARE * (sigma - theta):
                break
            # theta only grows, so a positive bound needs at least the steps at which eps < 1 - theta / sigma:
            # when that is past max_steps (lambda_min tiny against sigma), stop.
            if _kw_steps(N, 1 - theta / sigma, delta) > max_steps:
                break
        if invariant:
            break
        betas.append(beta)
        q_prev, q = q, w / beta
    return theta, lower, steps


def spectral_bounds(adj: sp.csr_array, degrees: np.ndarray, *, rng_seed: int = 0,
                    delta: float = SPECTRUM_FAILURE_PROBABILITY, max_steps: int = MAX_LANCZOS_STEPS) -> SpectrumBounds:
    """Proven bounds on lambda_2 and lambda_N of a large sparse Laplacian, without eigensolver guesses.

    lambda_N <= sigma is Gershgorin's (deterministic).  Then ``M = sigma I - L`` is PSD on the
    complement of the constant vector, with largest eigenvalue ``sigma - lambda_2``.  Lanczos
    from a random start in that complement gives a Ritz value theta; with probability at
    least ``1 - delta`` over the start, ``theta >= (1 - eps) (sigma - lambda_2)``, i.e.
    ``lambda_2 >= sigma - theta / (1 - eps)``.  Ritz values never exceed the largest
    eigenvalue, so ``sigma - theta`` is an upper bound of lambda_2.  In floating point,
    Lanczos without reorthogonalisation behaves like exact Lanczos on a matrix whose
    eigenvalues lie in tiny intervals around the true ones (Greenbaum, 1989), so the
    bound holds up to rounding of that order; a Ritz value can exceed the largest
    eigenvalue only by O(k eps ||M||) (Paige), which lowers the bound: the safe side.
    Mohar's deterministic bound is the floor when the randomised one is not larger
    (nearly disconnected graphs).

    Parameters
    ----------
    adj : symmetric adjacency; degrees : its row sums.
    rng_seed : seed of the start vector.
    delta : allowed failure probability of the lambda_2 certificate.
    max_steps : most Lanczos steps (one sparse product each).
    """
    N = adj.shape[0]
    sigma, upper_proof = _upper_lambda_n(adj, degrees)
    lap = sp.csr_array(sp.diags_array(degrees) - adj)
    # rounding reintroduces the constant vector, M's top eigenvector: keep it out
    theta, lower, steps = _lanczos_top(lambda q: sigma * q - lap @ q, lambda w: w - w.mean(), N, sigma,
                                       rng_seed=rng_seed, delta=delta, max_steps=max_steps)
    mohar, mohar_proof = _mohar_lower(adj)
    estimate = sigma - theta
    if lower >= mohar:
        lower_proof = (f"Lanczos ({steps} steps, seeded random start) on sigma I - L over 1-perp with the "
                       f"Kuczynski-Wozniakowski bound: holds with probability >= 1 - {delta:g} over the start vector")
    else:
        lower, lower_proof = mohar, mohar_proof + f" (the randomised bound after {steps} steps was not larger)"
    proof = f"lambda_2 >= {lower:.6g} by {lower_proof}; lambda_N <= {sigma:.6g} by {upper_proof} (deterministic)"
    return SpectrumBounds(float(lower), float(sigma), float(estimate), proof)


@dataclass(frozen=True, eq=False)
class DirectedSpectrum:
    """The spectrum of a directed Laplacian and a proven region holding its nonzero part.

    Attributes
    ----------
    eigenvalues : (N,) complex, computed (not proven), ``eigenvalues[0] = 0``, sorted by real
        part; None for large graphs.  Agents outside the root component contribute their
        diagonal blocks' eigenvalues (exactly ``d_i`` for a singleton component).
    region : complex vertices of a convex polygon (counterclockwise, closed under
        conjugation, at most 32 vertices) proven to hold every nonzero eigenvalue.
    lambda_2, lambda_N : ``min Re`` and ``max |z|`` over the region.
    proof : how the region was proven (one sentence per kind of block).
    left_vector : ``r >= 0``, ``r' L = 0``, ``sum r = 1``, zero outside the root component.
    """

    eigenvalues: np.ndarray | None
    region: np.ndarray
    lambda_2: float
    lambda_N: float
    proof: str
    left_vector: np.ndarray | None


_U = np.finfo(float).eps / 2  # unit roundoff
#: Most vertices of a directed graph's region.
MAX_REGION_VERTICES = 32
# A block's computed eigenvectors prove its region when the Bauer-Fike type radius is at most this share of its scale
# (and keeps the disc off 0); the weighted numerical range that replaces it is much looser on Jordan-like blocks.
_EIGVEC_SHARE = 1e-3
# Largest block whose computed eigenvectors are used (LAPACK's eig of 2000 x 2000 takes ~5 s on one core, the proof
# ~2 s more); larger blocks (only when DENSE_SPECTRUM_LIMIT is raised) get the weighted numerical range.
_EIGVEC_LIMIT = 2000
# Largest Jordan-like block that gets Osborne's balancing to convergence before the weighted numerical range.
_OSBORNE_LIMIT = 500
# Largest block whose weighted numerical range is evaluated at 9 angles (complex Hermitian eigensolves); larger
# blocks get the real directions and the imaginary axis only.
_RANGE_FULL_LIMIT = 300
# Backward error assumed for LAPACK's symmetric eigen- and singular value solvers: the computed values are exact
# for a matrix within _SOLVER_C n u ||X||_F of X (a generous version of the textbook O(n u ||X||_2)).
_SOLVER_C = 10.0
# Relative widening of the final half-planes: covers every rounding in forming the polygons (< 1e-12 relative).
_WIDEN = 1e-10


def _gamma(k: int) -> float:
    """Higham's ``gamma_k = k u / (1 - k u)``: relative error bound of a floating sum or dot product of k terms."""
    return k * _U / (1 - k * _U)


@dataclass(frozen=True)
class _Enclosure:
    """Every eigenvalue of a block lies in ``conv(points) + disc(radius)``; ``how`` says why."""

    points: np.ndarray
    radius: float
    how: str

    def support(self, angles: np.ndarray) -> np.ndarray:
        """Upper bounds of ``max Re(e^(-i theta) lambda)`` over the block's eigenvalues, one per angle."""
        return np.max(np.real(np.exp(-1j * angles)[:, None] * self.points[None, :]), axis=1) + self.radius


def _convex_hull(pts: np.ndarray) -> np.ndarray:
    """Vertices of the convex hull, counterclockwise, no collinear or repeated points (Andrew's monotone chain).

    Vertices within 1e-12 of the scale of their predecessor are merged (the callers widen
    their half-planes by far more than that).
    """
    p = np.unique(pts)  # sorts by real then imaginary part
    if len(p) <= 2:
        return p

    def cross(o: complex, a: complex, b: complex) -> float:
        return (a.real - o.real) * (b.imag - o.imag) - (a.imag - o.imag) * (b.real - o.real)

    lower: list[complex] = []
    upper: list[complex] = []
    for z in p:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], z) <= 0:
            lower.pop()
        lower.append(z)
    for z in p[::-1]:
        while len(upper) >= 2 and cross(upper[-2], upper[-1], z) <= 0:
            upper.pop()
        upper.append(z)
    hull = np.array(lower[:-1] + upper[:-1])
    close = np.abs(hull - np.roll(hull, 1)) <= 1e-12 * float(np.max(np.abs(hull)))
    close[0] = False
    return hull[~close]


def _polygon(angles: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Vertices of ``{z : Re(e^(-i a_k) z) <= h_k for all k}`` (bounded), counterclockwise, conjugate-symmetric.

    Every pairwise intersection of the boundary lines that satisfies all the constraints (up
    to 1e-9 of the scale, which can only add points) is a candidate; the vertices are their
    convex hull with its conjugate, so a (angles, h) closed under conjugation gives a
    polygon closed under conjugation.  Angles closer than 1e-3 rad are never both passed,
    so each 2 x 2 solve has condition below 2e3 and its rounding stays below 1e-12 of the scale.
    """
    c, s = np.cos(angles), np.sin(angles)
    i, j = np.triu_indices(len(angles), 1)
    det = c[i] * s[j] - s[i] * c[j]
    ok = np.abs(det) > 1e-4
    i, j, det = i[ok], j[ok], det[ok]
    pts = (h[i] * s[j] - s[i] * h[j]) / det + 1j * (c[i] * h[j] - h[i] * c[j]) / det
    scale = max(float(np.max(np.abs(h))), 1e-300)
    inside = np.all(c[:, None] * pts.real[None] + s[:, None] * pts.imag[None] <= h[:, None] + 1e-9 * scale, axis=0)
    hull = _convex_hull(np.concatenate([pts[inside], pts[inside].conj()]))
    tol = 1e-12 * scale
    upper = hull[hull.imag > tol]
    real = np.unique(hull[np.abs(hull.imag) <= tol].real)
    # the upper chain of a convex polygon is monotone in Re: right to left, up a vertical edge on the right and
    # down one on the left (sorting by angle about a centre is ambiguous for thin polygons)
    centre = float(np.mean(hull.real))
    upper = upper[np.lexsort((np.where(upper.real > centre, upper.imag, -upper.imag), -upper.real))]
    right = real[real > centre].astype(complex)
    left = real[real <= centre].astype(complex)
    if len(upper):  # the chain's neighbours: the real end vertices, or the first and last vertices' mirrors
        ends = (right[-1:] if len(right) else upper[:1].conj(), left[:1] if len(left) else upper[-1:].conj())
        upper = _merge_clusters(np.concatenate([ends[0], upper, ends[1]]), 1e-8 * scale)[1:-1]
    return np.concatenate([left[:1], upper.conj()[::-1], right[-1:], upper, left[1:]])


def _merge_clusters(chain: np.ndarray, eta: float) -> np.ndarray:
    """Replace runs of consecutive vertices of a convex chain closer than eta by the meeting point of the edges around them.

    A corner widened by the final margin becomes a run of tiny edges whose directions are
    rounding noise.  The lines of the long edges entering and leaving the run meet at X,
    and the run lies in the triangle (first, X, last), so replacing it by X only enlarges
    the polygon; it is done only when those edges are longer than eta and X lies within
    100 eta of the run (not for the nearly flat ends of a thin polygon).  The chain's first and last points are kept.
    """
    out = list(chain)
    k = 1
    while k < len(out) - 2:
        end = k
        while end + 1 < len(out) - 1 and abs(out[end + 1] - out[k]) <= eta:
            end += 1
        if end > k:
            a, b, c, d = out[k - 1], out[k], out[end], out[end + 1]
            u, w = b - a, d - c
            det = u.real * w.imag - u.imag * w.real
            if abs(det) > 1e-3 * abs(u) * abs(w) and abs(u) > eta and abs(w) > eta:
                t = ((c - a).real * w.imag - (c - a).imag * w.real) / det
                x = a + t * u
                if abs(x - b) <= 100 * eta and abs(x - c) <= 100 * eta:
                    out[k:end + 1] = [x]
        k += 1
    return np.array(out)


def _region_angles(points: np.ndarray, max_gap: float = np.pi / 8) -> np.ndarray:
    """Directions of the region's half-planes: the outward normals of the points' hull (at most 32, closed under conjugation).

    The normals of the hull's edges make the polygon hug the hull; gaps wider than max_gap
    are filled (a disc's radius grows a vertex by 1/cos(gap/2)); angles within 1e-3 rad
    merge.  With more than 32 edges the polygon is the regular 32-gon's directions (k pi / 16).
    """
    hull = _convex_hull(np.concatenate([points, points.conj()]))
    normals = np.angle(-1j * (np.roll(hull, -1) - hull)) if len(hull) >= 3 else np.array([np.pi / 2])
    upper = np.concatenate([[0.0, np.pi], normals[(normals >= 0) & (normals <= np.pi)]])
    upper = np.sort(upper)
    upper = upper[np.concatenate([[True], np.diff(upper) > 1e-3])]
    if upper[-1] < np.pi - 1e-3:
        upper = np.append(upper, np.pi)
    else:
        upper[-1] = np.pi
    filled = [upper[0]]
    for a in upper[1:]:
        pieces = int(np.ceil((a - filled[-1]) / max_gap - 1e-9))
        filled.extend(filled[-1] + (a - filled[-1]) * np.arange(1, pieces + 1) / pieces)
    upper = np.array(filled)
    if 2 * (len(upper) - 1) > MAX_REGION_VERTICES:
        upper = np.arange(MAX_REGION_VERTICES // 2 + 1) * np.pi / (MAX_REGION_VERTICES // 2)
    return np.concatenate([upper, -upper[1:-1][::-1]])


def _diag_error(adj: sp.csr_array, degrees: np.ndarray) -> np.ndarray:
    """Bound of ``|d_i - fl(d_i)|``: the stored degree is a floating sum of the row's weights."""
    return _gamma(max(int(np.max(np.diff(adj.indptr))), 1)) * degrees


def _osborne_scaling(M: np.ndarray, steps: int = 3000, tol: float = 1e-2) -> np.ndarray:
    """Powers of 2 ``s`` that nearly equalise the off-diagonal row and column norms of ``S^-1 M S`` (Osborne).

    LAPACK's balancing stops early on a cycle with one weak link (a Jordan-like block);
    iterated to convergence, Osborne's scaling spreads the weak link evenly around the
    cycle, which makes the block nearly normal.  Damped simultaneous updates
    ``s_i <- s_i (r_i / c_i)^(1/8)`` on the logarithms, rounded to powers of 2 (exact similarity).
    """
    off2 = np.abs(M) ** 2
    np.fill_diagonal(off2, 0.0)
    logs = np.zeros(len(M))
    for _ in range(steps):  # iterations of a vectorised update, not a loop over agents
        b2 = off2 * np.exp(2 * (logs[None, :] - logs[:, None]))
        gap = np.log(b2.sum(axis=1)) - np.log(b2.sum(axis=0))
        if np.max(np.abs(gap)) < tol:
            break
        logs += gap / 8
    return np.exp2(np.round(logs / np.log(2)))


def _cholesky_sigma_min_lower(T: np.ndarray) -> float:
    """A proven lower bound of the smallest singular value of a real T from Cholesky (0.0 when none is found).

    ``lambda_min(T'T) >= s^2`` once the floating-point Cholesky factorisation of
    ``fl(T'T) - (s^2 + c) I`` runs to completion, with c covering the rounding of
    ``T'T`` (``gamma_n ||T||_F^2``) and of the factorisation (twice Rump's
    ``gamma_(n+1) tr`` shift, BIT 46, 2006).  s^2 is a fraction of the Rayleigh quotient
    after inverse iteration with the Cholesky factor of ``T'T``.
    """
    n = T.shape[1]
    G = T.T @ T
    shift = _gamma(n) * float(np.sum(T * T)) + 2 * _gamma(n + 1) * float(np.trace(G)) + 1e-300
    try:
        factor = (np.linalg.cholesky(G), True)
    except np.linalg.LinAlgError:
        return 0.0
    x = np.random.default_rng(0).standard_normal(n)
    for _ in range(8):  # inverse iteration towards the smallest eigenvalue of T'T (an estimate is enough)
        x = cho_solve(factor, x)
        x /= np.sqrt(float(x @ x))
    estimate = float(x @ (G @ x))
    eye = np.eye(n)
    for share in (0.9, 0.5, 0.1, 0.01):
        try:
            np.linalg.cholesky(G - (share * estimate + shift) * eye)
        except np.linalg.LinAlgError:
            continue
        return float(np.sqrt(share * estimate))
    return 0.0


#: Blocks up to this order whose Cholesky certificate fails (T'T squares kappa(T)) get an SVD one.
_SVD_SIGMA_LIMIT = 500


def _sigma_min_lower(T: np.ndarray) -> float:
    """A proven lower bound of the smallest singular value of a real T (0.0 when none is found).

    First the Cholesky certificate (:func:`_cholesky_sigma_min_lower`), which works on
    ``T'T`` and so fails once ``kappa(T)^2`` reaches ``1/eps`` (a nearly defective
    eigenvalue, e.g. a double in-degree with a Jordan-like block).  Then, for blocks up to
    _SVD_SIGMA_LIMIT, the singular values themselves: the SVD is backward stable, its values
    are exact for ``T + dT`` with ``||dT||_2 <= p(n) u ||T||_2``, and Weyl's inequality gives
    ``sigma_min(T) >= sigma_min_computed - ||dT||_2``; ``p(n) = 10 n`` is the margin taken.
    """
    lower = _cholesky_sigma_min_lower(T)
    if lower > 0 or T.shape[1] > _SVD_SIGMA_LIMIT:
        return lower
    try:
        sigma = np.linalg.svd(T, compute_uv=False)
    except np.linalg.LinAlgError:
        return 0.0
    margin = 10 * T.shape[1] * np.finfo(float).eps * float(np.linalg.norm(T))
    return max(float(sigma[-1]) - margin, 0.0)


def _eigvec_enclosure(M: np.ndarray, derr: np.ndarray, root: bool,
                      scaling: np.ndarray | None = None) -> tuple[np.ndarray, _Enclosure | None]:
    """Computed eigenvalues of a block and, when its eigenvectors are well conditioned, a proven enclosure.

    The block is first balanced, ``M <- S^-1 M S`` with S a diagonal of powers of 2 (exact,
    same diagonal, root null vector ``S^-1 1``; LAPACK's balancing, or ``scaling``).  In
    real form, a complex pair ``a +- ib`` with eigenvector ``x + iy`` gives the columns
    ``x, y`` and the block ``[[a, b], [-b, a]]`` (normal, numerical range the segment
    between ``a +- ib``).  Let ``T`` be the real eigenvector matrix (grounded block) or
    ``[c S^-1 1, V_2]`` (root block: the exact null vector and the other eigenvectors),
    ``Lambda_2`` the real block-diagonal form and ``E = M V_2 - V_2 Lambda_2`` the exact
    residual of the exact block (whose diagonal differs from the stored one by at most
    ``derr``; ``M S^-1 1 = 0`` exactly for the root).  Then ``T^-1 M T = Lambda + T^-1 [0, E]``
    (block upper-triangular for the root, the zero eigenvalue split off exactly), so by
    ``W(Lambda + F) in W(Lambda) + W(F)`` and ``W(Lambda) = conv(eigenvalues)`` (Lambda
    normal) every other eigenvalue lies in ``conv(Lambda_2) + disc(||E||_F / sigma_min(T))``.
    ``||E||_F`` is bounded by the computed residual's plus ``2 gamma_(n+2) (||M||_F ||V||_F
    + || |V||Lambda| ||_F) + || derr |V| ||_F``; sigma_min(T) from below by :func:`_sigma_min_lower`.
    """
    n = M.shape[0]
    if n > _EIGVEC_LIMIT:
        w = np.linalg.eigvals(M)
        return (np.concatenate([[0.0], np.delete(w, int(np.argmin(np.abs(w))))]) if root else w), None
    # Balancing by powers of 2 (LAPACK gebal, or the given Osborne scaling) is an exact similarity B = S^-1 M S;
    # the root's null vector is S^-1 1.
    if scaling is None:
        M, (scaling, _) = matrix_balance(M, permute=False, separate=True)
    else:
        M = (M * scaling[None, :]) / scaling[:, None]
    w, V = np.linalg.eig(M)
    zero = int(np.argmin(np.abs(w)))
    eig = np.concatenate([[0.0], np.delete(w, zero)]) if root else w
    pos = np.flatnonzero(w.imag > 0)
    if (not np.all(np.isfinite(V)) or np.any(pos + 1 >= n) or not np.array_equal(w[np.minimum(pos + 1, n - 1)],
                                                                                  np.conj(w[pos]))
            or (root and w[zero].imag != 0)):
        return eig, None
    Vr = V.real.copy()
    Vr[:, pos + 1] = V[:, pos].imag
    b = w[pos].imag
    VL = Vr * w.real[None, :]
    VL[:, pos] -= Vr[:, pos + 1] * b
    VL[:, pos + 1] += Vr[:, pos] * b
    absV = np.abs(Vr)
    absVL = absV * np.abs(w.real)[None, :]
    absVL[:, pos] += absV[:, pos + 1] * b
    absVL[:, pos + 1] += absV[:, pos] * b
    keep = np.arange(n) != zero if root else np.ones(n, bool)
    # ||E||_F <= ||computed residual||_F + 2 gamma_(n+2) (|| |M||V| ||_F + || |V||Lambda| ||_F) + ||derr |V| ||_F,
    # and || |M||V| ||_F <= ||M||_F ||V||_F (cheaper than the product |M| |V|)
    resid = float(np.linalg.norm((M @ Vr - VL)[:, keep]))
    rounding = 2 * _gamma(n + 2) * (float(np.linalg.norm(M)) * float(np.linalg.norm(absV[:, keep]))
                                    + float(np.linalg.norm(absVL[:, keep])))
    bound = (resid + rounding + float(np.linalg.norm(derr[:, None] * absV[:, keep]))) * (1 + 1e-10)
    if root:
        w2 = w[keep]
        null = 1 / scaling
        T = np.column_stack([null / np.sqrt(float(null @ null)), Vr[:, keep]])  # a float times S^-1 1: exact
    else:
        w2, T = w, Vr
    smin = _sigma_min_lower(T)
    scale = max(float(np.max(np.abs(w2))), float(np.max(np.abs(np.diag(M)))))
    if smin <= 0:
        return eig, None
    radius = bound / smin * (1 + 1e-8)
    if radius > _EIGVEC_SHARE * scale or float(np.min(w2.real)) <= radius:
        return eig, None
    return eig, _Enclosure(w2, radius, "computed eigenvectors (Bauer-Fike type disc of radius "
                                       f"{radius:.1e} around the computed eigenvalues)")


def _gershgorin_support(centres: np.ndarray, radii: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Support of the union of discs ``|z - c_i| <= r_i`` (real centres) at each angle."""
    return np.max(np.cos(angles)[:, None] * centres[None, :] + radii[None, :], axis=1)


def _range_enclosure(M: np.ndarray, derr: np.ndarray, root: bool, r: np.ndarray | None) -> _Enclosure:
    """A proven enclosure of a block from a weighted numerical range, Gershgorin discs and a half-plane.

    With a positive diagonal ``G`` every eigenvalue of M lies in the numerical range of
    ``K = G M G^-1`` (similar to M), whose support at angle theta is ``lambda_max`` of the
    Hermitian part of ``e^(-i theta) K``, and in the union of K's Gershgorin discs.  Grounded
    block: ``G = diag(sqrt(x / y))``, ``x = M^-T 1``, ``y = M^-1 1`` (the weight that makes
    ``H M + M' H`` positive definite for an M-matrix), and discs scaled by ``y`` (radius
    ``d_i - 1 / y_i``).  Root block: ``G = diag(v)``, ``v = sqrt(r)``, and the half-plane
    ``Re z >= mu``: a left eigenvector y of a nonzero eigenvalue has ``1'y = 0`` exactly, so
    ``w = G^-1 y`` is orthogonal to v and ``Re lambda = w* sym(K) w / w* w >= min over v-perp``,
    which is at least ``lambda_min(sym(K) + tau v v')``.  Any positive weights are valid (the
    computed ones only make the bounds tight).  Margins: the rounding of K (2u |K|), of
    its Hermitian parts (2 gamma_4 ||K||_F), the eigensolver (``_SOLVER_C n u ||.||_F``) and
    the stored diagonal (``max derr``).
    """
    n = M.shape[0]
    one = np.ones(n)
    if root:
        g = np.sqrt(np.maximum(r, 0))
        scaling = "sqrt(r)"
    else:
        x, y = np.linalg.solve(M.T, one), np.abs(np.linalg.solve(M, one))
        y = np.where(np.isfinite(y) & (y > 0), y, 1.0)
        g = np.sqrt(np.abs(x) / y)
        scaling = "sqrt(x / y), x = M^-T 1, y = M^-1 1"
    g = np.where(np.isfinite(g) & (g > 0), g, 1.0)
    K = (g[:, None] * M) / g[None, :]
    normK = float(np.linalg.norm(K))
    kerr = 2 * _gamma(2) * normK + float(np.max(derr))
    margin = kerr + (2 * _gamma(4) + _SOLVER_C * n * _U) * normK
    angles = np.arange(16) * np.pi / 8
    sym = (K + K.T) / 2
    if root:
        # B >= sym(K), and w' B w = w' sym(K) w on v-perp: one eigensolve bounds both real directions
        v = g
        tau = float(np.max(np.diag(M))) / float(v @ v)
        B = sym + tau * np.outer(v, v)
        ev = np.linalg.eigvalsh(B)
        lift = kerr + 2 * _gamma(3) * tau * float(v @ v) + (2 * _gamma(4) + _SOLVER_C * n * _U) * float(np.linalg.norm(B))
        mu = float(ev[0]) - lift
        upper = {0: float(ev[-1]) + lift, 8: -mu}
    else:
        ev = np.linalg.eigvalsh(sym)
        upper = {0: float(ev[-1]) + margin, 8: -float(ev[0]) + margin}
    if n <= _RANGE_FULL_LIMIT:
        for k in range(1, 8):
            herm = (np.exp(-1j * angles[k]) * K + np.exp(1j * angles[k]) * K.T) / 2
            upper[k] = float(np.linalg.eigvalsh(herm)[-1]) + margin
    else:
        # Hermitian part of -i K is -i S, S = (K - K') / 2 real skew: its top eigenvalue is ||S||_2 = sqrt(lambda_max(S'S))
        skew = (K - K.T) / 2
        gram = skew.T @ skew
        top = float(np.linalg.eigvalsh(gram)[-1]) + (_gamma(n) + _SOLVER_C * n * _U) * float(np.sum(skew * skew))
        upper[4] = float(np.sqrt(max(top, 0.0))) + kerr + _gamma(2) * normK
    h_range = np.full(16, np.inf)
    for k, val in upper.items():
        h_range[k] = h_range[(16 - k) % 16] = val  # real K: the range is closed under conjugation
    off = np.abs(K - np.diag(np.diag(K)))
    radii = off.sum(axis=1) * (1 + _gamma(n + 2)) + derr  # K's entries (2 roundings) and their sum
    h_gersh = _gershgorin_support(np.diag(M), radii, angles)
    how = f"the numerical range of G M G^-1 with G = diag({scaling}) and its Gershgorin discs"
    if root:
        how += f", cut by Re z >= {mu:.6g} (left eigenvectors of nonzero eigenvalues are orthogonal to 1)"
    else:
        offy = (np.abs(M - np.diag(np.diag(M))) @ y) / y * (1 + _gamma(n + 2))
        h_gersh = np.minimum(h_gersh, _gershgorin_support(np.diag(M), offy + derr, angles))
    verts = _polygon(angles, np.minimum(h_range, h_gersh))
    return _Enclosure(verts, 0.0, how)


def _root_component(adj: sp.csr_array) -> tuple[np.ndarray, int]:
    """Strong component labels and the root component (the one hearing no one outside it; unique, checked before)."""
    n_comp, labels = csgraph.connected_components(adj, directed=True, connection="strong")
    coo = adj.tocoo()
    external = labels[coo.row] != labels[coo.col]
    hears_outside = np.zeros(n_comp, bool)
    hears_outside[labels[coo.row[external]]] = True
    return labels, int(np.flatnonzero(~hears_outside)[0])


def _left_vector(adj: sp.csr_array, degrees: np.ndarray, in_root: np.ndarray) -> np.ndarray:
    """``r >= 0``, ``r' L = 0``, ``sum r = 1``: zero off the root component, the root block's left null vector on it.

    Agents outside the root component hear it but are not heard by it, so ``r' L = 0``
    forces r = 0 there.  On the root component (strongly connected), small: fix ``r_0 = 1``
    and solve the remaining equations, whose matrix is a nonsingular M-matrix (inverse >= 0,
    so r >= 0), with one step of iterative refinement.  Large: ``pi = r * d`` is the
    stationary distribution of the chain ``P = D^-1 A`` (``r' L = 0`` iff ``pi' P = pi'``),
    found by the lazy power iteration ``pi <- (pi + pi P) / 2``, which converges for a
    strongly connected graph at the chain's mixing rate; a slowly mixing one falls back to
    a sparse LU solve (at most 50000 agents) or GMRES started at the iterate.
    """
    N = adj.shape[0]
    idx = np.flatnonzero(in_root)
    r = np.zeros(N)
    n = len(idx)
    if n == 1:
        r[idx] = 1.0
        return r
    sub = sp.csr_array(adj[idx][:, idx])
    d = degrees[idx]
    lap_t = sp.csr_array((sp.diags_array(d) - sub).T)
    x = _stationary(sp.csr_array(sub.T), d) if n > DENSE_SPECTRUM_LIMIT else None
    if x is None:
        reduced = sp.csc_array(lap_t[1:][:, 1:])
        rhs = -lap_t[1:][:, [0]].toarray().ravel()
        if n <= DENSE_SPECTRUM_LIMIT:
            dense = reduced.toarray()
            solve = lambda b: np.linalg.solve(dense, b)  # noqa: E731
        elif n <= 50_000:
            solve = spla.splu(reduced).solve
        else:
            solve = lambda b: spla.gmres(reduced, b, rtol=1e-14, atol=0.0, restart=30, maxiter=50)[0]  # noqa: E731
        x = np.concatenate([[1.0], solve(rhs)])
        x[1:] -= solve((lap_t @ x)[1:])
    x = np.maximum(x, 0.0)
    r[idx] = x / x.sum()
    return r


def _stationary(adj_t: sp.csr_array, degrees: np.ndarray, max_steps: int = 3000) -> np.ndarray | None:
    """r with ``r' L = 0`` from the lazy power iteration on ``pi = r * d`` (None if not converged to 1e-14)."""
    pi = np.full(len(degrees), 1.0 / len(degrees))
    for step in range(1, max_steps + 1):
        pi = (pi + adj_t @ (pi / degrees)) / 2  # (pi P)_j = sum_i pi_i a_ij / d_i
        if step % 20 == 0:
            r = pi / degrees
            if np.max(np.abs(degrees * r - adj_t @ r)) <= 1e-14 * np.max(pi):
                return r
    return None


def _region(enclosures: list[_Enclosure], angles: np.ndarray | None = None,
            support: np.ndarray | None = None) -> np.ndarray:
    """The polygon circumscribing the union of the enclosures (and half-planes ``support`` at ``angles``)."""
    if angles is None:
        points = np.concatenate([e.points for e in enclosures])
        # discs of rounding size need no fill: then a segment of real eigenvalues (a tree) gets a thin rectangle
        tiny = max(e.radius for e in enclosures) <= 1e-9 * float(np.max(np.abs(points)))
        angles = _region_angles(points, np.pi / 2 if tiny else np.pi / 8)
    h = np.full(len(angles), -np.inf) if support is None else support.copy()
    for e in enclosures:
        h = np.maximum(h, e.support(angles))
    h = np.maximum(h, h[(len(angles) - np.arange(len(angles))) % len(angles)])  # the spectrum of a real L is
    h += _WIDEN * float(np.max(np.abs(h)))                                       # closed under conjugation
    return _polygon(angles, h)


def _dense_directed(adj: sp.csr_array, degrees: np.ndarray, labels: np.ndarray, root: int,
                    left: np.ndarray) -> DirectedSpectrum:
    """Computed eigenvalues and a proven region block by block (see :func:`directed_spectrum`)."""
    derr = _diag_error(adj, degrees)
    counts = np.bincount(labels)
    single = (counts[labels] == 1) & (labels != root)
    enclosures, eig, kinds, widest = [], [np.zeros(1, complex)], {}, 0.0
    if single.any():
        d = degrees[single]
        enclosures.append(_Enclosure(d.astype(complex), float(np.max(derr[single])), "singleton components"))
        eig.append(d.astype(complex))
        kinds["a singleton component: its in-degree, exactly"] = int(single.sum())
    order = np.argsort(labels, kind="stable")
    for block in np.split(order, np.cumsum(counts)[:-1]):  # loop over components, not agents
        if len(block) == 1:
            continue
        is_root = bool(labels[block[0]] == root)
        M = np.diag(degrees[block]) - adj[block][:, block].toarray()
        vals, enc = _eigvec_enclosure(M, derr[block], is_root)
        if enc is None and len(block) <= _OSBORNE_LIMIT:
            vals, enc = _eigvec_enclosure(M, derr[block], is_root, _osborne_scaling(M))
        eig.append(vals[1:] if is_root else vals)
        if enc is None:
            enc = _range_enclosure(M, derr[block], is_root, left[block] if is_root else None)
            kind = (f"a block with ill-conditioned eigenvectors (or over {_EIGVEC_LIMIT} agents): " + enc.how)
        else:
            kind = ("a block with well-conditioned eigenvectors after exact balancing: the computed eigenvalues, each "
                    "within a disc of radius ||residual||_F / sigma_min(eigenvectors) (numerical range of the similar "
                    "matrix)")
            widest = max(widest, enc.radius)
        kinds[kind] = kinds.get(kind, 0) + 1
        enclosures.append(enc)
    rest = np.concatenate(eig[1:])
    eigenvalues = np.concatenate([[0.0], rest[np.lexsort((rest.imag, rest.real))]]).astype(complex)
    region = _region(enclosures)
    parts = "; ".join(f"{count} x {kind}" for kind, count in kinds.items())
    discs = f" (largest disc radius {widest:.1e})" if widest else ""
    proof = ("L is block lower-triangular in a topological order of the strongly connected components, so its "
             "nonzero eigenvalues are those of the diagonal blocks (the root block's zero split off exactly by its "
             f"null vector 1): {parts}{discs}; the region is a {len(region)}-gon circumscribing their union, its "
             f"half-planes widened by {_WIDEN:g} of the scale to cover rounding")
    return DirectedSpectrum(eigenvalues, region, float(region.real.min()), float(np.abs(region).max()), proof, left)


def _sparse_directed(adj: sp.csr_array, degrees: np.ndarray, labels: np.ndarray, root: int, left: np.ndarray, *,
                     rng_seed: int = 0, delta: float = SPECTRUM_FAILURE_PROBABILITY) -> DirectedSpectrum:
    """A proven region for a large sparse digraph without dense eigensolvers (see :func:`directed_spectrum`)."""
    angles = np.arange(MAX_REGION_VERTICES) * 2 * np.pi / MAX_REGION_VERTICES
    derr = _diag_error(adj, degrees)
    counts = np.bincount(labels)
    in_root = labels == root
    single = (counts[labels] == 1) & ~in_root
    enclosures, proofs = [], []
    h = np.full(len(angles), -np.inf)
    if single.any():
        enclosures.append(_Enclosure(degrees[single].astype(complex), float(np.max(derr[single])), "singletons"))
        proofs.append(f"{int(single.sum())} singleton components: their in-degrees, exactly")
    grounded = ~in_root & ~single
    if grounded.any():
        idx = np.flatnonzero(grounded)
        sub = sp.csr_array(adj[idx][:, idx])
        M = sp.csc_array(sp.diags_array(degrees[idx]) - sub)
        y = _grounded_solve(M)
        grow = 1 + _gamma(int(np.max(np.diff(sub.indptr), initial=0)) + 2)
        plain = _gershgorin_support(degrees[idx], np.asarray(sub.sum(axis=1)).ravel() * grow + derr[idx], angles)
        scaled = _gershgorin_support(degrees[idx], (sub @ y) / y * grow + derr[idx], angles)
        h = np.maximum(h, np.minimum(plain, scaled))
        proofs.append(f"{len(idx)} agents in downstream components: the Gershgorin discs of Y^-1 M Y, Y = diag(M^-1 1) "
                      "(M the nonsingular M-matrix of their rows and columns; radius d_i - 1/y_i)")
    if in_root.sum() > 1:
        idx = np.flatnonzero(in_root)
        hr, proof = _sparse_root_support(sp.csr_array(adj[idx][:, idx]), degrees[idx], derr[idx], left[idx], angles,
                                         rng_seed=rng_seed, delta=delta)
        h = np.maximum(h, hr)
        proofs.append(proof)
    region = _region(enclosures, angles, h)
    proof = ("L is block lower-triangular in a topological order of the strongly connected components, so its "
             "nonzero eigenvalues are those of the root block (zero split off) and of the rest: " + "; ".join(proofs))
    return DirectedSpectrum(None, region, float(region.real.min()), float(np.abs(region).max()), proof, left)


def _grounded_solve(M: sp.csc_array) -> np.ndarray:
    """A positive approximation of ``M^-1 1`` (sparse LU up to 50000 agents, else Jacobi-preconditioned GMRES).

    Any positive y gives valid scaled Gershgorin discs; the closer to ``M^-1 1``, the further
    they stay from 0.
    """
    n = M.shape[0]
    one = np.ones(n)
    if n <= 50_000:
        y = spla.splu(M).solve(one)
    else:
        jacobi = spla.LinearOperator(M.shape, matvec=lambda x: x / M.diagonal())
        y = spla.gmres(M, one, M=jacobi, rtol=1e-10, atol=0.0, restart=30, maxiter=20)[0]
    y = np.abs(y)
    return np.where(np.isfinite(y) & (y > 0), y, 1.0)


def _sparse_root_support(adj: sp.csr_array, degrees: np.ndarray, derr: np.ndarray, r: np.ndarray, angles: np.ndarray,
                         *, rng_seed: int, delta: float) -> tuple[np.ndarray, str]:
    """Support of a proven region of the root block's nonzero eigenvalues: Gershgorin cut by ``Re z >= mu``.

    With ``v = sqrt(r) > 0`` and ``K = V L V^-1``: a left eigenvector y of a nonzero
    eigenvalue has ``1'y = 0`` exactly, so ``w = V^-1 y`` is orthogonal to v and
    ``Re lambda = w* sym(K) w / w* w >= mu = min over v-perp of sym(K)`` (any v > 0 is valid;
    ``v = sqrt(r)`` makes v the null vector of sym(K), so mu is its second eigenvalue).  mu is
    bounded below by Lanczos on ``sigma I - sym(K)`` over v-perp (sigma from Gershgorin) with
    the Kuczynski-Wozniakowski bound, as in :func:`spectral_bounds`.  The discs are those of
    the rows of L, of K and of the columns of L (out-weights).
    """
    n = adj.shape[0]
    v = np.sqrt(np.maximum(r, 0))
    v = np.where(v > 0, v, float(np.min(v[v > 0])))
    vhat = v / np.sqrt(np.sum(v * v))
    lap = sp.csr_array(sp.diags_array(degrees) - adj)
    lap_t = sp.csr_array(lap.T)
    scaled = sp.csr_array(sp.diags_array(v) @ adj @ sp.diags_array(1 / v))
    grow = 1 + _gamma(int(np.max(np.diff(adj.indptr))) + 4)
    row_k = np.asarray(scaled.sum(axis=1)).ravel() * grow
    col_k = np.asarray(scaled.sum(axis=0)).ravel() * grow
    sigma = float(np.max(degrees + derr + (row_k + col_k) / 2)) * (1 + 1e-12)

    def apply(q: np.ndarray) -> np.ndarray:
        return sigma * q - (v * (lap @ (q / v)) + (lap_t @ (v * q)) / v) / 2

    theta, lower, steps = _lanczos_top(apply, lambda w: w - vhat * np.sum(vhat * w), n, sigma,
                                       rng_seed=rng_seed, delta=delta, max_steps=MAX_LANCZOS_STEPS)
    mu = lower - float(np.max(derr)) - 10 * steps * _U * sigma  # rounding of the Lanczos recurrence (Paige)
    if not mu > 0:
        raise GraphError(explain(
            "graph", "a directed graph whose root component's spectrum can be proven away from 0",
            f"a randomised bound of Re(lambda_2) that is not positive after {steps} Lanczos steps on {n} agents "
            f"(Ritz estimate {sigma - theta:.3g} against sigma = {sigma:.3g})",
            f"Add edges so that the graph mixes faster (a long cycle has Re(lambda_2) ~ 1/N^2, below what "
            f"{MAX_LANCZOS_STEPS} Lanczos steps certify); graphs of at most {DENSE_SPECTRUM_LIMIT} agents get the "
            "deterministic dense proof instead."))
    col = np.asarray(adj.sum(axis=0)).ravel() * grow
    h = np.minimum.reduce([_gershgorin_support(degrees, degrees * grow + derr, angles),
                           _gershgorin_support(degrees, row_k + derr, angles),
                           _gershgorin_support(degrees, col + derr, angles)])
    h[np.isclose(angles, np.pi)] = np.minimum(h[np.isclose(angles, np.pi)], -mu)
    proof = (f"root component ({n} agents): Gershgorin discs of L, of V L V^-1 (V = diag(sqrt(r))) and of L', cut by "
             f"Re z >= {mu:.6g}, the least eigenvalue of sym(V L V^-1) over sqrt(r)-perp (left eigenvectors of nonzero "
             f"eigenvalues are orthogonal to 1) by Lanczos ({steps} steps, seeded random start) with the "
             f"Kuczynski-Wozniakowski bound: holds with probability >= 1 - {delta:g} over the start vector")
    return h, proof


def directed_spectrum(adj: sp.csr_array, degrees: np.ndarray) -> DirectedSpectrum:
    """Eigenvalues of ``L = D - A`` for a directed graph and a proven region holding the nonzero ones.

    Proof.  In a topological order of the strongly connected components (upstream first), a
    row i has entries only in its own and upstream components, so L is block
    lower-triangular and its spectrum is the union of the diagonal blocks' spectra.  The
    root component hears no one outside: its block is a Laplacian with the simple
    eigenvalue 0 (eigenvector 1 exactly); every other block ``M = D_c - A_cc`` is a
    nonsingular M-matrix (its rows hear upstream), a singleton's block is ``[d_i]``: its
    eigenvalue is d_i exactly (every eigenvalue of a tree is exact).  Each other block gets a
    proven enclosure (below); the region is the polygon of half-planes
    ``Re(e^(-i theta_k) z) <= h_k`` with ``h_k`` the largest of the blocks' support bounds
    (the conjugate angle's too, as the spectrum of a real L is closed under conjugation),
    widened by 1e-10 of the scale to cover the rounding of the polygon.  Its directions
    are the normals of the hull of the blocks' enclosures (at most 32 of them, gaps filled
    to pi/8, or pi/2 when every disc is of rounding size) for small graphs, the 32
    directions ``k pi / 16`` for large ones.

    Blocks (N <= DENSE_SPECTRUM_LIMIT): with computed eigenvectors V, a Bauer-Fike type
    disc around each computed eigenvalue of radius ``||E||_F / sigma_min(T)`` (see
    :func:`_eigvec_enclosure`; the root block uses ``T = [1, V_2]``, splitting off the zero
    eigenvalue exactly) for blocks of at most 2000 agents when that radius is at most 1e-3
    of the block's scale, after LAPACK's
    balancing or else Osborne's balancing to convergence (:func:`_osborne_scaling`: it
    makes a cycle with a weak link nearly normal); otherwise
    (Jordan-like blocks) a weighted numerical range with Gershgorin discs and, for the root,
    the half-plane ``Re z >= mu`` (see :func:`_range_enclosure`).  Large graphs: Gershgorin
    discs (scaled by ``M^-1 1`` downstream) and, for the root component, the randomised
    half-plane of :func:`_sparse_root_support` (failure probability
    ``SPECTRUM_FAILURE_PROBABILITY``).  Rounding of every formed quantity is bounded with
    Higham's gamma_k; the smallest singular value of the eigenvectors is certified by a
    shifted Cholesky factorisation (Rump's criterion); the symmetric eigensolvers of the
    weighted numerical range are taken to be backward stable with constant ``_SOLVER_C n u``.

    Parameters
    ----------
    adj : sparse (N, N) adjacency, row i listing i's in-neighbours, with a directed spanning tree.
    degrees : its row sums.

    Returns
    -------
    DirectedSpectrum

    Raises
    ------
    GraphError
        When the region cannot be proven to exclude 0 (a large graph mixing too slowly for
        the randomised certificate).
    """
    labels, root = _root_component(adj)
    left = _left_vector(adj, degrees, labels == root)
    if adj.shape[0] > DENSE_SPECTRUM_LIMIT:
        spec = _sparse_directed(adj, degrees, labels, root, left)
    else:
        spec = _dense_directed(adj, degrees, labels, root, left)
    if not spec.lambda_2 > 0:
        raise GraphError(explain("graph", "a directed graph whose nonzero eigenvalues can be proven to have Re > 0",
                                 f"a proven region reaching Re z = {spec.lambda_2:.3g}",
                                 "Strengthen the weakest edges; the spectrum is too ill-conditioned to separate from 0."))
    return spec


def as_network(graph: Any) -> Network:
    """Validate a networkx graph (undirected or directed), an adjacency matrix (dense or sparse), or a Network.

    Parameters
    ----------
    graph : networkx.Graph, networkx.DiGraph, array_like, scipy sparse matrix or Network
        Nonnegatively weighted, at least 2 agents, no self-loops; undirected graphs connected,
        directed ones (a networkx DiGraph, edge ``j -> i`` when i hears j, or a non-symmetric
        adjacency whose row i lists i's in-neighbours) with a directed spanning tree.

    Returns
    -------
    Network
        Degrees; undirected: the exact Laplacian spectrum (N <= 2000) or proven bounds on
        lambda_2 and lambda_N; directed: a proven polygon holding every nonzero eigenvalue
        (see :func:`directed_spectrum`) and the left null vector.

    Examples
    --------
    >>> import networkx as nx
    >>> net = as_network(nx.petersen_graph())
    >>> net.N, round(net.lambda_2, 9), round(net.lambda_N, 9), net.distinct_degrees.tolist()
    (10, 2.0, 5.0, [3.0])
    >>> ring = as_network(nx.DiGraph([(0, 1), (1, 2), (2, 0)]))  # eigenvalues 0 and 3/2 +- i sqrt(3)/2
    >>> round(ring.lambda_2, 6), ring.left_vector.round(6).tolist()
    (1.5, [0.333333, 0.333333, 0.333333])

    Raises
    ------
    GraphError
        Self-loops, negative or non-finite weights, disconnected (undirected) or without a
        directed spanning tree (directed: names the agents the best root cannot reach),
        fewer than 2 agents, or a directed spectrum that cannot be proven away from 0.
    """
    if isinstance(graph, Network):
        return graph
    if hasattr(graph, "is_directed") and hasattr(graph, "edges"):
        adj = _from_networkx(graph)
    else:
        adj = _from_matrix(graph)
    adj.eliminate_zeros()
    _check_adjacency(adj)
    adj.sum_duplicates()  # canonical CSR: later scipy calls never sort the (read-only) indices in place
    degrees = np.asarray(adj.sum(axis=1)).ravel()
    distinct, index = np.unique(degrees, return_inverse=True)
    directed = not _is_symmetric(adj)
    if directed:
        spec = directed_spectrum(adj, degrees)
        eig, lam2, lamn, exact, proof = spec.eigenvalues, spec.lambda_2, spec.lambda_N, False, spec.proof
        region, left = spec.region, spec.left_vector
    elif adj.shape[0] <= DENSE_SPECTRUM_LIMIT:
        lap = sp.csr_array(sp.diags_array(degrees) - adj)
        eig = np.linalg.eigvalsh(lap.toarray())
        eig[0] = 0.0
        lam2, lamn = float(eig[1]), float(eig[-1])
        exact, proof = True, "all eigenvalues from the dense symmetric eigensolver (LAPACK syevd, backward stable)"
    else:
        eig = None
        bounds = spectral_bounds(adj, degrees)
        lam2, lamn, exact, proof = bounds.lambda_2_lower, bounds.lambda_N_upper, False, bounds.proof
    if not directed:
        region = np.array([lam2, lamn])
        left = np.full(adj.shape[0], 1.0 / adj.shape[0])
    for arr in (degrees, distinct, index, eig, adj.data, adj.indices, adj.indptr, region, left):
        if arr is not None:
            arr.setflags(write=False)
    return Network(adj, degrees, distinct, index, eig, lam2, lamn, exact, proof, directed, region, left)
