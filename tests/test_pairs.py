"""Worst-pair search and exact MILP against brute force written here from the paper's matrices."""

import itertools

import networkx as nx
import numpy as np
import pytest

import dpdesign as dp
from dpdesign.examples import example1
from dpdesign.analysis.pairs import agent_classes, exact_worst_pair, pair_loss, search_worst_pair, worst_pair


def paper_gains(c=1.0):
    ex = example1()
    return ex, dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=c, m=ex.m, alpha=ex.alpha)


def full_order_response(F, L, g, T):
    """g^-t x(s + t) for dy(s) = e_j: x(s + 1) = L e_j, then x <- F x (columns j)."""
    h = np.zeros((T, F.shape[0], L.shape[1]))
    x = L / g  # scaled as we go: g^-t overflows long before the response dies out
    for t in range(1, T):
        h[t] = x
        x = (F @ x) / g
    return h


def brute_force(F, L, g, c, m, alpha, J, T):
    """Max over every vertex sequence dy(s) = +-m alpha^s e_j of the first J steps (dy(0) on e_0 with + by symmetry)."""
    h = full_order_response(F, L, g, T)
    q = L.shape[1]
    a = alpha / g
    best = 0.0
    options = [(j, s) for j in range(q) for s in (1.0, -1.0)]
    for seq in itertools.product(range(2 * q), repeat=J - 1):
        codes = (0,) + seq if q == 1 else (0,) + seq
        beta = np.zeros((J + T, F.shape[0]))
        for s, o in enumerate(codes):
            j, sign = options[o]
            beta[s : s + T] += sign * a**s * h[:, :, j]
        best = max(best, m / c * np.abs(beta).sum())
    return best


def brute_force_q1(F, L, g, c, m, alpha, J, T):
    """Vectorised q = 1 enumeration (2^(J-1) sign sequences)."""
    h = full_order_response(F, L, g, T)[:, :, 0]
    signs = np.array(list(itertools.product([1.0, -1.0], repeat=J - 1)))
    signs = np.hstack([np.ones((len(signs), 1)), signs])
    a = alpha / g
    out = np.zeros(len(signs))
    for lo in range(0, len(signs), 4096):
        sg = signs[lo : lo + 4096]
        beta = np.zeros((len(sg), J + T, F.shape[0]))
        for s in range(J):
            beta[:, s : s + T] += (sg[:, s] * a**s)[:, None, None] * h[None]
        out[lo : lo + 4096] = m / c * np.abs(beta).sum(axis=(1, 2))
    return float(out.max())


def test_pair_loss_matches_plain_recursion():
    ex, d = paper_gains()
    F = ex.A - ex.L @ ex.C - 3 * ex.B @ ex.K
    dy = np.random.default_rng(0).uniform(-0.5, 0.5, (20, 1))
    x, loss = np.zeros(2), 0.0
    for k in range(400):
        loss += np.abs(x).sum() / (d.c[4] * d.g[4] ** k)
        x = F @ x + (ex.L[:, 0] * dy[k, 0] if k < 20 else 0.0)
    assert pair_loss(d, 4, dy) == pytest.approx(loss, rel=1e-10)


def test_reduced_pair_loss_matches_measured_output_recursion():
    """Reduced order: dx1+ = (A11 - Lb A21 - d (B1 - Lb B2) K1) dx1 + (A12 - Lb A22 - d (B1 - Lb B2) K2) dy + Lb dy+."""
    A = np.array([[0.3, 0.1], [0.8, 1.05]])
    B, C = np.array([[0.0], [1.0]]), np.array([[0.0, 1.0]])
    K = np.array([[0.3, 0.33]])
    d = dp.analyze(A, B, C, nx.petersen_graph(), K=K, L=[[0.3]], T=np.eye(2), g=0.8, c=1.0, observer="reduced")
    A11, A12, A21, A22, B1, B2, Lb = A[:1, :1], A[:1, 1:], A[1:, :1], A[1:, 1:], B[:1], B[1:], np.array([[0.3]])
    Bl = B1 - Lb @ B2
    F, G = A11 - Lb @ A21 - 3 * Bl @ K[:, :1], A12 - Lb @ A22 - 3 * Bl @ K[:, 1:]
    dy = np.r_[np.array([1.0, -0.5, 0.25, 0.125]), np.zeros(400)][:, None]
    x, loss = np.zeros((1, 1)), 0.0
    for k in range(300):
        loss += (np.abs(x).sum() + abs(dy[k, 0])) / 0.8**k
        x = F @ x + G * dy[k, 0] + Lb * dy[k + 1, 0]
    assert pair_loss(d, 0, dy[:4]) == pytest.approx(loss, rel=1e-10)


