"""Privacy accounting: the epsilon of a given design, pure functions, no simulation.

Two accountants:

* ``"paper"`` -- the closed forms of the paper, each under its theorem's name
  (:func:`epsilon_dp1`, :func:`epsilon_con2`, :func:`epsilon_con3`, :func:`epsilon_cdpp`
  for the full-order observer; :func:`epsilon_dp2`, :func:`epsilon_con4`,
  :func:`epsilon_con5`, :func:`epsilon_cdppp` for the reduced-order one).
* ``"tight"`` (the default) -- a sound bound built from the impulse response of the
  estimate difference ``beta = xhat_y - xhat_y'`` of the observer *as implemented from
  measured outputs* (DESIGN.md section 5).  It uses ``||M^t L||_1`` instead of
  ``||M||_1^t ||L||_1``, keeps the reduced observer's ``Lbar`` terms, and bounds the
  truncated tail rigorously.  It is never below the exact loss of any adjacent pair
  and, for the full-order observer, never above the paper's value.

The neighbouring relation is the explicit object :class:`Adjacency`: one agent's
output differs by ``||dy(k)||_1 <= m h(k)`` in absolute time (default ``h = alpha^k``),
optionally for every onset up to ``max_onset`` (Definition ``adjacent`` with a finite
onset; unbounded onsets admit no finite epsilon with decaying noise).

References
----------
Zong et al., Theorems ``DP1``, ``DP2``, Corollaries ``con2``-``con5``, ``CDPP``, ``CDPPP``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .errors import DpdesignInputError, InfeasibleDesignError, explain
from .linalg import induced_1norm, spectral_radius

__all__ = [
    "Adjacency",
    "ExponentialSchedule",
    "PolynomialSchedule",
    "GeneralSchedule",
    "DifferenceDynamics",
    "full_order_dynamics",
    "reduced_order_dynamics",
    "ImpulseNorms",
    "tight_epsilon",
    "epsilon_dp1",
    "epsilon_con2",
    "epsilon_con3",
    "epsilon_cdpp",
    "epsilon_dp2",
    "epsilon_con4",
    "epsilon_con5",
    "epsilon_cdppp",
    "induced_1norm",
]




# --------------------------------------------------------------------------- relation


@dataclass(frozen=True)
class Adjacency:
    """Adjacent outputs: one agent's ``||y(k) - y'(k)||_1 <= m h(k)`` (Definition ``adjacent``).

    Parameters
    ----------
    m : envelope amplitude > 0.
    alpha : geometric decay of the default envelope ``h(k) = alpha^k``, in (0, 1).
    h : optional general envelope; the tight accountant then assumes (as Corollary
        ``con3`` does) ``h(k) <= C alpha^k`` with C the largest ``h(k)/alpha^k`` on the
        evaluation horizon.
    max_onset : None for the absolute-time envelope; an integer K0 >= 1 to also cover
        every pair whose difference starts at an onset ``k0 <= K0`` with envelope
        ``m h(k - k0)``.
    """

    m: float = 1.0
    alpha: float = 0.5
    h: Callable[[np.ndarray], np.ndarray] | None = None
    max_onset: int | None = None

    def envelope(self, k: np.ndarray) -> np.ndarray:
        """``h(k)`` (without the factor m)."""
        k = np.asarray(k, dtype=float)
        return self.alpha**k if self.h is None else np.asarray(self.h(k), dtype=float)


# --------------------------------------------------------------------------- schedules


@dataclass(frozen=True)
class ExponentialSchedule:
    """``b_i(k) = c_i g_i^k`` (Corollaries ``con3``, ``CDPP``, ``con5``, ``CDPPP``)."""

    c: np.ndarray
    g: np.ndarray

    def scale(self, k: np.ndarray) -> np.ndarray:
        """``b_i(k)`` as an (N, len(k)) array."""
        return self.c[:, None] * self.g[:, None] ** np.asarray(k)[None, :]


@dataclass(frozen=True)
class PolynomialSchedule:
    """``b_i(k) = c_i / (k + 1)^power`` (Corollaries ``con2``, ``con4`` use power 2)."""

    c: np.ndarray
    power: float = 2.0

    def scale(self, k: np.ndarray) -> np.ndarray:
        return self.c[:, None] / (np.asarray(k, dtype=float)[None, :] + 1.0) ** self.power

    def growth_bound(self, T: int) -> float:
        """Bound on ``p(k)/p(k+1)`` for k >= T."""
        return ((T + 2.0) / (T + 1.0)) ** self.power


@dataclass(frozen=True)
class GeneralSchedule:
    """``b_i(k) = c_i p(k)`` for a user function p (Theorem ``DP1``).

    ``ratio`` is the user's promise ``p(k)/p(k+1) <= ratio`` for ``k >= horizon``; the
    tight accountant needs it to bound the tail.
    """

    c: np.ndarray
    p: Callable[[np.ndarray], np.ndarray]
    ratio: float
    horizon: int = 2000

    def scale(self, k: np.ndarray) -> np.ndarray:
        return self.c[:, None] * np.asarray(self.p(np.asarray(k, dtype=float)), dtype=float)[None, :]

    def growth_bound(self, T: int) -> float:
        return self.ratio


# --------------------------------------------------------------------------- dynamics


@dataclass(frozen=True, eq=False)
class DifferenceDynamics:
    """Dynamics of the estimate difference of one agent, per distinct degree.

    ``x(k+1) = F x(k) + G dy(k) + E dy(k+1)``, ``beta(k) = [x(k); R dy(k)]`` with
    ``x(0) = 0``.  Full order: ``F = M_d = A - LC - d BK``, ``G = L``, ``E = 0``, R empty.
    Reduced order (as implemented from measurements): ``F = A11 - Lbar A21 - d (B1 -
    Lbar B2) K1``, ``G = A12 - Lbar A22 - d (B1 - Lbar B2) K2``, ``E = Lbar``, ``R = I_q``.
    Arrays are stacked over the distinct degrees on axis 0.
    """

    F: np.ndarray
    G: np.ndarray
    E: np.ndarray
    released: bool

    @property
    def n_degrees(self) -> int:
        return self.F.shape[0]


def full_order_dynamics(A, B, C, K, L, degrees) -> DifferenceDynamics:
    """Difference dynamics of the full-order observer (proof of Theorem ``DP1``)."""
    d = np.asarray(degrees, dtype=float)[:, None, None]
    F = (A - L @ C)[None] - d * (B @ K)[None]
    G = np.broadcast_to(L, (d.shape[0],) + L.shape).copy()
    return DifferenceDynamics(F, G, np.zeros_like(G), released=False)


def reduced_order_dynamics(coords, K, Lbar, degrees) -> DifferenceDynamics:
    """Difference dynamics of the reduced observer as implemented from measured outputs.

    The paper's Theorem ``DP2`` drops the Lbar terms, which is right only when y' is
    also an output of the plant; here ``ybar(k) = y(k+1) - A22 y(k) - B2 u(k)`` is
    formed from the (adjacent) measurements, as a real agent would.
    """
    p = coords.p
    K1, K2 = K[:, :p], K[:, p:]
    d = np.asarray(degrees, dtype=float)[:, None, None]
    Bl = coords.B1 - Lbar @ coords.B2
    F = (coords.A11 - Lbar @ coords.A21)[None] - d * (Bl @ K1)[None]
    G = (coords.A12 - Lbar @ coords.A22)[None] - d * (Bl @ K2)[None]
    E = np.broadcast_to(Lbar, (d.shape[0],) + Lbar.shape).copy()
    return DifferenceDynamics(F, G, E, released=True)


# --------------------------------------------------------------------------- impulse norms


_T_START = 256
_T_MAX = 1 << 17
_REL_TAIL = 1e-13
#: Lags processed per vectorised block in ImpulseNorms.extend.
_BLOCK = 2048
#: Powers F^j, j < _POWER_BLOCK, multiply a renormalised anchor F^(q _POWER_BLOCK); small
#: enough that F^j stays far from underflow unless rho(F) < 1e-9.
_POWER_BLOCK = 16


@dataclass(eq=False)
class ImpulseNorms:
    """Cached 1-norms of the impulse response of :class:`DifferenceDynamics`.

    ``lag[t]`` = ||coefficient of dy(k - t) in x(k)||_1 for an interior step (all
    three terms), ``first[t]`` = the same for ``dy(0)`` (no ``E`` term, because
    ``y(0)`` only enters through ``G``), ``power[t]`` = ||F^t||_1.  All are (D, T);
    ``log_lag``, ``log_first``, ``log_power`` are their logarithms, kept exact far
    below the floating-point range.
    """

    dyn: DifferenceDynamics
    T: int = 0
    lag: np.ndarray = field(default=None, repr=False)
    first: np.ndarray = field(default=None, repr=False)
    power: np.ndarray = field(default=None, repr=False)
    log_lag: np.ndarray = field(default=None, repr=False)
    log_first: np.ndarray = field(default=None, repr=False)
    log_power: np.ndarray = field(default=None, repr=False)

    def __post_init__(self) -> None:
        self.extend(_T_START)

    def extend(self, T: int) -> None:
        """Compute the norms up to lag T (incremental, vectorised over degrees and lag blocks).

        Powers of F are kept renormalised with their scale in log space: unscaled powers
        would sink into subnormal numbers, where ``0.53 * 5e-324`` rounds back to
        ``5e-324`` and the tail would never decay.  Products with ``G + F E`` and ``G``
        and all norms are taken per block of lags at once.
        """
        if T <= self.T:
            return
        F, G, E = self.dyn.F, self.dyn.G, self.dyn.E
        D = F.shape[0]
        if self.T == 0:
            self._base = None
            self._logs = {key: np.empty((D, 0)) for key in ("lag", "first", "power")}
        GE = G + F @ E
        new = {key: np.empty((D, T - self.T)) for key in ("lag", "first", "power")}
        for a in range(0, T - self.T, _BLOCK):
            width = min(_BLOCK, T - self.T - a)
            powers, scales = self._next_powers(self.T + a, width)
            # x(k) = sum_s [F^(k-1-s) G + F^(k-s) E] dy(s) for 1 <= s <= k-1, E dy(k), F^(k-1) G dy(0):
            # lag[t] = ||F^(t-1) (G + F E)||, first[t] = ||F^(t-1) G||, power[t] = ||F^t|| (t >= 1).
            with np.errstate(divide="ignore", invalid="ignore"):
                new["lag"][:, a : a + width] = np.log(induced_1norm(powers @ GE[:, None])) + scales
                new["first"][:, a : a + width] = np.log(induced_1norm(powers @ G[:, None])) + scales
                new["power"][:, a : a + width] = np.log(induced_1norm(F[:, None] @ powers)) + scales
        if self.T == 0:
            with np.errstate(divide="ignore"):
                new["lag"][:, 0] = np.log(induced_1norm(E))
            new["first"][:, 0] = -np.inf
            new["power"][:, 0] = 0.0
        for key in new:
            self._logs[key] = np.concatenate([self._logs[key], new[key]], axis=1)
        self.T = T
        self.log_lag, self.log_first, self.log_power = self._logs["lag"], self._logs["first"], self._logs["power"]
        self.lag, self.first, self.power = np.exp(self.log_lag), np.exp(self.log_first), np.exp(self.log_power)

    def _next_powers(self, start: int, width: int) -> tuple[np.ndarray, np.ndarray]:
        """Scaled ``F^(t-1)`` and their log scales for t in [start, start + width) (t = 0: a NaN dummy).

        ``F^(qB + j) = F^(qB) F^j``: the sequential recurrence runs once per block of
        _POWER_BLOCK lags on the anchor ``F^(qB)``, which is renormalised to unit size
        with its scale in log space; the rest is one batched product per block.
        """
        F = self.dyn.F
        D, n = F.shape[0], F.shape[1]
        B = _POWER_BLOCK
        if self._base is None:
            base = np.empty((D, B + 1, n, n))
            base[:, 0] = np.eye(n)
            for j in range(1, B + 1):
                base[:, j] = F @ base[:, j - 1]
            self._base, self._anchor, self._anchor_log, self._anchor_q = base, base[:, 0].copy(), np.zeros(D), 0
        e = np.maximum(np.arange(start - 1, start + width - 1), 0)
        q_last = int(e[-1]) // B
        anchors, logs = [], []
        while self._anchor_q < int(e[0]) // B:
            self._advance_anchor()
        q_first = self._anchor_q
        for _ in range(q_first, q_last + 1):
            anchors.append(self._anchor)
            logs.append(self._anchor_log)
            if self._anchor_q < q_last:
                self._advance_anchor()
        anchors, logs = np.stack(anchors, axis=1), np.stack(logs, axis=1)  # (D, blocks, n, n), (D, blocks)
        k = e // B - q_first
        powers = anchors[:, k] @ self._base[:, e - (e // B) * B]
        scales = logs[:, k]
        if start == 0:
            powers[:, 0] = np.nan
        return powers, scales

    def _advance_anchor(self) -> None:
        anchor = self._anchor @ self._base[:, _POWER_BLOCK]
        size = np.abs(anchor).max(axis=(-2, -1))
        size = np.where(size > 0, size, 1.0)
        self._anchor = anchor / size[:, None, None]
        self._anchor_log = self._anchor_log + np.log(size)
        self._anchor_q += 1

    def radius(self) -> np.ndarray:
        """Spectral radius of F per degree."""
        return spectral_radius(self.dyn.F)

    def weighted_sum(self, which: str, g: np.ndarray, degree_idx: np.ndarray) -> np.ndarray:
        """Rigorous upper bound of ``sum_t seq[t] g^-t`` for each (g, degree) pair.

        For t >= T0 = T - p, ``seq[T0 + j p + r] g^-(T0+jp+r) <= q^j seq[T0+r] g^-(T0+r)``
        with ``q = ||F^p||_1 g^-p < 1`` (submultiplicativity), so the tail is at most
        the last p terms over ``1 - q``.  T doubles until the tail is below 1e-13 of
        the sum.  Returns inf where no p <= T/2 gives q < 1 even at the largest T.
        """
        g = np.asarray(g, dtype=float)
        degree_idx = np.asarray(degree_idx)
        while True:
            total, tail = self._sum_with_tail(which, g, degree_idx)
            ok = np.isfinite(tail) & (tail <= _REL_TAIL * np.maximum(total, 1e-300))
            if np.all(ok) or self.T >= _T_MAX:
                return np.where(np.isfinite(tail), total + tail, np.inf)
            self.extend(2 * self.T)

    def _sum_with_tail(self, which: str, g: np.ndarray, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        log_seq = (self.log_lag if which == "lag" else self.log_first)[idx]  # (P, T)
        log_pw = self.log_power[idx]
        t = np.arange(self.T)
        logg = np.log(g)[:, None]
        half = self.T // 2
        rows = np.arange(len(g))
        with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
            terms = np.exp(log_seq - t[None, :] * logg)
            # q_p = ||F^p|| g^-p < 1 is decided in log space; only the chosen q_p is exponentiated.
            candidates = (log_pw[:, 1 : half + 1] - t[None, 1 : half + 1] * logg) < 0.0
        terms = np.nan_to_num(terms, nan=0.0, posinf=np.inf)
        has = candidates.any(axis=1)
        p = np.where(has, np.argmax(candidates, axis=1) + 1, 1)
        q = np.exp(log_pw[rows, p] - p * logg[:, 0])
        T0 = self.T - p
        cum = np.cumsum(terms, axis=1)
        head = np.where(T0 > 0, cum[rows, np.maximum(T0 - 1, 0)], 0.0)
        last = cum[:, -1] - head
        with np.errstate(divide="ignore", invalid="ignore"):
            tail = np.where(has, last / (1.0 - q), np.inf)
        return head, tail


# --------------------------------------------------------------------------- tight accountant


def _check_domain(g: np.ndarray, rho: np.ndarray, alpha: float) -> None:
    bad = np.flatnonzero((g <= rho) | (g <= alpha) | (g >= 1) | ~np.isfinite(g))
    if bad.size:
        i = int(bad[0])
        raise InfeasibleDesignError(
            explain(f"g[{i}]", f"a decay in (max(rho(M_i), alpha), 1) = ({max(rho[i], alpha):.6g}, 1)", f"g = {g[i]:.6g}",
                    "Raise g_i above the spectral radius of the estimate-difference dynamics and alpha.")
        )


def tight_epsilon(norms: ImpulseNorms, degree_idx: np.ndarray, schedule, adjacency: Adjacency) -> np.ndarray:
    """Sound epsilon_i for every agent (the default accountant).

    ``epsilon_i >= sum_k ||beta(k)||_1 / b_i(k)`` for every adjacent pair, where the
    bound uses ``||sum_s H(k, s) dy(s)||_1 <= sum_s ||H(k, s)||_1 m h(s)``.

    Parameters
    ----------
    norms : impulse norms of the agents' difference dynamics, one row per distinct degree.
    degree_idx : (N,) index of each agent's degree in ``norms``.
    schedule : Exponential-, Polynomial- or GeneralSchedule.
    adjacency : the neighbouring relation.
    """
    degree_idx = np.asarray(degree_idx)
    if isinstance(schedule, ExponentialSchedule) and adjacency.h is None:
        # Agents sharing (degree, c, g) share epsilon: evaluate each distinct triple once.
        keys, inverse = np.unique(np.column_stack([degree_idx, schedule.c, schedule.g]), axis=0, return_inverse=True)
        eps = _tight_exponential(norms, keys[:, 0].astype(int), keys[:, 1], keys[:, 2], adjacency)
        return eps[inverse.ravel()]
    if adjacency.max_onset:
        raise DpdesignInputError(
            explain("max_onset", "None for non-exponential schedules or general envelopes", repr(adjacency.max_onset),
                    "Onset options are implemented for b = c g^k and h = alpha^k.")
        )
    return _tight_generic(norms, degree_idx, schedule, adjacency)


def _tight_exponential(norms: ImpulseNorms, idx: np.ndarray, c: np.ndarray, g: np.ndarray, adj: Adjacency) -> np.ndarray:
    """Closed form for ``b = c g^k``, ``h = alpha^k``.

    With ``S_lag(g) = sum_t lag[t] g^-t`` (so ``g S_lag = sum_t ||F^t L||_1 g^-t`` for full order):
    full order ``(m/c) g S_lag(g) / (g - alpha)``, which equals Corollary ``CDPP`` when
    ``||F^t L||_1 = ||F||_1^t ||L||_1``.
    Reduced: ``(m/c) [g/(g-alpha) + S_first(g) + alpha/(g-alpha) S_lag(g)]`` (the three
    terms: the released output, dy(0) through G only, later dy through G and Lbar).
    With onsets up to K0: ``g^-K0`` times the loss of a pair whose first step is interior.
    """
    g = np.asarray(g, dtype=float)
    _check_domain(g, norms.radius()[idx], adj.alpha)
    m, a = adj.m, adj.alpha
    s_lag = norms.weighted_sum("lag", g, idx)
    if not norms.dyn.released:
        base = m / c * s_lag * g / (g - a)
        onset = base
    else:
        s_first = norms.weighted_sum("first", g, idx)
        base = m / c * (g / (g - a) + s_first + a / (g - a) * s_lag)
        onset = m / c * g / (g - a) * (1.0 + s_lag)
    if adj.max_onset:
        return np.maximum(base, onset * g ** (-float(adj.max_onset)))
    return base


def _geometric_bound(log_seq: np.ndarray, log_power: np.ndarray, rate: float) -> np.ndarray:
    """C with ``seq[t] <= C rate^t`` for all t (same p-step argument as the tail), or inf."""
    T = log_seq.shape[1]
    t = np.arange(T)
    with np.errstate(divide="ignore", over="ignore"):
        scaled = np.exp(log_seq - t[None, :] * np.log(rate))
        qs = np.exp(log_power - t[None, :] * np.log(rate))
    cand = qs[:, 1 : T // 2 + 1] < 1.0
    return np.where(cand.any(axis=1), np.max(scaled, axis=1), np.inf)


def _tight_generic(norms: ImpulseNorms, idx: np.ndarray, schedule, adj: Adjacency) -> np.ndarray:
    """Finite-horizon sum of the loss series plus a proven geometric-times-linear tail.

    For k >= T, ``conv(k) <= D (k+1) mu^k`` with ``mu = max(rho_bar, alpha)`` where the
    impulse norms obey ``a_t <= C rho_bar^t``; the weights ``1/p(k)`` grow by at most
    the schedule's ``growth_bound`` per step, so the tail is a geometric series.
    """
    T = max(norms.T, getattr(schedule, "horizon", 0), 2000)
    norms.extend(T)
    k = np.arange(T)
    h = adj.envelope(k)
    rho = norms.radius()
    D = norms.dyn.n_degrees
    rho_bar = np.minimum(0.5 * (rho + 1.0), np.maximum(rho * 1.02, rho + 1e-3))
    conv = np.empty((D, T))
    for j in range(D):
        lag = norms.lag[j, :T]
        if norms.dyn.released:
            # sum_{s<=k} lag[k-s] h(s), with the s = 0 step swapped for its G-only norm, plus the released dy(k)
            inner = np.convolve(lag, h)[:T] - lag * h[0] + norms.first[j, :T] * h[0] + h
        else:
            inner = np.convolve(lag, h)[:T]  # lag[0] = ||E|| = 0: dy(k) first reaches xhat(k+1)
        conv[j] = inner
    with np.errstate(divide="ignore"):
        h_scale = 1.0 if adj.h is None else float(np.max(np.exp(np.log(h) - k * np.log(adj.alpha))))
    out = np.empty(idx.shape[0])
    weights = 1.0 / schedule.scale(k)  # (N, T)
    for j in range(D):
        agents = np.flatnonzero(idx == j)
        if agents.size == 0:
            continue
        mu = max(rho_bar[j], adj.alpha)
        cg = _geometric_bound(norms.log_lag[j : j + 1, :T], norms.log_power[j : j + 1, :T], rho_bar[j])[0]
        c0 = _geometric_bound(norms.log_first[j : j + 1, :T], norms.log_power[j : j + 1, :T], rho_bar[j])[0] if norms.dyn.released else 0.0
        Dk = h_scale * (cg / mu + c0 / mu + (1.0 if norms.dyn.released else 0.0))
        ratio = schedule.growth_bound(T) * (T + 2.0) / (T + 1.0) * mu
        head = adj.m * weights[agents] @ conv[j]
        if not np.isfinite(Dk) or ratio >= 1.0:
            out[agents] = np.inf
            continue
        first_tail = adj.m * Dk * (T + 1.0) * mu**T * weights[agents, -1] * schedule.growth_bound(T)
        out[agents] = head + first_tail / (1.0 - ratio)
    return out


# --------------------------------------------------------------------------- paper's closed forms


def _ratio_sum(num: np.ndarray, den: np.ndarray | None = None, *, log_den: np.ndarray | None = None) -> float:
    """``sum num / den`` in log space; a term whose numerator and denominator both underflow counts 0."""
    with np.errstate(divide="ignore", invalid="ignore"):
        log_den = np.log(den) if log_den is None else log_den
        terms = np.exp(np.log(num) - log_den)
    return float(np.sum(np.nan_to_num(terms, nan=0.0)))


def _require(cond: bool, name: str, expected: str, found: str, theorem: str) -> None:
    if not cond:
        raise InfeasibleDesignError(explain(name, expected + f" (hypothesis of {theorem})", found, f"The paper's {theorem} does not apply; use accountant='tight'."))


def epsilon_dp1(l: float, L_norm: float, m: float, c: float, h: Callable, p: Callable, *, horizon: int = 5000) -> float:
    """Theorem ``DP1``'s series ``||L||_1 m sum_{k>=1} sum_{b<k} l^(k-b-1) h(b) / (c p(k))``, truncated at ``horizon``.

    This is the paper's general series evaluated as written (a truncation, not a bound).
    """
    k = np.arange(1, horizon)
    hb = np.asarray(h(np.arange(horizon - 1, dtype=float)), dtype=float)
    conv = np.convolve(l ** np.arange(horizon - 1, dtype=float), hb)[: horizon - 1]
    return L_norm * m * _ratio_sum(conv, c * np.asarray(p(k.astype(float)), dtype=float))


def epsilon_con2(l: float, L_norm: float, m: float, c: float, h: Callable, *, horizon: int = 20000) -> float:
    """Corollary ``con2`` (b = c/(k+1)^2): ``||L|| m sum_b h(b) [(b+2)^2 - (2b^2+6b+3) l + (b+1)^2 l^2] / (c (1-l)^3)``."""
    _require(l < 1, "l_i", "l_i = ||A - LC - d_i BK||_1 < 1", f"l_i = {l:.6g}", "Corollary con2")
    b = np.arange(horizon, dtype=float)
    poly = (b + 2) ** 2 - (2 * b**2 + 6 * b + 3) * l + (b + 1) ** 2 * l**2
    return float(L_norm * m * np.sum(np.asarray(h(b), dtype=float) * poly) / (c * (1 - l) ** 3))


def epsilon_con3(l: float, L_norm: float, m: float, c: float, g: float, h: Callable, *, horizon: int = 20000) -> float:
    """Corollary ``con3`` (b = c g^k): ``||L|| m / (c (g - l)) sum_b h(b) g^-b``."""
    _require(l < g, "l_i", "l_i < g_i", f"l_i = {l:.6g}, g_i = {g:.6g}", "Corollary con3")
    b = np.arange(horizon, dtype=float)
    return L_norm * m / (c * (g - l)) * _ratio_sum(np.asarray(h(b), dtype=float), log_den=b * np.log(g))


def epsilon_cdpp(l, L_norm, m, c, g, alpha):
    """Corollary ``CDPP``: ``m g ||L||_1 / (c (g - l)(g - alpha))``; needs ``l_i, alpha < g_i`` (vectorised)."""
    l, g, c = np.asarray(l, float), np.asarray(g, float), np.asarray(c, float)
    _require(bool(np.all(l < g)), "l_i", "l_i < g_i", f"max(l_i - g_i) = {np.max(l - g):.6g}", "Corollary CDPP")
    _require(bool(np.all(alpha < g)), "alpha", "alpha < g_i", f"alpha = {alpha}, min g_i = {np.min(g):.6g}", "Corollary CDPP")
    return m * g * L_norm / (c * (g - l) * (g - alpha))


def epsilon_dp2(v: float, w: float, m: float, c: float, h: Callable, p: Callable, *, horizon: int = 5000) -> float:
    """Theorem ``DP2``'s series ``m sum_{k>=1} w sum_{l<k} v^(k-l-1) h(l) / (c p(k)) + m sum_k h(k)/(c p(k))``, truncated."""
    k = np.arange(horizon, dtype=float)
    hk = np.asarray(h(k), dtype=float)
    pk = np.asarray(p(k), dtype=float)
    conv = np.convolve(v ** k[:-1], hk[:-1])[: horizon - 1]
    return m * w * _ratio_sum(conv, c * pk[1:]) + m * _ratio_sum(hk, c * pk)


