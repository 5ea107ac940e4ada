"""Accountants against brute-force sums of the theorems' own series and exact pair losses."""

import numpy as np
import pytest

from dpdesign.core.errors import InfeasibleDesignError
from hypothesis import given, strategies as st

from dpdesign.privacy import (
    Neighbouring, ExponentialSchedule, ImpulseNorms, PolynomialSchedule, epsilon_cdpp, epsilon_cdppp, epsilon_con2,
    epsilon_con3, epsilon_con4, epsilon_con5, epsilon_dp1, epsilon_dp2, full_order_dynamics, induced_1norm,
    tight_epsilon,
)

H = 4000


def series_dp1(l, Ln, m, c, h, p):
    """Theorem 3 (differential privacy, full order)'s double sum written out term by term."""
    total = 0.0
    for k in range(1, 400):
        total += sum(l ** (k - b - 1) * h(b) for b in range(k)) / (c * p(k))
    return Ln * m * total


def test_dp1_general_series_brute_force():
    h, p = (lambda b: 0.5**b), (lambda k: 0.9**k)
    assert np.isclose(epsilon_dp1(0.6, 0.95, 0.5, 1.2, h, p, horizon=400), series_dp1(0.6, 0.95, 0.5, 1.2, h, p), rtol=1e-10)


@pytest.mark.parametrize("l, g, alpha", [(0.61, 0.9, 0.5), (0.3, 0.7, 0.6), (0.8, 0.95, 0.2)])
def test_cdpp_and_con3_equal_dp1(l, g, alpha):
    h, p = (lambda b: alpha**b), (lambda k: g**k)
    series = epsilon_dp1(l, 0.95, 0.5, 1.2, h, p, horizon=H)
    assert np.isclose(epsilon_cdpp(l, 0.95, 0.5, 1.2, g, alpha), series, rtol=1e-8)
    assert np.isclose(epsilon_con3(l, 0.95, 0.5, 1.2, g, h), series, rtol=1e-8)


def test_con2_equals_dp1_polynomial():
    h, p = (lambda b: 0.5**b), (lambda k: 1.0 / (k + 1) ** 2)
    assert np.isclose(epsilon_con2(0.6, 0.95, 0.5, 1.2, h), epsilon_dp1(0.6, 0.95, 0.5, 1.2, h, p, horizon=H), rtol=1e-7)


@pytest.mark.parametrize("v, w, g, alpha", [(0.1, 0.86, 0.92, 0.5), (0.4, 0.3, 0.8, 0.2)])
def test_reduced_closed_forms_equal_dp2(v, w, g, alpha):
    h = lambda b: alpha**b
    series = epsilon_dp2(v, w, 0.5, 0.52, h, lambda k: g**k, horizon=H)
    assert np.isclose(epsilon_cdppp(v, w, 0.5, 0.52, g, alpha), series, rtol=1e-8)
    assert np.isclose(epsilon_con5(v, w, 0.5, 0.52, g, h), series, rtol=1e-8)
    poly = epsilon_dp2(v, w, 0.5, 0.52, h, lambda k: 1.0 / (k + 1) ** 2, horizon=H)
    assert np.isclose(epsilon_con4(v, w, 0.5, 0.52, h), poly, rtol=1e-7)


def random_full(seed):
    g = np.random.default_rng(seed)
    n, r, q = int(g.integers(2, 5)), int(g.integers(1, 3)), int(g.integers(1, 3))
    F = g.standard_normal((n, n))
    F *= g.uniform(0.2, 0.85) / np.max(np.abs(np.linalg.eigvals(F)))
    L = g.standard_normal((n, q))
    # Build A, B, C, K with A - LC - d BK = F for the degree d = 2.
    C, B = g.standard_normal((q, n)), g.standard_normal((n, r))
    K = g.standard_normal((r, n)) * 0.3
    A = F + L @ C + 2.0 * B @ K
    return A, B, C, K, L, F, g


def exact_pair_loss(F, L, dy, b):
    """sum_k ||beta(k)||_1 / b(k), beta(k+1) = F beta + L dy(k): the Laplace log-likelihood sup."""
    beta, loss = np.zeros(F.shape[0]), 0.0
    for k in range(len(b)):
        loss += np.abs(beta).sum() / b[k]
        beta = F @ beta + (L @ dy[k] if k < len(dy) else 0.0)
    return loss