def test_example1_search_reaches_exhaustive_value():
    """Paper's gains, c = 1, agent 3 (g = 0.9008): every sign sequence of 16 steps gives 1.32178."""
    ex, d = paper_gains(c=1.0)
    F = ex.A - ex.L @ ex.C - 3 * ex.B @ ex.K
    exhaustive = brute_force_q1(F, ex.L, d.g[3], 1.0, ex.m, ex.alpha, 16, 120)
    assert exhaustive == pytest.approx(1.32178, abs=1e-5)
    found = search_worst_pair(d, 3, rng=0)
    assert found.loss >= exhaustive * (1 - 1e-9)
    assert found.loss <= d.epsilon_i_tight[3] * (1 + 1e-9)
    assert found.neglected < 1e-6 * found.loss


def test_milp_matches_enumeration_and_brackets_search():
    """A 2-output system: (2q)^H vertex sequences of H = 4 steps enumerated against HiGHS."""
    A = np.array([[0.9, 0.2], [-0.1, 0.8]])
    B, C = np.eye(2), np.eye(2)
    L = np.array([[0.3, 0.05], [0.02, 0.25]])
    K = np.array([[0.05, 0.0], [0.0, 0.05]])
    d = dp.analyze(A, B, C, nx.cycle_graph(5), K=K, L=L, g=0.85, c=1.0, m=1.0, alpha=0.3)
    F = A - L @ C - 2 * B @ K
    enum = brute_force(F, L, 0.85, 1.0, 1.0, 0.3, 4, 200)
    ex = exact_worst_pair(d, 0, 4, time_limit=30)
    assert ex.lower == pytest.approx(enum, rel=1e-6)
    found = search_worst_pair(d, 0, rng=0)
    assert ex.upper >= found.loss >= ex.lower * (1 - 1e-9)
    assert found.loss <= d.epsilon_i_tight[0] * (1 + 1e-9)


def slow_design(seed, q=1):
    rng = np.random.default_rng(seed)
    theta, r = 0.03, 0.985
    A = r * np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
    B, C = np.eye(2), np.eye(2)[:q]
    L = rng.uniform(-0.03, 0.03, (2, q))
    K = 0.002 * np.eye(2)
    F = A - L @ C - 2 * B @ K
    ev = np.linalg.eigvals(F)
    g = float(np.max(np.abs(ev))) + 0.0006
    return dp.analyze(A, B, C, nx.cycle_graph(6), K=K, L=L, g=g, c=1.0, m=1.0, alpha=0.5), F, L, g, ev


@pytest.mark.parametrize("seed", [0, 1])
def test_slow_oscillation_family_found_near_exact(seed):
    """Complex eigenvalues, g within 0.001 of rho(M_d), loss spread over > 3000 steps.

    Reference: every sign sequence of the first 8 steps (exact, 40000 lags) plus the triangle
    bound of steps >= 8 -- a proven upper bound on the worst pair.
    """
    d, F, L, g, ev = slow_design(seed)
    assert np.all(np.abs(ev.imag) > 1e-3) and g - np.max(np.abs(ev)) < 0.04
    T = 40000
    h = full_order_response(F, L, g, T)[:, :, 0]
    norms = np.abs(h).sum(axis=1)
    assert np.argmax(np.cumsum(norms) >= 0.9 * norms.sum()) > 3000  # the loss is spread over > 3000 steps
    J = 8
    a = 0.5 / g
    upper = brute_force_q1(F, L, g, 1.0, 1.0, 0.5, J, T) + a**J / (1 - a) * norms.sum() * 1.0001
    found = search_worst_pair(d, 0, rng=0)
    assert found.loss >= 0.95 * upper
    assert found.loss <= upper


def test_classes_group_degree_g_c():
    ex = example1()
    d = dp.analyze(ex.A, ex.B, ex.C, nx.path_graph(5), K=ex.K, L=ex.L, g=[0.9, 0.9, 0.9, 0.92, 0.9], c=1.0, m=ex.m, alpha=ex.alpha)
    assert sorted(agent_classes(d)) == [(0, 4), (1, 2), (3,)]


@pytest.mark.parametrize("call, match", [
    (lambda d: pair_loss({}, 0, [[1.0]]), "design"),
    (lambda d: pair_loss(d, 10, [[1.0]]), "agent"),
    (lambda d: pair_loss(d, 0, [[1.0, 2.0]]), "dy"),
    (lambda d: pair_loss(d, 0, [[np.nan]]), "dy"),
    (lambda d: pair_loss(d, 0, np.zeros((0, 1))), "dy"),
    (lambda d: worst_pair(d, -1), "agent"),
    (lambda d: worst_pair(d, 0.5), "agent"),
    (lambda d: worst_pair(d, 0, candidates=-3), "candidates"),
    (lambda d: worst_pair(d, 0, rng="garbage"), "rng"),
    (lambda d: exact_worst_pair(d, 0, 500), "steps"),
])
def test_door_checks(call, match):
    _, d = paper_gains()
    with pytest.raises(dp.DpdesignInputError, match=match):
        call(d)
