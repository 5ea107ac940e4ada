"""Where the agents agree: the deviation the privacy noise adds to the network average.

With ``u_i = K sum_j a_ij (theta_j - xhat_i)`` and ``theta_j = xhat_j + eta_j`` the
estimates cancel in any weighted sum ``sum_i r_i u_i`` whose weights satisfy
``r^T L_G = 0`` (then ``sum_i r_i a_ij = r_j d_j``), so the weighted average
``xbar_r = sum_i r_i x_i`` obeys, exactly,

    xbar_r(k+1) = A xbar_r(k) + B K sum_j r_j d_j eta_j(k).

On an undirected graph ``r = 1/N``; on a digraph with a directed spanning tree r is the
network's ``left_vector`` (nonnegative, unique), and the agents agree on ``xbar_r``, not on
the plain mean.  Its deviation from the noiseless run,
``delta(k) = xbar_r(k) - xbar_r,0(k)``, is driven by ``w(k) = sum_j r_j d_j eta_j(k)``,
whose coordinates are independent with variance ``2 sum_j (r_j d_j c_j)^2 g_j^(2k)``
(Laplace noise of scale b has variance 2 b^2).  Everything here is therefore a sum over
agents of ``amplitude_j^2 phi(g_j)`` with ``amplitude_j = r_j d_j c_j`` and one unit
response ``phi`` that does not depend on the agent.

* :func:`agreement_msd`: ``E||delta(k)||^2`` by the covariance recursion
  ``S(k+1) = A S(k) A' + 2 s(k) G G'`` with ``G = B K``.
* :func:`agreement_offset`: on the unstable and marginal modes the noise is never undone:
  ``delta(k) - A^k zeta -> 0`` in mean square, where the offset ``zeta`` added to the
  initial condition has the covariance of a Stein equation per decay g (finite for every
  g < 1, marginal modes included, since ``rho(g A_u^-1) = g / min |lambda_u| < 1``).
* :func:`disagreement_ms` / :func:`disagreement_cost`: the noise part of
  ``E sum_i ||x_i(k) - mean_j x_j(k)||^2``; undirected graphs per Laplacian mode
  ``A - lambda_l B K`` (dense eigen-decomposition, N <= ``DENSE_SPECTRUM_LIMIT``),
  directed graphs by an eigenvector-free formula on the disagreement subspace
  (``(N - 1) n <= DIRECTED_DISAGREEMENT_LIMIT``; a directed Laplacian may be defective).
* :func:`unit_deviation` / :func:`deviation`: the measure that
  :func:`dpdesign.budget.offset_schedule.accuracy_schedule` minimises on the sound budget curve.

Coordinates: the protocol runs in ``z = T x`` for the reduced observer (the broadcast is
the n-dimensional ``[x1hat; y]`` in those coordinates), so A, B are ``(Abar, Bbar)`` there
and every quantity is mapped back to the plant's x by ``back = T^-1``.

References
----------
Zong et al., eqs. (1), (4), (6), (24), (26);
Theorem 2 (mean-square rate, full order) (consensus of the disagreement modes).
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from dpdesign.core.errors import DpdesignInputError, explain
from dpdesign.core.linalg import spectral_radius
from dpdesign.model.network.graph import DENSE_SPECTRUM_LIMIT, Network
from dpdesign.model.protocol import back_map

__all__ = [
    "MARGINAL_TOLERANCE", "AgreementOffset", "average_amplitude", "agreement_msd", "agreement_offset",
    "disagreement_ms", "disagreement_cost", "unit_deviation", "deviation",
    "DIRECTED_DISAGREEMENT_LIMIT",
]

#: Largest ``(N - 1) n`` for the directed disagreement (dense recursions of that order per step).
DIRECTED_DISAGREEMENT_LIMIT = 120

#: An eigenvalue of A counts as marginal when ``| |lambda| - 1 | <= MARGINAL_TOLERANCE``.
MARGINAL_TOLERANCE = 1e-9


def average_amplitude(network: Network, c: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
    """``r_j d_j c_j``: how much of agent j's noise reaches the weighted average.

    By default r is the network's ``left_vector`` (the agreement weights: 1/N on an
    undirected graph), or 1/N when it was not computed.
    """
    if weights is None:
        left = getattr(network, "left_vector", None)
        r = np.full(network.N, 1.0 / network.N) if left is None else np.asarray(left, dtype=float)
    else:
        r = np.asarray(weights, dtype=float)
    return r * network.degrees * np.asarray(c, dtype=float)


def _grouped(amplitude: np.ndarray, g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distinct decays and the summed squared amplitudes of each (agents sharing g share the response)."""
    gu, inv = np.unique(np.asarray(g, dtype=float), return_inverse=True)
    return gu, np.bincount(inv.ravel(), weights=np.asarray(amplitude, dtype=float) ** 2, minlength=gu.size)


