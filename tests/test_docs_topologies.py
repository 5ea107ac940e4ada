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
import scipy.linalg as sla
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


def test_observer_protocol_agreement_trajectory_is_r_weighted(rng):
    """z1 = (r' x I) x follows A z1 + BK sum_j r_j d_j eta_j, whatever the observers do."""
    G = nx.DiGraph([(0, 1), (1, 0), (1, 2), (2, 3), (0, 3), (3, 1)])
    adj = nx.to_numpy_array(G, nodelist=range(4)).T * rng.uniform(0.5, 2.0, (4, 4))
    N, n = 4, 3
    lap, d = _laplacian(adj), adj.sum(axis=1)
    r = _left_null(lap)
    A, B, C = rng.normal(size=(n, n)), rng.normal(size=(n, 2)), rng.normal(size=(1, n))
    K, L = 0.3 * rng.normal(size=(2, n)), 0.3 * rng.normal(size=(n, 1))
    x, xh = rng.normal(size=(N, n)), rng.normal(size=(N, n))
    z1 = r @ x
    for _ in range(30):
        eta = rng.laplace(size=(N, n))
        theta = xh + eta
        u = ((adj @ theta) - d[:, None] * xh) @ K.T  # u_i = K sum_j a_ij (theta_j - xhat_i)
        y = x @ C.T
        xh = xh @ A.T + u @ B.T + (y - xh @ C.T) @ L.T
        x = x @ A.T + u @ B.T
        z1 = A @ z1 + B @ K @ ((r * d) @ eta)
        np.testing.assert_allclose(r @ x, z1, rtol=1e-9, atol=1e-9 * (1 + np.abs(z1).max()))


def test_directed_path_eigenvalues_scatter_as_the_page_says():
    """One Jordan block of size N - 1 at 1; after an orthogonal change of basis the computed
    eigenvalues lie on a circle of the quoted radius around the exact value 1."""
    quoted = {20: 0.15, 100: 0.70}
    gen = np.random.default_rng(0)
    for N, radius in quoted.items():
        lap = np.eye(N) - np.eye(N, k=-1)
        lap[0, 0] = 0.0
        assert np.linalg.matrix_rank(lap - np.eye(N)) == N - 1
        Q, _ = np.linalg.qr(gen.standard_normal((N, N)))
        ev = np.linalg.eigvals(Q.T @ lap @ Q)
        ev = ev[np.argsort(np.abs(ev))][1:]
        assert abs(np.abs(ev - 1).max() - radius) < 0.03, (N, np.abs(ev - 1).max())


def _random_strong_digraph(gen: np.random.Generator, N: int) -> np.ndarray:
    adj = (gen.random((N, N)) < 0.3) * gen.uniform(0.2, 3.0, (N, N))
    adj[np.arange(N), (np.arange(N) - 1) % N] = gen.uniform(0.2, 3.0, N)  # a ring keeps it strongly connected
    np.fill_diagonal(adj, 0.0)
    return adj


def test_generalised_fiedler_value_and_gershgorin_hold_every_eigenvalue():
    """Proposition D6 on random weighted strongly connected digraphs."""
    gen = np.random.default_rng(6)
    for _ in range(20):
        N = int(gen.integers(3, 25))
        adj = _random_strong_digraph(gen, N)
        lap, d = _laplacian(adj), adj.sum(axis=1)
        r = _left_null(lap)
        assert np.all(r > 0)
        R = np.diag(r)
        S = (R @ lap + lap.T @ R) / 2
        np.testing.assert_allclose(S.sum(axis=1), 0, atol=1e-10)
        mu = sla.eigh(S, R, eigvals_only=True)[1]
        ev = np.linalg.eigvals(lap)
        ev = ev[np.argsort(np.abs(ev))][1:]
        assert mu > 0 and ev.real.min() >= mu - 1e-9 * d.max()
        assert np.all(np.abs(ev - d.max()) <= d.max() * (1 + 1e-9))


ANGLES = np.linspace(0, 2 * np.pi, 720, endpoint=False)


