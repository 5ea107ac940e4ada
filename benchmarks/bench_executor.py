"""Speedup of 2 workers over 1, in one run: a local process pool and a local Dask cluster.

The workload is `run_bench` of SYSTEMS random systems with `method="auto"` (the benchmark recipe's
recipe), then a chunked `simulate` of the paper's Example 1; the records and statistics
are checked identical across executors.  Usage:

    python benchmarks/bench_executor.py [--systems 8]
"""

from __future__ import annotations

import argparse
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

import dpdesign as dp
from dpdesign.bench import run_bench
from dpdesign.examples import example1
from dpdesign.analysis.simulation import simulate


def options(systems: int) -> dict:
    return {"systems": systems, "seed": 0, "n_range": (2, 5), "radius_range": (0.9, 1.15), "agents_range": (8, 30),
            "graph": "erdos-renyi", "observer": "full", "eps_star": 5.0, "c": 10.0, "m": 1.0, "alpha": 0.5,
            "methods": ["auto"], "verify": 0}


def strip(result: dict) -> list:
    return [{k: (str(v) if isinstance(v, float) else v) for k, v in r.items() if k != "seconds"} for r in result["records"]]


def timed(fn) -> tuple[float, object]:
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--systems", type=int, default=8)
    args = parser.parse_args()
    ex = example1()
    d = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha)

    parts: dict = {}

    def workload(executor):
        t0 = time.perf_counter()
        bench = run_bench(options(args.systems), progress=False, executor=executor)
        t1 = time.perf_counter()
        sim = simulate(d, steps=200, trials=20_000, rng=0, record="stats", executor=executor, chunks=8)
        parts["bench"], parts["simulate"] = t1 - t0, time.perf_counter() - t1
        return strip(bench), sim.consensus_trials

    reference = workload(None)
    print(f"workload: bench of {args.systems} systems (method auto) + simulate 20,000 trials x 200 steps in 8 chunks")
    from distributed import Client, LocalCluster

    rows = []
    for name in ("process pool", "dask LocalCluster"):
        times = {}
        for workers in (1, 2):
            if name == "process pool":
                with ProcessPoolExecutor(workers) as pool:
                    workload(pool)  # warm the workers (imports) before timing
                    times[workers], out = timed(lambda: workload(pool))
            else:
                with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None, silence_logs=40) as cluster, Client(cluster) as client:
                    workload(client)
                    times[workers], out = timed(lambda: workload(client))
            assert out[0] == reference[0] and np.array_equal(out[1], reference[1]), "results depend on the executor"
            times[workers, "parts"] = dict(parts)
        rows.append((name, times))
    print(f"{'executor':>18} {'1 worker s':>11} {'2 workers s':>12} {'speedup':>8}   bench part 1 -> 2 workers, simulate part")
    for name, t in rows:
        p1, p2 = t[1, "parts"], t[2, "parts"]
        print(f"{name:>18} {t[1]:>11.2f} {t[2]:>12.2f} {t[1] / t[2]:>8.2f}   {p1['bench']:.2f} -> {p2['bench']:.2f} s, "
              f"{p1['simulate']:.2f} -> {p2['simulate']:.2f} s ({p1['simulate'] / p2['simulate']:.2f}x)")
    print("records and statistics identical to the serial run on every executor")


if __name__ == "__main__":
    main()
