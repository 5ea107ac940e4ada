"""Design time against the number of agents, up to 20,000 (sparse random graphs).

Ratios are against the smallest graph in the same run.  Usage:
    python benchmarks/bench_large_graph.py [--max-agents 20000]
"""

from __future__ import annotations

import argparse
import time

import networkx as nx
import numpy as np

import dpdesign as dp


def connected_graph(N: int, seed: int) -> nx.Graph:
    G = nx.random_regular_graph(6, N, seed=seed)
    assert nx.is_connected(G)
    return G


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--max-agents", type=int, default=20000)
    args = parser.parse_args()
    A, B, C = [[1.2, 0.0], [0.0, 0.5]], np.eye(2), [[1.0, 0.0]]
    sizes = [s for s in (100, 1000, 5000, 20000) if s <= args.max_agents]
    base = None
    print(f"{'agents':>7} {'graph s':>8} {'design s':>9} {'ratio':>7} {'epsilon':>8} {'rate':>7} certified")
    for N in sizes:
        t0 = time.perf_counter()
        G = connected_graph(N, seed=1)
        t1 = time.perf_counter()
        d = dp.design_gains(A, B, C, G, 5.0, c=1.2, m=0.5, alpha=0.5)
        t2 = time.perf_counter()
        base = base or (t2 - t1)
        print(f"{N:>7} {t1 - t0:>8.2f} {t2 - t1:>9.2f} {(t2 - t1) / base:>7.1f} {d.epsilon:>8.4f} {d.rate:>7.4f} {d.certified}")


if __name__ == "__main__":
    main()
