"""Rates measured from simulated mean-square errors: log-linear and ``k^p r^(2k)`` fits with bootstrap intervals.

References
----------
Zong et al., Theorem 2 (mean-square rate, full order).
"""

from __future__ import annotations

import numpy as np

from dpdesign.core.linalg import ALMOST_ONE

__all__ = ["fit_rate", "fit_poly_rate", "verification_steps"]


def fit_rate(trials_err: np.ndarray, rng: np.random.Generator) -> tuple[float, tuple[float, float]]:
    """Log-linear fit of the mean-square error over the second half of its decay.

    The window ends where the mean-square error is smallest: with an unstable A the
    agreement value grows like rho(A)^k and the disagreement, a difference of large
    numbers, hits a rounding floor that then grows with it (seen: 1e-20 at k = 60 on
    Example 1, rising at 1.2 per step after it), which is not the protocol's rate.
    """
    ms_all = np.mean(trials_err, axis=1)
    end = int(np.argmin(np.where(np.isfinite(ms_all), ms_all, np.inf)))
    if end < 20:
        end = trials_err.shape[0] - 1
    k = np.arange(end // 2, end + 1)

    def rate(sample: np.ndarray) -> float:
        ms = np.mean(sample[k], axis=1)
        return float(np.exp(np.polyfit(k, np.log(np.maximum(ms, 1e-300)), 1)[0] / 2))

    est = rate(trials_err)
    boots = [rate(trials_err[:, rng.integers(0, trials_err.shape[1], trials_err.shape[1])]) for _ in range(200)]
    return est, (float(np.quantile(boots, 0.025)), float(np.quantile(boots, 0.975)))


def verification_steps(rate: float) -> int:
    """Default Monte Carlo horizon: long enough for rate^k to fall by 1e-8 (60 to 5000 steps).

    A slow design (rate 0.95) is still in its transient after 60 steps, and the
    almost-sure test (final error below 1e-3 of the initial) would fail for that reason.
    """
    return int(min(5000, max(60, np.ceil(np.log(1e-8) / np.log(min(max(rate, 1e-3), ALMOST_ONE))))))


def fit_poly_rate(trials_err: np.ndarray, rng: np.random.Generator) -> tuple[float, tuple[float, float], float]:
    """Fit ``log ms = a + 2 k log r + p log k`` on the same window as :func:`fit_rate`.

    When two of the rate's radii coincide (or a closed-loop matrix has a Jordan block) the
    error decays like ``k^p r^(2k)``; a log-linear fit then reads ``r exp(p / (2 k))`` instead.
    """
    ms_all = np.mean(trials_err, axis=1)
    end = int(np.argmin(np.where(np.isfinite(ms_all), ms_all, np.inf)))
    if end < 20:
        end = trials_err.shape[0] - 1
    k = np.arange(max(1, end // 2), end + 1)
    X = np.stack([np.ones(k.size), k, np.log(k)], axis=1)

    def fit(sample: np.ndarray) -> np.ndarray:
        ms = np.mean(sample[k], axis=1)
        return np.linalg.lstsq(X, np.log(np.maximum(ms, 1e-300)), rcond=None)[0]

    coef = fit(trials_err)
    boots = np.array([fit(trials_err[:, rng.integers(0, trials_err.shape[1], trials_err.shape[1])])[1] for _ in range(200)])
    rates = np.exp(boots / 2)
    return float(np.exp(coef[1] / 2)), (float(np.quantile(rates, 0.025)), float(np.quantile(rates, 0.975))), float(coef[2])
