"""The vertex branch and bound of the Gaussian accountants: the largest l2 norm of a sum of one vertex per step.

Given the Gram matrix of vectors ``a_{s,j}`` (step s < J, output j < q), the search maximises
``||sum_{s<J} sigma_s a_{s,j_s}||_2`` over signs ``sigma_s`` and outputs ``j_s``.  A node that
fixes the first d steps keeps its squared norm ``||S||^2`` and its inner products with every
``a_{t,j}``; with ``rest[k]`` a bound on the norm of k free steps (the caller's, delayed by
``d + 1`` and scaled by ``r^(d+1)``) a node is worth at most

    ``min(||S|| + r^(d+1) rest[J-d-1],  sqrt(||S||^2 + 2 sum_{t>d} max_j |<S, a_{t,j}>| + (r^(d+1) rest[J-d-1])^2))``

(the triangle inequality; and ``||S + R||^2 = ||S||^2 + 2 <S, R> + ||R||^2`` with ``<S, R>`` at
most the per-step maxima of the kept inner products), and is pruned when that is not above
the incumbent.  ``z(-v) = -z(v)`` fixes the first sign.  The start is greedy with coordinate
ascent (a real vertex sequence); a search that runs out of nodes returns its largest open
bound, still an upper bound.  Used by :mod:`dpdesign.privacy.gaussian` and
:mod:`dpdesign.privacy.gaussian_gain`.
"""

from __future__ import annotations

import numpy as np

__all__ = ["NODE_BUDGET", "branch_and_bound"]

#: Node budget of one branch and bound, children expanded per batch, pruning slack.
NODE_BUDGET = 60_000
_BATCH = 512
_PRUNE = 1e-12


def branch_and_bound(gram: np.ndarray, J: int, q: int, rest: np.ndarray, r: float, *,
                     budget: int = NODE_BUDGET) -> tuple[float, float, np.ndarray, int, bool]:
    """max over vertex sequences of ``||sum_{s<J} sigma_s a_{s,j_s}||_2`` from the Gram matrix of the a's.

    ``rest[k]`` bounds the norm of k free interior steps.  Returns (upper, lower, choice,
    nodes, exact) with choice the signed vertex indices (+-(s q + j + 1)).
    """
    P = gram.shape[0]
    diag = np.diag(gram)
    # Greedy start, then coordinate ascent: a real pair and the first incumbent.
    choice = np.zeros(J, dtype=int)
    S = np.zeros(P)
    sq = 0.0
    for s in range(J):
        idx = s * q + np.arange(q)
        cand = np.concatenate([sq + 2 * S[idx] + diag[idx], sq - 2 * S[idx] + diag[idx]])
        k = int(np.argmax(cand))
        sign = 1.0 if k < q else -1.0
        col = idx[k % q]
        choice[s] = int(sign) * (col + 1)
        S, sq = S + sign * gram[col], float(cand[k])
    for _ in range(6):
        improved = False
        for s in range(J):
            col_old, sign_old = abs(choice[s]) - 1, np.sign(choice[s])
            S0 = S - sign_old * gram[col_old]
            sq0 = sq - 2 * sign_old * S[col_old] + diag[col_old]
            idx = s * q + np.arange(q)
            cand = np.concatenate([sq0 + 2 * S0[idx] + diag[idx], sq0 - 2 * S0[idx] + diag[idx]])
            k = int(np.argmax(cand))
            if cand[k] > sq * (1 + 1e-14):
                sign = 1.0 if k < q else -1.0
                choice[s] = int(sign) * (idx[k % q] + 1)
                S, sq, improved = S0 + sign * gram[idx[k % q]], float(cand[k]), True
        if not improved:
            break
    inc = np.sqrt(max(sq, 0.0))
    best = choice.copy()
    # Depth-first by batches; a node: (inner products with all a's, squared norm, choices so far).
    stack = [(np.zeros((1, P)), np.zeros(1), np.zeros((1, 0), dtype=int), np.array([np.inf]))]
    nodes = 0
    while stack:
        if nodes >= budget:
            open_bound = max(float(np.max(b)) for (_, _, _, b) in stack)
            return max(inc, open_bound), inc, best, nodes, False
        Sp, sqp, ch, bnd = stack.pop()
        keep = bnd > inc * (1 + _PRUNE)
        if not np.any(keep):
            continue
        Sp, sqp, ch = Sp[keep], sqp[keep], ch[keep]
        d = ch.shape[1]
        idx = d * q + np.arange(q)
        signs = (1.0,) if d == 0 else (1.0, -1.0)  # z(-v) = -z(v): fix the first sign
        kids_sq = np.concatenate([sqp[:, None] + 2 * s * Sp[:, idx] + diag[idx][None] for s in signs], axis=1).reshape(-1)
        kids_ch = np.concatenate([np.repeat(ch, q * len(signs), axis=0),
                                  np.tile(np.concatenate([int(s) * (idx + 1) for s in signs]), ch.shape[0])[:, None]], axis=1)
        parent = np.repeat(np.arange(Sp.shape[0]), q * len(signs))
        cols = np.abs(kids_ch[:, -1]) - 1
        sgn = np.sign(kids_ch[:, -1]).astype(float)
        nodes += kids_sq.size
        vals = np.sqrt(np.maximum(kids_sq, 0.0))
        top = int(np.argmax(vals))
        if vals[top] > inc and d + 1 == J:
            inc, best = float(vals[top]), kids_ch[top].copy()
        if d + 1 == J:
            continue
        # Free steps R: ||S + R|| <= ||S|| + ||R|| and ||S + R||^2 <= ||S||^2 + 2 max <S, R> + ||R||^2,
        # where max <S, R> over vertex sequences is a sum of per-step maxima of the kept inner products.
        free = r ** (d + 1) * rest[J - d - 1]
        inner = Sp[parent, (d + 1) * q :] + sgn[:, None] * gram[cols, (d + 1) * q :]
        kid_ahead = np.abs(inner.reshape(-1, J - d - 1, q)).max(axis=2).sum(axis=1)
        linear = np.sqrt(np.maximum(kids_sq + 2.0 * kid_ahead + free * free, 0.0))
        bound = np.minimum(vals + free, linear)
        alive = np.flatnonzero(bound > inc * (1 + _PRUNE))
        if alive.size == 0:
            continue
        order = alive[np.argsort(bound[alive])]  # best bound on top of the stack
        kids_S = Sp[parent[order]] + sgn[order, None] * gram[cols[order]]
        for a in range(0, order.size, _BATCH):
            sl = slice(a, a + _BATCH)
            stack.append((kids_S[sl], kids_sq[order][sl], kids_ch[order][sl], bound[order][sl]))
    return inc, inc, best, nodes, True
