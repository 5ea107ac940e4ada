"""Simulation throughput against raw numpy Laplace sampling, and memory against the horizon.

1. 2,000 trials x 10 agents x 100 steps (the paper's Example 1 on the Petersen graph) with
   running statistics, against ``Generator.laplace`` of the same number of variates, in one run.
2. Peak traced memory of ``simulate(record="stats")`` on a 10,000-agent random 6-regular network
   (10 trials) at 100 and 1000 steps: streaming keeps it independent of the horizon.
3. A 100,000-agent network for 100 steps with running statistics only.
"""

from __future__ import annotations

import time
import tracemalloc

import networkx as nx
import numpy as np

import dpdesign as dp
from dpdesign.examples import example1
from dpdesign.analysis.simulation import simulate


def best_of(fn, repeat: int = 5) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    ex = example1()
    d = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha)
    trials, steps, N, n = 2000, 100, 10, 2
    gen = np.random.default_rng(0)
    raw = best_of(lambda: gen.laplace(0.0, 1.0, size=(steps, N, trials, n)))
    sim = best_of(lambda: simulate(d, steps=steps, trials=trials, rng=1, record="stats"))
    print(f"laplace draws {steps * N * trials * n:,}: numpy {raw:.3f} s, simulate {sim:.3f} s, "
          f"simulation runs at {100 * raw / sim:.0f}% of the raw sampling rate")

    G = nx.random_regular_graph(6, 10_000, seed=2)  # lambda_2 ~ 1.5 > 1.11: the paper's K agrees
    mid = dp.analyze(ex.A, ex.B, ex.C, G, K=ex.K, L=ex.L, g=0.92, c=1.2, m=ex.m, alpha=ex.alpha)
    peaks = {}
    for horizon in (100, 1000):
        tracemalloc.start()
        simulate(mid, steps=horizon, trials=10, rng=0, record="stats")
        peaks[horizon] = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    upfront = 1000 * 10_000 * 10 * 2 * 8
    print(f"10,000 agents x 10 trials, record='stats': peak {peaks[100] / 2**20:.1f} MiB at 100 steps, "
          f"{peaks[1000] / 2**20:.1f} MiB at 1000 steps (ratio {peaks[1000] / peaks[100]:.2f}; "
          f"the noise drawn up front would take {upfront / 2**20:.0f} MiB at 1000 steps)")

    G = nx.random_regular_graph(6, 100_000, seed=2)
    t0 = time.perf_counter()
    big = dp.analyze(ex.A, ex.B, ex.C, G, K=ex.K, L=ex.L, g=0.92, c=1.2, m=ex.m, alpha=ex.alpha)
    t1 = time.perf_counter()
    s = simulate(big, steps=100, trials=1, rng=3, record="stats")
    t2 = time.perf_counter()
    print(f"100,000 agents: analyze {t1 - t0:.2f} s, 100 steps {t2 - t1:.2f} s, "
          f"final consensus error {s.consensus_ms[-1]:.3g} (initial {s.consensus_ms[0]:.3g})")


if __name__ == "__main__":
    main()