def agreement_msd(A: np.ndarray, G: np.ndarray, amplitude: np.ndarray, g: np.ndarray, steps: int, *,
                  back: np.ndarray | None = None, start: int = 0) -> np.ndarray:
    """``E||back delta(k)||^2`` for k = 0..steps, exactly, by the covariance recursion.

    Parameters
    ----------
    A, G : the average's dynamics and input matrix ``G = B K`` (protocol coordinates).
    amplitude : (N,) ``r_j d_j c_j`` (see :func:`average_amplitude`).
    g : (N,) noise decays.
    steps : horizon.
    back : map to the plant's coordinates (``T^-1`` for the reduced observer).
    start : first noisy step of the schedule (``b_j(k) = c_j g_j^k`` for k >= start, 0 before).

    Returns
    -------
    (steps + 1,) array, starting at 0.
    """
    n = A.shape[0]
    M = back_map(back, n)
    gu, a2 = _grouped(amplitude, g)
    s = 2.0 * (gu[None, :] ** (2.0 * np.arange(steps)[:, None])) @ a2  # (steps,) input variance per coordinate
    s[: min(start, steps)] = 0.0  # noiseless steps of the schedule
    GG = G @ G.T
    S = np.zeros((n, n))
    out = np.zeros(steps + 1)
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(steps):
            S = A @ S @ A.T + s[k] * GG
            out[k + 1] = np.trace(M @ S @ M.T)
            if not np.isfinite(out[k + 1]):
                out[k + 1 :] = np.inf  # beyond the float range (unstable A): the deviation is that large
                break
    return out


@dataclass(frozen=True, eq=False)
class _Split:
    """Real Schur split of A: unstable-or-marginal block S11 first, with the oblique projector onto it."""

    Qu: np.ndarray  # (n, nu) basis of the unstable invariant subspace
    S11: np.ndarray  # (nu, nu)
    Eu: np.ndarray  # (nu, n): coordinates on Qu along the stable invariant subspace
    moduli: np.ndarray  # |eigenvalues| of S11


def _split(A: np.ndarray) -> _Split:
    n = A.shape[0]
    S, Q, nu = scipy.linalg.schur(A, output="real", sort=lambda re, im: np.hypot(re, im) >= 1.0 - MARGINAL_TOLERANCE)
    S11, S12, S22 = S[:nu, :nu], S[:nu, nu:], S[nu:, nu:]
    # Y with S11 Y - Y S22 = -S12 block-diagonalises S; the unstable coordinate of v is (Q'v)_u - Y (Q'v)_s.
    Y = scipy.linalg.solve_sylvester(S11, -S22, -S12) if 0 < nu < n else np.zeros((nu, n - nu))
    Eu = np.hstack([np.eye(nu), -Y]) @ Q.T
    return _Split(Q[:, :nu], S11, Eu, np.abs(np.linalg.eigvals(S11)) if nu else np.zeros(0))


@dataclass(frozen=True, eq=False)
class AgreementOffset:
    """The shift the noise adds to the agreement's initial condition on the unstable and marginal modes.

    Attributes
    ----------
    covariance : (n, n) ``E zeta zeta'`` in the plant's coordinates; ``delta(k) - A^k zeta -> 0``.
    mean_square : ``E||zeta||^2`` (trace of ``covariance``).
    kind : "stable" (A Schur: no offset, the deviation tends to 0), "marginal" (every
        non-stable eigenvalue is a semisimple 1: the deviation tends to ``limit``),
        "oscillating" (semisimple unit-modulus eigenvalues other than 1: bounded, no limit),
        "unstable" (``|lambda| > 1`` or a Jordan block on the unit circle: the deviation grows
        like the noiseless trajectory does).
    limit : ``lim E||delta(k)||^2`` where it exists (0, a finite value, or inf), else None.
    dimension : dimension of the unstable-or-marginal invariant subspace.
    """

    covariance: np.ndarray
    mean_square: float
    kind: str
    limit: float | None
    dimension: int