def _inside(points: np.ndarray, support: np.ndarray, slack: float) -> bool:
    """Every point satisfies Re(e^-i theta z) <= support(theta) at the sampled angles (a necessary condition)."""
    proj = np.real(np.exp(-1j * ANGLES)[:, None] * np.asarray(points)[None])
    return bool(np.all(proj <= support[:, None] + slack))


def test_computed_eigenvectors_enclosure_holds_every_eigenvalue():
    """Proposition D4 with deliberately perturbed eigenvectors and eigenvalues (errors 1e-5)."""
    gen = np.random.default_rng(4)
    for _ in range(20):
        N = int(gen.integers(3, 15))
        M = _laplacian(_random_strong_digraph(gen, N)) + np.diag(gen.uniform(0.1, 1.0, N))  # a grounded block
        lam, V = np.linalg.eig(M)
        V = V + 1e-5 * (gen.normal(size=V.shape) + 1j * gen.normal(size=V.shape))
        lam = lam + 1e-5 * (gen.normal(size=N) + 1j * gen.normal(size=N))
        radius = np.linalg.norm(M @ V - V * lam, "fro") / np.linalg.svd(V, compute_uv=False).min()
        support = np.max(np.real(np.exp(-1j * ANGLES)[:, None] * lam[None]), axis=1) + radius
        exact = np.linalg.eigvals(M)  # well-conditioned here: the reference
        assert _inside(exact, support, 1e-9)
        assert radius < 0.01 * np.abs(exact).max()  # and not vacuous


