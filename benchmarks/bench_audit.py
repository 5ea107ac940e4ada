"""Audit power against sample size, and the worst-pair search against the exact MILP.

Run: ``python benchmarks/bench_audit.py`` (a few minutes on one core).
"""

from __future__ import annotations

import time

import networkx as nx
import numpy as np

import dpdesign as dp
from dpdesign.analysis.audit import audit
from dpdesign.examples import example1
from dpdesign.analysis.pairs import exact_worst_pair, search_worst_pair


def designs():
    ex = example1()
    d1 = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha)
    A = np.array([[0.3, 0.1], [0.8, 1.05]])
    B, C = np.array([[0.0], [1.0]]), np.array([[0.0, 1.0]])
    d2 = dp.analyze(A, B, C, nx.petersen_graph(), K=[[0.3082, 0.3276]], L=[[1.0]], T=np.eye(2), g=0.7, c=1.0,
                    observer="reduced", accountant="paper")
    return {"example 1 (paper's gains), agent 3": (d1, 3), "false reduced-order claim (Lbar = 1), agent 0": (d2, 0)}


def audit_power() -> None:
    print("audit power: lower bound / worst pair found, by samples per hypothesis")
    for name, (d, agent) in designs().items():
        worst = search_worst_pair(d, agent, rng=0).loss
        for n in (2000, 5000, 20000, 40000, 80000):
            t = time.perf_counter()
            r = audit(d, agent=agent, trials=n, rng=0)
            print(f"  {name:48s} n = {n:6d}: lower {r.lower:.3f} / worst {worst:.3f} = {r.lower / worst:.2f}; "
                  f"claim {d.epsilon_i[agent]:.3f}; {time.perf_counter() - t:.1f} s")


def search_vs_milp() -> None:
    print("search vs exact MILP (horizon 8)")
    rng = np.random.default_rng(3)
    for i in range(4):
        A = rng.uniform(-0.6, 0.6, (2, 2))
        L = rng.uniform(-0.4, 0.4, (2, 2))
        d = dp.analyze(A, np.eye(2), np.eye(2), nx.cycle_graph(5), K=0.05 * np.eye(2), L=L, g=0.9, c=1.0, m=1.0, alpha=0.4)
        t = time.perf_counter()
        s = search_worst_pair(d, 0, rng=0)
        ts = time.perf_counter() - t
        e = exact_worst_pair(d, 0, 8, time_limit=60)
        print(f"  system {i}: search {s.loss:.6f} ({ts:.2f} s); MILP [{e.lower:.6f}, {e.upper:.6f}] ({e.seconds:.1f} s, "
              f"optimal {e.optimal}); sound epsilon {d.epsilon_i_tight[0]:.6f}")


if __name__ == "__main__":
    search_vs_milp()
    audit_power()
