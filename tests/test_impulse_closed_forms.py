"""Impulse-norm sums near the singular point against the closed form of a Jordan block.

For ``F = [[rho, 1], [0, rho]]`` and ``G = e_2``, ``F^(t-1) G = [(t-1) rho^(t-2), rho^(t-1)]``, so with
``x = rho / g`` the weighted sum ``S_lag(g) = sum_{t>=1} ||F^(t-1) G||_1 g^-t`` is
``1 / (g (1 - x)) + 1 / (g^2 (1 - x)^2)``, and the full-order triangle bound is ``m g S_lag / (c (g - alpha))``.
Close to rho the terms decay slowly (and ||F||_1 > g, so no one-step geometric tail exists): the
cached horizon must grow, and the tail it adds must be a proven one.
"""

import numpy as np
import pytest

from dpdesign.privacy import DifferenceDynamics, ExponentialSchedule, ImpulseNorms, Neighbouring, tight_epsilon

RHO, ALPHA = 0.5, 0.3


@pytest.mark.parametrize("g", [0.51, 0.6, 0.9])
def test_triangle_bound_of_a_jordan_block_is_its_closed_form(g):
    F = np.array([[RHO, 1.0], [0.0, RHO]])
    G = np.array([[0.0], [1.0]])
    norms = ImpulseNorms(DifferenceDynamics(F[None], G[None], np.zeros((1, 2, 1)), False))
    x = RHO / g
    s_lag = 1 / (g * (1 - x)) + 1 / (g * g * (1 - x) ** 2)
    assert np.abs(F).sum(axis=0).max() > g
    assert norms.weighted_sum("lag", np.array([g]), np.array([0]))[0] == pytest.approx(s_lag, rel=1e-12)
    eps = tight_epsilon(norms, [0], ExponentialSchedule(np.ones(1), np.array([g])), Neighbouring(1.0, ALPHA), bound="triangle")[0]
    assert eps == pytest.approx(g * s_lag / (g - ALPHA), rel=1e-12)
