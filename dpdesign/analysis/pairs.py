"""Adjacent pairs: exact losses, an adversarial worst-pair search and an exact small MILP.

The privacy loss of one adjacent pair (agent ``i`` sees ``y`` or ``y' = y + dy``, every
other broadcast equal) is ``sum_k ||beta(k)||_1 / b_i(k)`` where ``beta = xhat_y - xhat_y'``
is the difference of the agent's two estimates.  Given the broadcasts the observer is
affine, so ``beta`` is the estimate of one copy run on ``dy`` with silent neighbours; every
response below is produced by the protocol's own observer update
(:func:`~dpdesign.analysis.simulation.observer_step`), never by the accountant's formulas, so a wrong
model in the accountant shows up as a pair that beats it.

Scaled coordinates.  With ``dy(s) = m alpha^s v(s)`` and ``||v(s)||_1 <= 1`` the loss is
``(m / c) sum_k ||sum_s a^s H_s(k - s) v(s)||_1`` with ``a = alpha / g`` and ``H_s(t) =
g^-t (response at lag t to an impulse at step s)`` (``H_0`` differs from ``H_s, s >= 1``
only because ``y(0)`` enters the reduced observer once).  It is convex in ``v`` over a
product of l1 balls, so the worst pair sits at a vertex ``v(s) = +-e_j``.

Horizons with a proof.  For lags ``t >= 1`` the response is ``(F/g)^t`` applied to a
state, so with ``q = ||(F/g)^p||_1 <= 1/2`` the tail after lag T is at most
``q / (1 - q)`` times the last p lags.  The dy horizon H bounds what steps ``s >= H`` can
add by the triangle inequality: ``(m/c) a^H / (1 - a) max_j sum_t ||H(t) e_j||_1``.  Both
are chosen below ``1e-6`` of a pair's loss; :class:`PairSearch` records the bound.

References
----------
Zong et al., Definition of adjacent outputs, Theorems 3 (differential privacy, full order) and 8 (differential privacy, reduced order).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from dpdesign.core.errors import DpdesignInputError, SolverFailedError, explain
from dpdesign.core.linalg import induced_1norm
from dpdesign.analysis.simulation import ProtocolMatrices, estimate, observer_step, protocol_matrices
from dpdesign.core.validation import as_rng

__all__ = ["Response", "PairSearch", "ExactPair", "impulse_response", "pair_losses", "pair_loss", "worst_pair",
           "search_worst_pair", "exact_worst_pair", "agent_classes", "check_degrees"]

#: Share of a pair's loss the horizons may neglect (provably).
NEGLECT = 1e-6
#: Longest response computed (lags); past it the tail bound is reported, not reduced.
MAX_LAGS = 1 << 18
#: Longest dy horizon searched (past it the neglected bound is reported, not reduced).
MAX_DY = 512


# --------------------------------------------------------------------------- checks at the door


def check_design(design, name: str = "design"):
    from dpdesign.design.result import Design

    if not isinstance(design, Design):
        raise DpdesignInputError(explain(name, "a dpdesign.Design (from design_gains or analyze)", f"{type(design).__name__}",
                                         "Build one with dpdesign.design_gains(...) or dpdesign.analyze(...)."))
    return design


def check_int(name: str, value, *, low: int, high: int, fix: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise DpdesignInputError(explain(name, f"an integer in [{low}, {high}]", f"{value!r} of type {type(value).__name__}", fix))
    if not low <= int(value) <= high:
        raise DpdesignInputError(explain(name, f"an integer in [{low}, {high}]", repr(int(value)), fix))
    return int(value)


def check_agent(design, agent, name: str = "agent") -> int:
    N = design.network.N
    return check_int(name, agent, low=0, high=N - 1, fix=f"Pass an agent index between 0 and {N - 1}.")


def check_dy(design, dy, name: str = "dy") -> np.ndarray:
    q = design.system.q
    try:
        arr = np.array(dy, dtype=float)
    except (TypeError, ValueError):
        raise DpdesignInputError(explain(name, f"a real array of shape (steps, {q})", f"{type(dy).__name__}",
                                         "Pass the output difference as a numpy array, one row per step.")) from None
    if arr.ndim == 1 and q == 1:
        arr = arr[:, None]
    if arr.ndim != 2 or arr.shape[1] != q or arr.shape[0] < 1:
        raise DpdesignInputError(explain(name, f"shape (steps, {q}) with steps >= 1", f"shape {arr.shape}",
                                         f"Give one row of {q} output differences per step."))
    if arr.shape[0] > MAX_LAGS:
        raise DpdesignInputError(explain(name, f"at most {MAX_LAGS} steps", f"{arr.shape[0]} steps", "Shorten dy; its tail is bounded anyway."))
    if not np.all(np.isfinite(arr)):
        raise DpdesignInputError(explain(name, "finite entries", "NaN or inf", "Replace the non-finite entries of dy."))
    return arr


# --------------------------------------------------------------------------- the protocol's linear pieces


def _step(P: ProtocolMatrices, d: float, x: np.ndarray, y: np.ndarray, y_next: np.ndarray) -> np.ndarray:
    """One update of the estimate difference: the protocol's observer with silent neighbours."""
    beta = estimate(P, x, y)
    return observer_step(P, x, y, y_next, (-d * beta) @ P.K.T)


