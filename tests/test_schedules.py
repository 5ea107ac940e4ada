"""The noise schedules' scales and growth bounds against their closed forms, and the general accountant's tail.

The general (non-exponential) accountant sums the loss series up to a horizon and bounds the rest
with the schedule's promised growth ``b(k) / b(k+1) <= ratio``; a promise that holds only from the
schedule's own horizon on must not be used before it.  The references are the closed forms of the
schedules and a step-by-step recursion of a scalar pair's loss.
"""

import numpy as np
import pytest

from dpdesign.privacy import (
    DifferenceDynamics, ExponentialSchedule, GeneralSchedule, ImpulseNorms, Neighbouring, PolynomialSchedule, tight_epsilon,
)

K = np.arange(6.0)


def _norms(F):
    F = np.asarray(F, dtype=float)[None]
    n = F.shape[1]
    G = np.zeros((1, n, 1))
    G[0, -1, 0] = 1.0
    return ImpulseNorms(DifferenceDynamics(F, G, np.zeros_like(G), False))


def test_scales_are_the_closed_forms():
    c = np.array([1.5, 0.2])
    np.testing.assert_allclose(ExponentialSchedule(c, np.array([0.9, 0.5])).scale(K),
                               [1.5 * 0.9**K, 0.2 * 0.5**K], rtol=1e-14)
    np.testing.assert_allclose(PolynomialSchedule(c, power=3.0).scale(K), [1.5 / (K + 1) ** 3, 0.2 / (K + 1) ** 3], rtol=1e-14)
    p = lambda k: 1.0 / (k + 2.0)
    np.testing.assert_allclose(GeneralSchedule(c, p, ratio=1.5).scale(K), [1.5 / (K + 2), 0.2 / (K + 2)], rtol=1e-15)
    np.testing.assert_allclose(GeneralSchedule(c, p, ratio=1.5).log_scale(K), np.log([1.5 / (K + 2), 0.2 / (K + 2)]), rtol=1e-14)


@pytest.mark.parametrize("start", [0, 7, 2000])
def test_growth_bounds_are_the_largest_one_step_ratio_from_start_on(start):
    """b(k)/b(k+1) over k >= start, brute force on a long window (the polynomial ratio falls with k, the exponential is flat)."""
    k = np.arange(start, start + 5000, dtype=float)
    poly = PolynomialSchedule(np.ones(1), power=2.5)
    b = poly.scale(np.append(k, k[-1] + 1))[0]
    assert np.isclose(poly.growth_bound(start), np.max(b[:-1] / b[1:]), rtol=1e-13)
    expo = ExponentialSchedule(np.ones(3), np.array([0.95, 0.7, 0.9]))
    log_b = expo.log_scale(np.append(k, k[-1] + 1))  # b itself underflows near k = 2000
    assert np.isclose(expo.growth_bound(start), np.max(np.exp(log_b[:, :-1] - log_b[:, 1:])), rtol=1e-9)


def test_general_schedule_promise_is_used_only_from_its_horizon():
    """p(k) = 1 up to k = 2500, then 1e-200 (ratio 1 holds only from there, so horizon = 3000): the loss after the
    drop dominates.  The all-plus pair of beta(k+1) = 0.9 beta(k) + 0.5^k (the worst pair of a positive scalar system)
    loses about 1e87; a bound that trusted the ratio from its own 2000 steps on would stop near 10."""
    p = lambda k: np.where(np.asarray(k) < 2500, 1.0, 1e-200)
    eps = tight_epsilon(_norms([[0.9]]), [0], GeneralSchedule(np.ones(1), p, ratio=1.0, horizon=3000), Neighbouring(1.0, 0.5))[0]
    beta, loss = 0.0, 0.0
    for k in range(6000):
        loss += beta / p(k)
        beta = 0.9 * beta + 0.5**k
    assert loss > 1e86 and loss <= eps < np.inf


def test_a_transient_longer_than_the_horizon_is_priced_inf_never_nan():
    """A Jordan block at 0.99: ||F^t||_1 stays above the trial rate's powers for every p the horizon allows, so no
    geometric tail is proven and the general accountant answers inf (sound), without an exception or NaN."""
    eps = tight_epsilon(_norms([[0.99, 1.0], [0.0, 0.99]]), [0], PolynomialSchedule(np.ones(1)), Neighbouring(1.0, 0.5))
    assert np.isposinf(eps[0])


@pytest.mark.parametrize("schedule, b", [
    (PolynomialSchedule(np.ones(1)), lambda k: 1.0 / (k + 1.0) ** 2),
    (GeneralSchedule(np.ones(1), lambda k: 0.97 ** np.asarray(k, float), ratio=1 / 0.97), lambda k: 0.97**k),
])
def test_general_accountant_prices_the_released_output_and_the_first_step(schedule, b):
    """The reduced observer: x(k+1) = F x(k) + G dy(k) + E dy(k+1), the loss counts ||x(k)||_1 + ||dy(k)||_1, and y(0)
    enters through G only.  For a positive scalar system the all-plus pair is the worst, and its loss (summed here
    step by step) is what the general accountant must give, up to its proven tail."""
    F, G, E, alpha = 0.6, 0.5, 0.3, 0.5
    norms = ImpulseNorms(DifferenceDynamics(np.full((1, 1, 1), F), np.full((1, 1, 1), G), np.full((1, 1, 1), E), True))
    eps = tight_epsilon(norms, [0], schedule, Neighbouring(1.0, alpha))[0]
    x, loss = 0.0, 0.0
    for k in range(5000):
        loss += (x + alpha**k) / b(k)
        x = F * x + G * alpha**k + E * alpha ** (k + 1)
    assert loss * (1 - 1e-12) <= eps <= loss * (1 + 1e-9)  # the sums differ in rounding only
