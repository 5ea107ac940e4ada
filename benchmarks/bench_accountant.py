"""Accountant time against the horizon the tail bound needs (g approaching rho(M)), for both sound bounds.

As g -> rho(M_i) the series sum_t ||M^t L||_1 g^-t converges more slowly and the cached
impulse norms grow; times are ratios to the easiest case in the same run.  Past the
longest cached horizon (2^17 lags) the closed-form Lyapunov tail takes over, so the
epsilon stays finite (last rows: a 2x2 Jordan block at 0.999, exact value in closed form).
"""

from __future__ import annotations

import time

import numpy as np

from dpdesign.privacy import (
    Neighbouring, DifferenceDynamics, ExponentialSchedule, ImpulseNorms, full_order_dynamics, tight_epsilon,
)


def main() -> None:
    A, B, C = np.array([[1.2, 0.0], [0.0, 0.5]]), np.eye(2), np.array([[1.0, 0.0]])
    K, L = np.array([[0.18, 0.0], [0.0, 0.0]]), np.array([[0.5], [0.45]])
    rho = float(np.max(np.abs(np.linalg.eigvals(A - L @ C - 3.0 * B @ K))))  # 0.5
    base = None
    print(f"{'g - rho':>9} {'horizon T':>10} {'seconds':>9} {'ratio':>7} {'triangle':>10} {'vertex':>10} {'vertex s':>9}")
    for gap in (0.2, 0.05, 1e-2, 1e-3, 1e-4):
        t0 = time.perf_counter()
        norms = ImpulseNorms(full_order_dynamics(A, B, C, K, L, [3.0]))
        sched = ExponentialSchedule(np.array([1.2]), np.array([rho + gap]))
        eps = tight_epsilon(norms, [0], sched, Neighbouring(0.5, 0.3), bound="triangle")[0]
        dt = time.perf_counter() - t0
        t0 = time.perf_counter()
        ver = tight_epsilon(norms, [0], sched, Neighbouring(0.5, 0.3))[0]
        dv = time.perf_counter() - t0
        base = base or dt
        print(f"{gap:>9.0e} {norms.T:>10d} {dt:>9.4f} {dt / base:>7.1f} {eps:>10.4g} {ver:>10.4g} {dv:>9.4f}")
    F, G = np.array([[0.999, 1.0], [0.0, 0.999]]), np.array([[0.0], [1.0]])
    norms = ImpulseNorms(DifferenceDynamics(F[None], G[None], np.zeros((1, 2, 1)), False))
    g, a = 0.9991, 0.5
    x = 0.999 / g
    exact = g / (g - a) / g * (1.0 / (g * (1 - x) ** 2) + 1.0 / (1 - x))
    for bound in ("triangle", "vertex"):
        t0 = time.perf_counter()
        eps = tight_epsilon(norms, [0], ExponentialSchedule(np.ones(1), np.array([g])), Neighbouring(1.0, a), bound=bound)[0]
        print(f"Jordan block 0.999, g = 0.9991, {bound}: {eps:.6g} (exact {exact:.6g}, +{eps / exact - 1:.1e}), "
              f"{time.perf_counter() - t0:.2f} s, horizon {norms.T}")


if __name__ == "__main__":
    main()