def _free_matrix(P: ProtocolMatrices, d: float) -> np.ndarray:
    """F with ``x(k+1) = F x(k)`` when dy = 0, read off the protocol's update applied to unit states."""
    q = P.C.shape[0]
    eye = np.eye(P.p)
    return _step(P, d, eye, np.zeros((P.p, q)), np.zeros((P.p, q))).T


def _contraction(Fs: np.ndarray, max_power: int = 1 << 22) -> tuple[int, float]:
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


#: Longest degree period accepted (steps); the tail proof works per period.
MAX_PERIOD = 4096


def check_degrees(design, agent: int, degrees=None, sequence=None) -> np.ndarray:
    """Agent ``agent``'s in-degree at each step of one period (repeated forever), validated.

    ``degrees`` wins; else ``sequence`` (graph indices) reads the agent's column of
    ``design.network.degree_table`` (a switching network); else the fixed degree of
    ``design.network.degrees`` (length 1).
    """
    if degrees is not None and sequence is not None:
        raise DpdesignInputError(explain("degrees, sequence", "one of them", "both",
                                         "Pass the agent's degrees per step, or the graph indices, not both."))
    if sequence is not None:
        table = getattr(design.network, "degree_table", None)
        if table is None:
            raise DpdesignInputError(explain("sequence", "a design whose network switches (has degree_table)",
                                             type(design.network).__name__, "Pass degrees= instead, or use a switching design."))
        seq = _index_array("sequence", sequence, len(table))
        return np.asarray(table, float)[seq, agent]
    if degrees is None:
        if not hasattr(design.network, "degrees"):
            raise DpdesignInputError(explain("degrees", "the agent's degree per step (the network switches)", "None",
                                             "Pass degrees= or sequence= (graph indices) for a switching design."))
        return np.array([float(design.network.degrees[agent])])
    try:
        arr = np.array(degrees, dtype=float).reshape(-1) if np.ndim(degrees) <= 1 else None
    except (TypeError, ValueError):
        arr = None
    if arr is None or arr.size < 1 or arr.size > MAX_PERIOD or not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise DpdesignInputError(explain("degrees", f"a 1-D array of 1..{MAX_PERIOD} finite nonnegative degrees",
                                         repr(degrees)[:60], "Pass the agent's in-degree at each step of one period."))
    return arr


def _index_array(name: str, value, count: int) -> np.ndarray:
    arr = np.asarray(value).reshape(-1) if np.ndim(value) <= 1 else np.zeros(0)
    if arr.size < 1 or arr.size > MAX_PERIOD or not np.issubdtype(arr.dtype, np.integer) or arr.min() < 0 or arr.max() >= count:
        raise DpdesignInputError(explain(name, f"1..{MAX_PERIOD} graph indices in 0..{count - 1}", repr(value)[:60],
                                         "Index the graphs from 0."))
    return arr.astype(np.intp)


def _free_matrices(P: ProtocolMatrices, degs: np.ndarray) -> np.ndarray:
    """(period, p, p): F(d(t)) in column layout for each step of the period."""
    return np.stack([_free_matrix(P, float(d)) for d in degs])


def _period_contraction(Fs: np.ndarray) -> tuple[int, float]:
    """Lags ``w`` (a multiple of the period) with ``||Phi(t + w, t)||_1 <= qn <= 1/2`` for every t; (0, inf) if none.

    ``Fs`` (period, p, p) holds the scaled ``F(d(t))/g``; the w-step transition from phase phi
    is the w/period-th power of the period product started at phi, so every phase's product
    is contracted by repeated squaring and the worst norm kept.
    """
    per = Fs.shape[0]
    if per == 1:
        return _contraction(Fs[0])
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


#: Periods up to this get every phase's product exactly; longer ones the prefix/suffix bound.
_EXACT_PHASES = 16
#: Longest period of the impulse responses behind the worst-pair search (one response per phase).
MAX_SEARCH_PERIOD = 64


