"""Accountant time against the horizon the tail bound needs (g approaching rho(M)).

As g -> rho(M_i) the series sum_t ||M^t L||_1 g^-t converges more slowly and the cached
impulse norms grow; times are ratios to the easiest case in the same run.
"""

from __future__ import annotations

import time

import numpy as np

from dpdesign.privacy import Adjacency, ExponentialSchedule, ImpulseNorms, full_order_dynamics, tight_epsilon


def main() -> None:
    A, B, C = np.array([[1.2, 0.0], [0.0, 0.5]]), np.eye(2), np.array([[1.0, 0.0]])
    K, L = np.array([[0.18, 0.0], [0.0, 0.0]]), np.array([[0.5], [0.45]])
    rho = float(np.max(np.abs(np.linalg.eigvals(A - L @ C - 3.0 * B @ K))))  # 0.5
    base = None
    print(f"{'g - rho':>9} {'horizon T':>10} {'seconds':>9} {'ratio':>7} {'epsilon':>10}")
    for gap in (0.2, 0.05, 1e-2, 1e-3, 1e-4):
        t0 = time.perf_counter()
        norms = ImpulseNorms(full_order_dynamics(A, B, C, K, L, [3.0]))
        eps = tight_epsilon(norms, [0], ExponentialSchedule(np.array([1.2]), np.array([rho + gap])), Adjacency(0.5, 0.3))[0]
        dt = time.perf_counter() - t0
        base = base or dt
        print(f"{gap:>9.0e} {norms.T:>10d} {dt:>9.4f} {dt / base:>7.1f} {eps:>10.4g}")


if __name__ == "__main__":
    main()
