"""The communication graph: validation, adjacency, degrees and the Laplacian spectrum (:class:`Network`).

Convention (undirected and directed alike): row i of the adjacency holds agent i's
in-neighbours, ``a_ij > 0`` when agent i receives agent j's broadcast (the edge
``j -> i``), ``d_i = sum_j a_ij`` is the (in-)degree and ``L = D - A``.

Privacy depends on an agent only through its degree ``d_i``; consensus depends on the
nonzero Laplacian eigenvalues (complex for directed graphs).  :class:`Network`
therefore keeps the distinct degrees and a proven region of the complex plane that
holds every nonzero eigenvalue: the interval ``[lambda_2, lambda_N]`` for undirected
graphs (:mod:`dpdesign.model.network.undirected`; for large ones only proven bounds), a
convex polygon for directed graphs (:mod:`dpdesign.model.network.directed`, Propositions
D3 to D6 of the topologies notes), which must have a directed spanning tree (Proposition D1).
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import chain
from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph

from dpdesign.core.errors import GraphError, explain
from dpdesign.core.validation import describe
from dpdesign.model.network.directed import directed_spectrum
from dpdesign.model.network.left_vector import source_components
from dpdesign.model.network.undirected import undirected_spectrum

__all__ = ["DENSE_SPECTRUM_LIMIT", "Network", "as_network"]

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
        lambda_N (see :func:`dpdesign.model.network.undirected.spectral_bounds`).  Directed: a proven lower bound of the
        smallest real part and upper bound of the largest modulus of the nonzero
        eigenvalues (the extremes of ``region``).
    spectrum_exact : True when the whole spectrum was computed by a backward-stable
        symmetric eigensolver (small undirected graphs).  Always False for directed
        graphs, whose Laplacian eigenvalues can be ill-conditioned.
    spectrum_proof : how lambda_2 and lambda_N (and the region) were obtained or proven.
    directed : the adjacency is not symmetric.
    region : complex vertices of a convex polygon (counterclockwise, closed under
        conjugation, at most 32 vertices, all with ``Re > 0``) proven to hold every nonzero
        Laplacian eigenvalue (see :func:`dpdesign.model.network.directed.directed_spectrum` for the proof);
        ``[lambda_2, lambda_N]`` (two real points) for undirected graphs.  Consensus
        certificates are checked at these vertices (the Lyapunov inequality is convex in lambda).
    left_vector : ``r >= 0`` with ``r' L = 0`` and ``sum r = 1`` (the weights of the
        agreement value; ``1/N`` for undirected graphs; for directed graphs exactly zero
        outside the root strongly connected component), or None when not computed.
    labels : tuple, (N,)
        The agents' names: agent i is ``labels[i]``, the i-th node of a networkx graph
        (``list(graph)``), or ``i`` for a matrix input.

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
    labels: tuple = ()

    def __post_init__(self) -> None:
        # a frozen dataclass: the default (no names given) is filled in once, here
        if not self.labels:
            object.__setattr__(self, "labels", tuple(range(self.adjacency.shape[0])))
        elif len(self.labels) != self.adjacency.shape[0] or len(set(self.labels)) != len(self.labels):
            raise GraphError(explain("labels", f"{self.adjacency.shape[0]} distinct agent names", f"{len(self.labels)} names "
                                     f"({len(set(self.labels))} distinct)", "Give each agent one name, in the adjacency's order."))
        else:
            object.__setattr__(self, "labels", tuple(self.labels))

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
    kind = graph.dtype.kind if sp.issparse(graph) else None
    if kind is None:
        try:
            kind = np.asarray(graph).dtype.kind
        except (TypeError, ValueError):
            kind = "O"
    if kind == "c":  # as a complex networkx weight is: numpy would drop the imaginary part with a warning
        raise GraphError(explain("graph", "real edge weights", "a complex adjacency matrix",
                                 "Pass the real weights (e.g. W.real); the paper's graphs are real."))
    if sp.issparse(graph):
        mat = sp.csr_array(graph, dtype=float, copy=True)
    else:
        try:
            dense = np.array(graph, dtype=float)
        except (TypeError, ValueError):
            raise GraphError(explain("graph", "a networkx graph or a numeric adjacency matrix",
                                     f"{type(graph).__name__} {describe(graph)}",
                                     "Pass a networkx Graph or DiGraph, an N x N adjacency array, or a list of them "
                                     "for a switching network.")) from None
        if dense.ndim == 0:
            raise GraphError(explain("graph", "a square N x N adjacency matrix", f"the number {describe(graph)}",
                                     "Pass the graph (a networkx graph or an N x N array); the arguments are "
                                     "design_gains(A, B, C, graph, eps_star, ...)."))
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
    labels, sources = source_components(adj)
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
        f"{adj.shape[0]} agents and cannot reach {'agent' if len(missed) == 1 else 'agents'} {shown}",
        "Add an edge into each unreached group from the rest (a_ij > 0 with i unreached), or reverse edges "
        "that point the wrong way: row i of the adjacency lists the agents i receives from."))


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
        (see :func:`dpdesign.model.network.directed.directed_spectrum`) and the left null vector.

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
    labels: tuple = ()
    if hasattr(graph, "is_directed") and hasattr(graph, "edges"):
        adj = _from_networkx(graph)
        labels = tuple(graph)
    else:
        adj = _from_matrix(graph)
    adj.eliminate_zeros()
    _check_adjacency(adj)
    adj.sum_duplicates()  # canonical CSR: later scipy calls never sort the (read-only) indices in place
    degrees = np.asarray(adj.sum(axis=1)).ravel()
    distinct, index = np.unique(degrees, return_inverse=True)
    directed = not _is_symmetric(adj)
    if directed:
        spec = directed_spectrum(adj, degrees, dense_limit=DENSE_SPECTRUM_LIMIT)
        eig, lam2, lamn, exact, proof = spec.eigenvalues, spec.lambda_2, spec.lambda_N, False, spec.proof
        region, left = spec.region, spec.left_vector
    else:
        sym = undirected_spectrum(adj, degrees, dense_limit=DENSE_SPECTRUM_LIMIT)
        eig, lam2, lamn, exact, proof = sym.eigenvalues, sym.lambda_2, sym.lambda_N, sym.exact, sym.proof
        region = np.array([lam2, lamn])
        left = np.full(adj.shape[0], 1.0 / adj.shape[0])
    for arr in (degrees, distinct, index, eig, adj.data, adj.indices, adj.indptr, region, left):
        if arr is not None:
            arr.setflags(write=False)
    return Network(adjacency=adj, degrees=degrees, distinct_degrees=distinct, degree_index=index, eigenvalues=eig,
                   lambda_2=lam2, lambda_N=lamn, spectrum_exact=exact, spectrum_proof=proof, directed=directed, region=region,
                   left_vector=left, labels=labels)