def epsilon_con4(v: float, w: float, m: float, c: float, h: Callable, *, horizon: int = 20000) -> float:
    """Corollary ``con4`` (b = c/(k+1)^2)."""
    _require(v < 1, "v_i", "v_i = ||A11 - d_i B1 K1||_1 < 1", f"v_i = {v:.6g}", "Corollary con4")
    b = np.arange(horizon, dtype=float)
    hb = np.asarray(h(b), dtype=float)
    poly = (b + 2) ** 2 - (2 * b**2 + 6 * b + 3) * v + (b + 1) ** 2 * v**2
    return float(m * w / (c * (1 - v) ** 3) * np.sum(hb * poly) + m / c * np.sum(hb * (b + 1) ** 2))


def epsilon_con5(v: float, w: float, m: float, c: float, g: float, h: Callable, *, horizon: int = 20000) -> float:
    """Corollary ``con5`` (b = c g^k): ``m (w + g - v) / (c (g - v)) sum_b h(b) g^-b``."""
    _require(v < g, "v_i", "v_i < g_i", f"v_i = {v:.6g}, g_i = {g:.6g}", "Corollary con5")
    b = np.arange(horizon, dtype=float)
    return m * (w + g - v) / (c * (g - v)) * _ratio_sum(np.asarray(h(b), dtype=float), log_den=b * np.log(g))


def epsilon_cdppp(v, w, m, c, g, alpha):
    """Corollary ``CDPPP``: ``m g (w + g - v) / (c (g - v)(g - alpha))``; needs ``v_i, alpha < g_i`` (vectorised)."""
    v, w, g, c = (np.asarray(x, float) for x in (v, w, g, c))
    _require(bool(np.all(v < g)), "v_i", "v_i < g_i", f"max(v_i - g_i) = {np.max(v - g):.6g}", "Corollary CDPPP")
    _require(bool(np.all(alpha < g)), "alpha", "alpha < g_i", f"alpha = {alpha}, min g_i = {np.min(g):.6g}", "Corollary CDPPP")
    return m * g * (w + g - v) / (c * (g - v) * (g - alpha))
