"""The ZeroMQ fleet's step rate and start-up: 10 agents on loopback, and its scaling to 20 and 50.

Each run starts one ``dpdesign agent`` program per agent (``run_fleet(..., transport="zmq")``)
on loopback and reports

* start-up: seconds from launching the programs until the first agent has finished step 0
  (every program imported, bound, heard every other's hello);
* CPU per step: the agent programs' CPU seconds (user and system, from ``getrusage``) of a
  run, less those of a run of a tenth of the steps, per step; the CPU count over it is the
  step rate the agents' own CPU time allows ("CPU-implied"): the protocol's cost, less
  dependent on what else runs than the wall-clock rate, though contention (context
  switches, caches) still inflates it on a loaded machine;
* step rate: steps over the slowest agent's seconds from step 0 to its last step, on runs in
  which every step broadcasts (secure noise stops at its horizon, a few dozen steps for these
  designs, so its runs are that long; the simulation noise broadcasts every step).

Goals for 10 agents: at least 500 steps per second and start-up within 3 s.  One two-state
plant (unstable A, one measured state) with designed gains on the Petersen graph (10 agents)
and on random 3-regular graphs (20 and 50 agents).  Secure noise (OpenDP,
operating-system entropy: what a deployment runs; its agent programs import OpenDP) and the
simulation noise (its agent programs import only the simulator's noise module, numpy, not the
simulator); plaintext and CurveZMQ.  Each configuration runs ``repeat`` times; the median is reported.  Wall-clock
figures depend on the machine and its load: run it on a quiet machine and say how loaded
it was (the load average is printed).

Run: ``python benchmarks/bench_fleet.py [--steps 2000] [--repeat 3] [--quick]``.
"""

from __future__ import annotations

import argparse
import os
import resource
import time

import networkx as nx
import numpy as np

import dpdesign as dp


# The secure noise's grid may add this much to epsilon_i: coarser grids reach further (its horizon).
FRACTION = 0.01


def designs() -> dict[int, object]:
    """One two-state plant (unstable A, one measured state) with designed gains on 3-regular graphs of 10, 20, 50 agents."""
    A, B, C = np.array([[1.05, 0.1], [0.0, 0.9]]), np.eye(2), np.array([[1.0, 0.0]])
    graphs = {10: nx.petersen_graph(), 20: nx.random_regular_graph(3, 20, seed=20), 50: nx.random_regular_graph(3, 50, seed=50)}
    return {N: dp.design_gains(A, B, C, G, 5.0, c=1.0, m=1.0, alpha=0.5) for N, G in graphs.items()}


def secure_steps(design, steps: int) -> int:
    """The most steps up to ``steps`` that secure noise broadcasts throughout (its horizon is then the run's length)."""
    from dpdesign.runtime import Agent, SecureNoise

    return int(Agent(design, 0, noise=SecureNoise(steps, fraction=FRACTION)).horizon)


def children_cpu() -> float:
    """CPU seconds (user + system) of every child process that has ended so far."""
    use = resource.getrusage(resource.RUSAGE_CHILDREN)
    return use.ru_utime + use.ru_stime


def one(design, steps: int, noise: str, curve: bool) -> tuple[float, ...]:
    """(start-up seconds, steps per second, wall seconds, steps, links down, agents' CPU seconds) of one ZeroMQ run."""
    cpu, t0 = children_cpu(), time.perf_counter()
    run = dp.run_fleet(design, steps, transport="zmq", noise=noise, rng=0, timeout=1.0, curve=curve, fraction=FRACTION)
    wall = time.perf_counter() - t0
    assert not run.dead and run.horizon == steps, (run.dead, run.horizon)  # every step broadcast: the rate is the protocol's
    return run.start_seconds, steps / run.run_seconds, wall, steps, len(run.missing), children_cpu() - cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="10 agents only")
    args = parser.parse_args()
    print(f"load average before: {os.getloadavg()}, {os.cpu_count()} CPUs")
    ds = designs()
    sizes = (10,) if args.quick else (10, 20, 50)
    print(f"{'agents':>6} {'noise':>10} {'curve':>5} {'start s':>8} {'steps/s':>8} {'wall s':>7} {'steps':>6} {'links down':>10} "
          f"{'CPU ms/step':>11} {'CPU-implied steps/s':>20}")
    for N in sizes:
        configs = [("simulation", False), ("simulation", True), ("secure", False)] if N == 10 else [("simulation", False)]
        for noise, curve in configs:
            steps = secure_steps(ds[N], args.steps) if noise == "secure" else args.steps
            rows, short = [], []
            for _ in range(args.repeat):  # alternate a long and a short run: their CPU difference is the steps'
                rows.append(one(ds[N], steps, noise, curve))
                short.append(one(ds[N], max(1, steps // 10), noise, curve))
            start, rate, wall, ran, down, cpu = (float(np.median([r[c] for r in rows])) for c in range(6))
            per_step = (cpu - float(np.median([r[5] for r in short]))) / (steps - max(1, steps // 10))
            idle = (os.cpu_count() or 1) / per_step if per_step > 0 else float("nan")
            print(f"{N:>6} {noise:>10} {str(curve):>5} {start:>8.2f} {rate:>8.0f} {wall:>7.2f} {int(ran):>6} {int(down):>10} "
                  f"{1e3 * per_step:>11.3f} {idle:>20.0f}", flush=True)
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
