"""The communication graph: adjacency, degrees and the Laplacian spectrum.

Privacy depends on an agent only through its (weighted) degree ``d_i``; consensus
depends on the Laplacian eigenvalues ``lambda_2 .. lambda_N``.  :class:`Network`
therefore keeps the distinct degrees and, for large graphs, only ``lambda_2`` and
``lambda_N`` from sparse eigensolvers.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csgraph
import scipy.sparse.linalg as sla

from .errors import GraphError, SolverFailedError, explain

__all__ = ["Network", "as_network", "DENSE_SPECTRUM_LIMIT"]

#: Graphs with at most this many agents get the full dense Laplacian spectrum.
DENSE_SPECTRUM_LIMIT = 2000


@dataclass(frozen=True, eq=False)
class Network:
    """A validated undirected, connected, nonnegatively weighted graph of N >= 2 agents.

    Attributes
    ----------
    adjacency : scipy.sparse.csr_array, (N, N), symmetric, zero diagonal.
    degrees : (N,) weighted degrees ``d_i = sum_j a_ij``.
    distinct_degrees : sorted distinct degrees; ``degree_index[i]`` maps agent i into it.
    eigenvalues : all Laplacian eigenvalues (ascending) when N <= DENSE_SPECTRUM_LIMIT,
        else None.
    lambda_2, lambda_N : the extreme nonzero Laplacian eigenvalues.
    """

    adjacency: sp.csr_array
    degrees: np.ndarray
    distinct_degrees: np.ndarray
    degree_index: np.ndarray
    eigenvalues: np.ndarray | None
    lambda_2: float
    lambda_N: float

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
        """The nonzero Laplacian eigenvalues known exactly (all, or the two extremes)."""
        if self.eigenvalues is not None:
            return np.unique(np.round(self.eigenvalues[1:], 12))
        return np.array([self.lambda_2, self.lambda_N])


def _from_networkx(graph: Any) -> sp.csr_array:
    import networkx as nx

    if graph.is_directed():
        raise GraphError(
            explain("graph", "an undirected graph", f"a directed {type(graph).__name__}",
                    "Use graph.to_undirected() if the links are two-way; the paper's results need a symmetric Laplacian.")
        )
    if graph.number_of_nodes() == 0:
        raise GraphError(explain("graph", "at least 2 agents", "an empty graph", "Add agents and edges."))
    weights = [d.get("weight", 1) for _, _, d in graph.edges(data=True)]
    try:
        np.asarray(weights, dtype=float)
    except (TypeError, ValueError):
        raise GraphError(explain("graph", "numeric edge weights", f"weights {weights[:3]}...", "Set edge attribute 'weight' to numbers.")) from None
    return sp.csr_array(nx.to_scipy_sparse_array(graph, weight="weight", dtype=float, format="csr"))


def _from_matrix(graph: Any) -> sp.csr_array:
    if sp.issparse(graph):
        mat = sp.csr_array(graph, dtype=float)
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
    asym = abs(adj - adj.T)
    if asym.nnz and asym.max() > 1e-12 * max(1.0, abs(adj).max()):
        raise GraphError(explain("graph", "a symmetric adjacency (undirected graph)", f"max |a_ij - a_ji| = {asym.max():g}",
                                 "Symmetrise the weights, e.g. (A + A.T) / 2, if the links are two-way."))
    n_comp, labels = csgraph.connected_components(adj, directed=False)
    if n_comp > 1:
        sizes = np.bincount(labels)
        raise GraphError(explain("graph", "a connected graph", f"{n_comp} components of sizes {sorted(sizes.tolist(), reverse=True)[:5]}",
                                 "Add edges between the components; disconnected groups cannot agree."))


def _extreme_eigenvalues(lap: sp.csr_array, rng_seed: int = 0) -> tuple[float, float]:
    """lambda_2 and lambda_N of a large sparse Laplacian.

    lambda_N comes from Lanczos (ARPACK); lambda_2 from LOBPCG restricted to the
    complement of the constant vector.  The residual norm of the LOBPCG pair is
    subtracted from lambda_2 so the returned value errs on the safe (low) side.
    """
    n = lap.shape[0]
    lam_n = float(sla.eigsh(lap, k=1, which="LA", return_eigenvectors=False, tol=1e-10)[0])
    ones = np.ones((n, 1)) / np.sqrt(n)
    x0 = np.random.default_rng(rng_seed).standard_normal((n, 2))
    x0 -= ones @ (ones.T @ x0)
    inv_deg = sp.diags_array(1.0 / lap.diagonal())
    vals, vecs = sla.lobpcg(lap, x0, Y=ones, M=inv_deg, largest=False, tol=1e-7, maxiter=800)
    order = np.argsort(vals)
    lam2, vec = float(vals[order[0]]), vecs[:, order[0]]
    residual = float(np.linalg.norm(lap @ vec - lam2 * vec) / np.linalg.norm(vec))
    if not np.isfinite(lam2) or lam2 - residual <= 0:
        raise SolverFailedError(
            explain("graph", "a converged estimate of lambda_2", f"lambda_2 ~ {lam2:g} with residual {residual:g}",
                    "The graph may be nearly disconnected; pass a smaller graph or check connectivity.")
        )
    return lam2 - residual, lam_n + 1e-9 * lam_n


def as_network(graph: Any) -> Network:
    """Validate a networkx graph, a symmetric adjacency matrix (dense or sparse), or a Network.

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
    degrees = np.asarray(adj.sum(axis=1)).ravel()
    distinct, index = np.unique(degrees, return_inverse=True)
    lap = sp.csr_array(sp.diags_array(degrees) - adj)
    if adj.shape[0] <= DENSE_SPECTRUM_LIMIT:
        eig = np.linalg.eigvalsh(lap.toarray())
        eig[0] = 0.0
        lam2, lamn = float(eig[1]), float(eig[-1])
    else:
        eig = None
        lam2, lamn = _extreme_eigenvalues(lap)
    degrees.setflags(write=False)
    return Network(adj, degrees, distinct, index, eig, lam2, lamn)
