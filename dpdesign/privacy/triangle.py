"""The triangle bound: today's sound accountant, kept by name (``bound="triangle"``).

For every adjacent pair, ``||sum_s H(k, s) dy(s)||_1 <= sum_s ||H(k, s)||_1 m h(s)``
(the triangle inequality and the induced 1-norm), so the loss
``sum_k ||beta(k)||_1 / b(k)`` is at most ``m sum_s h(s) sum_k ||H(k, s)||_1 / b(k)``.
It is the worst case only if one dy could align with every lag at once; the vertex
bound of :mod:`dpdesign.privacy.vertex` is never above it.

References
----------
Zong et al., Theorems 3 (differential privacy, full order), 8 (differential privacy, reduced order); Corollaries 5 (closed-form epsilon, full order), 10 (closed-form epsilon, reduced order).
"""

from __future__ import annotations

import numpy as np

from dpdesign.core.errors import DpdesignInputError, InfeasibleDesignError, explain
from dpdesign.privacy.neighbouring import Neighbouring, ExponentialSchedule
from dpdesign.privacy.impulse import ImpulseNorms

__all__ = ["triangle_exponential", "triangle_generic", "check_domain"]

#: Far points at which a general envelope's promise h(k) <= C alpha^k is spot-checked.
_FAR = 2.0 ** np.arange(12, 31)


def check_domain(g: np.ndarray, rho: np.ndarray, alpha: float) -> None:
    """Raise unless every ``g_i`` lies in ``(max(rho_i, alpha), 1)``."""
    bad = np.flatnonzero((g <= rho) | (g <= alpha) | (g >= 1) | ~np.isfinite(g))
    if bad.size:
        i = int(bad[0])
        raise InfeasibleDesignError(
            explain(f"g[{i}]", f"a decay in (max(rho(M_i), alpha), 1) = ({max(rho[i], alpha):.6g}, 1)", f"g = {g[i]:.6g}",
                    "Raise g_i above the spectral radius of the estimate-difference dynamics and alpha.")
        )


def triangle_exponential(norms: ImpulseNorms, idx: np.ndarray, c: np.ndarray, g: np.ndarray, neighbouring: Neighbouring) -> np.ndarray:
    """Closed form for ``b = c g^k``, ``h = alpha^k``.

    With ``S_lag(g) = sum_t lag[t] g^-t`` (so ``g S_lag = sum_t ||F^t L||_1 g^-t`` for full order):
    full order ``(m/c) g S_lag(g) / (g - alpha)``, which equals Corollary 5 (closed-form epsilon, full order) when
    ``||F^t L||_1 = ||F||_1^t ||L||_1``.
    Reduced: ``(m/c) [g/(g-alpha) + S_first(g) + alpha/(g-alpha) S_lag(g)]`` (the three
    terms: the released output, dy(0) through G only, later dy through G and Lbar).
    With onsets up to K0: ``g^-K0`` times the loss of a pair whose first step is interior.
    """
    g = np.asarray(g, dtype=float)
    check_domain(g, norms.radius()[idx], neighbouring.alpha)
    base, onset = triangle_parts(norms, idx, g, neighbouring)
    base, onset = base / c, onset / c
    if neighbouring.max_onset:
        return np.maximum(base, onset * g ** (-float(neighbouring.max_onset)))
    return base


def triangle_parts(norms: ImpulseNorms, idx: np.ndarray, g: np.ndarray, neighbouring: Neighbouring) -> tuple[np.ndarray, np.ndarray]:
    """Triangle bounds at c = 1 of the pair starting at 0 and of an all-interior pair (onset)."""
    m, a = neighbouring.m, neighbouring.alpha
    s_lag = norms.weighted_sum("lag", g, idx)
    if not norms.dyn.released:
        base = m * s_lag * g / (g - a)
        return base, base
    s_first = norms.weighted_sum("first", g, idx)
    base = m * (g / (g - a) + s_first + a / (g - a) * s_lag)
    onset = m * g / (g - a) * (1.0 + s_lag)
    return base, onset