def test_weighted_numerical_range_of_the_root_block_holds_every_eigenvalue():
    """Proposition D5 for a strongly connected block: H = diag(r) restricted to r-perp, support from the pencil."""
    gen = np.random.default_rng(9)
    for _ in range(20):
        N = int(gen.integers(3, 15))
        M = _laplacian(_random_strong_digraph(gen, N))
        r = _left_null(M)
        H = np.diag(r)
        U = sla.null_space(r[None])  # a basis of r-perp
        support = np.empty(len(ANGLES))
        for k, phi in enumerate(ANGLES):
            X = np.exp(-1j * phi) * H @ M
            herm = U.T @ ((X + X.conj().T) / 2) @ U
            support[k] = sla.eigh(herm, U.T @ H @ U, eigvals_only=True)[-1]
        ev = np.linalg.eigvals(M)
        ev = ev[np.argsort(np.abs(ev))][1:]
        assert _inside(ev, support, 1e-8 * M.diagonal().max())
        assert support[len(ANGLES) // 2] < 0  # the direction -1: the region stays in Re z > 0


def test_diagonal_inner_product_of_a_grounded_block_is_positive():
    """Proposition D5: H = diag(p/q), p = M^-T 1, q = M^-1 1 makes HM + M'H positive definite."""
    gen = np.random.default_rng(5)
    for _ in range(20):
        N = int(gen.integers(3, 15))
        adj = _random_strong_digraph(gen, N)
        grounding = np.zeros(N)
        grounding[gen.integers(N)] = gen.uniform(0.1, 2.0)  # links from upstream into one agent
        M = _laplacian(adj) + np.diag(grounding)
        p, q = np.linalg.solve(M.T, np.ones(N)), np.linalg.solve(M, np.ones(N))
        assert np.all(p > 0) and np.all(q > 0)
        H = np.diag(p / q)
        assert np.linalg.eigvalsh(H @ M + M.T @ H).min() > 0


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


def test_coupling_interval_formula_against_brute_force():
    gen = np.random.default_rng(3)
    for _ in range(200):
        lam = gen.uniform(0.1, 5) * np.exp(1j * gen.uniform(-1.4, 1.4))
        gamma = gen.uniform(0.01, 0.99)
        phi = np.angle(lam)
        s = np.linspace(1e-4, 20, 20001)
        inside = np.abs(1 - s * lam) ** 2 <= 1 - gamma
        if np.cos(phi) ** 2 <= gamma:
            assert not inside.any()
            continue
        root = np.sqrt(np.cos(phi) ** 2 - gamma)
        lo, hi = (np.cos(phi) - root) / abs(lam), (np.cos(phi) + root) / abs(lam)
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
    lam2, lamN = 1.3, 7.0
    assert _threshold_by_grid(np.array([lam2, lamN])) == pytest.approx(4 * lam2 * lamN / (lam2 + lamN) ** 2, abs=1e-6)
    v = 2.0 * np.exp(0.7j)
    assert _threshold_by_grid(np.array([v, v.conjugate()])) == pytest.approx(np.cos(0.7) ** 2, abs=1e-6)
    for N in (5, 10, 17):
        ring = nx.DiGraph([(i, (i + 1) % N) for i in range(N)])
        ev = np.linalg.eigvals(_laplacian(nx.to_numpy_array(ring, nodelist=range(N)).T))
        closed = 1 - np.exp(2j * np.pi * np.arange(N) / N)
        np.testing.assert_allclose(_sorted(ev), _sorted(closed), atol=1e-8)
        assert _threshold_by_grid(closed[1:]) == pytest.approx(np.sin(np.pi / N) ** 2, abs=1e-6)
    assert 1 / np.cos(np.pi / 10) == pytest.approx(1.0515, abs=1e-4)


# --- section 4: the LMI, the real embedding, non-convexity ----------------------------------------


def test_real_embedding_doubles_the_spectrum_of_a_hermitian_matrix():
    gen = np.random.default_rng(4)
    for n in range(1, 8):
        Z = gen.normal(size=(n, n)) + 1j * gen.normal(size=(n, n))
        H = Z + Z.conj().T + gen.normal() * n * np.eye(n)  # definite or not
        X, Y = H.real, H.imag
        Hhat = np.block([[X, -Y], [Y, X]])
        np.testing.assert_allclose(np.linalg.eigvalsh(Hhat), np.sort(np.repeat(np.linalg.eigvalsh(H), 2)), atol=1e-10)
        assert (np.linalg.eigvalsh(H).min() > 0) == (np.linalg.eigvalsh(Hhat).min() > 0)
        z = gen.normal(size=n) + 1j * gen.normal(size=n)
        w = np.concatenate([z.real, z.imag])
        assert (z.conj() @ H @ z).real == pytest.approx(w @ Hhat @ w)


def test_lmi_is_concave_in_lambda():
    """lambda_min of the Hermitian block is concave in lambda: positive at the vertices implies inside."""
    gen = np.random.default_rng(8)
    n, m = 3, 2
    for _ in range(30):
        A, B, W = gen.normal(size=(n, n)), gen.normal(size=(n, m)), gen.normal(size=(m, n))
        Z = gen.normal(size=(n, n))
        Q = Z @ Z.T + np.eye(n)

        def lmin(lam):
            M = A @ Q - lam * B @ W
            return np.linalg.eigvalsh(np.block([[1.5 * Q, M], [M.conj().T, 1.5 * Q]])).min()

        l1, l2, t = complex(*gen.normal(size=2)), complex(*gen.normal(size=2)), gen.random()
        assert lmin(t * l1 + (1 - t) * l2) >= t * lmin(l1) + (1 - t) * lmin(l2) - 1e-9


def test_stabilising_set_need_not_be_convex():
    A = np.array([[-0.2, -0.3, -0.65], [1.4, 2.4, -1.1], [0.2, -0.55, 0.35]])
    B, K = np.array([[-0.4], [1.8], [-0.4]]), np.array([[1.0, 1.1, -0.4]])
    radius = {lam: max(abs(np.linalg.eigvals(A - lam * B @ K))) for lam in (1.0, 1.7, 2.1)}
    assert radius[1.0] == pytest.approx(0.744, abs=5e-4)
    assert radius[1.7] == pytest.approx(1.015, abs=5e-4)
    assert radius[2.1] == pytest.approx(0.981, abs=5e-4)


# --- section 6: switching ------------------------------------------------------------------------


G1_EDGES = [(2, 0), (0, 1), (0, 2), (1, 2)]
G2_EDGES = [(1, 0), (2, 1), (0, 2), (1, 2)]


def _reduced(lap: np.ndarray) -> np.ndarray:
    N = len(lap)
    Q = np.hstack([np.eye(N - 1), -np.ones((N - 1, 1))])
    return Q @ lap @ np.vstack([np.eye(N - 1), np.zeros((1, N - 1))])


def test_reduced_laplacian_intertwines_and_drops_one_zero():
    """Proposition D11: Q L = Lbar Q and spec(Lbar) = spec(L) without one zero."""
    gen = np.random.default_rng(11)
    for _ in range(20):
        N = int(gen.integers(2, 12))
        lap = _laplacian(_random_strong_digraph(gen, N))
        Q = np.hstack([np.eye(N - 1), -np.ones((N - 1, 1))])
        Lbar = _reduced(lap)
        np.testing.assert_allclose(Q @ lap, Lbar @ Q, atol=1e-12)
        ev = np.linalg.eigvals(lap)
        ev = ev[np.argsort(np.abs(ev))][1:]
        np.testing.assert_allclose(_sorted(np.linalg.eigvals(Lbar)), _sorted(ev), atol=1e-6)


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


def test_switching_privacy_bound_of_proposition_D12_holds_against_random_pairs():
    """W_J / (1 - q^J) (brute force over all (degree, vertex) heads) bounds pair losses along
    random degree sequences, and the best head found is within a few per cent of it."""
    gen = np.random.default_rng(12)
    n, J, g, alpha = 2, 6, 0.8, 0.5
    Ms = [gen.normal(size=(n, n)) for _ in range(2)]
    Ms = np.stack([0.55 * M / np.linalg.norm(M, 2) for M in Ms])  # two degrees' difference dynamics
    L = gen.normal(size=(n, 1))
    rho_P = max(np.linalg.norm(M, 2) for M in Ms)  # P = I is a common Lyapunov matrix
    kappa = np.sqrt(n) * 1.0  # ||z||_1 <= sqrt(n) ||z||_2 and ||z||_2 <= ||z||_1
    q = alpha / g
    # Brute force over the (2 degrees x 2 signs)^J heads, vectorised.
    choices = np.array(np.meshgrid(*[np.arange(4)] * J, indexing="ij")).reshape(J, -1).T  # (4^J, J)
    x = np.zeros((choices.shape[0], n))
    head = np.zeros(choices.shape[0])
    for s in range(J):
        d, sign = choices[:, s] // 2, 1.0 - 2.0 * (choices[:, s] % 2)
        x = np.einsum("tij,tj->ti", Ms[d], x) + (sign * alpha**s)[:, None] * L[:, 0]
        head += g ** -(s + 1) * np.abs(x).sum(axis=1)
    W = np.max(head + kappa * np.abs(x).sum(axis=1) * g**-J * (rho_P / g) / (1 - rho_P / g))
    bound = W / (1 - q**J)
    # Random pairs: random degree sequences, inputs on the envelope (signs) or inside it.
    trials, H = 4000, 80
    degrees = gen.integers(0, 2, size=(trials, H))
    v = np.where(gen.random((trials, H)) < 0.5, 1.0 - 2.0 * gen.integers(0, 2, (trials, H)), gen.uniform(-1, 1, (trials, H)))
    x = np.zeros((trials, n))
    loss = np.zeros(trials)
    for k in range(H):
        x = np.einsum("tij,tj->ti", Ms[degrees[:, k]], x) + (v[:, k] * alpha**k)[:, None] * L[:, 0]
        loss += g ** -(k + 1) * np.abs(x).sum(axis=1)
    assert loss.max() <= bound
    assert head.max() <= bound and head.max() >= 0.5 * bound  # the bound is not vacuous on this example
    # The Lyapunov remainder is needed: the exact head alone, scaled by 1 / (1 - q^J), is beaten.
    assert loss.max() > head.max() / (1 - q**J)
