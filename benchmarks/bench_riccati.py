"""``solve_mare`` at gamma = 1 against ``control.dare`` (the same Riccati equation with Q = R = I), in one run.

For n = 2, 5, 10, 20, 50 (a random A of spectral radius 1.2 and a random n x max(1, n // 4) B,
seeded), the two calls alternate ``--repeat`` times (default 7) and the ratio of their median
wall times is printed with ``max |P - X| / max |X|`` (goal: at most 2x and 1e-10).  Then
``solve_mare`` at gamma = 0.99 and halfway between gamma* and 1 (the modified equation, which
control.dare does not solve), up to ``--modified-up-to`` (default 20).

Usage: ``python benchmarks/bench_riccati.py [--repeat 7] [--sizes 2 5 10 20 50]``
"""

from __future__ import annotations

import argparse
import time

import control
import numpy as np

import dpdesign as dp


def system(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    gen = np.random.default_rng(seed)
    A = gen.standard_normal((n, n))
    A *= 1.2 / np.max(np.abs(np.linalg.eigvals(A)))
    return A, gen.standard_normal((n, max(1, n // 4)))


def medians(first, second, repeat: int) -> tuple[float, float]:
    """Median wall seconds of ``first()`` and ``second()``, called alternately ``repeat`` times."""
    a, b = [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        first()
        t1 = time.perf_counter()
        second()
        a.append(t1 - t0)
        b.append(time.perf_counter() - t1)
    return float(np.median(a)), float(np.median(b))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--sizes", type=int, nargs="+", default=[2, 5, 10, 20, 50])
    parser.add_argument("--modified-up-to", type=int, default=20, help="largest n timed at gamma < 1 (default 20)")
    args = parser.parse_args()
    print(f"{'n':>4} {'r':>3} {'dare s':>10} {'solve_mare s':>13} {'ratio':>7} {'max|P-X|/max|X|':>16}"
          f" {'gamma=0.99 s':>13} {'mid-gamma s':>12}")
    for n in args.sizes:
        A, B = system(n, n)
        I_n, I_r = np.eye(n), np.eye(B.shape[1])
        X = control.dare(A, B, I_n, I_r)[0]
        P = dp.solve_mare(A, B, 1.0)
        err = float(np.max(np.abs(P - X)) / np.max(np.abs(X)))
        dare_s, ours_s = medians(lambda: control.dare(A, B, I_n, I_r), lambda: dp.solve_mare(A, B, 1.0), args.repeat)
        near_s = mid_s = float("nan")
        if n <= args.modified_up_to:  # gamma < 1 solves an n^2 linear system per Newton step (and gamma* an LMI)
            mid = (dp.critical_gamma(A, B) + 1.0) / 2
            _, near_s = medians(lambda: None, lambda: dp.solve_mare(A, B, 0.99), max(3, args.repeat // 2))
            _, mid_s = medians(lambda: None, lambda: dp.solve_mare(A, B, mid), max(3, args.repeat // 2))
        print(f"{n:>4} {B.shape[1]:>3} {dare_s:>10.2e} {ours_s:>13.2e} {ours_s / dare_s:>7.2f} {err:>16.1e}"
              f" {near_s:>13.2e} {mid_s:>12.2e}", flush=True)


if __name__ == "__main__":
    main()
