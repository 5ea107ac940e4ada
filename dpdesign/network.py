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
from scipy.linalg import eigvalsh_tridiagonal

from .errors import GraphError, explain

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
    region : complex vertices of a convex polygon, closed under conjugation, proven to
        hold every nonzero Laplacian eigenvalue; ``[lambda_2, lambda_N]`` (two real
        points) for undirected graphs.  Consensus certificates are checked at these
        vertices (the Lyapunov inequality is convex in lambda).
    left_vector : ``r >= 0`` with ``r' L = 0`` and ``sum r = 1`` (the weights of the
        agreement value; ``1/N`` for undirected graphs), or None when not computed.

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
    q = np.random.default_rng(rng_seed).standard_normal(N)
    q -= q.mean()
    q /= np.sqrt(np.sum(q * q))
    q_prev = np.zeros(N)
    alphas, betas = [], []
    beta, theta, lower, steps = 0.0, 0.0, -np.inf, 0
    for steps in range(1, max_steps + 1):
        w = sigma * q - lap @ q
        w -= w.mean()  # rounding reintroduces the constant vector, M's top eigenvector: keep it out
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
            # when that is past max_steps (lambda_2 tiny against sigma), stop and keep Mohar's bound.
            if _kw_steps(N, 1 - theta / sigma, delta) > max_steps:
                break
        if invariant:
            break
        betas.append(beta)
        q_prev, q = q, w / beta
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
    eigenvalues : (N,) complex, computed (not proven), ``eigenvalues[0] = 0``; None for large graphs.
    region : complex vertices of a convex polygon, closed under conjugation, holding every
        nonzero eigenvalue.
    lambda_2, lambda_N : ``min Re`` and ``max |z|`` over the region.
    proof : how the region was proven.
    left_vector : ``r >= 0``, ``r' L = 0``, ``sum r = 1``.
    """

    eigenvalues: np.ndarray | None
    region: np.ndarray
    lambda_2: float
    lambda_N: float
    proof: str
    left_vector: np.ndarray | None


def _left_null_vector(lap: np.ndarray) -> np.ndarray:
    """``r' L = 0``, ``sum r = 1`` by least squares (unique with a directed spanning tree)."""
    N = lap.shape[0]
    system = np.vstack([lap.T, np.ones((1, N))])
    rhs = np.zeros(N + 1)
    rhs[-1] = 1.0
    r = np.linalg.lstsq(system, rhs, rcond=None)[0]
    r[np.abs(r) < 1e-14] = 0.0
    return r


def directed_spectrum(adj: sp.csr_array, degrees: np.ndarray) -> DirectedSpectrum:
    """Eigenvalues of ``L = D - A`` for a directed graph and a region holding the nonzero ones.

    PROVISIONAL: the region is the convex hull of the computed eigenvalues widened by
    1e-8 of the largest degree, not yet a proof.
    """
    lap = (sp.diags_array(degrees) - adj).toarray()
    eig = np.linalg.eigvals(lap)
    zero = int(np.argmin(np.abs(eig)))
    rest = np.delete(eig, zero)
    eig = np.concatenate([[0.0], rest[np.lexsort((rest.imag, rest.real))]])
    margin = 1e-8 * float(degrees.max())
    pts = np.concatenate([rest, rest.conj()])
    angles = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    support = np.max(np.real(np.exp(-1j * angles)[:, None] * pts[None]), axis=1) + margin
    region = _polygon_from_support(angles, support)
    return DirectedSpectrum(eig, region, float(region.real.min()), float(np.abs(region).max()),
                            "PROVISIONAL hull of computed eigenvalues", _left_null_vector(lap))


def _polygon_from_support(angles: np.ndarray, support: np.ndarray) -> np.ndarray:
    """Vertices of ``{z : Re(e^(-i theta_k) z) <= h_k for all k}`` for sorted angles spanning less than pi per step.

    Consecutive half-planes meet at ``z = e^(i t)(h_k + i (h_k cos d - h_(k+1)) / -sin d)`` ...
    solved here as 2 x 2 systems.
    """
    m = len(angles)
    verts = np.empty(m, complex)
    for k in range(m):
        a1, a2 = angles[k], angles[(k + 1) % m]
        M = np.array([[np.cos(a1), np.sin(a1)], [np.cos(a2), np.sin(a2)]])
        x, y = np.linalg.solve(M, [support[k], support[(k + 1) % m]])
        verts[k] = x + 1j * y
    return verts


def as_network(graph: Any) -> Network:
    """Validate a networkx graph, a symmetric adjacency matrix (dense or sparse), or a Network.

    Parameters
    ----------
    graph : networkx.Graph, array_like, scipy sparse matrix or Network
        Undirected, connected, nonnegatively weighted, at least 2 agents, no self-loops.

    Returns
    -------
    Network
        Degrees, the exact Laplacian spectrum (N <= 2000) or proven bounds on lambda_2 and lambda_N.

    Examples
    --------
    >>> import networkx as nx
    >>> net = as_network(nx.petersen_graph())
    >>> net.N, round(net.lambda_2, 9), round(net.lambda_N, 9), net.distinct_degrees.tolist()
    (10, 2.0, 5.0, [3.0])

    Raises
    ------
    GraphError
        Directed/asymmetric, self-loops, negative or non-finite weights, disconnected,
        fewer than 2 agents.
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
