"""Every protocol shape through the whole pipeline: design, simulate, verify, accuracy, record.

The shapes are observer (full, reduced) x n in 2..5 x q in 1..n-1 x topology (undirected
graph, directed graph, switching list of 2-3 graphs) x method (auto, riccati, lmi, and paper
on one fixed graph) x c (given or None).  For each drawn shape and random system (A with
spectral radius 0.9..1.1, B random n x r, C random q x n of full row rank) on a small graph
(5-8 agents), ``dp.design_gains`` either returns a certified design or raises a
:class:`dpdesign.DpdesignError`.  A certified design then goes through ``simulate``,
``verify`` (whose privacy claim must hold: no adjacent pair found beats it), ``accuracy``
and a record round trip that reproduces epsilon_i and is certified again.  Any exception
other than a DpdesignError fails the test, wherever it is raised.

A floor keeps the matrix from passing by refusing everything: the fast slice (one fixed draw
per observer x (n - q = 1 or >= 2) x topology, in the default run) needs every draw
certified, and the slow sweep (derandomized hypothesis draws) needs a certified design in every (observer, topology) cell and
in at least a third of its draws.
"""

from __future__ import annotations

import warnings
from collections import Counter

import networkx as nx
import numpy as np
import pytest
from hypothesis import HealthCheck, given, seed, settings
from hypothesis import strategies as st

import dpdesign as dp

OBSERVERS = ("full", "reduced")
TOPOLOGIES = ("undirected", "directed", "switching")
EPS_STAR = 8.0


# --------------------------------------------------------------------------- draws


