"""``dp.verify(design)`` with its defaults at the scale dpdesign designs: 20,000 and 100,000 agents.

The design is the README's system A = diag(1.2, 0.5), B = I, C = [1 0] on a random
6-regular graph (networkx's ``random_regular_graph``, seed 1), eps* = 5, c = 1, m = 1,
alpha = 0.5.  verify chooses the horizon from the certified rate and the runs from a
pilot within its time budget; the audit replays the attacked agent alone against one
fixed history of what it hears.  The goals: under 60 s at 20,000 agents and under
5 minutes at 100,000 on a 2-core machine.  Each size runs once, in this process, and
prints the design time, the verify time and the report's headline lines.  Usage:

    python benchmarks/bench_verify_scale.py              # 20000 and 100000
    python benchmarks/bench_verify_scale.py 20000        # one size
"""

from __future__ import annotations

import argparse
import time

import networkx as nx
import numpy as np

import dpdesign as dp

GOALS = {20_000: 60.0, 100_000: 300.0}


def run(N: int) -> dict:
    A, B, C = np.array([[1.2, 0.0], [0.0, 0.5]]), np.eye(2), np.array([[1.0, 0.0]])
    start = time.perf_counter()
    graph = nx.random_regular_graph(6, N, seed=1)
    design = dp.design_gains(A, B, C, graph, 5.0, c=1.0, m=1.0, alpha=0.5)
    designed = time.perf_counter() - start
    start = time.perf_counter()
    report = dp.verify(design, rng=0)
    verified = time.perf_counter() - start
    return {"N": N, "design_s": designed, "verify_s": verified, "holds": report.holds, "report": report.report()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sizes", nargs="*", type=int, default=sorted(GOALS))
    args = parser.parse_args()
    for N in args.sizes:
        out = run(N)
        goal = GOALS.get(N)
        verdict = "" if goal is None else f" (goal < {goal:.0f} s: {'met' if out['verify_s'] < goal else 'MISSED'})"
        print(f"N = {N}: design {out['design_s']:.1f} s, verify(design) {out['verify_s']:.1f} s{verdict}, "
              f"holds = {out['holds']}")
        print("\n".join(out["report"].splitlines()[:6]), flush=True)


if __name__ == "__main__":
    main()
