"""docs/topologies.rst: it is on the site, what it cites exists, and what it states holds.

Each numerical test checks a statement of the page against an independent computation
(numpy/scipy linear algebra, brute force over a grid, a direct simulation), not against the
code that uses the statement.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import re
from pathlib import Path

import networkx as nx
import numpy as np
import pytest
from scipy.optimize import minimize_scalar

import dpdesign as dp

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "topologies.rst"
TEXT = PAGE.read_text(encoding="utf-8")

# --- the page is part of the site --------------------------------------------------------


def _toctree_entries(rst: str) -> list[str]:
    entries = []
    for block in re.findall(r"\.\. toctree::\n((?:[ \t]+.*\n|\n)+)", rst):
        entries += [line.strip() for line in block.splitlines() if line.strip() and not line.strip().startswith(":")]
    return entries


def test_page_is_in_the_toctree_and_the_changelog():
    assert "topologies" in _toctree_entries((ROOT / "docs" / "index.rst").read_text(encoding="utf-8"))
    assert ":doc:`topologies`" in (ROOT / "docs" / "changelog.rst").read_text(encoding="utf-8")
    assert TEXT.splitlines()[0] == "Directed and switching topologies"


def test_page_uses_only_math_directives_and_unexecuted_code_blocks():
    """The build executes nothing: code is in code-block directives, no doctest prompts."""
    assert ".. math::" in TEXT and ".. code-block:: python" in TEXT
    assert ">>>" not in TEXT and ".. ipython" not in TEXT and ".. jupyter-execute" not in TEXT


def test_paper_results_are_cited_by_printed_number_and_name():
    for citation in ("Theorem 1 (consensus)", "Theorem 2 (mean-square consensus rate)",
                     "Theorem 3 (differential privacy, full order)", "Theorem 8 (differential privacy, reduced order)"):
        assert citation in " ".join(TEXT.split()), citation
    # dpdesign's own statements are labelled as such, numbered without gaps.
    numbers = sorted({int(n) for n in re.findall(r"\*\*Proposition D(\d+)\b", TEXT)})
    assert numbers == list(range(1, len(numbers) + 1)) and len(numbers) >= 10
    for ref in re.findall(r"Propositions? D(\d+)", TEXT):
        assert int(ref) in numbers, f"Proposition D{ref} is cited but not stated"


# --- what it cites exists -----------------------------------------------------------------


def _resolve(dotted: str) -> bool:
    """True when ``dpdesign.a.b...`` names a module, an attribute or a dataclass field."""
    parts = dotted.split(".")
    obj = None
    for i in range(len(parts), 0, -1):  # the longest importable module prefix
        try:
            obj = importlib.import_module(".".join(parts[:i]))
            rest = parts[i:]
            break
        except ImportError:
            continue
    if obj is None:
        return False
    for name in rest:
        if hasattr(obj, name):
            obj = getattr(obj, name)
        elif dataclasses.is_dataclass(obj) and name in {f.name for f in dataclasses.fields(obj)}:
            return True  # a field without a class-level default (e.g. Network.adjacency)
        else:
            return False
    return True


def _cited_names() -> set[str]:
    roles = set(re.findall(r":(?:func|class|attr|meth|mod|data):`~?(dpdesign(?:\.\w+)+)`", TEXT))
    code = set()
    for block in re.findall(r"\.\. code-block:: python\n\n((?:[ \t]+.*\n|\n)+)", TEXT):
        code |= {f"dpdesign.{name}" for name in re.findall(r"\bdp\.(\w+)", block)}
    return roles | code


def test_every_cited_dpdesign_name_exists():
    names = _cited_names()
    assert {"dpdesign.design_gains", "dpdesign.as_switching_network", "dpdesign.SwitchingNetwork"} <= names
    missing = sorted(n for n in names if not _resolve(n))
    assert not missing, f"the page cites names the package does not have: {missing}"


def test_the_api_reference_lists_the_switching_names_and_modules():
    """docs/conf.py writes the API page from dpdesign.__all__ and the module list."""
    source = (ROOT / "docs" / "conf.py").read_text(encoding="utf-8")
    assert {"SwitchingNetwork", "as_switching_network", "Network", "as_network"} <= set(dp.__all__)
    listed = re.search(r"API_MODULE_NAMES = \(([^)]*)\)", source).group(1)
    for module in ("dpdesign.model", "dpdesign.synthesis", "dpdesign.privacy", "dpdesign.analysis"):  # each layer, recursively
        assert f'"{module}"' in listed, module


def test_attributes_used_in_the_examples_exist():
    """The examples read Network and SwitchingNetwork attributes: they must be real."""
    for attr in ("directed", "left_vector", "region_vertices", "spectrum_proof", "region", "laplacian"):
        assert _resolve(f"dpdesign.Network.{attr}"), attr
    for attr in ("sequence", "degree_table", "graphs", "transition"):
        assert _resolve(f"dpdesign.SwitchingNetwork.{attr}"), attr
    sw = dp.as_switching_network([nx.cycle_graph(4), nx.path_graph(4)], transition=[[0.9, 0.1], [0.3, 0.7]])
    assert sw.sequence(10, rng=0).shape == (10,) and sw.degree_table.shape == (2, 4)


def test_simulate_takes_the_switching_keyword_the_page_shows():
    assert "simulate(design, switching=" in TEXT or "switching=" in TEXT
    assert "switching" in inspect.signature(dp.simulate).parameters


def test_no_spanning_tree_error_is_the_one_the_page_shows():
    G = nx.DiGraph([(0, 1), (2, 1), (3, 4)])
    with pytest.raises(dp.GraphError) as info:
        dp.as_network(G)
    message = " ".join(str(info.value).split())
    page = " ".join(TEXT.split())
    for phrase in ("expected a directed spanning tree", "cannot reach agents 2, 3, 4", "row i of the adjacency lists"):
        assert phrase in message and phrase in page, phrase


# --- section 1: convention, spanning tree, left vector ----------------------------------------


def _laplacian(adj: np.ndarray) -> np.ndarray:
    return np.diag(adj.sum(axis=1)) - adj


def _sorted(values: np.ndarray) -> np.ndarray:
    """Complex values in a rounding-proof order (conjugate pairs share a real part)."""
    return np.sort_complex(np.round(values, 7))


def _left_null(lap: np.ndarray) -> np.ndarray:
    """r' L = 0, sum r = 1 from the SVD (independent of dpdesign's least squares)."""
    _, _, vt = np.linalg.svd(lap.T)
    r = vt[-1]
    return r / r.sum()


def test_left_vector_is_zero_outside_the_root_component():
    # Root SCC {0, 1} (a 2-cycle), then 2 hears 1, 3 hears 2 and 0, 4 hears 3.
    G = nx.DiGraph([(0, 1), (1, 0), (1, 2), (2, 3), (0, 3), (3, 4)])
    adj = nx.to_numpy_array(G, nodelist=range(5)).T  # row i = in-neighbours of i
    r = _left_null(_laplacian(adj))
    np.testing.assert_allclose(r, [0.5, 0.5, 0, 0, 0], atol=1e-12)
    net = dp.as_network(G)
    np.testing.assert_allclose(net.left_vector, r, atol=1e-9)
    assert net.directed and not net.spectrum_exact


# --- section 2: consensus on a digraph, the agreement trajectory ------------------------------


def _random_strong_digraph(gen: np.random.Generator, N: int) -> np.ndarray:
    adj = (gen.random((N, N)) < 0.3) * gen.uniform(0.2, 3.0, (N, N))
    adj[np.arange(N), (np.arange(N) - 1) % N] = gen.uniform(0.2, 3.0, N)  # a ring keeps it strongly connected
    np.fill_diagonal(adj, 0.0)
    return adj


ANGLES = np.linspace(0, 2 * np.pi, 720, endpoint=False)


def _inside(points: np.ndarray, support: np.ndarray, slack: float) -> bool:
    """Every point satisfies Re(e^-i theta z) <= support(theta) at the sampled angles (a necessary condition)."""
    proj = np.real(np.exp(-1j * ANGLES)[:, None] * np.asarray(points)[None])
    return bool(np.all(proj <= support[:, None] + slack))


def test_the_region_dpdesign_certifies_holds_every_eigenvalue_and_the_gershgorin_disc():
    """Section 1 (Propositions D4 to D6) through dpdesign: on random weighted strongly connected
    digraphs the region of :func:`dpdesign.as_network` contains every nonzero Laplacian eigenvalue
    numpy computes, lies in Re z > 0, and inside the Gershgorin disc |z - d_max| <= d_max."""
    gen = np.random.default_rng(6)
    for _ in range(12):
        N = int(gen.integers(3, 15))
        adj = _random_strong_digraph(gen, N)
        d = adj.sum(axis=1)
        G = nx.from_numpy_array(adj.T, create_using=nx.DiGraph)  # edge j -> i for a_ij: i hears j
        net = dp.as_network(G)
        np.testing.assert_allclose(net.laplacian.toarray(), _laplacian(adj), atol=1e-12)
        region = np.asarray(net.region, complex)
        hull = np.concatenate([region, region.conj()])
        support = np.max(np.real(np.exp(-1j * ANGLES)[:, None] * hull[None]), axis=1)
        ev = np.linalg.eigvals(_laplacian(adj))
        ev = ev[np.argsort(np.abs(ev))][1:]
        assert _inside(ev, support, 1e-8 * d.max())
        assert np.all(region.real > 0)
        assert np.all(np.abs(region - d.max()) <= d.max() * (1 + 1e-6))
        np.testing.assert_allclose(net.left_vector, _left_null(_laplacian(adj)), atol=1e-9)


# --- section 3: the Riccati disc lemma and the coupling ------------------------------------------


def _riccati_case(gen: np.random.Generator):
    n, m = int(gen.integers(2, 5)), int(gen.integers(1, 3))
    while True:
        A = gen.normal(size=(n, n))
        A *= gen.uniform(1.0, 1.15) / max(abs(np.linalg.eigvals(A)))  # mildly unstable
        B = gen.normal(size=(n, m))
        try:
            crit = dp.critical_gamma(A, B)
        except dp.DpdesignError:
            continue
        if crit < 0.9:
            return A, B, crit


def test_riccati_disc_lemma_at_random_complex_sigma():
    """Proposition D7 with P from dpdesign.solve_mare, F and the inequality computed here."""
    gen = np.random.default_rng(7)
    for _ in range(12):
        A, B, crit = _riccati_case(gen)
        gamma = crit + gen.uniform(0.05, 0.95) * (1 - crit)
        P = dp.solve_mare(A, B, gamma)
        G = np.eye(B.shape[1]) + B.T @ P @ B
        F = np.linalg.solve(G, B.T @ P @ A)
        residual = A.T @ P @ A - gamma * F.T @ G @ F + np.eye(len(A)) - P
        assert np.abs(residual).max() <= 1e-8 * np.abs(P).max()
        radius = np.sqrt(1 - gamma)
        sigma = 1 + radius * np.sqrt(gen.random(200)) * np.exp(2j * np.pi * gen.random(200))
        sigma[:8] = 1 + radius * np.exp(2j * np.pi * np.arange(8) / 8)  # the boundary too
        bound = np.sqrt(1 - 1 / np.linalg.eigvalsh(P).max())
        for s in sigma:
            X = A - s * B @ F
            gap = P - np.eye(len(A)) - abs(s) ** 2 * F.T @ F - X.conj().T @ P @ X
            assert np.linalg.eigvalsh(gap).min() >= -1e-8 * np.abs(P).max()
            assert max(abs(np.linalg.eigvals(X))) <= bound + 1e-9


def test_riccati_interval_against_brute_force():
    """Section 3: dpdesign.synthesis.riccati_interval is the set of s > 0 with |1 - s lambda|^2 <= 1 - gamma."""
    from dpdesign.synthesis import riccati_interval

    gen = np.random.default_rng(3)
    s = np.linspace(1e-4, 20, 20001)
    for _ in range(100):
        lam = gen.uniform(0.1, 5) * np.exp(1j * gen.uniform(-1.4, 1.4))
        gamma = gen.uniform(0.01, 0.99)
        inside = np.abs(1 - s * lam) ** 2 <= 1 - gamma
        found = riccati_interval(gamma, np.array([lam]))
        if found is None:
            assert not inside[1:-1].any()
            continue
        lo, hi = found
        np.testing.assert_array_equal(inside[(s < lo - 1e-9) | (s > hi + 1e-9)], False)
        assert inside[(s > lo + 1e-3) & (s < hi - 1e-3)].all()


def _threshold_by_grid(vertices: np.ndarray) -> float:
    """max over s of min_v (2 s Re v - s^2 |v|^2): a grid, then a bounded scalar search around its best point."""
    def worst(s: float) -> float:
        return -float(np.min(2 * s * vertices.real - s**2 * np.abs(vertices) ** 2))

    grid = np.linspace(1e-4, 3.0 / np.abs(vertices).min(), 20001)
    best = grid[np.argmin([worst(s) for s in grid])]
    step = grid[1] - grid[0]
    res = minimize_scalar(worst, bounds=(max(best - step, 1e-6), best + step), method="bounded", options={"xatol": 1e-13})
    return -res.fun


def test_threshold_generalises_the_undirected_one_and_the_ring_value():
    """dpdesign's riccati_threshold against a grid search and the page's closed forms."""
    from dpdesign.synthesis.consensus import riccati_threshold

    lam2, lamN = 1.3, 7.0
    assert riccati_threshold(np.array([lam2, lamN])) == pytest.approx(4 * lam2 * lamN / (lam2 + lamN) ** 2, abs=1e-6)
    assert _threshold_by_grid(np.array([lam2, lamN])) == pytest.approx(4 * lam2 * lamN / (lam2 + lamN) ** 2, abs=1e-6)
    v = 2.0 * np.exp(0.7j)
    assert riccati_threshold(np.array([v, v.conjugate()])) == pytest.approx(np.cos(0.7) ** 2, abs=1e-6)
    for N in (5, 10, 17):
        ring = nx.DiGraph([(i, (i + 1) % N) for i in range(N)])
        closed = 1 - np.exp(2j * np.pi * np.arange(N) / N)
        ev = np.linalg.eigvals(_laplacian(nx.to_numpy_array(ring, nodelist=range(N)).T))
        np.testing.assert_allclose(_sorted(ev), _sorted(closed), atol=1e-8)
        assert _threshold_by_grid(closed[1:]) == pytest.approx(np.sin(np.pi / N) ** 2, abs=1e-6)
        # the region dpdesign certifies encloses the exact spectrum: its threshold is at most the exact one
        assert riccati_threshold(dp.as_network(ring)) <= np.sin(np.pi / N) ** 2 + 1e-9
    assert 1 / np.cos(np.pi / 10) == pytest.approx(1.0515, abs=1e-4)  # the value printed on the page
    assert "1.0515" in TEXT


# --- section 4: the LMI, the real embedding, non-convexity ----------------------------------------


def test_stabilising_set_need_not_be_convex():
    """The page's numbers (0.744, 1.015, 0.981) from dpdesign: the consensus radius of K on two
    agents joined by an edge of weight lambda / 2 (Laplacian eigenvalue lambda)."""
    from dpdesign.synthesis.consensus import given_consensus_gain

    A = np.array([[-0.2, -0.3, -0.65], [1.4, 2.4, -1.1], [0.2, -0.55, 0.35]])
    B, K = np.array([[-0.4], [1.8], [-0.4]]), np.array([[1.0, 1.1, -0.4]])
    for lam, quoted in ((1.0, "0.744"), (1.7, "1.015"), (2.1, "0.981")):
        net = dp.as_network(np.array([[0.0, lam / 2], [lam / 2, 0.0]]))
        radius = given_consensus_gain(A, B, K, net).radius
        assert radius == pytest.approx(max(abs(np.linalg.eigvals(A - lam * B @ K))), abs=1e-9)
        assert f"{radius:.3f}" == quoted and quoted in TEXT


# --- section 6: switching ------------------------------------------------------------------------


G1_EDGES = [(2, 0), (0, 1), (0, 2), (1, 2)]
G2_EDGES = [(1, 0), (2, 1), (0, 2), (1, 2)]


def _reduced(lap: np.ndarray) -> np.ndarray:
    N = len(lap)
    Q = np.hstack([np.eye(N - 1), -np.ones((N - 1, 1))])
    return Q @ lap @ np.vstack([np.eye(N - 1), np.zeros((1, N - 1))])


def test_the_switching_counterexample_of_the_page():
    laps = []
    for edges, r_quoted in ((G1_EDGES, [0.5, 0.25, 0.25]), (G2_EDGES, [0.25, 0.5, 0.25])):
        G = nx.DiGraph()
        G.add_nodes_from(range(3))  # agents 0, 1, 2 in this order (networkx keeps insertion order)
        G.add_edges_from(edges)
        net = dp.as_network(G)  # both have a spanning tree (strongly connected)
        lap = _laplacian(nx.to_numpy_array(G, nodelist=range(3)).T)
        np.testing.assert_allclose(net.laplacian.toarray(), lap)
        np.testing.assert_allclose(np.sort(np.linalg.eigvals(lap).real), [0, 2, 2], atol=1e-6)
        np.testing.assert_allclose(_left_null(lap), r_quoted, atol=1e-12)
        laps.append(lap)
    Phi = [np.eye(2) - 0.8 * _reduced(lap) for lap in laps]  # x(k+1) = x + u, K = 0.8
    for P in Phi:
        assert max(abs(np.linalg.eigvals(P))) == pytest.approx(0.6, abs=1e-6)
    period = max(abs(np.linalg.eigvals(Phi[1] @ Phi[0])))
    assert period == pytest.approx(1.2569, abs=1e-4) and np.sqrt(period) == pytest.approx(1.121, abs=1e-3)
    x = np.array([1.0, 0.0, -1.0])  # the disagreement grows under alternation
    for k in range(40):
        x = x - 0.8 * laps[k % 2] @ x
    assert np.ptp(x) > 100


def test_undirected_switching_contracts_at_the_riccati_certificate():
    """Propositions D7 and D10: one P for the union interval contracts V under random switching."""
    A, B = np.array([[1.1, 0.2], [0.0, 0.95]]), np.array([[0.0], [1.0]])
    graphs = [nx.cycle_graph(6), nx.complete_graph(6), nx.circular_ladder_graph(3)]
    laps = [nx.laplacian_matrix(g).toarray().astype(float) for g in graphs]
    eigs = [np.linalg.eigvalsh(lap)[1:] for lap in laps]
    lo, hi = min(e.min() for e in eigs), max(e.max() for e in eigs)
    crit = dp.critical_gamma(A, B)
    Gamma = 4 * lo * hi / (lo + hi) ** 2
    assert crit < Gamma
    gamma = (crit + Gamma) / 2
    s = ((1 - np.sqrt(1 - gamma)) / lo + (1 + np.sqrt(1 - gamma)) / hi) / 2
    P = dp.solve_mare(A, B, gamma)
    K = s * np.linalg.solve(np.eye(1) + B.T @ P @ B, B.T @ P @ A)
    rho_c2 = 1 - 1 / np.linalg.eigvalsh(P).max()
    gen = np.random.default_rng(10)
    trials, steps, N = 300, 60, 6
    Pi = np.eye(N) - np.ones((N, N)) / N
    x = gen.normal(size=(trials, N, 2))
    sequence = gen.integers(0, len(graphs), size=(trials, steps))
    lap_stack = np.stack(laps)
    for k in range(steps):
        delta = np.einsum("ij,tjn->tin", Pi, x)
        V = np.einsum("tin,nm,tim->t", delta, P, delta)
        lap_k = lap_stack[sequence[:, k]]
        x = x @ A.T - np.einsum("tij,tjn->tin", lap_k, x) @ (B @ K).T
        delta = np.einsum("ij,tjn->tin", Pi, x)
        V_next = np.einsum("tin,nm,tim->t", delta, P, delta)
        assert np.all(V_next <= rho_c2 * V * (1 + 1e-9) + 1e-300)
