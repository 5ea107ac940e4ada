"""Hypothesis strategies that draw systems and graphs themselves, so that a failure shrinks to a small case.

A seed-based strategy shrinks to "seed 0", which says nothing; these draw the matrix
entries and the edges, so hypothesis reports the smallest system and graph that fail.
"""

from __future__ import annotations

import networkx as nx
import numpy as np
from hypothesis import assume
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

ENTRY = st.floats(-2.0, 2.0, allow_nan=False, width=32)


@st.composite
def matrices(draw, rows: int, cols: int) -> np.ndarray:
    return draw(arrays(np.float64, (rows, cols), elements=ENTRY))


@st.composite
def state_matrices(draw, n: int, radius: tuple[float, float] = (0.6, 1.15)) -> np.ndarray:
    """An n x n A rescaled to a spectral radius drawn from ``radius``."""
    A = draw(matrices(n, n))
    rho = float(np.max(np.abs(np.linalg.eigvals(A))))
    # A nearly nilpotent draw rescaled to radius ~1 has entries ~1e3 and a defective spectrum:
    # hostile input is the fuzz test's job; these strategies draw well-posed models.
    assume(rho > 1e-3 and rho >= 0.1 * float(np.max(np.abs(A))))
    return A * draw(st.floats(*radius)) / rho


@st.composite
def systems(draw, n: tuple[int, int] = (2, 3), r: tuple[int, int] = (1, 2), radius: tuple[float, float] = (0.6, 1.15),
            reducible: bool = True):
    """(A, B, C) with rank-q C; q < n when ``reducible`` (so the reduced observer applies)."""
    size = draw(st.integers(*n))
    inputs = draw(st.integers(*r))
    outputs = draw(st.integers(1, size - 1 if reducible else size))
    A = draw(state_matrices(size, radius))
    B, C = draw(matrices(size, inputs)), draw(matrices(outputs, size))
    assume(np.linalg.matrix_rank(C) == outputs and np.linalg.matrix_rank(B) >= 1)
    return A, B, C


@st.composite
def pairs(draw, n: tuple[int, int] = (2, 5), r: tuple[int, int] = (1, 3), radius: tuple[float, float] = (1.05, 1.4)):
    """(A, B) with B of rank >= 1; by default A has an unstable mode, as the Riccati design needs."""
    size = draw(st.integers(*n))
    A, B = draw(state_matrices(size, radius)), draw(matrices(size, draw(st.integers(*r))))
    # B of rank >= 1 and not vanishing: with ||B|| ~ 1e-7 the MARE's solution is ~1e14 and its fixed-point iteration
    # needs more than max_iter steps (a solver refusal, not a property of the equation)
    assume(np.linalg.matrix_rank(B) >= 1 and np.linalg.norm(B) > 1e-3)
    return A, B


@st.composite
def connected_graphs(draw, agents: tuple[int, int] = (4, 9)) -> nx.Graph:
    """A connected graph: a random spanning tree (drawn parents) plus drawn extra edges."""
    N = draw(st.integers(*agents))
    G = nx.Graph()
    G.add_nodes_from(range(N))
    for i in range(1, N):
        G.add_edge(i, draw(st.integers(0, i - 1)))
    extra = draw(st.lists(st.tuples(st.integers(0, N - 1), st.integers(0, N - 1)), max_size=2 * N))
    G.add_edges_from((i, j) for i, j in extra if i != j)
    return G


def chain(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A fixed reduced-order test plant: a stable chain of n states, one input, the last state measured (q = 1), so n - 1 states are unmeasured."""
    A = 0.6 * np.eye(n) + 0.2 * np.diag(np.ones(n - 1), 1)
    A[-1, 0] = 0.1
    B = np.full((n, 1), 0.5)
    B[-1] = 1.0
    C = np.zeros((1, n))
    C[0, -1] = 1.0
    return A, B, C

