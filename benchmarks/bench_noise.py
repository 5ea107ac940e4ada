"""The simulator's Laplace and Gaussian samplers against numpy's ``Generator.laplace`` / ``Generator.normal``, in one run.

1. The sampler alone: ``10^7`` standard Laplace variates (exponential and sign byte) against
   ``Generator.laplace`` of the same count.
2. ``simulate(record="stats")`` on 2,000 agents (the paper's Example 1 plant on a random
   6-regular graph), 50 trials x 100 steps: simulated variates per second over
   ``Generator.laplace`` variates per second (goal: at least 1.5), with the paper's gains
   (K drives one input from one coordinate) and with a dense K (every input driven from
   every coordinate: the general case of the block-product loop), and with the gains of
   ``design_gains`` (method auto, eps* = 5, c = 1.2).
3. The Gaussian sampler alone (``Generator.standard_normal`` on the block streams) against
   ``Generator.normal`` of the same count, and ``simulate(record="stats")`` of a Gaussian design
   of ``method="auto"`` (``design_gains(..., noise="gaussian")``) on the same 2,000 agents against
   ``Generator.normal`` of the same number of variates (goal: at least 1.0).

Each comparison alternates the two timed calls, ``repeat`` times, and reports the ratio of
their medians: on a shared machine the load moves between calls, and alternating spreads
it over both.
"""

from __future__ import annotations

import time

import networkx as nx
import numpy as np

import dpdesign as dp
from dpdesign.analysis.simulation import simulate
from dpdesign.analysis.simulation.gaussian_noise import normal_from_streams
from dpdesign.analysis.simulation.noise import laplace_from_streams
from dpdesign.examples import example1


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
    gen = np.random.default_rng(0)
    count = 10**7
    numpy_s, ours_s = medians(lambda: gen.laplace(0.0, 1.0, size=count), lambda: laplace_from_streams(1, count), 5)
    print(f"sampler alone, {count:,} variates: Generator.laplace {numpy_s:.3f} s, dpdesign {ours_s:.3f} s, "
          f"ratio {numpy_s / ours_s:.2f}")

    ex = example1()
    G = nx.random_regular_graph(6, 2000, seed=2)  # lambda_2 ~ 1.5 > 1.11: the paper's K agrees
    dense_K = np.array([[0.18, 0.01], [0.01, 0.1]])  # agrees on [1.5, 10.5] too; reads both coordinates
    steps, trials, N, n = 100, 50, 2000, 2
    variates = steps * trials * N * n
    auto = dp.design_gains(ex.A, ex.B, ex.C, G, 5.0, c=1.2, m=ex.m, alpha=ex.alpha)  # its K: diagonal plus 1e-20 residue
    for label, K in (("paper's K", ex.K), ("dense K", dense_K), ("design_gains auto K", None)):
        d = auto if K is None else dp.analyze(ex.A, ex.B, ex.C, G, K=K, L=ex.L, g=0.92, c=1.2, m=ex.m, alpha=ex.alpha)
        simulate(d, steps=2, trials=trials, rng=1, record="stats")  # first-call costs out of the timing
        raw, sim = medians(lambda: gen.laplace(0.0, 1.0, size=variates),
                           lambda d=d: simulate(d, steps=steps, trials=trials, rng=1, record="stats"), 7)
        print(f"simulate ({label}), 2,000 agents x {trials} trials x {steps} steps ({variates:,} variates): "
              f"Generator.laplace {raw:.3f} s, simulate {sim:.3f} s, "
              f"ratio simulate / Generator.laplace (variates per second, medians of 7) {raw / sim:.2f}")
    _gaussian(gen, ex, G, steps, trials)


def _gaussian(gen: np.random.Generator, ex, G, steps: int, trials: int) -> None:
    """Section 3: the Gaussian sampler alone, then simulate of a Gaussian auto design, against Generator.normal."""
    count = 10**7
    numpy_s, ours_s = medians(lambda: gen.normal(0.0, 1.0, size=count), lambda: normal_from_streams(1, count), 5)
    print(f"Gaussian sampler alone, {count:,} variates: Generator.normal {numpy_s:.3f} s, dpdesign {ours_s:.3f} s, "
          f"ratio {numpy_s / ours_s:.2f}")
    d = dp.design_gains(ex.A, ex.B, ex.C, G, 5.0, m=ex.m, alpha=ex.alpha, noise="gaussian", delta=1e-6)
    variates = steps * trials * G.number_of_nodes() * ex.A.shape[0]
    simulate(d, steps=2, trials=trials, rng=1, record="stats")
    raw, sim = medians(lambda: gen.normal(0.0, 1.0, size=variates),
                       lambda: simulate(d, steps=steps, trials=trials, rng=1, record="stats"), 7)
    print(f"simulate (Gaussian auto design), 2,000 agents x {trials} trials x {steps} steps ({variates:,} variates): "
          f"Generator.normal {raw:.3f} s, simulate {sim:.3f} s, "
          f"ratio simulate / Generator.normal (variates per second, medians of 7) {raw / sim:.2f}")


if __name__ == "__main__":
    main()
