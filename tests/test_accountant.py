"""The sound accountant's bounds against brute force, closed forms and adversarial pairs.

Every reference here is computed independently of dpdesign.privacy: the estimate
difference is simulated step by step from its recursion, vertex sequences are
enumerated exhaustively, and adversarial pairs are found by a local search written here.
"""

import itertools

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from hypothesis.extra.numpy import arrays

from dpdesign.core.errors import DpdesignInputError
from dpdesign.examples import example1
from dpdesign.privacy import (
    BOUNDS, Neighbouring, DifferenceDynamics, ExponentialSchedule, GeneralSchedule, ImpulseNorms, PolynomialSchedule,
    full_order_dynamics, tight_epsilon,
)


def dynamics(F, G, E=None):
    F, G = np.asarray(F, float), np.asarray(G, float)
    released = E is not None
    E = np.zeros_like(G) if E is None else np.asarray(E, float)
    return ImpulseNorms(DifferenceDynamics(F[None], G[None], E[None], released))


def losses(F, G, E, dy, weights):
    """Exact losses of many pairs at once: dy (P, K, q), weights 1/b(k) for k < len(weights).

    x(k+1) = F x(k) + G dy(k) + E dy(k+1), x(0) = 0; beta(k) = [x(k); dy(k)] if E is given.
    """
    P, K, q = dy.shape
    n = F.shape[0]
    x = np.zeros((P, n))
    total = np.zeros(P)
    for k in range(len(weights)):
        d_k = dy[:, k] if k < K else np.zeros((P, q))
        total += weights[k] * (np.abs(x).sum(1) + (np.abs(d_k).sum(1) if E is not None else 0.0))
        d_next = dy[:, k + 1] if k + 1 < K else np.zeros((P, q))
        x = x @ F.T + d_k @ G.T + (d_next @ E.T if E is not None else 0.0)
    return total


def all_vertex_sequences(steps, q, m, alpha):
    """Every dy with dy(s) = +-m alpha^s e_j for s < steps (the first sign fixed: the loss is even)."""
    choices = [(j, s) for j in range(q) for s in (1.0, -1.0)]
    seqs = []
    for combo in itertools.product(range(2 * q), repeat=steps - 1):
        dy = np.zeros((steps, q))
        dy[0, 0] = m  # symmetric in the sign; the output of step 0 still varies below
        for s, c in enumerate(combo, start=1):
            j, sg = choices[c]
            dy[s, j] = sg * m * alpha**s
        seqs.append(dy)
    out = np.array(seqs)
    if q > 1:  # step 0 on every output
        shifted = []
        for j in range(q):
            o = out.copy()
            o[:, 0, :] = 0.0
            o[:, 0, j] = m
            shifted.append(o)
        out = np.concatenate(shifted)
    return out


def unit(norms, g, neighbouring, bound):
    return float(tight_epsilon(norms, [0], ExponentialSchedule(np.ones(1), np.array([g])), neighbouring, bound=bound)[0])


@pytest.mark.parametrize("q, steps, released", [(1, 10, False), (2, 6, False), (1, 9, True), (2, 5, True)])
def test_vertex_between_exhaustive_search_and_triangle(q, steps, released):
    rng = np.random.default_rng(q * 10 + steps)
    n = 2
    F = rng.standard_normal((n, n))
    F *= 0.7 / np.max(np.abs(np.linalg.eigvals(F)))
    G = rng.standard_normal((n, q))
    E = rng.standard_normal((n, q)) * 0.5 if released else None
    g, neighbouring = 0.85, Neighbouring(0.7, 0.5)
    norms = dynamics(F, G, E)
    vertex, triangle = unit(norms, g, neighbouring, "vertex"), unit(norms, g, neighbouring, "triangle")
    dy = all_vertex_sequences(steps, q, neighbouring.m, neighbouring.alpha)
    brute = losses(F, G, E, dy, g ** -np.arange(300.0)).max()
    assert brute <= vertex * (1 + 1e-9)
    assert vertex <= triangle * (1 + 1e-12)
    # The unsearched steps s >= steps carry at most (alpha/g)^steps of the loss: vertex is close to the brute force.
    assert vertex <= brute * (1 + 3 * (neighbouring.alpha / g) ** steps) + 1e-12


def test_vertex_equals_exhaustive_search_for_a_finite_response():
    """F nilpotent: the response of each input ends after two steps; with a fast envelope the first 8 steps are all."""
    F, G = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[2.0, 0.1], [0.1, 1.0]])
    g, neighbouring = 0.9, Neighbouring(1.0, 0.05)
    norms = dynamics(F, G)
    vertex = unit(norms, g, neighbouring, "vertex")
    brute = losses(F, G, None, all_vertex_sequences(6, 2, neighbouring.m, neighbouring.alpha), g ** -np.arange(40.0)).max()
    assert brute <= vertex <= brute * (1 + 1e-5)
    assert vertex < unit(norms, g, neighbouring, "triangle")


