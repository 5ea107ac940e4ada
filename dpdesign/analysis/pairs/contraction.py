"""The linear pieces of one agent's estimate difference, and proofs that its autonomous part contracts.

Given the broadcasts the observer is affine, so the difference ``beta = xhat_y - xhat_y'``
of one agent's two estimates is the estimate of one copy run on ``dy`` with silent
neighbours: :func:`silent_step` is that update, the protocol's own
(:func:`~dpdesign.model.protocol.observer_step` and :func:`~dpdesign.model.protocol.control`),
and ``F(d)`` (``x(k+1) = F x(k)`` when ``dy = 0``) is read off it.  The tail proofs need a
number of lags ``p`` with ``||(F/g)^p||_1 <= 1/2``, per phase of a periodic degree
sequence.

References
----------
Zong et al., eqs. (4), (6), (24).
"""

from __future__ import annotations

import numpy as np

from dpdesign.core.linalg import induced_1norm
from dpdesign.model.protocol import ProtocolMatrices, control, estimate, observer_step

__all__ = ["silent_step", "free_matrix", "free_matrices", "contraction", "period_contraction", "sequence_powers"]

#: Periods up to this get every phase's product exactly; longer ones the prefix/suffix bound.
_EXACT_PHASES = 16


def silent_step(P: ProtocolMatrices, d: float, x: np.ndarray, y: np.ndarray, y_next: np.ndarray) -> np.ndarray:
    """One update of the estimate difference: the protocol's observer with silent neighbours."""
    beta = estimate(P, x, y)
    return observer_step(P, x, y, y_next, control(P, -d * beta))


def free_matrix(P: ProtocolMatrices, d: float) -> np.ndarray:
    """F with ``x(k+1) = F x(k)`` when dy = 0, read off the protocol's update applied to unit states."""
    q = P.C.shape[0]
    eye = np.eye(P.p)
    return silent_step(P, d, eye, np.zeros((P.p, q)), np.zeros((P.p, q))).T


def free_matrices(P: ProtocolMatrices, degs: np.ndarray) -> np.ndarray:
    """(period, p, p): F(d(t)) in column layout for each step of the period."""
    return np.stack([free_matrix(P, float(d)) for d in degs])


def contraction(Fs: np.ndarray, max_power: int = 1 << 22) -> tuple[int, float]:
    """Smallest ``p = 2^i`` with ``||Fs^p||_1 <= 1/2`` (and that norm), by repeated squaring; (0, inf) if none."""
    M, p = Fs.copy(), 1
    while p <= max_power:
        nrm = induced_1norm(M)
        if nrm <= 0.5:
            return p, float(nrm)
        if not np.isfinite(nrm):
            break
        M, p = M @ M, 2 * p
    return 0, float("inf")


def period_contraction(Fs: np.ndarray) -> tuple[int, float]:
    """Lags ``w`` (a multiple of the period) with ``||Phi(t + w, t)||_1 <= qn <= 1/2`` for every t; (0, inf) if none.

    ``Fs`` (period, p, p) holds the scaled ``F(d(t))/g``; the w-step transition from phase phi
    is the w/period-th power of the period product started at phi, so every phase's product
    is contracted by repeated squaring and the worst norm kept.
    """
    per = Fs.shape[0]
    if per == 1:
        return contraction(Fs[0])
    if per > _EXACT_PHASES:
        return _long_period_contraction(Fs)
    prods = []
    for phi in range(per):
        M = np.eye(Fs.shape[1])
        for t in range(per):
            M = Fs[(phi + t) % per] @ M
        prods.append(M)
    prods = np.stack(prods)
    p = 1
    while p * per <= (1 << 22):
        nrm = float(np.max(induced_1norm(prods)))
        if nrm <= 0.5:
            return p * per, nrm
        if not np.isfinite(nrm):
            break
        prods, p = prods @ prods, 2 * p
    return 0, float("inf")


def _long_period_contraction(Fs: np.ndarray) -> tuple[int, float]:
    """The contraction of :func:`period_contraction` for a long period, in O(period) products.

    From phase phi, ``j + 1`` periods are ``Phi = Q_phi Pi^j S_phi`` with the prefix ``Q_phi =
    F(phi - 1) ... F(0)`` and the suffix ``S_phi = F(per - 1) ... F(phi)`` (``Pi = S_0`` the period
    product from phase 0), so ``||Phi||_1 <= c ||Pi^j||_1`` with ``c = max_phi ||Q_phi||_1 ||S_phi||_1``.
    """
    per, n = Fs.shape[0], Fs.shape[1]
    Q = np.empty((per, n, n))
    Q[0] = np.eye(n)
    for t in range(1, per):
        Q[t] = Fs[t - 1] @ Q[t - 1]
    S = np.empty((per, n, n))
    S[per - 1] = Fs[per - 1]
    for t in range(per - 2, -1, -1):
        S[t] = S[t + 1] @ Fs[t]
    c = float(np.max(induced_1norm(Q) * induced_1norm(S)))
    M, j = S[0].copy(), 1
    while (j + 1) * per <= (1 << 22) and np.isfinite(c):
        nrm = c * float(induced_1norm(M))
        if nrm <= 0.5:
            return (j + 1) * per, nrm
        if not np.isfinite(nrm):
            break
        M, j = M @ M, 2 * j
    return 0, float("inf")


def sequence_powers(Fs_T: np.ndarray, phase: int, T: int) -> np.ndarray:
    """Row-layout transitions from ``phase``, the products ``Fs_T[phase] @ (...) @ Fs_T[phase + t - 1]`` (mod period)."""
    per, n = Fs_T.shape[0], Fs_T.shape[1]
    out = np.empty((T, n, n))
    out[0] = np.eye(n)
    for t in range(1, T):
        out[t] = out[t - 1] @ Fs_T[(phase + t - 1) % per]
    return out
