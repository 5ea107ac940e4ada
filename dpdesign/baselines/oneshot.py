"""The one-shot idea carried to higher-order agents: perturb the plant once, then run the protocol noiselessly.

Nozari et al.'s optimum adds ``Lap(m / eps)`` to each agent's initial state once and never
again; everything after is post-processing, so epsilon costs nothing more and the agreement
moves by the average of the perturbations (F = 1).  A plant ``x(k+1) = A x + B u`` cannot
add noise to its state directly unless B is invertible, but p silent steps of noisy input
(p the controllability index) reach every direction:

    x(p) = A^p x(0) + Gamma w,    Gamma = [A^(p-1) B, ..., B],    w ~ Lap(b)^(p r).

The observer protocol then runs without noise from ``x(p)``: its broadcasts are a function of
``x(p)``, which is epsilon-DP in ``x(0)``.  A difference ``v`` in ``x(0)`` (``||v||_1 <= m``) is
absorbed by the input shift ``u = Gamma^+ A^p v`` (``Gamma u = A^p v``), so with a Laplace scale ``b_t`` on input coordinate t, ``epsilon <=
m max_j sum_t |S_tj| / b_t`` with ``S = Gamma^+ A^p`` (the worst vertex ``+-m e_j``); the scales are
chosen to minimise the offset below at that epsilon (equal scales are the starting point).  The agreement moves
as if the initial state were shifted by ``z = A^-p Gamma mean_i(w_i)``; what stays is its part
``zeta = P_u z`` on the unstable and marginal modes (``P_u`` the spectral projector), and

    F = N eps^2 E||zeta||^2 / (2 m^2 dim_u),

1 when A is diagonal and B invertible, as for first-order agents.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.optimize

from dpdesign.core.errors import DpdesignInputError, explain

__all__ = ["OneShot", "one_shot", "unstable_projector"]


def unstable_projector(A: np.ndarray, *, tol: float = 1e-9) -> np.ndarray:
    """The spectral projector onto A's unstable-or-marginal invariant subspace, along the stable one."""
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    outside = lambda re, im: np.hypot(re, im) >= 1.0 - tol  # noqa: E731 - schur's sort callback
    T, Q, k = scipy.linalg.schur(A, output="real", sort=outside)
    if k == 0:
        return np.zeros((n, n))
    if k == n:
        return np.eye(n)
    # block-diagonalise T = [[T11, T12], [0, T22]]: T11 Y - Y T22 = -T12, projector [[I, -Y], [0, 0]]
    Y = scipy.linalg.solve_sylvester(T[:k, :k], -T[k:, k:], -T[:k, k:])
    P = np.zeros((n, n))
    P[:k, :k] = np.eye(k)
    P[:k, k:] = -Y
    return Q @ P @ Q.T


@dataclass(frozen=True)
class OneShot:
    """The one-shot perturbation of a plant: its steps p, Laplace scales b (per input coordinate), epsilon and F."""

    steps: int
    scale: np.ndarray
    epsilon: float
    offset_covariance: np.ndarray
    F: float
    dimension: int


def one_shot(A, B, *, eps_star: float, m: float, agents: int) -> OneShot:
    """The one-shot perturbation of ``x(p)`` that meets ``eps_star`` and the agreement offset it causes.

    Raises
    ------
    DpdesignInputError
        (A, B) not controllable or A singular (the offset is expressed in initial-state coordinates).
    """
    A, B = np.atleast_2d(np.asarray(A, dtype=float)), np.atleast_2d(np.asarray(B, dtype=float))
    n = A.shape[0]
    blocks, p = [], 0
    while p < n:
        p += 1
        blocks = [np.linalg.matrix_power(A, p - 1 - t) @ B for t in range(p)]
        if np.linalg.matrix_rank(np.hstack(blocks)) == n:
            break
    Gamma = np.hstack(blocks)
    if np.linalg.matrix_rank(Gamma) < n or abs(np.linalg.det(A)) < 1e-12:
        raise DpdesignInputError(explain("A, B", "(A, B) controllable and A invertible", f"rank Gamma = "
                                         f"{np.linalg.matrix_rank(Gamma)} of {n}, |det A| = {abs(np.linalg.det(A)):.3g}",
                                         "The one-shot perturbation needs every direction reachable by the input."))
    Ap = np.linalg.matrix_power(A, p)
    S = np.abs(np.linalg.pinv(Gamma) @ Ap)
    M = unstable_projector(A) @ np.linalg.solve(Ap, Gamma)
    weight = np.sum(M**2, axis=0)

    def merit(log_b: np.ndarray) -> float:  # offset at unit epsilon: scale-free in b
        b = np.exp(log_b)
        return float(np.sum(weight * b**2) * np.max(S.T @ (1.0 / b)) ** 2)

    start = np.zeros(Gamma.shape[1])
    best = scipy.optimize.minimize(merit, start, method="Nelder-Mead", options={"xatol": 1e-8, "fatol": 1e-12})
    log_b = best.x if best.fun < merit(start) else start
    b = np.exp(log_b)
    b = b * m * float(np.max(S.T @ (1.0 / b))) / eps_star  # meet eps_star exactly
    epsilon = float(m * np.max(S.T @ (1.0 / b)))
    cov = 2.0 / agents * (M * b**2) @ M.T
    dim = int(round(np.trace(unstable_projector(A))))
    F = float(agents * epsilon**2 * np.trace(cov) / (2.0 * m**2 * max(dim, 1)))
    return OneShot(steps=p, scale=b, epsilon=epsilon, offset_covariance=cov, F=F, dimension=dim)