def _long_period_contraction(Fs: np.ndarray) -> tuple[int, float]:
    """The contraction of :func:`_period_contraction` for a long period, in O(period) products.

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


def _seq_powers(Fs_T: np.ndarray, phase: int, T: int) -> np.ndarray:
    """Row-layout transitions from ``phase``: ``out[t] = Fs_T[phase] @ ... @ Fs_T[phase + t - 1]`` (mod period)."""
    per, n = Fs_T.shape[0], Fs_T.shape[1]
    out = np.empty((T, n, n))
    out[0] = np.eye(n)
    for t in range(1, T):
        out[t] = out[t - 1] @ Fs_T[(phase + t - 1) % per]
    return out


@dataclass(frozen=True, eq=False)
class Response:
    """Scaled impulse responses of one agent's estimate difference.

    ``first[t]`` (nb, q): ``g^-t beta(t)`` for ``dy(0) = e_j``; ``lag[t]``: the same for an impulse
    at any step ``s >= 1`` seen ``t`` steps later.  ``tail_*[j]`` bound ``sum_{t >= T} ||.[t] e_j||_1``;
    ``total_*[j]`` = full sums including that bound.  ``a = alpha / g``, ``weight = m / c``.

    With time-varying degrees (``degrees``, one period, repeated) the response to an impulse
    at step s depends on the phase ``s mod period``: ``lag_phase[phi]`` is it for phase phi
    (``lag = lag_phase[0]``) and ``powers_phase[phi][t]`` the row-layout transition of t
    autonomous steps started at phase phi (``powers = powers_phase[0]``); tails and totals
    are maxima over phases, and ``power`` counts lags (a multiple of the period).
    """

    first: np.ndarray = field(repr=False)
    lag: np.ndarray = field(repr=False)
    powers: np.ndarray = field(repr=False)
    tail_first: np.ndarray
    tail_lag: np.ndarray
    total_first: np.ndarray
    total_lag: np.ndarray
    a: float
    weight: float
    g: float
    power: int
    contraction: float
    degrees: np.ndarray = field(default_factory=lambda: np.zeros(1), repr=False)
    lag_phase: np.ndarray | None = field(default=None, repr=False)
    powers_phase: np.ndarray | None = field(default=None, repr=False)

    @property
    def length(self) -> int:
        return self.lag.shape[0]

    @property
    def q(self) -> int:
        return self.lag.shape[2]

    @property
    def period(self) -> int:
        return 1 if self.lag_phase is None else self.lag_phase.shape[0]

    def lag_at(self, s: int) -> np.ndarray:
        """Response to an impulse at step s >= 1 (its phase's)."""
        return self.lag if self.lag_phase is None else self.lag_phase[s % self.period]

    def powers_at(self, k: int) -> np.ndarray:
        """Autonomous transitions started at step k (its phase's)."""
        return self.powers if self.powers_phase is None else self.powers_phase[k % self.period]


def _powers(P: ProtocolMatrices, d: float, g: float, T: int) -> np.ndarray:
    """``((F/g)^T)^t`` for t < T (row-vector layout), F read off the protocol's update."""
    Fs_T = _free_matrix(P, d).T / g
    out = np.empty((T, P.p, P.p))
    out[0] = np.eye(P.p)
    for t in range(1, T):
        out[t] = out[t - 1] @ Fs_T
    return out


def _responses(P: ProtocolMatrices, degs: np.ndarray, g: float, powers: np.ndarray, phase: int = 0,
               first: bool | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Scaled responses (T, nb, q) to ``dy(0) = e_j`` and to an impulse at a later step of phase ``phase``.

    ``powers`` (period, T, p, p) are the transitions per starting phase (period 1: fixed degree).
    """
    T = powers.shape[1]
    per = len(degs)
    d = float(degs[phase % per])
    after = powers[(phase + 1) % per]
    q = P.C.shape[0]
    eye, zero = np.eye(q), np.zeros((q, q))
    out = []
    for is_first in (True, False):
        if first is not None and is_first != first:
            out.append(None)
            continue
        resp = np.empty((T, q, P.p + (q if P.reduced else 0)))
        if is_first:
            resp[0] = estimate(P, np.zeros((q, P.p)), eye)
            x = _step(P, d, np.zeros((q, P.p)), eye, zero) / g
        else:
            x0 = _step(P, d, np.zeros((q, P.p)), zero, eye)  # E e_j: dy(s) reaches x(s) through Lbar
            resp[0] = estimate(P, x0, eye)
            x = _step(P, d, x0, eye, zero) / g
        # after the impulse the update is autonomous: x(t) = x(1) Phi(t, 1)
        states = np.einsum("jp,tpr->tjr", x, after[: T - 1])
        resp[1:] = estimate(P, states, np.zeros((T - 1, q, q)))
        out.append(np.swapaxes(resp, 1, 2))  # (T, nb, q)
    return out[0], out[1]


def _tail(resp: np.ndarray, p: int, qn: float) -> np.ndarray:
    """Bound on ``sum_{t >= T} ||resp[t] e_j||_1`` from the last p lags (needs T - p >= 1)."""
    T = resp.shape[0]
    if p == 0 or T - p < 1:
        return np.full(resp.shape[2], np.inf)
    last = np.abs(resp[T - p :]).sum(axis=(0, 1))
    return last * qn / (1.0 - qn)


def impulse_response(design, agent: int, *, length: int | None = None, degrees=None, sequence=None) -> Response:
    """Scaled impulse responses of ``agent``'s estimate difference, long enough for a 1e-6 tail.

    Parameters
    ----------
    design : Design
    agent : int
    length : optional number of lags; default: doubled from 64 until the neglected tail of any
        vertex pair is below ``1e-6`` of the single-impulse pair's loss (at most 2^18).
    degrees : optional 1-D array, the agent's in-degree at each step of one period repeated
        forever (default: its fixed degree); ``design.network.degrees`` is not read then.
    sequence : optional graph indices of one period (switching designs): the degrees are
        the agent's column of ``design.network.degree_table``.

    Returns
    -------
    Response
    """
    check_design(design)
    agent = check_agent(design, agent)
    degs = check_degrees(design, agent, degrees, sequence)
    if len(degs) > MAX_SEARCH_PERIOD:
        raise DpdesignInputError(explain("degrees", f"a period of at most {MAX_SEARCH_PERIOD} steps for impulse responses and the search",
                                         f"{len(degs)} steps", "Search along a shorter period; pair_losses accepts longer ones."))
    P = protocol_matrices(design)
    g, c = float(design.g[agent]), float(design.c[agent])
    a = design.alpha / g
    Fs = _free_matrices(P, degs) / g
    per = len(degs)
    p, qn = _period_contraction(Fs)
    Fs_T = np.swapaxes(Fs, 1, 2)
    T = max(64, 4 * p) if length is None else int(length)
    while True:
        T = min(T, MAX_LAGS)
        if per == 1:
            powers = _powers(P, float(degs[0]), g, T)[None]
        else:
            powers = np.stack([_seq_powers(Fs_T, phi, T) for phi in range(per)])
        first, lag = _responses(P, degs, g, powers)
        lags = [lag] + [_responses(P, degs, g, powers, phi, first=False)[1] for phi in range(1, per)]
        tf = _tail(first, p, qn)
        tl = np.max([_tail(x, p, qn) for x in lags], axis=0)
        nf = np.abs(first).sum(axis=(0, 1))
        nl = np.max([np.abs(x).sum(axis=(0, 1)) for x in lags], axis=0)
        ref = max(float(np.max(nf)), float(np.max(nl)) * min(a, 1.0), 1e-300)  # a single-impulse pair's loss / weight
        neglected = max(float(np.max(tf)), float(np.max(tl))) / max(1.0 - a, 1e-12)
        if length is not None or T >= MAX_LAGS or neglected <= 0.5 * NEGLECT * ref:
            phased = (None, None) if per == 1 else (np.stack(lags), powers)
            return Response(first, lag, powers[0], tf, tl, nf + tf, nl + tl, a, design.m / c, g, p, qn, degs, *phased)
        T *= 2


def dy_horizon(resp: Response, reference: float) -> tuple[int, float]:
    """Steps of dy to search so that the later steps can add at most ``0.5e-6 reference``; and that bound."""
    if resp.a >= 1.0:
        return MAX_DY, float("inf")
    S = float(np.max(resp.total_lag)) * resp.weight
    target = 1e-3 * NEGLECT * reference  # far below the promise: H grows only like log(1/target)
    H = int(np.ceil(np.log(max(target * (1 - resp.a) / max(S, 1e-300), 1e-300)) / np.log(resp.a))) if S > 0 else 1
    H = int(min(MAX_DY, max(8, H)))
    return H, S * resp.a**H / (1 - resp.a)


# --------------------------------------------------------------------------- fast vertex evaluation


class _Vertices:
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


# --------------------------------------------------------------------------- exact pair losses


def pair_losses(design, agent: int, dy: np.ndarray, *, with_bound: bool = False, degrees=None, sequence=None):
    """Exact losses of a batch of adjacent pairs ``dy`` (R, H, q) of one agent.

    Runs the protocol's observer on ``dy`` with silent neighbours in scaled coordinates
    ``z(k) = x(k) g^-k`` (no underflow of ``b(k) = c g^k``), then the autonomous part in blocks
    of transitions of ``F(d(k))/g`` until the proven tail is below ``1e-12`` of the loss.

    With time-varying degrees (``degrees``: the agent's in-degree at each step of one period,
    repeated forever from step 0; or ``sequence``: graph indices read through
    ``design.network.degree_table``) the step k update uses ``d(k)``.  Tail proof: blocks start
    at a period boundary; with w lags (a multiple of the period) such that the w-step
    transition from every phase has induced 1-norm ``<= qn <= 1/2`` (the period products of
    every phase, raised to w/period), each term of the next w lags is at most qn times the
    term w lags before, so the rest is at most ``qn / (1 - qn)`` times the last w lags.

    Returns
    -------
    ndarray (R,), or (losses, upper bounds) with ``with_bound=True``.
    """
    P = protocol_matrices(design)
    degs = check_degrees(design, agent, degrees, sequence)
    per = len(degs)
    g, c = float(design.g[agent]), float(design.c[agent])
    dy = np.asarray(dy, float)
    R, H, q = dy.shape
    logg = np.log(g)
    k = np.arange(H + 1)
    # dy(k) g^-k without overflow: a huge g^-k only meets a dy that is tiny or zero
    with np.errstate(divide="ignore", over="ignore", under="ignore", invalid="ignore"):
        scaled = np.where(dy == 0, 0.0, np.sign(dy) * np.exp(np.log(np.abs(dy)) - k[:H, None] * logg))
    scaled = np.concatenate([scaled, np.zeros((R, 1, q))], axis=1)
    z = np.zeros((R, P.p))
    loss = np.zeros(R)
    for t in range(H):
        # z(t+1) = step(z(t), dy(t) g^-t, dy(t+1) g^-t) / g: the update is linear in all three
        loss += np.abs(estimate(P, z, scaled[:, t])).sum(axis=1)
        z = _step(P, float(degs[t % per]), z, scaled[:, t], scaled[:, t + 1] * g) / g
    Fs = _free_matrices(P, degs) / g
    Fs_T = np.swapaxes(Fs, 1, 2)
    p, qn = _period_contraction(Fs)
    # autonomous steps up to the next period boundary, one at a time (beta = [x; 0] after the support)
    for t in range(H, H + (-H) % per):
        loss += np.abs(z).sum(axis=1)
        z = z @ Fs_T[t % per]
    B = int(min(max(512, p), 8192))
    B = -(-B // per) * per
    powers = _seq_powers(Fs_T, 0, B)
    last = Fs_T[(B - 1) % per]
    done = 0
    upper = np.full(R, np.inf)
    while done < MAX_LAGS:
        block = np.einsum("rp,bpq->rbq", z, powers)  # (R, B, p), beta = [x; 0] after the support
        terms = np.abs(block).sum(axis=2)
        loss += terms.sum(axis=1)
        done += B
        z = block[:, -1] @ last
        if p and p <= B:
            tail = terms[:, B - p :].sum(axis=1) * qn / (1 - qn)
            upper = loss + tail
            if np.all(tail <= 1e-12 * np.maximum(loss, 1e-300)):
                break
        elif np.all(np.abs(z).sum(axis=1) == 0):
            upper = loss.copy()
            break
    loss, upper = loss / c, upper / c
    return (loss, upper) if with_bound else loss


def pair_loss(design, agent: int, dy, *, degrees=None, sequence=None) -> float:
    """Exact privacy loss of one adjacent pair: agent ``agent``'s outputs differ by ``dy`` (steps, q).

    Parameters
    ----------
    design : Design
    agent : int, the agent whose output differs.
    dy : array (steps, q) (a 1-D array when q = 1); zero after the last row.
    degrees, sequence : optional time-varying degrees, as for :func:`pair_losses`.

    Returns
    -------
    float, ``sum_k ||xhat_y(k) - xhat_y'(k)||_1 / b(k)`` to 1e-12 relative.

    Examples
    --------
    >>> from dpdesign.examples import example1
    >>> import dpdesign as dp
    >>> ex = example1()
    >>> d = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha)
    >>> round(pair_loss(d, 0, [[0.5]]), 6) > 0
    True
    """
    check_design(design)
    agent = check_agent(design, agent)
    dy = check_dy(design, dy)
    return float(pair_losses(design, agent, dy[None], degrees=degrees, sequence=sequence)[0])


# --------------------------------------------------------------------------- worst-pair search


@dataclass(frozen=True)
class PairSearch:
    """Result of :func:`search_worst_pair` for one agent.

    ``loss`` is the exact loss of ``dy`` (a real adjacent pair, so a lower bound on the worst);
    ``neglected`` bounds what the horizons can hide (the worst pair is at most the best pair
    on the horizons plus it); ``onset`` is the step where dy starts; ``degrees`` the agent's
    degree period the search ran along (from step 0).
    """

    agent: int
    loss: float
    dy: np.ndarray = field(repr=False)
    horizon: int
    lags: int
    neglected: float
    onset: int
    starts: int
    degrees: np.ndarray | None = field(default=None, repr=False, compare=False)


def _vertex_dy(design, code: np.ndarray, q: int, onset: int) -> np.ndarray:
    H = code.shape[0]
    dy = np.zeros((onset + H, q))
    dy[onset + np.arange(H), code % q] = np.where(code < q, 1.0, -1.0) * design.m * design.alpha ** np.arange(H)
    return dy


def search_worst_pair(design, agent: int, *, rng=None, candidates: int = 64, sweeps: int = 4,
                      horizon: int | None = None, onset: int | None = None, degrees=None, sequence=None) -> PairSearch:
    """Adversarial search for the adjacent pair with the largest loss for ``agent``.

    Structured starts (all mass on one output, alternating signs, signs matched to the impulse
    response at reference times, greedy lag by lag) and ``candidates`` random vertex sequences,
    each improved by alternating maximisation; the best few then by coordinate ascent
    (``sweeps`` passes) alternated with further alternating maximisation.

    Parameters
    ----------
    design : Design
    agent : int
    rng : None, int or Generator (random starts).
    candidates : number of random starts (>= 0).
    sweeps : coordinate-ascent passes (>= 0).
    horizon : dy steps searched; default from ``alpha / g`` so later steps add < 1e-6 of the loss.
    onset : step where dy starts; default the design's ``max_onset`` (the worst onset, since the
        loss of a later onset is ``g^-k0`` times larger) or 0.
    degrees : optional 1-D array, the agent's in-degree at each step of one period repeated
        forever from step 0 (default: its fixed degree; ``design.network.degrees`` is then not read).
    sequence : optional graph indices of one period (switching designs), read through
        ``design.network.degree_table``.

    Returns
    -------
    PairSearch
    """
    check_design(design)
    agent = check_agent(design, agent)
    gen = as_rng(rng)
    candidates = check_int("candidates", candidates, low=0, high=1_000_000, fix="Pass a number of random starts such as 64.")
    sweeps = check_int("sweeps", sweeps, low=0, high=10_000, fix="Pass a number of coordinate-ascent passes such as 4.")
    if horizon is not None:
        horizon = check_int("horizon", horizon, low=1, high=MAX_DY, fix=f"Pass a dy horizon between 1 and {MAX_DY}, or None.")
    k0 = int(design.max_onset or 0) if onset is None else check_int("onset", onset, low=0, high=100_000, fix="Pass an onset step >= 0.")
    degs = check_degrees(design, agent, degrees, sequence)
    # the search runs in the onset's time frame: the degrees seen from step k0 on
    resp = impulse_response(design, agent, degrees=np.roll(degs, -(k0 % len(degs))))
    q = resp.q
    late = k0 > 0
    shift = resp.g ** (-k0) if late else 1.0
    # the loss of one impulse at the first step is a real pair's loss: a lower bound on the worst
    reference = resp.weight * float(np.max(np.abs(resp.lag if late else resp.first).sum(axis=(0, 1))))
    H, rest = dy_horizon(resp, reference)
    if horizon is not None:
        H = horizon
        rest = float(np.max(resp.total_lag)) * resp.weight * resp.a**H / (1 - resp.a) if resp.a < 1 else float("inf")
    # The search ranks sequences on the lags that carry all but 1e-5 of the response (the final
    # value is re-evaluated exactly); long responses get fewer random starts.
    norms = np.abs(resp.lag if resp.lag_phase is None else resp.lag_phase).sum(axis=(-2, -1)).reshape(-1, resp.length).max(axis=0)
    remaining = np.cumsum(norms[::-1])[::-1]
    Ts = int(min(resp.length, max(64, H + 2, int(np.argmax(remaining <= 1e-5 * remaining[0])) or resp.length)))
    view = replace(resp, first=resp.first[:Ts], lag=resp.lag[:Ts], powers=resp.powers[:Ts],
                   lag_phase=None if resp.lag_phase is None else resp.lag_phase[:, :Ts],
                   powers_phase=None if resp.powers_phase is None else resp.powers_phase[:, :Ts])
    vx = _Vertices(view, H, late)
    codes = vx.alternate(vx.starts(gen, candidates if Ts <= 4096 else max(4, candidates * 4096 // Ts)))
    losses = vx.losses(codes)
    order = np.argsort(-losses)[: min(4, len(codes))]
    best_code, best = codes[order[0]], float(losses[order[0]])
    for idx in order:
        code = codes[idx]
        for _ in range(8):
            code = vx.coordinate_ascent(code, sweeps)
            again = vx.alternate(code[None])[0]
            if np.array_equal(again, code):
                break
            code = again
        val = float(vx.losses(code[None])[0])
        if val > best:
            best, best_code = val, code
    dy = _vertex_dy(design, best_code, q, k0)
    exact = float(pair_losses(design, agent, dy[None], degrees=degs)[0])
    eval_tail = resp.weight * max(float(np.max(resp.tail_first)), float(np.max(resp.tail_lag))) / max(1 - min(resp.a, 1 - 1e-12), 1e-12)
    return PairSearch(agent, exact, dy, H, resp.length, shift * (rest + eval_tail), k0, int(len(codes)), degs)


def worst_pair(design, agent: int, *, rng=None, candidates: int = 64, sweeps: int = 4,
               horizon: int | None = None, degrees=None, sequence=None) -> tuple[float, np.ndarray]:
    """The worst adjacent pair found for ``agent``: ``(exact loss, dy)``; see :func:`search_worst_pair`.

    Examples
    --------
    >>> from dpdesign.examples import example1
    >>> import dpdesign as dp
    >>> ex = example1()
    >>> d = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha)
    >>> loss, dy = worst_pair(d, 3, rng=0)
    >>> bool(loss <= d.epsilon_i_tight[3])
    True
    """
    found = search_worst_pair(design, agent, rng=rng, candidates=candidates, sweeps=sweeps, horizon=horizon,
                              degrees=degrees, sequence=sequence)
    return found.loss, found.dy


def agent_classes(design) -> list[tuple[int, ...]]:
    """Agents grouped by (degree, g_i, c_i): agents of one class have the same worst pair.

    On switching graphs (a network with ``degree_table``) the degree is the agent's column of
    the table (its degree in each graph).
    """
    table = getattr(design.network, "degree_table", None)
    degrees = np.asarray(design.network.degrees, float)[:, None] if table is None else np.asarray(table, float).T
    keys = np.concatenate([degrees, np.asarray(design.g, float)[:, None], np.asarray(design.c, float)[:, None]], axis=1)
    _, inverse = np.unique(keys, axis=0, return_inverse=True)
    inverse = np.asarray(inverse).ravel()
    groups: dict[int, list[int]] = {}
    for i, key in enumerate(inverse.tolist()):
        groups.setdefault(key, []).append(i)
    return [tuple(v) for v in sorted(groups.values(), key=lambda v: v[0])]


# --------------------------------------------------------------------------- exact MILP on a short horizon


@dataclass(frozen=True)
class ExactPair:
    """The exact worst vertex pair over the first ``horizon`` steps, from a MILP (HiGHS).

    ``lower`` is the exact loss of ``dy`` (an adjacent pair); ``upper`` bounds every adjacent
    pair's loss: the MILP's dual bound on the modelled lags, plus the tails past them and past
    ``horizon`` (triangle inequality), plus 1e-5 relative for the solver's tolerances.  ``optimal`` is False when HiGHS stopped at its
    time limit (the interval is still valid).
    """

    agent: int
    lower: float
    upper: float
    dy: np.ndarray = field(repr=False)
    horizon: int
    lags: int
    optimal: bool
    seconds: float


def exact_worst_pair(design, agent: int, horizon: int = 12, *, lags: int | None = None, time_limit: float = 60.0) -> ExactPair:
    """Solve ``max sum_k ||beta(k)||_1 / b(k)`` over dy on the first ``horizon`` steps exactly (MILP).

    v(s) ranges over the l1 ball (continuous: with the signs fixed the objective is linear, so a
    vertex is optimal); each entry of beta up to ``horizon + lags`` gets a binary sign z with the
    big-M pair ``t <= beta + 2M (1 - z)``, ``t <= -beta + 2M z`` (M the entry's largest modulus).
    One sign is fixed because ``dy`` and ``-dy`` lose the same.

    Parameters
    ----------
    design : Design
    agent : int
    horizon : dy steps (1..64); the binaries grow with ``(horizon + lags) * dim(beta)``.
    lags : response lags modelled after the last dy step; default: where the response's tail
        falls below 1e-6 of its sum (at most 400).
    time_limit : seconds for HiGHS.

    Returns
    -------
    ExactPair

    Raises
    ------
    SolverFailedError
        When HiGHS returns no feasible point.
    """
    import time

    from scipy.optimize import Bounds, LinearConstraint, milp
    from scipy.sparse import coo_array

    check_design(design)
    agent = check_agent(design, agent)
    horizon = check_int("horizon", horizon, low=1, high=64, fix="Pass a short horizon such as 12 (the MILP grows exponentially with it).")
    resp = impulse_response(design, agent)
    T_full, nb, q = resp.lag.shape
    if lags is None:
        cum = np.cumsum(np.abs(resp.lag).sum(axis=(1, 2))[::-1])[::-1]
        lags = int(min(400, max(8, np.argmax(cum <= 1e-6 * cum[0]) if np.any(cum <= 1e-6 * cum[0]) else T_full)))
    lags = check_int("lags", lags, low=1, high=T_full, fix=f"Pass at most {T_full} lags.")
    H, Tm = horizon, lags
    K = H + Tm
    # Phi[(k, i), (s, j)] = a^s H_s(k - s)[i, j]
    Phi = np.zeros((K, nb, H, q))
    for s in range(H):
        base = resp.first if s == 0 else resp.lag
        w = min(Tm, K - s)
        Phi[s : s + w, :, s, :] = resp.a**s * base[:w]
    Phi = Phi.reshape(K * nb, H * q)
    keep = np.flatnonzero(np.abs(Phi).sum(axis=1) > 0)
    Phi = Phi[keep]
    nrow = Phi.shape[0]
    M = np.sum(np.abs(Phi).reshape(nrow, H, q).max(axis=2), axis=1)  # the entry's largest |value| over the l1 balls
    # variables: vp (Hq), vm (Hq), t (nrow), z (nrow)
    nv = H * q
    n = 2 * nv + 2 * nrow
    c = np.zeros(n)
    c[2 * nv : 2 * nv + nrow] = -resp.weight
    rows, cols, vals = [], [], []
    lo, hi = [], []
    r = 0
    # sum_j (vp + vm) <= 1 per step
    for s in range(H):
        for j in range(q):
            rows += [r, r]
            cols += [s * q + j, nv + s * q + j]
            vals += [1.0, 1.0]
        lo.append(-np.inf)
        hi.append(1.0)
        r += 1
    # t <= beta + 2M (1 - z) and t <= -beta + 2M z, |beta| <= M: t = |beta| at the right z
    A1 = np.zeros((nrow, n))
    A1[:, :nv], A1[:, nv : 2 * nv] = -Phi, Phi
    A1[np.arange(nrow), 2 * nv + np.arange(nrow)] = 1.0
    A1[np.arange(nrow), 2 * nv + nrow + np.arange(nrow)] = 2 * M
    A2 = np.zeros((nrow, n))
    A2[:, :nv], A2[:, nv : 2 * nv] = Phi, -Phi
    A2[np.arange(nrow), 2 * nv + np.arange(nrow)] = 1.0
    A2[np.arange(nrow), 2 * nv + nrow + np.arange(nrow)] = -2 * M
    head = coo_array((vals, (rows, cols)), shape=(r, n)).toarray()
    A = coo_array(np.vstack([head, A1, A2])).tocsr()
    lb_c = np.r_[lo, np.full(2 * nrow, -np.inf)]
    ub_c = np.r_[hi, 2 * M, np.zeros(nrow)]
    lb = np.zeros(n)
    ub = np.r_[np.ones(2 * nv), M, np.ones(nrow)]
    fix = int(np.argmax(M))
    lb[2 * nv + nrow + fix] = 1.0  # symmetry: dy and -dy lose the same
    integrality = np.r_[np.zeros(2 * nv + nrow), np.ones(nrow)]
    start = time.perf_counter()
    res = milp(c, constraints=LinearConstraint(A, lb_c, ub_c), integrality=integrality, bounds=Bounds(lb, ub),
               options={"time_limit": float(time_limit), "disp": False, "mip_rel_gap": 1e-7})
    seconds = time.perf_counter() - start
    if res.x is None:
        raise SolverFailedError(explain("exact_worst_pair", "a feasible MILP solution from HiGHS", f"status {res.status}: {res.message}",
                                        "Lower horizon or lags, or raise time_limit."))
    v = res.x[:nv] - res.x[nv : 2 * nv]
    v = v.reshape(H, q)
    # round to the best vertex per step (the LP optimum is a vertex up to solver tolerance)
    code = np.argmax(np.abs(v), axis=1) + q * (np.take_along_axis(v, np.argmax(np.abs(v), axis=1)[:, None], axis=1)[:, 0] < 0)
    dy = _vertex_dy(design, code, q, 0)
    lower = float(pair_losses(design, agent, dy[None])[0])
    bound = res.get("mip_dual_bound", None)
    dual = max(-float(res.fun), -float(bound) if bound is not None and np.isfinite(bound) else -float(res.fun))
    # tails: lags past Tm for steps < H; steps >= H (triangle inequality)
    past = np.abs(resp.lag[Tm:]).sum(axis=(0, 1)).max() + float(np.max(resp.tail_lag))
    past_first = np.abs(resp.first[Tm:]).sum(axis=(0, 1)).max() + float(np.max(resp.tail_first))
    eval_tail = resp.weight * (past_first + sum(resp.a**s for s in range(1, H)) * past)
    rest = float(np.max(resp.total_lag)) * resp.weight * resp.a**H / (1 - resp.a) if resp.a < 1 else float("inf")
    # HiGHS works to feasibility and gap tolerances near 1e-7 on rows scaled by big-M: 1e-5 covers them
    upper = (dual + eval_tail + rest) * (1 + 1e-5)
    return ExactPair(agent, lower, upper, dy, H, Tm, bool(res.status == 0), seconds)
