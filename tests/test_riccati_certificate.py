"""The Riccati solver's n x n stability certificates against the n^2 x n^2 Kronecker map they replace."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

import dpdesign as dp
from dpdesign.core.linalg import spectral_radius
from dpdesign.synthesis.riccati import _policy_step


def _kronecker_radius(A: np.ndarray, Acl: np.ndarray, gamma: float) -> float:
    return spectral_radius((1 - gamma) * np.kron(A.T, A.T) + gamma * np.kron(Acl.T, Acl.T))


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 5), r=st.integers(1, 3),
       gamma=st.sampled_from([1.0, 0.99, 0.8, 0.5, 0.2]), scale=st.floats(0.2, 1.5))
def test_policy_step_certifies_exactly_the_stable_maps(seed, n, r, gamma, scale):
    """``_policy_step`` returns a solution iff rho of the Kronecker map is below 1, and then the solution of that map."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    A *= scale / max(spectral_radius(A), 1e-3)
    B = rng.standard_normal((n, r))
    F = rng.standard_normal((r, n)) * rng.uniform(0, 1)
    rho = _kronecker_radius(A, A - B @ F, gamma)
    if abs(rho - 1) < 1e-6:
        return  # on the boundary rounding decides either way
    P = _policy_step(A, B, F, gamma)
    assert (P is not None) == (rho < 1), (rho, P)
    if P is not None:
        Acl = A - B @ F
        rhs = (1 - gamma) * A.T @ P @ A + gamma * Acl.T @ P @ Acl + gamma * F.T @ F + np.eye(n)
        np.testing.assert_allclose(P, rhs, rtol=1e-8, atol=1e-8 * np.linalg.norm(P))


@pytest.mark.parametrize("n", [2, 5, 10, 20, 50])
def test_gamma_one_is_the_standard_dare(n):
    """At gamma = 1 the equation is the DARE with Q = R = I: the same P as scipy's QZ solver to 1e-10."""
    rng = np.random.default_rng(n)
    A = rng.standard_normal((n, n))
    A *= 1.2 / spectral_radius(A)
    B = rng.standard_normal((n, max(1, n // 4)))
    X = scipy.linalg.solve_discrete_are(A, B, np.eye(n), np.eye(B.shape[1]))
    P = dp.solve_mare(A, B, 1.0)
    assert np.max(np.abs(P - X)) <= 1e-10 * np.max(np.abs(X))


def test_a_diverging_gain_is_refused_without_an_overflow_warning():
    """A gain of 1e200 (what a diverging iterate produces) is not stabilising, and says so without a RuntimeWarning."""
    A, B = np.diag([1.2, 0.5]), np.eye(2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert _policy_step(A, B, np.full((2, 2), 1e200), 0.9) is None
        assert _policy_step(A, B, np.full((2, 2), 1e200), 1.0) is None