def test_example1_vertex_bound_between_best_pair_and_triangle():
    """Example 1 (paper's K, L, g_i, c_i): the worst of 2^16 vertex pairs, the vertex bound, the triangle bound."""
    ex = example1()
    F = ex.A - ex.L @ ex.C - 3.0 * ex.B @ ex.K
    norms = ImpulseNorms(full_order_dynamics(ex.A, ex.B, ex.C, ex.K, ex.L, [3.0]))
    sched = ExponentialSchedule(ex.c, ex.g)
    neighbouring = Neighbouring(ex.m, ex.alpha)
    vertex = tight_epsilon(norms, np.zeros(10, int), sched, neighbouring)
    triangle = tight_epsilon(norms, np.zeros(10, int), sched, neighbouring, bound="triangle")
    i = int(np.argmax(vertex))
    dy = all_vertex_sequences(16, 1, ex.m, ex.alpha)
    brute = losses(F, ex.L, None, dy, 1.0 / (ex.c[i] * ex.g[i] ** np.arange(300.0))).max()
    assert np.isclose(brute, 1.10025, atol=1e-5) and np.isclose(triangle.max(), 1.22445, atol=1e-4)
    assert brute <= vertex[i] <= brute * (1 + 1e-3)
    assert np.all(vertex <= triangle)


@settings(max_examples=15, deadline=None)
@given(F=arrays(np.float64, (2, 2), elements=st.floats(-1.0, 1.0)), G=arrays(np.float64, (2, 2), elements=st.floats(-1.0, 1.0)),
       gap=st.floats(0.02, 0.3), seed=st.integers(0, 2**16))
def test_vertex_bound_sound_against_adversarial_pairs(F, G, gap, seed):
    rho = np.max(np.abs(np.linalg.eigvals(F)))
    if rho > 0.9 or np.abs(G).sum() < 1e-3:
        F = F * 0.9 / max(rho, 1e-9)
        rho = np.max(np.abs(np.linalg.eigvals(F)))
    g = float(min(max(rho, 0.5) + gap, 0.99))
    neighbouring = Neighbouring(1.0, 0.5)
    vertex = unit(dynamics(F, G), g, neighbouring, "vertex")
    # Adversary: random vertex sequences over 15 steps, then coordinate ascent step by step (a cut horizon only lowers a loss).
    rng = np.random.default_rng(seed)
    steps, weights = 15, g ** -np.arange(150.0)
    env = neighbouring.m * neighbouring.alpha ** np.arange(steps)
    dy = np.zeros((8, steps, 2))
    dy[np.arange(8)[:, None], np.arange(steps)[None], rng.integers(0, 2, (8, steps))] = rng.choice([-1.0, 1.0], (8, steps)) * env
    best = losses(F, G, None, dy, weights)
    for s in range(steps):
        for j, sg in itertools.product(range(2), (1.0, -1.0)):
            trial = dy.copy()
            trial[:, s] = 0.0
            trial[:, s, j] = sg * env[s]
            val = losses(F, G, None, trial, weights)
            better = val > best
            dy[better], best[better] = trial[better], val[better]
    assert best.max() <= vertex * (1 + 1e-9)


def test_near_singular_jordan_block_is_finite_and_close_to_exact():
    """2x2 Jordan block at 0.999, g = 0.9991: the exact loss is a closed-form series (about 2.0e8)."""
    F, G = np.array([[0.999, 1.0], [0.0, 0.999]]), np.array([[0.0], [1.0]])
    g, a = 0.9991, 0.5
    x = 0.999 / g
    # Every entry of F^t G is >= 0, so the all-plus pair is the worst and the triangle inequality is tight:
    # sum_s (a/g)^s sum_t g^-(t+1) (t 0.999^(t-1) + 0.999^t).
    exact = g / (g - a) / g * (1.0 / (g * (1 - x) ** 2) + 1.0 / (1 - x))
    norms = dynamics(F, G)
    for bound in BOUNDS:
        eps = unit(norms, g, Neighbouring(1.0, a), bound)
        assert np.isfinite(eps) and exact <= eps <= exact * (1 + 1e-3)


def test_bound_keyword_is_validated():
    norms = dynamics(np.array([[0.5]]), np.array([[1.0]]))
    with pytest.raises(DpdesignInputError, match="bound"):
        tight_epsilon(norms, [0], ExponentialSchedule(np.ones(1), np.array([0.8])), Neighbouring(), bound="sdp")


# ----------------------------------------------------------------------------- regressions: nothing wrong comes back silently


def pair_loss_scalar(f, weight, steps=60_000):
    """Loss of the all-plus pair of beta(k+1) = f beta(k) + 0.5^k (positive response: the worst pair), weights w(k)."""
    k = np.arange(steps, dtype=float)
    beta = np.zeros(steps)
    for t in range(1, steps):
        beta[t] = f * beta[t - 1] + (0.5 ** (t - 1) if t < 1100 else 0.0)
    return float(np.sum(beta * weight(k)))