def random_system(gen: np.random.Generator, n: int, q: int, r: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A with spectral radius in [0.9, 1.1], B n x r, C q x n of full row rank."""
    while True:
        A = gen.standard_normal((n, n))
        rho = float(np.max(np.abs(np.linalg.eigvals(A))))
        if rho > 0.1 * float(np.max(np.abs(A))):  # not nearly nilpotent (rescaling would blow it up)
            break
    A *= gen.uniform(0.9, 1.1) / rho
    B = gen.standard_normal((n, r))
    while True:
        C = gen.standard_normal((q, n))
        if np.linalg.matrix_rank(C) == q:
            return A, B, C


def _spanning_tree_edges(gen: np.random.Generator, N: int) -> list[tuple[int, int]]:
    """A random tree rooted at 0: each agent i > 0 hears an earlier one."""
    return [(int(gen.integers(0, i)), i) for i in range(1, N)]


def random_undirected(gen: np.random.Generator, N: int) -> nx.Graph:
    G = nx.Graph()
    G.add_nodes_from(range(N))
    G.add_edges_from(_spanning_tree_edges(gen, N))
    for _ in range(int(gen.integers(0, N))):
        i, j = (int(v) for v in gen.integers(0, N, 2))
        if i != j:
            G.add_edge(i, j)
    return G


def random_directed(gen: np.random.Generator, N: int) -> nx.DiGraph:
    """A digraph with a directed spanning tree (edge j -> i: i hears j), plus extra edges."""
    G = nx.DiGraph()
    G.add_nodes_from(range(N))
    G.add_edges_from(_spanning_tree_edges(gen, N))
    for _ in range(int(gen.integers(1, N + 1))):
        i, j = (int(v) for v in gen.integers(0, N, 2))
        if i != j:
            G.add_edge(i, j)
    return G


def random_topology(gen: np.random.Generator, kind: str, N: int, graphs: int | None = None):
    """One graph, or a switching list of ``graphs`` undirected graphs (2 or 3 drawn when None)."""
    if kind == "undirected":
        return random_undirected(gen, N)
    if kind == "directed":
        return random_directed(gen, N)
    return [random_undirected(gen, N) for _ in range(int(gen.integers(2, 4)) if graphs is None else graphs)]


def methods_for(kind: str) -> tuple[str, ...]:
    """The paper's recipe is for one fixed graph; on a switching list it is refused by design."""
    return ("auto", "riccati", "lmi") if kind == "switching" else ("auto", "riccati", "lmi", "paper")


# --------------------------------------------------------------------------- the pipeline


def run_pipeline(A, B, C, graph, *, observer: str, method: str, c, m: float, alpha: float, rng: int,
                 audit_trials: int | None = 0, search_agents: int | None = None) -> dp.Design | None:
    """Design, then simulate, verify, accuracy and a record round trip: None when refused.

    Only a DpdesignError may end a call; anything else propagates and fails the caller.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            design = dp.design_gains(A, B, C, graph, EPS_STAR, observer=observer, method=method, c=c, m=m, alpha=alpha)
        except dp.DpdesignError as exc:
            assert str(exc), "a refusal must say why"
            return None
        assert design.certified, design.failing
        assert np.all(np.isfinite(design.epsilon_i)) and design.epsilon <= EPS_STAR * (1 + 1e-9)
        gen = np.random.default_rng(rng)
        sim = dp.simulate(design, steps=30, trials=4, rng=gen)
        assert np.all(np.isfinite(sim.consensus_ms))
        report = dp.verify(design, trials=20, steps=40, rng=gen, audit_trials=audit_trials,
                           search_agents=search_agents)
        assert report.privacy.holds, report.report()
        dp.accuracy(design)
        again = dp.load_design(design.to_dict())
        assert again.certified, again.failing
        np.testing.assert_allclose(again.epsilon_i, design.epsilon_i, rtol=1e-9)
    return design


# --------------------------------------------------------------------------- fast deterministic slice

#: One draw per (observer, n - q, topology): n - q = 1 (n = 2, a scalar reduced observer) and
#: n - q = 2 (n = 3, the first with a matrix Lbar); the seed picks a draw known to be feasible.
SLICE = {
    ("full", 1, "undirected"): 2, ("full", 2, "undirected"): 3, ("full", 1, "directed"): 1, ("full", 2, "directed"): 0,
    ("full", 1, "switching"): 3, ("full", 2, "switching"): 3,
    ("reduced", 1, "undirected"): 5, ("reduced", 2, "undirected"): 0, ("reduced", 1, "directed"): 3,
    ("reduced", 2, "directed"): 0, ("reduced", 1, "switching"): 1, ("reduced", 2, "switching"): 3,
}


def slice_draw(observer: str, gap: int, kind: str, seed_: int):
    n = 1 + gap
    gen = np.random.default_rng([seed_, OBSERVERS.index(observer), gap, TOPOLOGIES.index(kind)])
    A, B, C = random_system(gen, n, 1, 2)
    return A, B, C, random_topology(gen, kind, 5, graphs=2)


@pytest.mark.parametrize("observer, gap, kind", list(SLICE), ids=[f"{o}-gap{g}-{k}" for o, g, k in SLICE])
def test_every_shape_runs_the_whole_pipeline(observer, gap, kind):
    """Fast slice: every one of these fixed draws is certified (the floor) and survives the pipeline."""
    A, B, C, graph = slice_draw(observer, gap, kind, SLICE[(observer, gap, kind)])
    design = run_pipeline(A, B, C, graph, observer=observer, method="riccati", c=None, m=0.5, alpha=0.4, rng=7,
                          search_agents=1)
    assert design is not None, "this fixed draw is known to be feasible: a refusal here is a regression"
    assert design.observer == observer and design.switching == (kind == "switching")


# --------------------------------------------------------------------------- the slow sweep

CERTIFIED: Counter = Counter()
DRAWS: Counter = Counter()


@st.composite
def shapes(draw):
    observer = draw(st.sampled_from(OBSERVERS))
    kind = draw(st.sampled_from(TOPOLOGIES))
    n = draw(st.integers(2, 5))
    q = draw(st.integers(1, n - 1))
    r = draw(st.integers(1, 2))
    method = draw(st.sampled_from(methods_for(kind)))
    c = draw(st.one_of(st.none(), st.floats(2.0, 10.0)))
    return dict(observer=observer, kind=kind, n=n, q=q, r=r, method=method, c=c,
                agents=draw(st.integers(5, 8)), m=draw(st.floats(0.5, 1.0)), alpha=draw(st.floats(0.3, 0.5)),
                rng=draw(st.integers(0, 2**32 - 1)))


@seed(20261213)
@settings(max_examples=60, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(shape=shapes())
def random_shapes_are_certified_or_refused(shape):
    gen = np.random.default_rng(shape["rng"])
    A, B, C = random_system(gen, shape["n"], shape["q"], shape["r"])
    graph = random_topology(gen, shape["kind"], shape["agents"])
    cell = (shape["observer"], shape["kind"])
    DRAWS[cell] += 1
    design = run_pipeline(A, B, C, graph, observer=shape["observer"], method=shape["method"], c=shape["c"], m=shape["m"],
                          alpha=shape["alpha"], rng=shape["rng"], audit_trials=200)
    if design is not None:
        CERTIFIED[cell] += 1


@pytest.mark.slow
def test_random_shapes_are_certified_or_refused():
    """The sweep, then its floor: a certified design in every (observer, topology) cell and in a third of all draws."""
    DRAWS.clear()
    CERTIFIED.clear()
    random_shapes_are_certified_or_refused()
    for observer in OBSERVERS:
        for kind in TOPOLOGIES:
            assert CERTIFIED[(observer, kind)] >= 1, (observer, kind, dict(DRAWS), dict(CERTIFIED))
    assert sum(CERTIFIED.values()) >= sum(DRAWS.values()) / 3, (dict(DRAWS), dict(CERTIFIED))
