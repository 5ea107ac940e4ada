"""The paper's two examples on documented 10-agent graphs (the paper's Fig. 1 is missing).

Graph choices, each meeting every condition the paper states:

* Example 1 (full order) -- the Petersen graph: 3-regular, Laplacian spectrum
  {0, 2 (x5), 5 (x4)}.  With the paper's K, ``rho(A - lambda B K) = max(|1.2 -
  0.18 lambda|, 0.5)`` is below 1 for lambda in (1.11, 12.2), and
  ``l_i = ||A - LC - 3 BK||_1 = 0.61`` lies in (alpha, g_i) = (0.5, >= 0.9).  No integer
  degree gives the paper's l_i = 0.68 or 0.86 (``l = |0.7 - 0.18 d| + 0.45``), so its
  printed values cannot be reproduced; dpdesign reports what it computes.
* Example 2 (reduced order) -- K_10 minus a perfect matching: 8-regular, spectrum
  {0, 8 (x5), 10 (x4)}.  Degree 8 is the one that gives the paper's
  ``max v_i = |0.5 - 0.05 d| = 0.1``, and ``Abar - lambda Bbar K`` is stable for lambda
  in (3.6, 14).

References
----------
Zong et al., Section ``S5`` (Examples 1 and 2).
"""

from __future__ import annotations

from dataclasses import dataclass

import networkx as nx
import numpy as np

from dpdesign.core.validation import as_rng

__all__ = ["PaperExample", "example1", "example2", "example1_graph", "example2_graph"]


@dataclass(frozen=True, eq=False)
class PaperExample:
    """The inputs of one of the paper's examples (arrays as printed)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    K: np.ndarray
    L: np.ndarray
    graph: nx.Graph
    g: np.ndarray
    c: np.ndarray
    m: float
    alpha: float
    observer: str
    T: np.ndarray | None
    paper_epsilon: float


_A = np.array([[1.2, 0.0], [0.0, 0.5]])
_B = np.eye(2)
_C = np.array([[1.0, 0.0]])


def example1_graph() -> nx.Graph:
    """The Petersen graph (10 agents, degree 3)."""
    return nx.petersen_graph()


def example2_graph() -> nx.Graph:
    """K_10 minus the perfect matching {(0,1), (2,3), ...}: 10 agents, degree 8."""
    return nx.complement(nx.Graph([(2 * i, 2 * i + 1) for i in range(5)]))


def example1(rng=0) -> PaperExample:
    """Example 1: L = [0.5, 0.45]', K = diag(0.18, 0), g_i ~ U[0.9, 0.95], c_i ~ U[1.2, 1.24], m = alpha = 0.5."""
    gen = as_rng(rng)
    g = gen.uniform(0.9, 0.95, 10)
    c = gen.uniform(1.2, 1.24, 10)
    return PaperExample(A=_A, B=_B, C=_C, K=np.array([[0.18, 0.0], [0.0, 0.0]]), L=np.array([[0.5], [0.45]]),
                        graph=example1_graph(), g=g, c=c, m=0.5, alpha=0.5, observer="full", T=None, paper_epsilon=23.4)


def example2(rng=0) -> PaperExample:
    """Example 2: T = P = [[1, 1], [1, 0]], Lbar = 0.03, K = diag(0.05, -0.02) on xbar, c_i ~ U[0.5, 0.54]."""
    gen = as_rng(rng)
    g = gen.uniform(0.9, 0.95, 10)
    c = gen.uniform(0.5, 0.54, 10)
    return PaperExample(A=_A, B=_B, C=_C, K=np.diag([0.05, -0.02]), L=np.array([[0.03]]), graph=example2_graph(), g=g, c=c,
                        m=0.5, alpha=0.5, observer="reduced", T=np.array([[1.0, 1.0], [1.0, 0.0]]), paper_epsilon=4.4)