def test_polynomial_tail_starts_at_the_right_scale():
    """A slow difference (0.995) against b = 1/(k+1)^2: the tail after the horizon carries a large share of the loss."""
    norms = dynamics(np.array([[0.995]]), np.array([[1.0]]))
    eps = tight_epsilon(norms, [0], PolynomialSchedule(np.ones(1)), Neighbouring(1.0, 0.5), bound="triangle")[0]
    exact = pair_loss_scalar(0.995, lambda k: (k + 1.0) ** 2)
    assert exact <= eps < np.inf


def test_general_schedule_first_tail_term():
    """GeneralSchedule p(k) = 1/(k+1): the tail's first weight is 1/p(T), not 1/p(T-1) times the ratio."""
    norms = dynamics(np.array([[0.995]]), np.array([[1.0]]))
    sched = GeneralSchedule(np.ones(1), lambda k: 1.0 / (k + 1.0), ratio=2002.0 / 2001.0, horizon=2000)
    eps = tight_epsilon(norms, [0], sched, Neighbouring(1.0, 0.5), bound="triangle")[0]
    exact = pair_loss_scalar(0.995, lambda k: k + 1.0)
    assert exact <= eps < np.inf


def test_exponential_schedule_with_general_envelope():
    """Used to raise AttributeError (growth_bound); must give a sound, finite bound."""
    norms = dynamics(np.array([[0.6]]), np.array([[1.0]]))
    h = lambda k: 0.5 ** np.asarray(k, float)  # noqa: E731
    eps = tight_epsilon(norms, [0], ExponentialSchedule(np.ones(1), np.array([0.8])), Neighbouring(1.0, 0.5, h=h, h_constant=1.0))[0]
    default = tight_epsilon(norms, [0], ExponentialSchedule(np.ones(1), np.array([0.8])), Neighbouring(1.0, 0.5), bound="triangle")[0]
    assert np.isfinite(eps) and default * (1 - 1e-9) <= eps <= default * 1.01


def test_general_envelope_promise_is_required_and_checked():
    norms = dynamics(np.array([[0.6]]), np.array([[1.0]]))
    sched = PolynomialSchedule(np.ones(1))
    jump = lambda k: np.where(np.asarray(k) < 3000, 0.5 ** np.asarray(k, float), 1.0)  # noqa: E731 -- the loss diverges
    with pytest.raises(DpdesignInputError, match="h_constant"):
        tight_epsilon(norms, [0], sched, Neighbouring(1.0, 0.5, h=jump))
    with pytest.raises(DpdesignInputError, match="neighbouring.h"):
        tight_epsilon(norms, [0], sched, Neighbouring(1.0, 0.5, h=jump, h_constant=1.0))


def test_divergent_epsilon_is_inf_without_warnings():
    """b(k) = g^k with g below the envelope decay: the loss diverges; inf, no NaN and no overflow warning."""
    norms = dynamics(np.array([[0.6]]), np.array([[1.0]]))
    h = lambda k: 0.5 ** np.asarray(k, float)  # noqa: E731
    with np.errstate(over="raise", invalid="raise", divide="raise"):
        eps = tight_epsilon(norms, [0], ExponentialSchedule(np.ones(1), np.array([0.3])), Neighbouring(1.0, 0.5, h=h, h_constant=1.0))
    assert np.isposinf(eps[0])
    with np.errstate(over="raise", invalid="raise", divide="raise"):
        eps = tight_epsilon(norms, [0], PolynomialSchedule(np.ones(1), power=1e4), Neighbouring(1.0, 0.5))
    assert not np.isnan(eps[0])


@pytest.mark.parametrize("agent", [0, 4, 9])
def test_vertex_bound_reports_the_real_pair_behind_its_lower_bound(agent):
    """The vertex bound's ``lower`` is the loss of a real adjacent pair: the best vertex sequence it returns
    (``dy(s) = signs[s] m alpha^s e_{outputs[s]}``), priced by the brute-force recursion above at c = 1, gives it
    again; it lies below the bound, which lies below the triangle bound."""
    from dpdesign.privacy.vertex import vertex_bound

    ex = example1()
    g = float(ex.g[agent])
    F = ex.A - ex.L @ ex.C - 3.0 * ex.B @ ex.K
    norms = ImpulseNorms(full_order_dynamics(ex.A, ex.B, ex.C, ex.K, ex.L, [3.0]))
    vb = vertex_bound(norms, 0, g, Neighbouring(ex.m, ex.alpha))
    steps = len(vb.outputs)
    dy = np.zeros((1, steps, ex.C.shape[0]))
    dy[0, np.arange(steps), vb.outputs] = vb.signs * ex.m * ex.alpha ** np.arange(steps)
    priced = losses(F, ex.L, None, dy, g ** -np.arange(400.0))[0]
    np.testing.assert_allclose(priced, vb.lower, rtol=1e-9)
    assert vb.lower <= vb.value <= vb.triangle * (1 + 1e-12)
