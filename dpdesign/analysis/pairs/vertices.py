"""Fast evaluation of vertex pairs: losses, adjoints and local moves over sequences of signed unit outputs.

The loss is convex in ``v`` over a product of l1 balls, so the worst pair sits at a vertex
``v(s) = +-e_j``; a vertex sequence is coded as integers in ``[0, 2q)``.
"""

from __future__ import annotations

import numpy as np

from dpdesign.analysis.pairs.responses import Response

__all__ = ["Vertices", "vertex_dy"]


class Vertices:
    """Losses, adjoints and local moves for vertex sequences ``codes`` (R, H) in [0, 2q).

    ``j = code % q`` is the output, ``code < q`` the sign.  Steps ``k < H`` are summed
    directly (H x H); after the last dy step beta is ``[z(H) ((F/g)^T)^t; 0]``, so the long
    tail of a slow design costs one product with the stored powers, and its adjoint is one
    vector ``lam = sum_t (F/g)^t sigma(H + t)``.
    """

    def __init__(self, resp: Response, H: int, onset: bool) -> None:
        T, nb, q = resp.lag.shape
        self.resp, self.H, self.q, self.nb, self.onset = resp, H, q, nb, onset
        self.p = resp.powers.shape[1]
        unit = np.concatenate([np.eye(q), -np.eye(q)])  # (2q, q)
        # contrib[s, o, k, :] = a^s H_s(k - s) v_o for k < H; state[s, o] = a^s x_s(H) v_o
        self.head = np.zeros((H, 2 * q, H, nb))
        self.state = np.empty((H, 2 * q, self.p))
        for s in range(H):
            base = resp.first if (s == 0 and not onset) else resp.lag_at(s)
            w = min(H - s, T)
            self.head[s, :, s : s + w] = resp.a**s * np.einsum("tij,oj->oti", base[:w], unit)
            lag = H - s
            st = base[lag, : self.p] if lag < T else np.zeros((self.p, q))
            self.state[s] = resp.a**s * (unit @ st.T)
        self.powers = resp.powers_at(H)  # (T, p, p), row-vector layout: z(H + t) = z(H) @ powers[t]
        self.chunk = max(1, int(2_000_000 // max(1, T * self.p)))

    def parts(self, codes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = np.arange(self.H)
        head = self.head[s[None, :], codes].sum(axis=1)  # (R, H, nb)
        zH = self.state[s[None, :], codes].sum(axis=1)  # (R, p)
        return head, zH

    def tail(self, zH: np.ndarray) -> np.ndarray:
        out = np.empty(zH.shape[0])
        for a in range(0, zH.shape[0], self.chunk):
            out[a : a + self.chunk] = np.abs(np.einsum("rp,tpq->rtq", zH[a : a + self.chunk], self.powers)).sum(axis=(1, 2))
        return out

    def losses(self, codes: np.ndarray) -> np.ndarray:
        head, zH = self.parts(codes)
        return self.resp.weight * (np.abs(head).sum(axis=(1, 2)) + self.tail(zH))

    def best_response(self, codes: np.ndarray) -> np.ndarray:
        """Signs of beta, then for each step the vertex that maximises the linearised loss."""
        head, zH = self.parts(codes)
        sig_head = np.where(head >= 0, 1.0, -1.0)
        lam = np.empty_like(zH)
        for a in range(0, zH.shape[0], self.chunk):
            tail = np.einsum("rp,tpq->rtq", zH[a : a + self.chunk], self.powers)
            lam[a : a + self.chunk] = np.einsum("tpq,rtq->rp", self.powers, np.where(tail >= 0, 1.0, -1.0))
        # score[r, s, o] = <head[s, o], sigma> + <state[s, o], lam>
        score = np.einsum("sokn,rkn->rso", self.head, sig_head) + np.einsum("sop,rp->rso", self.state, lam)
        return np.argmax(score, axis=2)

    def alternate(self, codes: np.ndarray, iters: int = 60) -> np.ndarray:
        """Alternating maximisation until no sequence improves (each accepted move raises the loss)."""
        loss = self.losses(codes)
        for _ in range(iters):
            new = self.best_response(codes)
            new_loss = self.losses(new)
            better = new_loss > loss * (1 + 1e-13)
            if not np.any(better):
                break
            codes = np.where(better[:, None], new, codes)
            loss = np.where(better, new_loss, loss)
        return codes

    def coordinate_ascent(self, code: np.ndarray, sweeps: int) -> np.ndarray:
        """Gauss-Seidel over the steps: each step takes the best of its 2q vertices given the others."""
        code = code.copy()
        head, zH = (x[0] for x in self.parts(code[None]))
        for _ in range(sweeps):
            changed = False
            for s in range(self.H):
                h_rest = head - self.head[s, code[s]]
                z_rest = zH - self.state[s, code[s]]
                vals = np.abs(h_rest[None] + self.head[s]).sum(axis=(1, 2)) + self.tail(z_rest[None] + self.state[s])
                best = int(np.argmax(vals))
                if vals[best] > vals[code[s]] * (1 + 1e-13):
                    code[s], changed = best, True
                head, zH = h_rest + self.head[s, code[s]], z_rest + self.state[s, code[s]]
            if not changed:
                break
        return code

    def greedy(self) -> np.ndarray:
        """Lag by lag: each step takes the vertex that maximises the loss of the sequence so far."""
        code = np.zeros(self.H, dtype=int)
        head, zH = np.zeros((self.H, self.nb)), np.zeros(self.p)
        for s in range(self.H):
            vals = np.abs(head[None] + self.head[s]).sum(axis=(1, 2)) + self.tail(zH[None] + self.state[s])
            code[s] = int(np.argmax(vals))
            head, zH = head + self.head[s, code[s]], zH + self.state[s, code[s]]
        return code

    def starts(self, gen: np.random.Generator, candidates: int) -> np.ndarray:
        """Structured starts (one output, alternating signs, matched to the response, greedy) and random ones."""
        H, q, nb = self.H, self.q, self.nb
        s = np.arange(H)
        rows = []
        for j in range(q):
            rows.append(np.full(H, j))
            rows.append(np.where(s % 2 == 0, j, j + q))
        # matched: every step's contribution to component i of beta(k) with the same sign
        resp = self.resp
        norms = np.abs(resp.lag).sum(axis=(1, 2))
        refs = sorted(set(int(x) for x in (np.argmax(norms[:4 * H]), 1, 2, H // 2, H - 1, H, 2 * H)))
        for k in refs:
            for i in range(nb):
                for j in range(q):
                    row = np.full(H, j)
                    for t in range(min(H, k + 1)):
                        base = resp.first if (t == 0 and not self.onset) else resp.lag_at(t)
                        if k - t < resp.length and base[k - t, i, j] < 0:
                            row[t] = j + q
                    rows.append(row)
        rows.append(self.greedy())
        rows.extend(gen.integers(0, 2 * q, size=(max(0, candidates), H)))
        return np.unique(np.array(rows, dtype=int), axis=0)


def vertex_dy(design, code: np.ndarray, q: int, onset: int) -> np.ndarray:
    H = code.shape[0]
    dy = np.zeros((onset + H, q))
    dy[onset + np.arange(H), code % q] = np.where(code < q, 1.0, -1.0) * design.m * design.alpha ** np.arange(H)
    return dy
