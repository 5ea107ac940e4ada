"""A long-horizon adversary for Gaussian designs: best-response ascent over the product of l1 balls.

:func:`~dpdesign.analysis.pairs.gaussian.search_gaussian_pair` searches a horizon of a few
hundred dy steps, which is too short where the secret fades slowly (``r = alpha / g`` near 1,
where a pair keeps adding to mu for thousands of steps).  This adversary searches a horizon
of ``K`` steps with ``r^K`` below ``tol``, in the scaled coordinates ``u(k) = g^-k dy(k) = m
r^k v(k)``, ``||v(k)||_1 <= 1`` (no overflow), from the difference equations alone:

    ``xt(k+1) = (F xt(k) + G u(k)) / g + E u(k+1)``,  ``xt(0) = 0``,  ``mu^2 = sum_k ||xt(k)||^2 + [released] ||u(k)||^2``

(``xt(k) = g^-k x(k)``, at c = 1).  mu is the norm of a linear map of v, so it is convex and
each **best response** ``v(k) <- sign(h_j(k)) e_j``, ``j = argmax_j |h_j(k)|``, with ``h`` the
gradient of ``mu^2 / 2`` (one adjoint pass), never decreases it.  Starts: pure frequencies on
every output (the worst input of a slowly fading pair is near one), the constant sequence and
random vertex sequences.  The best pair is priced again by the protocol's own run
(:func:`~dpdesign.analysis.pairs.losses.pair_sensitivities`), never by an accountant.

References
----------
Zong et al., Definition of adjacent outputs, Theorems 3 (differential privacy, full order) and 8 (differential privacy, reduced order).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dpdesign.analysis.pairs.losses import pair_sensitivities
from dpdesign.core.validation import as_rng
from dpdesign.privacy.dynamics import gain_privacy

__all__ = ["AscentPair", "ascend_along", "ascend_gaussian_pair"]

#: Most ascent rounds per start; frequencies of the pure-frequency starts.
_ROUNDS = 40
_FREQUENCIES = 48


@dataclass(frozen=True)
class AscentPair:
    """The best pair of :func:`ascend_gaussian_pair`: ``mu`` its sensitivity (the protocol's run), ``dy`` (K, q)."""

    agent: int
    mu: float
    dy: np.ndarray = field(repr=False)
    horizon: int
    starts: int


def _forward(A, B, E, released: bool, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """States ``xt(0..K-1)`` (S, K, n) and ``mu^2`` (S,) of scaled inputs U (S, K, q); A, B stacked by step mod their period."""
    S, K, q = U.shape
    per = A.shape[0]
    X = np.zeros((S, K, A.shape[1]))
    x = np.zeros((S, A.shape[1]))
    for k in range(K - 1):
        x = x @ A[k % per].T + U[:, k] @ B[k % per].T + U[:, k + 1] @ E.T
        X[:, k + 1] = x
    total = np.einsum("skn,skn->s", X, X) + (np.einsum("skq,skq->s", U, U) if released else 0.0)
    return X, total


def _gradient(A, B, E, released: bool, U: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Gradient of ``mu^2 / 2`` in U: ``p(k) = xt(k) + A(k)' p(k+1)``, ``dU(k) = B(k)' p(k+1) + [k >= 1] E' p(k) + [released] U(k)``."""
    S, K, q = U.shape
    per = A.shape[0]
    grad = U.copy() if released else np.zeros_like(U)
    p = np.zeros((S, A.shape[1]))
    for k in range(K - 1, -1, -1):
        grad[:, k] += p @ B[k % per]  # p holds p(k+1)
        p = X[:, k] + p @ A[k % per]
        if k >= 1:
            grad[:, k] += p @ E
    return grad


def _vertices(H: np.ndarray) -> np.ndarray:
    """The vertex ``sign(h_j) e_j``, ``j = argmax |h_j|``, of every step of H (S, K, q)."""
    j = np.argmax(np.abs(H), axis=2)
    out = np.zeros_like(H)
    S, K, _ = H.shape
    s_idx, k_idx = np.meshgrid(np.arange(S), np.arange(K), indexing="ij")
    out[s_idx, k_idx, j] = np.where(H[s_idx, k_idx, j] >= 0, 1.0, -1.0)
    return out


def _starts(K: int, q: int, gen: np.random.Generator, randoms: int) -> np.ndarray:
    k = np.arange(K)
    waves = [np.cos(w * k + phase) for w in np.linspace(0.0, np.pi, _FREQUENCIES) for phase in (0.0, np.pi / 4)]
    rows = []
    for j in range(q):
        for wave in waves:
            V = np.zeros((K, q))
            V[:, j] = wave
            rows.append(V)
    rows.extend(gen.standard_normal((randoms, K, q)))
    return _vertices(np.asarray(rows))


def _ascend(A, B, E, released: bool, r: float, K: int, gen: np.random.Generator, randoms: int) -> tuple[np.ndarray, float]:
    """The best vertex sequence V (K, q) of the ascent and its ``mu^2`` at m = c = 1."""
    env = r ** np.arange(K)
    V = _starts(K, B.shape[2], gen, randoms)
    best = np.full(V.shape[0], -np.inf)
    for _ in range(_ROUNDS):
        U = V * env[None, :, None]
        X, total = _forward(A, B, E, released, U)
        improved = total > best * (1 + 1e-13)
        best = np.maximum(best, total)
        if not np.any(improved):
            break
        V = np.where(improved[:, None, None], _vertices(_gradient(A, B, E, released, U, X) * env[None, :, None]), V)
    top = int(np.argmax(best))
    return V[top], float(best[top])


def _horizon(r: float, tol: float, most_steps: int) -> int:
    return int(min(most_steps, max(8, np.ceil(np.log(tol) / np.log(r)))))


def ascend_gaussian_pair(design, agent: int, *, rng=None, tol: float = 1e-7, randoms: int = 8,
                         most_steps: int = 20_000) -> AscentPair:
    """Best-response ascent for the adjacent pair of largest mu of ``agent`` of a fixed-graph design (module notes).

    ``tol``: the horizon K is the least with ``r^K <= tol`` (at most ``most_steps``);
    ``randoms``: random vertex starts besides the pure frequencies.
    """
    gen = as_rng(rng)
    priv = gain_privacy(design.system, design.network, design.K, design)
    dyn, j = priv.norms.dyn, int(priv.idx[agent])
    g, alpha, m = float(np.asarray(design.g)[agent]), float(design.alpha), float(design.m)
    K = _horizon(alpha / g, tol, most_steps)
    V, _ = _ascend(dyn.F[j][None] / g, dyn.G[j][None] / g, dyn.E[j], dyn.released, alpha / g, K, gen, randoms)
    dy = m * alpha ** np.arange(K)[:, None] * V
    mu = float(pair_sensitivities(design, agent, dy[None])[0])
    return AscentPair(agent, mu, dy, K, V.shape[0])


def ascend_along(dyn, signal, g: float, alpha: float, m: float = 1.0, *, rng=None, tol: float = 1e-7, randoms: int = 8,
                 most_steps: int = 20_000) -> float:
    """mu at c = 1 of the ascent's best pair along the periodic degree signal ``signal`` (indices into ``dyn``'s degrees).

    For switching classes (the adversary picks the signal): the pair is a real pair along a
    real signal, priced by the same recursion it was found with (a lower bound on the sup).
    """
    gen = as_rng(rng)
    idx = np.asarray(signal, dtype=int)
    K = _horizon(alpha / g, tol, most_steps)
    _, sq = _ascend(dyn.F[idx] / g, dyn.G[idx] / g, dyn.E[0], dyn.released, alpha / g, K, gen, randoms)
    return m * float(np.sqrt(sq))