@given(seed=st.integers(0, 100_000))
def test_tight_between_pairs_and_paper(seed):
    A, B, C, K, L, F, g = random_full(seed)
    rho = np.max(np.abs(np.linalg.eigvals(F)))
    gi = float(np.clip(rho + 0.1, 0.55, 0.97))
    c, m, alpha = 1.3, 0.7, 0.5
    norms = ImpulseNorms(full_order_dynamics(A, B, C, K, L, [2.0]))
    eps = tight_epsilon(norms, [0], ExponentialSchedule(np.array([c]), np.array([gi])), Neighbouring(m, alpha))[0]
    triangle = tight_epsilon(norms, [0], ExponentialSchedule(np.array([c]), np.array([gi])), Neighbouring(m, alpha), bound="triangle")[0]
    assert eps <= triangle * (1 + 1e-12)
    l = induced_1norm(F)
    if l < gi:
        assert triangle <= epsilon_cdpp(l, induced_1norm(L), m, c, gi, alpha) * (1 + 1e-12)
    # adversarial vertices of the l1 balls, written independently of the accountant
    q = L.shape[1]
    steps = 300
    b = c * gi ** np.arange(steps)
    env = m * alpha ** np.arange(40)
    for trial in range(30):
        j = g.integers(0, q, 40)
        s = g.choice([-1.0, 1.0], 40)
        dy = np.zeros((40, q))
        dy[np.arange(40), j] = s * env
        assert exact_pair_loss(F, L, dy, b) <= eps * (1 + 1e-9)


def test_tight_polynomial_above_pair():
    A, B, C, K, L, F, g = random_full(7)
    norms = ImpulseNorms(full_order_dynamics(A, B, C, K, L, [2.0]))
    eps = tight_epsilon(norms, [0], PolynomialSchedule(np.array([1.0])), Neighbouring(1.0, 0.5))[0]
    dy = 0.5 ** np.arange(60)[:, None] * np.ones((1, L.shape[1])) / L.shape[1]
    b = 1.0 / (np.arange(2000) + 1.0) ** 2
    assert exact_pair_loss(F, L, dy, b) <= eps


def test_onset_costs_g_to_the_minus_k0():
    A, B, C, K, L, F, g = random_full(3)
    norms = ImpulseNorms(full_order_dynamics(A, B, C, K, L, [2.0]))
    sched = ExponentialSchedule(np.array([1.0]), np.array([0.95]))
    base = tight_epsilon(norms, [0], sched, Neighbouring(1.0, 0.5))[0]
    onset = tight_epsilon(norms, [0], sched, Neighbouring(1.0, 0.5, max_onset=10))[0]
    assert np.isclose(onset, base * 0.95**-10)


def _h(b):
    return 0.5**b


@pytest.mark.parametrize("call, argument, result", [
    (lambda: epsilon_con2(1.2, 0.9, 0.5, 1.0, _h), "l_i", "Corollary 3 "),
    (lambda: epsilon_con3(0.8, 0.9, 0.5, 1.0, 0.7, _h), "l_i", "Corollary 4 "),
    (lambda: epsilon_cdpp(0.8, 0.9, 0.5, 1.0, 0.7, 0.5), "l_i", "Corollary 5 "),
    (lambda: epsilon_cdpp(0.5, 0.9, 0.5, 1.0, 0.7, 0.8), "alpha", "Corollary 5 "),
    (lambda: epsilon_con4(1.5, 0.3, 0.5, 1.0, _h), "v_i", "Corollary 8 "),
    (lambda: epsilon_con5(0.8, 0.3, 0.5, 1.0, 0.7, _h), "v_i", "Corollary 9 "),
    (lambda: epsilon_cdppp(0.8, 0.3, 0.5, 1.0, 0.7, 0.5), "v_i", "Corollary 10 "),
    (lambda: epsilon_cdppp(0.5, 0.3, 0.5, 1.0, 0.7, 0.8), "alpha", "Corollary 10 "),
])
def test_closed_forms_refuse_outside_their_hypothesis(call, argument, result):
    """Each closed form holds only under its corollary's hypothesis (l_i or v_i below 1 or g_i, alpha below g_i):
    outside it the paper's formula is not a bound (a negative or meaningless number), so it must refuse, naming
    the argument and the corollary by its printed number."""
    with pytest.raises(InfeasibleDesignError) as err:
        call()
    message = str(err.value)
    assert message.startswith(argument + ": expected"), message
    assert result + "(" in message and "accountant='tight'" in message, message
