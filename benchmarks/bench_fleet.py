"""The ZeroMQ fleet's step rate and start-up: 10 agents on loopback, and its scaling to 20 and 50.

Each run starts one ``dpdesign agent`` program per agent (``run_fleet(..., transport="zmq")``)
on loopback and reports

* start-up: seconds from launching the programs until the first agent has finished step 0
  (every program imported, bound, heard every other's hello);
* step rate: steps over the slowest agent's seconds from step 0 to its last step.

Goals for 10 agents: at least 500 steps per second and start-up within 3 s.  One two-state
plant (unstable A, one measured state) with designed gains on the Petersen graph (10 agents)
and on random 3-regular graphs (20 and 50 agents).  Secure noise (OpenDP,
operating-system entropy: what a deployment runs) and the simulation noise; plaintext and
CurveZMQ.  Each configuration runs ``repeat`` times; the median is reported.  Wall-clock
figures depend on the machine and its load: run it on a quiet machine and say how loaded
it was (the load average is printed).

Run: ``python benchmarks/bench_fleet.py [--steps 2000] [--repeat 3] [--quick]``.
"""

from __future__ import annotations

import argparse
import os
import time

import networkx as nx
import numpy as np

import dpdesign as dp


def designs() -> dict[int, object]:
    """One two-state plant (unstable A, one measured state) with designed gains on 3-regular graphs of 10, 20, 50 agents."""
    A, B, C = np.array([[1.05, 0.1], [0.0, 0.9]]), np.eye(2), np.array([[1.0, 0.0]])
    graphs = {10: nx.petersen_graph(), 20: nx.random_regular_graph(3, 20, seed=20), 50: nx.random_regular_graph(3, 50, seed=50)}
    return {N: dp.design_gains(A, B, C, G, 5.0, c=1.0, m=1.0, alpha=0.5) for N, G in graphs.items()}


def one(design, steps: int, noise: str, curve: bool) -> tuple[float, ...]:
    """(start-up seconds, steps per second, wall seconds, steps broadcast, links down) of one ZeroMQ run."""
    t0 = time.perf_counter()
    run = dp.run_fleet(design, steps, transport="zmq", noise=noise, rng=0, timeout=1.0, curve=curve, fraction=0.5)
    wall = time.perf_counter() - t0
    ran = run.horizon if noise == "secure" else steps  # past the secure horizon nobody broadcasts
    assert not run.dead, run.dead
    return run.start_seconds, steps / run.run_seconds, wall, ran, len(run.missing)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="10 agents only")
    args = parser.parse_args()
    print(f"load average before: {os.getloadavg()}, {os.cpu_count()} CPUs")
    ds = designs()
    sizes = (10,) if args.quick else (10, 20, 50)
    configs = [("secure", False), ("secure", True), ("simulation", False)]
    print(f"{'agents':>6} {'noise':>10} {'curve':>5} {'start s':>8} {'steps/s':>8} {'wall s':>7} {'broadcast':>9} {'links down':>10}")
    for N in sizes:
        for noise, curve in configs if N == 10 else configs[:2]:
            rows = [one(ds[N], args.steps, noise, curve) for _ in range(args.repeat)]
            start, rate, wall, ran, down = (float(np.median([r[c] for r in rows])) for c in range(5))
            print(f"{N:>6} {noise:>10} {str(curve):>5} {start:>8.2f} {rate:>8.0f} {wall:>7.2f} {int(ran):>9} {int(down):>10}", flush=True)
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