def _from_start(X: np.ndarray, g: float, Si: np.ndarray, start: int) -> np.ndarray:
    """The Stein sum without its first ``start`` terms: ``sum_{t >= s} (g Si)^t Y (g Si)^t' = (g Si)^s X (g Si)^s'``."""
    if start == 0:
        return X
    P = np.linalg.matrix_power(g * Si, start)
    return P @ X @ P.T


def _offset_unit(split: _Split, G: np.ndarray, M: np.ndarray, g: float, start: int = 0) -> float:
    """``2 tr(M Qu X Qu' M')`` with ``X = sum_{t >= start} g^2t S11^-(t+1) H H' S11^-(t+1)'``, ``H = Eu G`` (a Stein equation)."""
    Si = np.linalg.inv(split.S11)
    H = Si @ split.Eu @ G
    X = _from_start(scipy.linalg.solve_discrete_lyapunov(g * Si, H @ H.T), g, Si, start)
    P = M @ split.Qu
    return float(2.0 * np.trace(P @ X @ P.T))


def _offset_covariance(split: _Split, G: np.ndarray, M: np.ndarray, gu: np.ndarray, a2: np.ndarray, start: int = 0) -> np.ndarray:
    n = M.shape[0]
    if split.S11.size == 0:
        return np.zeros((n, n))
    Si = np.linalg.inv(split.S11)
    H = Si @ split.Eu @ G
    X = sum(2.0 * w * _from_start(scipy.linalg.solve_discrete_lyapunov(gj * Si, H @ H.T), gj, Si, start) for gj, w in zip(gu, a2))
    P = M @ split.Qu
    cov = P @ X @ P.T
    return (cov + cov.T) / 2


def _limit_kind(split: _Split) -> str:
    if split.S11.size == 0:
        return "stable"
    if np.any(split.moduli > 1.0 + MARGINAL_TOLERANCE):
        return "unstable"
    if not _semisimple(split.S11):
        return "unstable"  # a Jordan block on the unit circle grows polynomially
    return "marginal" if np.allclose(split.S11, np.eye(split.S11.shape[0]), atol=1e-8) else "oscillating"


def _semisimple(S: np.ndarray, *, cluster: float = 1e-6, rank_tol: float = 1e-8) -> bool:
    """Every eigenvalue's geometric multiplicity equals its algebraic one (rank test per cluster).

    Eigenvalues of a Jordan block are computed to about sqrt(machine epsilon), hence the
    cluster radius; the rank of ``S - lambda I`` is taken relative to ``max(1, ||S||)``.
    """
    nu = S.shape[0]
    lam = np.linalg.eigvals(S)
    tol = rank_tol * max(1.0, float(np.linalg.norm(S, 2)))
    seen = np.zeros(nu, dtype=bool)
    for i in range(nu):
        if seen[i]:
            continue
        near = np.abs(lam - lam[i]) < cluster
        seen |= near
        centre = lam[near].mean()
        geometric = nu - np.linalg.matrix_rank(S - centre * np.eye(nu), tol=tol)
        if geometric < int(near.sum()):
            return False
    return True


