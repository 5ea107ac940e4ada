"""The simulator's Laplace sampler against numpy's ``Generator.laplace``, in one run.

1. The sampler alone: ``10^7`` standard Laplace variates (exponential and sign byte) against
   ``Generator.laplace`` of the same count.
2. ``simulate(record="stats")`` on 2,000 agents (the paper's Example 1 plant on a random
   6-regular graph), 50 trials x 100 steps: simulated variates per second over
   ``Generator.laplace`` variates per second (goal: at least 1.5).
"""

from __future__ import annotations

import time

import networkx as nx
import numpy as np

import dpdesign as dp
from dpdesign.analysis.simulation import simulate
from dpdesign.analysis.simulation.noise import laplace_from_streams
from dpdesign.examples import example1


def best_of(fn, repeat: int = 5) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    gen = np.random.default_rng(0)
    count = 10**7
    numpy_s = best_of(lambda: gen.laplace(0.0, 1.0, size=count))
    ours_s = best_of(lambda: laplace_from_streams(1, count))
    print(f"sampler alone, {count:,} variates: Generator.laplace {numpy_s:.3f} s, dpdesign {ours_s:.3f} s, "
          f"ratio {numpy_s / ours_s:.2f}")

    ex = example1()
    G = nx.random_regular_graph(6, 2000, seed=2)  # lambda_2 ~ 1.5 > 1.11: the paper's K agrees
    d = dp.analyze(ex.A, ex.B, ex.C, G, K=ex.K, L=ex.L, g=0.92, c=1.2, m=ex.m, alpha=ex.alpha)
    steps, trials, N, n = 100, 50, 2000, 2
    variates = steps * trials * N * n
    raw = best_of(lambda: gen.laplace(0.0, 1.0, size=variates), 3)
    sim = best_of(lambda: simulate(d, steps=steps, trials=trials, rng=1, record="stats"), 3)
    print(f"simulate, 2,000 agents x {trials} trials x {steps} steps ({variates:,} variates): "
          f"Generator.laplace {raw:.3f} s, simulate {sim:.3f} s, "
          f"ratio simulate / Generator.laplace (variates per second) {raw / sim:.2f}")


if __name__ == "__main__":
    main()
