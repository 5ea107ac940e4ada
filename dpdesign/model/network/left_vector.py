"""The strongly connected components of a digraph and the left null vector r of its Laplacian.

``r >= 0`` with ``r' L = 0`` and ``sum r = 1`` weighs the agents in the agreement value; it
is zero outside the root component (the one source of the condensation, Proposition D1 of
the topologies notes) and positive on it.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.sparse import csgraph

__all__ = ["left_null_vector", "source_components"]


def source_components(adj: sp.csr_array) -> tuple[np.ndarray, np.ndarray]:
    """Strong component labels of the agents and the source components (those hearing no one outside themselves).

    A directed spanning tree exists iff there is exactly one source, the root component
    (Proposition D1).
    """
    n_comp, labels = csgraph.connected_components(adj, directed=True, connection="strong")
    coo = adj.tocoo()
    external = labels[coo.row] != labels[coo.col]
    hears_outside = np.zeros(n_comp, bool)
    hears_outside[labels[coo.row[external]]] = True
    return labels, np.flatnonzero(~hears_outside)


def left_null_vector(adj: sp.csr_array, degrees: np.ndarray, in_root: np.ndarray, *, dense_limit: int) -> np.ndarray:
    """``r >= 0``, ``r' L = 0``, ``sum r = 1``: zero off the root component, the root block's left null vector on it.

    Agents outside the root component hear it but are not heard by it, so ``r' L = 0``
    forces r = 0 there.  On the root component (strongly connected), small: fix ``r_0 = 1``
    and solve the remaining equations, whose matrix is a nonsingular M-matrix (inverse >= 0,
    so r >= 0), with one step of iterative refinement.  Large: ``pi = r * d`` is the
    stationary distribution of the chain ``P = D^-1 A`` (``r' L = 0`` iff ``pi' P = pi'``),
    found by the lazy power iteration ``pi <- (pi + pi P) / 2``, which converges for a
    strongly connected graph at the chain's mixing rate; a slowly mixing one falls back to
    a sparse LU solve (at most 50000 agents) or GMRES started at the iterate.  "Small" is at
    most ``dense_limit`` agents in the root component.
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
    x = _stationary(sp.csr_array(sub.T), d) if n > dense_limit else None
    if x is None:
        reduced = sp.csc_array(lap_t[1:][:, 1:])
        rhs = -lap_t[1:][:, [0]].toarray().ravel()
        if n <= dense_limit:
            dense = reduced.toarray()
            solve = lambda b: np.linalg.solve(dense, b)
        elif n <= 50_000:
            solve = spla.splu(reduced).solve
        else:
            solve = lambda b: spla.gmres(reduced, b, rtol=1e-14, atol=0.0, restart=30, maxiter=50)[0]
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