def agreement_offset(A: np.ndarray, G: np.ndarray, amplitude: np.ndarray, g: np.ndarray, *,
                     back: np.ndarray | None = None, start: int = 0) -> AgreementOffset:
    """Covariance of the offset the noise adds to the agreement on the unstable and marginal modes.

    ``zeta = Qu sum_t S11^-(t+1) Eu G w(t)`` (real Schur form, unstable block first), so per
    distinct decay g its covariance solves ``X = (g S11^-1) X (g S11^-1)' + S11^-1 H H' S11^-T``.  A schedule
    that starts at step s (``w(t) = 0`` for t < s) keeps the terms t >= s: ``(g S11^-1)^s X (g S11^-1)^s'``,
    so the step-t term carries ``b(t)^2`` and dropping k = 0 removes the largest one.

    Returns
    -------
    AgreementOffset
    """
    n = A.shape[0]
    M = back_map(back, n)
    split = _split(np.asarray(A, dtype=float))
    gu, a2 = _grouped(amplitude, g)
    cov = _offset_covariance(split, G, M, gu, a2, start)
    kind = _limit_kind(split)
    ms = float(np.trace(cov))
    limit = {"stable": 0.0, "marginal": ms, "oscillating": None, "unstable": float("inf") if ms > 0 else 0.0}[kind]
    return AgreementOffset(cov, ms, kind, limit, int(split.S11.shape[0]))


# --------------------------------------------------------------------------- disagreement


#: The Laplacian modes of each network already decomposed (a frozen Network is hashed by identity; entries go with it).
_MODES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _modes(network: Network) -> tuple[np.ndarray, np.ndarray]:
    """Laplacian eigenvalues l >= 2 and the squared entries of ``U' A_G`` (rows: modes, columns: agents).

    Undirected graphs only: the modes are orthogonal, so the disagreement splits over them.
    One dense eigen-decomposition per network: the (read-only) result is kept with the
    frozen network, so ``disagreement_ms`` and ``disagreement_cost`` of one verify share it.
    """
    cached = _MODES.get(network)
    if cached is None:
        cached = _MODES[network] = _laplacian_modes(network)
    return cached


def _laplacian_modes(network: Network) -> tuple[np.ndarray, np.ndarray]:
    if network.N > DENSE_SPECTRUM_LIMIT:
        raise DpdesignInputError(explain("network", f"at most {DENSE_SPECTRUM_LIMIT} agents for the disagreement cost",
                                         f"N = {network.N}", "It needs the whole Laplacian eigen-decomposition; use a smaller graph."))
    lap = network.laplacian.toarray()
    lam, U = np.linalg.eigh(lap)
    W = (U.T @ network.adjacency.toarray()) ** 2
    lam, W = lam[1:], W[1:]
    lam.setflags(write=False)
    W.setflags(write=False)
    return lam, W


@dataclass(frozen=True, eq=False)
class _Subspace:
    """The disagreement of a (directed) graph in coordinates ``w = W' x`` of ``r^perp``.

    ``x - 1 xbar_r`` lies in ``r^perp`` (``r' L = 0``), which L maps into itself, so with an
    orthonormal basis W of it the disagreement obeys ``w+ = (I (x) A - Lw (x) G) w + (Y (x) G) eta``
    with ``Lw = W' L W`` (its eigenvalues are L's nonzero ones) and
    ``Y = W' (I - 1 r') A_G``; the measured quantity ``x_i - mean_j x_j`` is ``(Pi W (x) I) w``
    with ``Pi = I - 11'/N``.  No eigenvectors are needed, so defective Laplacians are fine.
    """

    F: np.ndarray  # ((N-1) n, (N-1) n) closed loop of w
    Y: np.ndarray  # (N-1, N) noise map
    R: np.ndarray  # (N-1, N-1) W' Pi W: the measure's weight


def _subspace(network: Network, A: np.ndarray, G: np.ndarray) -> _Subspace:
    N, n = network.N, A.shape[0]
    if (N - 1) * n > DIRECTED_DISAGREEMENT_LIMIT:
        raise DpdesignInputError(explain(
            "network", f"(N - 1) n <= {DIRECTED_DISAGREEMENT_LIMIT} for the disagreement of a directed graph",
            f"N = {N}, n = {n}", "The directed formula runs dense recursions of order (N - 1) n; use a smaller graph "
                                 "or estimate the disagreement with dpdesign.simulate."))
    r = np.asarray(network.left_vector, dtype=float)
    W = scipy.linalg.null_space(r[None, :])  # (N, N - 1), orthonormal
    lap = network.laplacian.toarray()
    adj = network.adjacency.toarray()
    Y = W.T @ adj - np.outer(W.T @ np.ones(N), r @ adj)
    Z = W - np.ones((N, 1)) @ W.mean(axis=0, keepdims=True)  # Pi W
    F = np.kron(np.eye(N - 1), A) - np.kron(W.T @ lap @ W, G)
    return _Subspace(F, Y, Z.T @ Z)


