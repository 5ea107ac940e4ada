"""The time loop of one chunk of trials as one block product per step (outputs measured from the plant).

Each agent of each trial is one row ``[x | e | s]`` of an (N, trials, width) array (its
state, its estimation error ``e = x - xhat`` and what the coupling contributes) and the
step is one product with the matrix of :func:`~dpdesign.model.protocol.step_blocks`.
What it needs from the network is ``s``, the coupling through ``Kp``::

    s_i = sum_j a_ij w_j - d_i v_i,   w_j = theta_j Kp = v_j + c_j g_j^k (eta_j Kp),   v_i = xhat_i Kp,

one sparse product with ``[A_G, -D]`` on ``[w; v]``, ``r`` columns per trial (``r`` is
the number of inputs K drives, when fewer than the n states).  The noise is mapped by
``Kp`` in the layout it is drawn in (trial, agent), so only those ``r`` columns are
transposed.  This is the protocol of :mod:`~dpdesign.model.protocol` when the outputs are
the plant's own (``y = C x``); runs with exogenous or offset outputs take the
per-equation loop of :mod:`~dpdesign.analysis.simulation.chunk`.  The noise is the same
stream; the results agree with that loop to rounding.  Every product has a shape fixed by
the run (fixed BLAS row blocks, a CSR product summing each row in order), so a trial's
result does not depend on the chunk it runs in.

References
----------
Zong et al., eqs. (1), (3), (4), (6), (24), (25).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from dpdesign.model.protocol import StepBlocks, matmul_rows_into, step_blocks

__all__ = ["initial_rows", "run_fused"]


def _width(n: int, p: int, r: int) -> int:
    """Row length of the block product: ``n + p + r``, except 7 -> 8 (OpenBLAS runs (rows, 8) @ (8, 8) faster than 7)."""
    need = n + p + r
    return 8 if need == 7 else need


def initial_rows(S: StepBlocks, x0: np.ndarray, xhat0: np.ndarray, Tc: int) -> np.ndarray:
    """(N, Tc, width) rows at step 0: every trial at ``x0`` with estimate ``xhat0`` ((N, n) each)."""
    Z = np.zeros((x0.shape[0], Tc, S.width))
    Z[:, :, S.x] = x0[:, None, :]
    Z[:, :, S.e] = (x0 - xhat0)[:, None, : S.p]
    Z[:, :, S.s] = (xhat0 @ S.Kp)[:, None, :]
    return Z


def estimates(S: StepBlocks, rows: np.ndarray) -> np.ndarray:
    """``xhat = x - [e, 0]`` of (..., width) rows."""
    xhat = np.array(rows[..., S.x])
    xhat[..., : S.p] -= rows[..., S.e]
    return xhat


def _column_squares(Z: np.ndarray) -> np.ndarray:
    """(Tc, width): ``sum_i Z[i, t, c]^2`` (over agents: one pass, rows contiguous)."""
    flat = Z.reshape(Z.shape[0], -1)
    return np.einsum("ij,ij->j", flat, flat).reshape(Z.shape[1], Z.shape[2])


def _items(a: np.ndarray, cols: slice) -> np.ndarray:
    """The columns ``cols`` of the rows of ``a`` (..., width) as one opaque item per row (copies run per item, not per float)."""
    width = cols.stop - cols.start
    return a.reshape(-1, a.shape[-1])[:, cols].view(np.dtype((np.void, 8 * width)))[:, 0]


def run_fused(job: Any, coupling: Callable, noise: Any, tick: Callable[[], None] | None = None):
    """Simulate trials [t0, t1) of ``job`` (a :class:`~dpdesign.analysis.simulation.chunk.Chunk`).

    ``coupling(k, wv)`` is ``sum_j a_ij(k) w_j - d_i(k) v_i`` as an (N, Tc * r) array, from
    the (2N, Tc, r) array ``wv`` holding ``w`` (rows ``[0, N)``) over ``v`` (rows ``[N, 2N)``);
    ``noise`` is the chunk's stream.  Returns (cons, obs, xs, hs, ths) as the per-equation loop does.
    """
    P, N, Tc, steps = job.P, job.x0.shape[0], job.t1 - job.t0, job.steps
    n = P.A.shape[0]
    S = step_blocks(P)
    S = step_blocks(P, _width(n, S.p, S.r))
    r = S.r
    x0 = np.asarray(job.x0, float)
    # xhat(0) = 0, or [x1hat(0); y(0)] = [0; C x0] for the reduced observer (eq. (25))
    xhat0 = np.zeros_like(x0)
    if P.reduced:
        xhat0[:, P.p:] = x0 @ P.C.T
    Z = initial_rows(S, x0, xhat0, Tc)
    Znext = np.empty_like(Z)
    sel = slice(None) if job.agents is None else job.agents
    Na = N if job.agents is None else len(job.agents)
    keep = job.keep
    xs = np.empty((steps + 1, Na, Tc, n)) if keep else None
    hs = np.empty((steps + 1, Na, Tc, n)) if keep else None
    ths = np.empty((steps, Na, Tc, n)) if keep else None
    cons = np.empty((steps + 1, Tc))
    obs = np.empty((steps + 1, Tc))
    eta = np.empty((Tc, N, n))
    ek = np.empty((Tc, N, r))
    wv = np.empty((2 * N, Tc, r))
    w_items, v_items = _items(wv[:N], slice(0, r)).reshape(N, Tc), _items(wv[N:], slice(0, r))
    ek_items = _items(ek, slice(0, r)).reshape(Tc, N)
    shift = np.zeros((Tc, S.width))
    c, g = np.asarray(job.c, float), np.asarray(job.g, float)
    for k in range(steps + 1):
        sq = _column_squares(Z)
        obs[k] = sq[:, S.e].sum(axis=1)
        if job.recentre and k:  # x is its own deviation from the network mean (up to rounding)
            cons[k] = sq[:, S.x].sum(axis=1)
        else:
            x = np.ascontiguousarray(Z[:, :, S.x])
            x -= x.mean(axis=0)
            cons[k] = _column_squares(x).sum(axis=1)
            del x
        if keep:
            xs[k], hs[k] = Z[sel, :, S.x], estimates(S, Z[sel])
        if tick is not None:
            tick()
        if k == steps:
            break
        noise.next_trials(out=eta)  # (Tc, N, n) as drawn
        scale = c * g**k
        if keep:
            ths[k] = (eta[:, sel] * scale[sel, None]).transpose(1, 0, 2) + hs[k]
        matmul_rows_into(eta.reshape(-1, n), S.Kp, ek.reshape(-1, r))
        # contiguous inner loops only: the scale repeated per column, rows moved as items
        ek2 = ek.reshape(Tc, N * r)
        np.multiply(ek2, np.repeat(scale, r), out=ek2)
        np.copyto(w_items, ek_items.T)
        np.copyto(v_items, _items(Z, S.s))
        np.add(wv[:N], wv[N:], out=wv[:N])
        np.copyto(_items(Z, S.s), coupling(k, wv).view(np.dtype((np.void, 8 * r))).reshape(-1))
        matmul_rows_into(Z.reshape(-1, S.width), S.M, Znext.reshape(-1, S.width))
        Z, Znext = Znext, Z
        if job.recentre:
            # remove the agreement trajectory: every agent at the network mean m of x with an
            # exact estimate (e unchanged, v = xhat Kp shifted by m Kp)
            flat = Z.reshape(N, -1)
            mean = (np.add.reduce(flat, axis=0) / N).reshape(Tc, S.width)
            shift[:, S.x] = mean[:, S.x]
            shift[:, S.s] = mean[:, S.x] @ S.Kp
            flat -= shift.reshape(1, -1)
    return cons, obs, xs, hs, ths
