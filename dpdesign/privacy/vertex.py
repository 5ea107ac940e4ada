"""The vertex bound: the exact worst vertex sequence of the first J steps plus a proven rest.

Setting (``b = c g^k``, ``||dy(k)||_1 <= m alpha^k``; everything below at m = c = 1, the
loss is exactly proportional to m/c).  Write ``dy(s) = alpha^s v(s)`` with ``||v(s)||_1 <= 1``
and ``r = alpha/g < 1``.  The estimate difference is ``beta(k) = [x(k); R dy(k)]`` with
``x(k) = sum_{s <= k} H(k - s) dy(s)``, ``H(0) = E``, ``H(t) = F^(t-1) (G + F E)`` for an
interior input and, for ``s = 0`` only, ``H_0(0) = 0``, ``H_0(t) = F^(t-1) G`` (y(0) enters
through G alone; full order: E = 0 and both coincide).  The loss of the pair is

    ``ell(v) = sum_k g^-k ||x(k)||_1 + [released] sum_k r^k ||v(k)||_1``.

**Proposition (soundness).**  Let ``a_{s,j}`` be the response of ``v(s) = e_j`` weighted by
``g^-k`` and cut at the horizon H (a vector over k < H), ``W_J`` the maximum of
``||sum_{s<J} sigma_s a_{s,j_s}||_1`` over vertex sequences (``j_s`` an output, ``sigma_s = +-1``),
``tau(t) = sum_{k >= t} g^-k ||H(k)||_1`` (the triangle tail of one input), and ``V*`` the
worst loss of an all-interior pair.  Then every adjacent pair loses at most

    ``W_J + rel_J + sum_{s<J} r^s tau(H - s) + r^J V*``,  ``rel_J = [released] sum_{k<J} r^k``,

and ``V* <= (W_J^int + rel_J + tail^int) / (1 - r^J)``.

*Proof.*  Split dy into its first J inputs and the rest; by the triangle inequality the
x-part of the loss is at most the x-loss of the first J inputs plus that of the rest.
(i) The x-loss of the first J inputs is a convex function of (v(0), ..., v(J-1)) on a
product of l1 balls, so it is maximal at a product of vertices ``v(s) = +-e_j``.  Its
part at k < H is ``||sum_s sigma_s a_{s,j_s}||_1 <= W_J``; its part at k >= H is at most
``sum_s r^s tau(H - s)`` (triangle inequality).  The released part of these inputs is
``sum_{k<J} r^k ||v(k)||_1 <= rel_J``.  (ii) The system is time invariant after s = 0, and
``g^-(J+k) alpha^(J+s) = r^J g^-k alpha^s``: the loss of the inputs s >= J is r^J times the
loss of an all-interior pair (the shifted v(J + .)), at most ``r^J V*``.  Applied to an
all-interior pair this gives ``V* <= A + r^J V*`` with V* finite (g > rho(F), g > alpha),
hence the second claim.  The tails tau come from :meth:`ImpulseNorms.weighted_tail`,
proven bounds.  QED.

The result is also capped by the triangle bound (both are upper bounds), and the best
vertex sequence found is a real adjacent pair, so the bound comes with a lower bound.

``W_J`` is found by branch and bound over the (2q)^J vertex sequences: a node fixes
v(0..d-1) and its partial sum S; the free inputs d..J-1 contribute at most ``r^d W_(J-d)``
(the same argument as (ii) on the cut horizon), so the node is pruned when
``||S||_1 + r^d W_(J-d) <= incumbent``.  The values ``W_1, ..., W_J`` are computed in
that order (each bounds the next, a "Russian doll" search) and each search starts from
the previous optimum extended greedily and improved by coordinate ascent.  Nodes are
expanded in vectorised batches, best bound first; if the node budget runs out the bound
returned is the largest bound of any open node, still sound.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dpdesign.privacy.neighbouring import Neighbouring
from dpdesign.privacy.impulse import ImpulseNorms
from dpdesign.privacy.triangle import triangle_parts

__all__ = ["VertexBound", "vertex_exponential", "vertex_bound", "vertex_response"]

#: Steps searched exactly: the least J with r^J <= _R_TOL, within [1, _J_MAX].
_R_TOL = 1e-3
_J_MAX = 80
#: Response horizon: until the triangle tail of one input is below _H_TOL of its total.
_H_TOL = 1e-6
_H_MIN, _H_MAX = 32, 4096
#: Node budget of one branch and bound; beyond it the open nodes' bounds are returned.
_NODE_BUDGET = 60_000
#: Children expanded per batch (memory: batch x 2q x H n doubles).
_BATCH = 256
#: Pruning slack: a node survives only if its bound beats the incumbent by this factor.
_PRUNE = 1e-12
#: Memory caps, in doubles: the J shifted responses, and the queued nodes of one search.
_VEC_DOUBLES = 1 << 23
_QUEUE_DOUBLES = 1 << 24


@dataclass(frozen=True)
class VertexBound:
    """The vertex bound of one (degree, g) at m = c = 1.

    Attributes
    ----------
    value : the sound bound (capped by the triangle bound).
    lower : loss of the best vertex pair found (a lower bound on the worst pair).
    triangle : the triangle bound, for comparison.
    interior : the bound on an all-interior pair (the onset case), at most its triangle bound.
    J, H : steps searched exactly and response horizon.
    nodes : branch-and-bound nodes expanded; ``exact`` False if the budget ran out.
    outputs, signs : the best vertex sequence, ``dy(s) = signs[s] alpha^s e_{outputs[s]}``.
    """

    value: float
    lower: float
    triangle: float
    interior: float
    J: int
    H: int
    nodes: int
    exact: bool
    outputs: np.ndarray
    signs: np.ndarray


def vertex_exponential(norms: ImpulseNorms, idx: np.ndarray, g: np.ndarray, neighbouring: Neighbouring) -> np.ndarray:
    """Sound epsilon at c = 1 for each (degree ``idx[i]``, decay ``g[i]``) pair (g in the domain).

    With ``max_onset = K0``: ``max(V, g^-K0 V_interior)``, as for the triangle bound.
    """
    out = np.empty(len(g))
    for i, (j, gi) in enumerate(zip(np.asarray(idx), np.asarray(g, dtype=float))):
        vb = vertex_bound(norms, int(j), float(gi), neighbouring)
        # g^-K0 overflows to inf for absurd onsets: that is the honest value, not a warning.
        with np.errstate(over="ignore"):
            onset_factor = float(np.exp(-neighbouring.max_onset * np.log(gi))) if neighbouring.max_onset else 1.0
        out[i] = max(vb.value, vb.interior * onset_factor) if neighbouring.max_onset else vb.value
    return out


def choose_exact_steps(r: float, *, most: int = _J_MAX) -> int:
    """Steps J searched exactly: until ``r^J`` falls below ``_R_TOL`` (r = alpha / g), at most ``most``."""
    return int(min(most, max(1, np.ceil(np.log(_R_TOL) / np.log(r)))))


def choose_horizon(norms: ImpulseNorms, j: int, g: float, J: int, *, tol: float = _H_TOL) -> int:
    """Least power of two H >= J + _H_MIN whose one-input triangle tail beyond H - J is below ``tol`` of the total."""
    total = norms.weighted_sum("lag", np.array([g]), np.array([j]))[0]
    H = _H_MIN
    while H < J + _H_MIN:
        H *= 2
    while H < _H_MAX and norms.weighted_tail("lag", g, j, H - J)[0] > tol * total:
        H *= 2
    return H


def vertex_response(F: np.ndarray, X: np.ndarray, E0: np.ndarray, g: float, H: int) -> np.ndarray:
    """``g^-t`` times the x-response to ``v = e_j`` at time 0, t < H: an (q, H n) array, time-major.

    ``t = 0``: ``E0 e_j``; ``t >= 1``: ``g^-t F^(t-1) X e_j``, computed as ``(F/g)^(t-1) X / g``
    by doubling (no overflow: rho(F/g) < 1).
    """
    n, q = X.shape
    Fg = F / g
    out = np.empty((H, n, q))
    out[0] = E0
    if H > 1:
        blocks = [X[None] / g]  # t = 1
        power = Fg.copy()  # (F/g)^len(done)
        done = 1
        while done < H - 1:
            nxt = np.einsum("ij,tjk->tik", power, np.concatenate(blocks))[: H - 1 - done]
            blocks.append(nxt)
            done += nxt.shape[0]
            power = power @ power
        out[1:] = np.concatenate(blocks)[: H - 1]
    return np.ascontiguousarray(out.transpose(2, 0, 1).reshape(q, H * n))


def _shifted(base: np.ndarray, s: int, n: int, r: float) -> np.ndarray:
    """``a_{s,j}``: base delayed by s steps (n entries each) and scaled by r^s."""
    q, L = base.shape
    out = np.zeros((q, L))
    out[:, s * n :] = base[:, : L - s * n] * r**s
    return out


def _local_search(vecs: list[np.ndarray], outs: np.ndarray, signs: np.ndarray, sweeps: int = 6) -> tuple[np.ndarray, np.ndarray, float]:
    """Coordinate ascent over steps: each step's vertex replaced by its best given the others."""
    outs, signs = outs.copy(), signs.copy()
    S = sum(signs[s] * vecs[s][outs[s]] for s in range(len(outs)))
    best = float(np.abs(S).sum())
    for _ in range(sweeps):
        improved = False
        for s in range(len(outs)):
            rest = S - signs[s] * vecs[s][outs[s]]
            cand = np.concatenate([rest[None] + vecs[s], rest[None] - vecs[s]])  # (2q, L)
            vals = np.abs(cand).sum(axis=1)
            k = int(np.argmax(vals))
            if vals[k] > best * (1 + 1e-14):
                q = vecs[s].shape[0]
                outs[s], signs[s] = k % q, (1.0 if k < q else -1.0)
                S, best, improved = cand[k], float(vals[k]), True
        if not improved:
            break
    return outs, signs, best