def _directed_inputs(sub: _Subspace, G: np.ndarray, c: np.ndarray, g: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """Distinct decays and, per decay, ``(Y C_g^2 Y') (x) G G'`` (C_g: the c_j of the agents with that decay)."""
    gu, inv = np.unique(np.asarray(g, dtype=float), return_inverse=True)
    c2 = np.asarray(c, dtype=float) ** 2
    GG = G @ G.T
    blocks = []
    for l in range(gu.size):
        w = np.where(inv.ravel() == l, c2, 0.0)
        blocks.append(np.kron((sub.Y * w) @ sub.Y.T, GG))
    return gu, blocks


def _directed_ms(A: np.ndarray, G: np.ndarray, network: Network, c: np.ndarray, g: np.ndarray, steps: int,
                 Mb: np.ndarray, start: int = 0) -> np.ndarray:
    sub = _subspace(network, A, G)
    gu, blocks = _directed_inputs(sub, G, c, g)
    Q = np.kron(sub.R, Mb.T @ Mb)
    S = np.zeros_like(sub.F)
    out = np.zeros(steps + 1)
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(steps):
            S = sub.F @ S @ sub.F.T + (k >= start) * sum(2.0 * gl ** (2.0 * k) * Wl for gl, Wl in zip(gu, blocks))
            out[k + 1] = float(np.sum(Q * S))
            if not np.isfinite(out[k + 1]):
                out[k + 1:] = np.inf
                break
    return out


def _directed_cost(A: np.ndarray, G: np.ndarray, network: Network, c: np.ndarray, g: np.ndarray, Mb: np.ndarray,
                   start: int = 0) -> float:
    sub = _subspace(network, A, G)
    if spectral_radius(sub.F) >= 1.0:
        return float("inf")
    gu, blocks = _directed_inputs(sub, G, c, g)
    # sum_k S(k) solves one Stein equation whose input sums 2 W_g sum_{k >= start} g^2k = 2 W_g g^(2 start) / (1 - g^2)
    X = scipy.linalg.solve_discrete_lyapunov(sub.F, sum(2.0 * gl ** (2 * start) / (1.0 - gl**2) * Wl for gl, Wl in zip(gu, blocks)))
    return float(np.sum(np.kron(sub.R, Mb.T @ Mb) * X))


def disagreement_ms(A: np.ndarray, G: np.ndarray, network: Network, c: np.ndarray, g: np.ndarray, steps: int, *,
                    back: np.ndarray | None = None, start: int = 0) -> np.ndarray:
    """Noise part of ``E sum_i ||back (x_i(k) - mean_j x_j(k))||^2``, k = 0..steps.

    In Laplacian modes ``U' x``, mode l evolves by ``A - lambda_l G`` driven by
    ``(U' A_G eta)_l``, whose coordinates have variance ``2 sum_j (U' A_G)_lj^2 c_j^2 g_j^2k``;
    the estimation errors do not see the noise (u is known to the observer), so only the
    diagonal blocks of the mode covariance are needed, one n x n recursion per mode.
    Directed graphs: the covariance recursion of the disagreement subspace (see
    :class:`_Subspace`), for ``(N - 1) n <= DIRECTED_DISAGREEMENT_LIMIT``.
    """
    n = A.shape[0]
    Mb = back_map(back, n)
    if network.directed:
        return _directed_ms(A, G, network, c, g, steps, Mb, start)
    lam, W = _modes(network)
    gu, inv = np.unique(np.asarray(g, dtype=float), return_inverse=True)
    onehot = np.zeros((network.N, gu.size))
    onehot[np.arange(network.N), inv.ravel()] = np.asarray(c, dtype=float) ** 2
    Wg = W @ onehot  # (modes, distinct g)
    Ml = A[None] - lam[:, None, None] * G[None]
    GG = G @ G.T
    S = np.zeros((lam.size, n, n))
    out = np.zeros(steps + 1)
    for k in range(steps):
        v = 2.0 * Wg @ gu ** (2.0 * k) * (k >= start)  # no noise before the schedule's start
        S = Ml @ S @ Ml.transpose(0, 2, 1) + v[:, None, None] * GG[None]
        out[k + 1] = np.einsum("ij,ljk,ik->", Mb, S, Mb)
    return out


def disagreement_cost(A: np.ndarray, G: np.ndarray, network: Network, c: np.ndarray, g: np.ndarray, *,
                      back: np.ndarray | None = None, start: int = 0) -> float:
    """``sum_k`` of :func:`disagreement_ms` over k >= 0: one Stein equation per distinct Laplacian eigenvalue.

    inf when a disagreement mode ``A - lambda_l G`` is not Schur.  Directed graphs: one
    Stein equation on the disagreement subspace.
    """
    Mb = back_map(back, A.shape[0])
    if network.directed:
        return _directed_cost(A, G, network, c, g, Mb, start)
    lam, W = _modes(network)
    gg = np.asarray(g, dtype=float)
    weight = 2.0 * W @ (np.asarray(c, dtype=float) ** 2 * gg ** (2 * start) / (1.0 - gg**2))  # sum_{k >= start} g^2k
    keys, inv = np.unique(np.round(lam, 10), return_inverse=True)
    per = np.bincount(inv.ravel(), weights=weight, minlength=keys.size)
    total = 0.0
    GG = G @ G.T
    for value, wt in zip(keys, per):
        Ml = A - value * G
        if spectral_radius(Ml) >= 1.0:
            return float("inf")
        P = scipy.linalg.solve_discrete_lyapunov(Ml, GG)
        total += wt * float(np.trace(Mb @ P @ Mb.T))
    return total


# --------------------------------------------------------------------------- the accuracy objective


def unit_deviation(A: np.ndarray, G: np.ndarray, *, back: np.ndarray | None = None, steps: int | None = None, start: int = 0):
    """``(kind, phi)``: the deviation is ``sum_j amplitude_j^2 phi(g_j)`` for one of three measures.

    * ``steps`` given: ``E||delta(steps)||^2`` ("msd at k = steps");
    * A with unstable or marginal modes: ``E||zeta||^2``, the mean-square offset ("offset");
    * A Schur: ``sum_k E||delta(k)||^2`` ("energy").

    ``phi`` maps an array of decays to an array of unit responses; ``start`` is the schedule's
    first noisy step (the terms before it are dropped).
    """
    n = A.shape[0]
    M = back_map(back, n)
    if steps is not None:
        q = np.empty(steps)
        P = G.copy()
        for s in range(steps):  # q_s = ||M A^s G||_F^2
            q[s] = np.sum((M @ P) ** 2)
            P = A @ P
        powers = np.arange(steps)

        def phi_h(g: np.ndarray) -> np.ndarray:
            return 2.0 * (np.asarray(g, dtype=float)[:, None] ** (2.0 * powers[None, :]) * (powers >= start)[None, :]) @ q[::-1]

        return f"msd at k = {steps}", phi_h
    split = _split(np.asarray(A, dtype=float))
    if split.S11.size:
        return "offset", lambda g: np.array([_offset_unit(split, G, M, float(x), start) for x in np.atleast_1d(g)])
    P = scipy.linalg.solve_discrete_lyapunov(A, G @ G.T)
    base = 2.0 * float(np.trace(M @ P @ M.T))
    return "energy", lambda g: base * np.asarray(g, dtype=float) ** (2 * start) / (1.0 - np.asarray(g, dtype=float) ** 2)


def deviation(A: np.ndarray, G: np.ndarray, amplitude: np.ndarray, g: np.ndarray, *, back: np.ndarray | None = None,
              horizon: int | None = None, start: int = 0) -> tuple[str, float]:
    """The measure :func:`dpdesign.budget.offset_schedule.accuracy_schedule` minimises, for given amplitudes and decays."""
    kind, phi = unit_deviation(A, G, back=back, steps=horizon, start=start)
    gu, a2 = _grouped(amplitude, g)
    return kind, float(np.sum(a2 * phi(gu)))
