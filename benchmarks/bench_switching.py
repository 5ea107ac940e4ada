"""Designs on switching graphs: time and looseness of the switching accountant, against the fixed graph in the same run.

For each case (a system and a set of graphs) it designs with ``design_gains`` on the set
and on its first graph alone (the baseline), times both, and reports per agent class of the
switching design the sound epsilon against the best real pair the accountant's own search
found (a lower bound of the truth: ``sound / pair`` is the looseness) and against the worst
fixed graph (what a design for one graph would have priced: ``sound / fixed``).

    python benchmarks/bench_switching.py
"""

from __future__ import annotations

import time

import networkx as nx
import numpy as np

import dpdesign as dp
from dpdesign.examples import example1
from dpdesign.analysis.looseness import switching_looseness


def _platoon(P: int = 8) -> list[nx.Graph]:
    full = nx.Graph()
    full.add_nodes_from(range(P))
    full.add_edges_from([(i, i + 1) for i in range(P - 1)] + [(i, i + 2) for i in range(P - 2)])
    graphs = [full]
    for lost in ([(2, 3)], [(4, 6), (5, 6)], [(0, 1), (3, 5)]):
        degraded = full.copy()
        degraded.remove_edges_from(lost)
        graphs.append(degraded)
    return graphs


def _rings(N: int = 6) -> list[nx.Graph]:
    ring = nx.cycle_graph(N)
    return [ring, nx.compose(ring, nx.Graph([(0, 3)])), nx.compose(ring, nx.Graph([(1, 4), (2, 5)]))]


def _directed(N: int = 6) -> list[nx.DiGraph]:
    """A directed ring with three chords, losing one or two of them (the bare ring admits no K for Example 1)."""
    ring = nx.DiGraph([(i, (i + 1) % N) for i in range(N)])
    return [nx.compose(ring, nx.DiGraph([(0, 3), (2, 5), (4, 1)])), nx.compose(ring, nx.DiGraph([(0, 3), (3, 0)])),
            nx.compose(ring, nx.DiGraph([(2, 5), (4, 1)]))]


def _cases():
    ex = example1()
    dt = 0.2
    A1, B1, C1 = np.array([[1.0, dt], [0.0, 1.0]]), np.array([[dt**2 / 2], [dt]]), np.array([[1.0, 0.0]])
    yield "Example 1, rings with chords", (ex.A, ex.B, ex.C), _rings(), dict(c=1.2, m=ex.m, alpha=ex.alpha)
    yield "Example 1, directed rings", (ex.A, ex.B, ex.C), _directed(), dict(c=1.2, m=ex.m, alpha=ex.alpha)
    yield "double integrator, platoon", (A1, B1, C1), _platoon(), dict(c=None, m=0.2, alpha=0.5)


def main() -> None:
    print(f"{'case':34s} {'fixed s':>8} {'switch s':>9} {'ratio':>6} {'eps fixed':>10} {'eps switch':>11} {'rate fixed':>11} "
          f"{'rate switch':>12}")
    rows = []
    for name, (A, B, C), graphs, opts in _cases():
        t0 = time.perf_counter()
        fixed = dp.design_gains(A, B, C, graphs[0], 4.0, **opts)
        t_fixed = time.perf_counter() - t0
        t0 = time.perf_counter()
        try:
            switching = dp.design_gains(A, B, C, graphs, 4.0, **opts)
        except dp.DpdesignError as exc:
            print(f"{name:34s} refused: {str(exc)[:120]}")
            continue
        t_switch = time.perf_counter() - t0
        print(f"{name:34s} {t_fixed:8.2f} {t_switch:9.2f} {t_switch / t_fixed:6.1f} {fixed.epsilon:10.4g} {switching.epsilon:11.4g} "
              f"{fixed.rate:11.4f} {switching.rate:12.4f}")
        rows.append((name, switching))
    print()
    print(f"{'case':34s} {'agents':>12} {'degrees':>14} {'sound':>8} {'pair':>8} {'sound/pair':>11} {'fixed':>8} {'sound/fixed':>12}")
    for name, design in rows:
        for cl in switching_looseness(design):
            pair = max(cl.search_lower, cl.periodic_worst)
            print(f"{name:34s} {str(cl.agents)[:12]:>12} {str(cl.degrees)[:14]:>14} {cl.sound:8.4f} {pair:8.4f} "
                  f"{cl.sound / pair - 1:10.2%} {cl.fixed_worst:8.4f} {cl.sound / cl.fixed_worst - 1:11.2%}")


if __name__ == "__main__":
    main()