def _greedy_extend(vecs: list[np.ndarray], outs: np.ndarray, signs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Extend a vertex sequence to len(vecs) steps, each new step the best given the ones before."""
    d0 = len(outs)
    outs = np.concatenate([outs, np.zeros(len(vecs) - d0, int)]).astype(int)
    signs = np.concatenate([signs, np.ones(len(vecs) - d0)])
    S = sum((signs[s] * vecs[s][outs[s]] for s in range(d0)), np.zeros(vecs[0].shape[1]))
    q = vecs[0].shape[0]
    for s in range(d0, len(vecs)):
        cand = np.concatenate([S[None] + vecs[s], S[None] - vecs[s]])
        k = int(np.argmax(np.abs(cand).sum(axis=1)))
        outs[s], signs[s] = k % q, (1.0 if k < q else -1.0)
        S = cand[k]
    return outs, signs


def _branch_and_bound(vecs: list[np.ndarray], rest: np.ndarray, r: float, start: tuple[np.ndarray, np.ndarray],
                      budget: int) -> tuple[float, float, np.ndarray, np.ndarray, int, bool]:
    """max over vertex sequences of ``||sum_s sigma_s vecs[s][j_s]||_1``; rest[k] bounds k free interior steps.

    Returns (upper, lower, outputs, signs, nodes, exact): upper = lower when the search finished.
    Open nodes wait in one queue per depth; the deepest queue is served first, up to
    _BATCH nodes at a time, so memory stays near J _BATCH 2q H n doubles.
    """
    J = len(vecs)
    q, L = vecs[0].shape
    outs, signs, inc = _local_search(vecs, *start)
    best = (outs, signs)
    labels = {sg: np.array([(j, s) for s in sg for j in range(q)], dtype=float) for sg in ((1.0,), (1.0, -1.0))}
    # queues[d]: list of (S (b, L), choices (b, d, 2), bound (b,)) waiting at depth d.
    queues: list[list[tuple[np.ndarray, np.ndarray, np.ndarray]]] = [[] for _ in range(J)]
    queues[0].append((np.zeros((1, L)), np.zeros((1, 0, 2)), np.array([np.inf])))
    nodes = 0
    while True:
        live = [d for d in range(J) if queues[d]]
        if not live:
            return inc, inc, best[0], best[1], nodes, True
        queued = sum(e[0].shape[0] for qd in queues for e in qd)
        if nodes >= budget or queued * L > _QUEUE_DOUBLES:
            open_bound = max(float(np.max(b)) for qd in queues for (_, _, b) in qd)
            return max(inc, open_bound), inc, best[0], best[1], nodes, False
        d = live[-1]
        S, ch, bnd = _take(queues[d])
        keep = bnd > inc * (1 + _PRUNE)  # the incumbent may have risen since the node was queued
        if not np.any(keep):
            continue
        S, ch = S[keep], ch[keep]
        sgn = (1.0,) if d == 0 else (1.0, -1.0)  # ell(v) = ell(-v): fix the first sign
        kids = np.concatenate([S[:, None, :] + s * vecs[d][None] for s in sgn], axis=1).reshape(-1, L)
        vals = np.abs(kids).sum(axis=1)
        nodes += kids.shape[0]
        lab = labels[sgn]
        kch = np.concatenate([np.repeat(ch, len(lab), axis=0), np.tile(lab, (S.shape[0], 1))[:, None, :]], axis=1)
        top = int(np.argmax(vals))
        if vals[top] > inc:
            o, g_ = kch[top, :, 0].astype(int), kch[top, :, 1]
            inc = float(vals[top])
            if d + 1 < J:
                o, g_, inc = _local_search(vecs, *_greedy_extend(vecs, o, g_))
            best = (o, g_)
        if d + 1 == J:
            continue
        bound = vals + r ** (d + 1) * rest[J - d - 1]
        alive = np.flatnonzero(bound > inc * (1 + _PRUNE))
        if alive.size:
            queues[d + 1].append((kids[alive], kch[alive], bound[alive]))


def _take(queue: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Up to _BATCH nodes of one depth, best bounds first (the rest stays queued)."""
    S = np.concatenate([e[0] for e in queue])
    ch = np.concatenate([e[1] for e in queue])
    bnd = np.concatenate([e[2] for e in queue])
    queue.clear()
    if bnd.size > _BATCH:
        order = np.argsort(-bnd)
        now, later = order[:_BATCH], order[_BATCH:]
        queue.append((S[later], ch[later], bnd[later]))
        S, ch, bnd = S[now], ch[now], bnd[now]
    return S, ch, bnd


def _doll_sizes(J: int) -> list[int]:
    """Sizes solved exactly before J (1, J/4, J/2); other sizes get the recursion bound."""
    return sorted({1, max(1, J // 4), max(1, J // 2), J})


def vertex_bound(norms: ImpulseNorms, j: int, g: float, neighbouring: Neighbouring) -> VertexBound:
    """The vertex bound (module docstring) of degree row j at decay g, m = c = 1 times ``neighbouring.m``."""
    dyn = norms.dyn
    F, G, E = dyn.F[j], dyn.G[j], dyn.E[j]
    n, q = G.shape
    r = neighbouring.alpha / g
    J = choose_exact_steps(r)
    H = choose_horizon(norms, j, g, J)
    while J * q * H * n > _VEC_DOUBLES and (J > 8 or H > J + 1):
        # Large systems: fewer exact steps, then a shorter horizon; the proven remainders grow, soundness does not change.
        if J > 8:
            J //= 2
        else:
            H = max(J + 1, H // 2)
    tri_base, tri_int = (float(x[0]) * 1.0 for x in triangle_parts(norms, np.array([j]), np.array([g]), Neighbouring(1.0, neighbouring.alpha)))
    base_int = vertex_response(F, G + F @ E, E, g, H)
    vecs_int = [_shifted(base_int, s, n, r) for s in range(J)]
    # Triangle tails beyond H of each of the first J inputs (interior), proven.
    gs, ids = np.full(J, g), np.full(J, j)
    tails_int = norms.weighted_tail("lag", gs, ids, H - np.arange(J)) * r ** np.arange(J)
    rel = float(np.sum(r ** np.arange(J))) if dyn.released else 0.0
    # Russian doll: W[k] bounds the max over k interior steps (cut at H): exact at the sizes
    # of _doll_sizes, else the recursion W[k] <= W[a] + r^a W[k - a] of (ii).
    W = np.zeros(J + 1)
    exact_sizes = _doll_sizes(J)
    outs, signs = np.zeros(0, int), np.zeros(0)
    nodes, exact = 0, True
    for k in range(1, J + 1):
        known = [a for a in exact_sizes if a < k]
        W[k] = min((W[a] + r**a * W[k - a] for a in known), default=np.inf)
        if k in exact_sizes:
            start = _greedy_extend(vecs_int[:k], outs, signs)
            up, lo, outs, signs, nk, ok = _branch_and_bound(vecs_int[:k], W, r, start, _NODE_BUDGET)
            W[k], nodes, exact = min(W[k], up), nodes + nk, exact and ok
    lower_int = lo + rel
    interior = min(tri_int, (W[J] + rel + float(np.sum(tails_int))) / (1.0 - r**J))
    if not dyn.released:
        value, lower, best = min(tri_base, interior), lower_int, (outs, signs)
    else:
        base_first = vertex_response(F, G, np.zeros_like(E), g, H)
        vecs_first = [base_first] + vecs_int[1:]
        tails_first = tails_int.copy()
        tails_first[0] = norms.weighted_tail("first", np.array([g]), np.array([j]), H)[0]
        start = _greedy_extend(vecs_first, np.zeros(0, int), np.zeros(0))
        up, lo, o1, s1, nk, ok = _branch_and_bound(vecs_first, W, r, start, _NODE_BUDGET)
        nodes, exact = nodes + nk, exact and ok
        value = min(tri_base, up + rel + float(np.sum(tails_first)) + r**J * interior)
        lower, best = lo + rel, (o1, s1)
    m = neighbouring.m
    return VertexBound(value=m * value, lower=m * lower, triangle=m * tri_base, interior=m * interior, J=J, H=H, nodes=nodes,
                       exact=exact, outputs=best[0], signs=best[1])