def _geometric_bound(log_seq: np.ndarray, log_power: np.ndarray, rate: float) -> np.ndarray:
    """C with ``seq[t] <= C rate^t`` for all t (same p-step argument as the tail), or inf."""
    T = log_seq.shape[1]
    t = np.arange(T)
    with np.errstate(divide="ignore", over="ignore"):
        scaled = np.exp(log_seq - t[None, :] * np.log(rate))
        qs = np.exp(log_power - t[None, :] * np.log(rate))
    cand = qs[:, 1 : T // 2 + 1] < 1.0
    return np.where(cand.any(axis=1), np.max(scaled, axis=1), np.inf)


def _envelope_constant(neighbouring: Neighbouring, k: np.ndarray, h: np.ndarray) -> float:
    """The constant C of ``h(k) <= C alpha^k``: 1 for the default envelope, else the checked promise."""
    if neighbouring.h is None:
        return 1.0
    if neighbouring.h_constant is None:
        raise DpdesignInputError(
            explain("neighbouring.h_constant", "the promise h(k) <= C alpha^k for every k (a general envelope h needs it)", "None",
                    "No finite table proves a bound beyond it; pass Neighbouring(h=..., h_constant=C).")
        )
    far = neighbouring.envelope(_FAR)
    kk = np.concatenate([k, _FAR])
    hh = np.concatenate([h, far])
    with np.errstate(divide="ignore", over="ignore"):
        ratio = np.exp(np.log(np.maximum(hh, 0.0)) - kk * np.log(neighbouring.alpha))
    if not np.all(np.isfinite(hh)) or np.any(hh < 0) or np.any(ratio > neighbouring.h_constant * (1 + 1e-12)):
        bad = int(np.argmax(np.where(np.isfinite(ratio), ratio, np.inf)))
        raise DpdesignInputError(
            explain("neighbouring.h", f"h(k) finite, >= 0 and at most h_constant alpha^k = {neighbouring.h_constant:g} * {neighbouring.alpha:g}^k",
                    f"h({kk[bad]:.0f}) = {hh[bad]:.6g}", "Fix the envelope or state a larger h_constant.")
        )
    return float(neighbouring.h_constant)


def _growth(schedule, T: int, agents: np.ndarray) -> np.ndarray:
    """Per agent, a bound on ``b(k) / b(k+1)`` for k >= T."""
    if isinstance(schedule, ExponentialSchedule):
        return 1.0 / np.asarray(schedule.g, dtype=float)[agents]
    return np.full(agents.size, float(schedule.growth_bound(T)))


def triangle_generic(norms: ImpulseNorms, idx: np.ndarray, schedule, neighbouring: Neighbouring) -> np.ndarray:
    """Finite-horizon sum of the loss series plus a proven geometric-times-linear tail.

    For k >= T, ``conv(k) <= D (k+1) mu^k`` with ``mu = max(rho_bar, alpha)`` where the
    impulse norms obey ``a_t <= C rho_bar^t`` and ``h(k) <= h_constant alpha^k``; the
    weights ``1/b(k)`` grow by at most the schedule's ``growth_bound`` per step from
    ``1/b(T)`` on, so the tail is the geometric series
    ``m D (T+1) mu^T / b(T) / (1 - growth (T+2)/(T+1) mu)``.  Sums are taken in log
    space: a divergent epsilon is inf, never NaN.
    """
    T = max(norms.T, getattr(schedule, "horizon", 0), 2000)
    norms.extend(T)
    k = np.arange(T)
    h = neighbouring.envelope(k)
    h_scale = _envelope_constant(neighbouring, k, h)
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
        conv[j] = np.maximum(inner, 0.0)
    out = np.empty(idx.shape[0])
    log_b = schedule.log_scale(np.arange(T + 1))  # (N, T + 1): b at T starts the tail
    for j in range(D):
        agents = np.flatnonzero(idx == j)
        if agents.size == 0:
            continue
        mu = max(rho_bar[j], neighbouring.alpha)
        cg = _geometric_bound(norms.log_lag[j : j + 1, :T], norms.log_power[j : j + 1, :T], rho_bar[j])[0]
        c0 = _geometric_bound(norms.log_first[j : j + 1, :T], norms.log_power[j : j + 1, :T], rho_bar[j])[0] if norms.dyn.released else 0.0
        Dk = h_scale * (cg / mu + c0 / mu + (1.0 if norms.dyn.released else 0.0))
        with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
            terms = np.where(conv[j][None, :] > 0, np.exp(np.log(conv[j])[None, :] - log_b[agents, :T]), 0.0)
            head = neighbouring.m * np.sum(terms, axis=1)
            ratio = _growth(schedule, T, agents) * (T + 2.0) / (T + 1.0) * mu
            first_tail = neighbouring.m * Dk * np.exp(np.log(T + 1.0) + T * np.log(mu) - log_b[agents, T])
            tail = np.where(ratio < 1.0, first_tail / (1.0 - ratio), np.inf)
        total = head + tail
        out[agents] = np.where(np.isfinite(Dk) & ~np.isnan(total), total, np.inf)
    return out
