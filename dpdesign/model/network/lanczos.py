"""The randomised Lanczos certificate of the top eigenvalue of a PSD operator (Kuczynski-Wozniakowski).

Both large-graph proofs use it: the lower bound of lambda_2 of an undirected Laplacian
(:func:`dpdesign.model.network.undirected.spectral_bounds`) and the half-plane
``Re z >= mu`` of a large root component of a digraph (Proposition D6 of the topologies
notes, :mod:`dpdesign.model.network.directed`).  A bound holds with probability at least
``1 - delta`` over the seeded random start vector.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.linalg import eigvalsh_tridiagonal

__all__ = ["MAX_LANCZOS_STEPS", "SPECTRUM_FAILURE_PROBABILITY", "kw_epsilon", "kw_steps", "lanczos_top"]

#: Failure probability of the randomised certificate for lambda_2 on large graphs.
SPECTRUM_FAILURE_PROBABILITY = 1e-9
# Lanczos steps for the lambda_2 certificate: stop once the bound is within this share of the
# Ritz estimate, or after MAX_LANCZOS_STEPS matrix-vector products.
_TARGET_SHARE = 0.95
MAX_LANCZOS_STEPS = 1500


def kw_epsilon(N: int, steps: int, delta: float) -> float:
    """Relative error that k Lanczos steps miss with probability <= delta (Kuczynski-Wozniakowski).

    For a PSD matrix of order N and a start uniform on the sphere, after k steps
    ``P(theta_k < (1 - eps) lambda_max) <= 1.648 sqrt(N) exp(-sqrt(eps) (2k - 1))``
    (SIAM J. Matrix Anal. Appl. 13, 1992, Thm 4.2).  Solved for eps, with k - 1 for k as margin.
    """
    root = np.log(1.648 * np.sqrt(N) / delta) / (2 * (steps - 1) - 1)
    return float(min(1.0, root**2))


def kw_steps(N: int, eps: float, delta: float) -> float:
    """Fewest Lanczos steps k with ``kw_epsilon(N, k, delta) <= eps`` (inf when eps <= 0)."""
    if eps <= 0:
        return float("inf")
    return (np.log(1.648 * np.sqrt(N) / delta) / np.sqrt(eps) + 1) / 2 + 1


def lanczos_top(apply: Callable[[np.ndarray], np.ndarray], project: Callable[[np.ndarray], np.ndarray], N: int,
                sigma: float, *, rng: int, delta: float, max_steps: int) -> tuple[float, float, int]:
    """Lanczos on the PSD operator ``w = project(apply(q))`` over a subspace; bound of ``sigma - lambda_max``.

    ``apply(q)`` is ``sigma q - M q`` and ``project`` the orthogonal projection onto the
    subspace (of dimension about N) on which it is PSD.  Returns the top Ritz value theta,
    the randomised lower bound ``sigma - theta / (1 - eps)`` of ``lambda_min(M)`` on the
    subspace (Kuczynski-Wozniakowski, failure probability ``delta``; -inf if none) and the
    number of steps.  Stops once the bound is within ``_TARGET_SHARE`` of the Ritz
    estimate, or when no positive bound is reachable within ``max_steps``.
    """
    q = project(np.random.default_rng(rng).standard_normal(N))
    q /= np.sqrt(np.sum(q * q))
    q_prev = np.zeros(N)
    alphas, betas = [], []
    beta, theta, lower, steps = 0.0, 0.0, -np.inf, 0
    for steps in range(1, max_steps + 1):
        w = project(apply(q))
        a = float(np.sum(q * w))  # not BLAS: its threads spin on a loaded machine (25 ms per dot seen)
        w -= a * q + beta * q_prev
        alphas.append(a)
        beta = float(np.sqrt(np.sum(w * w)))
        invariant = beta <= 1e-12 * sigma
        if steps >= 8 and (steps % 25 == 0 or invariant or steps == max_steps):
            theta = float(eigvalsh_tridiagonal(np.array(alphas), np.array(betas), select="i",
                                               select_range=(steps - 1, steps - 1))[0])
            eps = kw_epsilon(N, steps, delta)
            lower = sigma - theta / (1 - eps) if eps < 1 else -np.inf
            if invariant or lower >= _TARGET_SHARE * (sigma - theta):
                break
            # theta only grows, so a positive bound needs at least the steps at which eps < 1 - theta / sigma:
            # when that is past max_steps (lambda_min tiny against sigma), stop.
            if kw_steps(N, 1 - theta / sigma, delta) > max_steps:
                break
        if invariant:
            break
        betas.append(beta)
        q_prev, q = q, w / beta
    return theta, lower, steps

