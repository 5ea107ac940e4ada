"""How far the Gaussian accountant's mu sits above the worst adjacent pair, by how slowly the secret fades (r = alpha / g).

Before: the vertex bound alone (``GaussianBound.vertex``, ``mu* <= (W_J + tail) / (1 - r^J)``);
after: the least of it and the l2-gain bound (``GaussianBound.value``,
:mod:`dpdesign.privacy.gaussian_gain`).  Found: the best real pair of two adversaries that do
not use the accountant's bound, the best-response ascent of
:mod:`dpdesign.analysis.pairs.gaussian_ascent` (a horizon of thousands of steps, priced by the
protocol's run) and the vertex search's own best sequence.  Each row is one (system, degree)
at one r; ``found / claimed`` is a lower estimate of the bound's tightness (1 = exact).

Part 1, the benchmark class: ``dpdesign.bench.random_case`` systems (n in 2..3, 5 to 8 agents),
``method="riccati"`` gains, g halfway between the largest ``rho(F_i)`` of the degrees (the
accountant's domain) and 1, and alpha = r g.
Part 2, the named cases (Example 1's gains at alpha 0.89, g 0.9; the double integrator on
cycle(4) at alpha 0.97, g 0.98; Example 2's reduced observer, runs = 20, c free; the double
integrator with c free on path(4) and cycle(4) at alpha 0.9) with the noise c free designs need.
Part 3, switching agents whose degree changes (path/cycle(4), c free): the vertex bound against
the common l2-gain bound, and pairs of the adversary along constant and alternating signals.

Run: ``python benchmarks/bench_gaussian_tightness.py [--cases 8]``.
"""

from __future__ import annotations

import argparse
import time

import networkx as nx
import numpy as np

import dpdesign as dp
from dpdesign.analysis.pairs.gaussian_ascent import ascend_gaussian_pair
from dpdesign.bench import random_case
from dpdesign.examples import example1, example2
from dpdesign.privacy.dynamics import gain_privacy
from dpdesign.privacy.gaussian import gaussian_bound
from dpdesign.privacy.neighbouring import Neighbouring

DELTA = 1e-6
RATIOS = (0.5, 0.8, 0.9, 0.95, 0.98)
A2 = np.array([[1.0, 0.1], [0.0, 1.0]])
B2 = np.array([[0.0], [1.0]])


def _per_degree(d) -> list[tuple[int, float, float, float]]:
    """(agent, vertex, after, found) at c = 1 for one agent of each distinct degree of a fixed-graph design."""
    priv = gain_privacy(d.system, d.network, d.K, d)
    rows = []
    for j in np.unique(priv.idx):
        agent = int(np.flatnonzero(priv.idx == j)[0])
        g = float(np.asarray(d.g)[agent])
        c = float(np.asarray(d.c)[agent])
        b = gaussian_bound(priv.norms, int(j), g, Neighbouring(d.m, d.alpha))
        found = max(ascend_gaussian_pair(d, agent, rng=0).mu * c, b.lower)
        rows.append((agent, b.vertex, b.value, found))
    return rows


def _random_table(cases: int) -> None:
    rng = np.random.default_rng(2026)
    systems = []
    while len(systems) < cases:
        A, B, C, G = random_case(rng, n_range=(2, 3), agents_range=(5, 8))
        try:
            d = dp.design_gains(A, B, C, G, 5.0, method="riccati", c=1.0, m=1.0, alpha=0.5)
        except dp.DpdesignError:
            continue
        radius = float(np.max(gain_privacy(d.system, d.network, d.K, d).norms.radius()))  # rho(F) of every degree
        if radius < 0.97:
            systems.append((A, B, C, G, d.K, d.L, radius))
    print(f"part 1: {cases} random systems of the benchmark class, every degree; found / claimed mu")
    print(f"{'r = alpha/g':>11} {'rows':>5} {'before med':>11} {'before min':>11} {'after med':>10} {'after min':>10} "
          f"{'after >= 0.95':>14} {'claimed before/after (med)':>27}")
    for r in RATIOS:
        before, after = [], []
        for A, B, C, G, K, L, rate in systems:
            g = 0.5 * (rate + 1.0)
            d = dp.analyze(A, B, C, G, K=K, L=L, g=g, c=1.0, m=1.0, alpha=r * g, noise="gaussian", delta=DELTA)
            for _, vertex, value, found in _per_degree(d):
                before.append(found / vertex)
                after.append(found / value)
        b, a = np.array(before), np.array(after)
        print(f"{r:>11.2f} {b.size:>5d} {np.median(b):>11.4f} {b.min():>11.4f} {np.median(a):>10.4f} {a.min():>10.4f} "
              f"{np.mean(a >= 0.95):>14.2f} {np.median(a / b):>27.3f}")


def _named() -> None:
    ex, e2 = example1(), example2()
    fixed = [
        ("Example 1 gains, a 0.89, g 0.9", dict(A=ex.A, B=ex.B, C=ex.C, graph=ex.graph, K=ex.K, L=ex.L, g=0.9, m=ex.m,
                                               alpha=0.89)),
        ("double integrator cycle(4), a 0.97, g 0.98", dict(A=A2, B=B2, C=np.eye(2), graph=nx.cycle_graph(4), K=[[0.1, 0.3]],
                                                          L=0.5 * np.eye(2), g=0.98, m=1.0, alpha=0.97)),
    ]
    print("\npart 2: named cases (c = 1 for the fixed-g cases; c free: the design's least c), at the agent of largest mu")
    print(f"{'case':>46} {'r':>6} {'found':>10} {'before':>10} {'after':>10} {'found/before':>13} {'found/after':>12}")
    for label, kw in fixed:
        d = dp.analyze(kw.pop("A"), kw.pop("B"), kw.pop("C"), kw.pop("graph"), c=1.0, noise="gaussian", delta=DELTA, **kw)
        _named_row(label, d)
    free = [
        ("Example 2 reduced, runs 20, c free", (e2.A, e2.B, e2.C, e2.graph, 5.0),
         dict(observer="reduced", runs=20, m=e2.m, alpha=e2.alpha)),
        ("double integrator path(4), a 0.9, c free", (A2, B2, np.eye(2), nx.path_graph(4), 4.2),
         dict(K=[[0.1, 0.3]], L=0.5 * np.eye(2), m=1.0, alpha=0.9)),
        ("double integrator cycle(4), a 0.9, c free", (A2, B2, np.eye(2), nx.cycle_graph(4), 4.2),
         dict(K=[[0.1, 0.3]], L=0.5 * np.eye(2), m=1.0, alpha=0.9)),
    ]
    for label, args, kw in free:
        d = dp.design_gains(*args, c=None, noise="gaussian", delta=DELTA, **kw)
        _named_row(label, d)


def _named_row(label: str, d) -> None:
    rows = _per_degree(d)
    agent, vertex, value, found = max(rows, key=lambda row: row[1])
    g, c = float(np.asarray(d.g)[agent]), float(np.asarray(d.c)[agent])
    print(f"{label:>46} {d.alpha / g:>6.3f} {found / c:>10.5g} {vertex / c:>10.5g} {value / c:>10.5g} {found / vertex:>13.4f} "
          f"{found / value:>12.4f}   c free needs {vertex / value:.2f}x less noise")


def _switching() -> None:
    from dpdesign.privacy.gaussian_gain import switching_gain_bound
    from dpdesign.privacy.gaussian_switching import gaussian_switching_bound

    print("\npart 3: switching agents whose degree changes (double integrator, path/cycle(4), c free, eps* 4.2)")
    print(f"{'alpha':>6} {'degrees':>10} {'r':>6} {'found':>8} {'after':>8} {'gain alone':>11} {'found/after':>12}")
    for alpha in (0.5, 0.9):
        d = dp.design_gains(A2, B2, np.eye(2), [nx.path_graph(4), nx.cycle_graph(4)], 4.2, K=[[0.1, 0.3]], L=0.5 * np.eye(2),
                            c=None, m=1.0, alpha=alpha, noise="gaussian", delta=DELTA)
        for cl in d.switching_privacy.classes:
            if cl.fixed:
                continue
            agent = cl.agents[0]
            g, c = float(np.asarray(d.g)[agent]), float(np.asarray(d.c)[agent])
            sb = gaussian_switching_bound(cl, g, Neighbouring(1.0, alpha))
            gain = switching_gain_bound(cl.dyn.F, cl.dyn.G, cl.dyn.E[0], cl.dyn.released, g, alpha,
                                        lyapunov=cl.P if cl.lift == 1 else None)
            found = max(_switching_pair(d, agent, cl, g, alpha), sb.lower)
            print(f"{alpha:>6.2f} {str(cl.degrees):>10} {alpha / g:>6.3f} {found / c:>8.4g} {sb.value / c:>8.4g} "
                  f"{(gain.value if gain else np.inf) / c:>11.4g} {found / sb.value:>12.4f}")


def _switching_pair(d, agent: int, cl, g: float, alpha: float) -> float:
    """Best ascent pair (c = 1) along constant and alternating degree signals (each a fixed time-varying system)."""
    from dpdesign.analysis.pairs.gaussian_ascent import ascend_along

    best = 0.0
    D = len(cl.degrees)
    for signal in [[k] for k in range(D)] + [[0, 1], [0, 0, 1], [0, 1, 1]]:
        if max(signal) >= D:
            continue
        best = max(best, ascend_along(cl.dyn, signal, g, alpha, d.m, rng=0))
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=8, help="random systems (default 8)")
    args = parser.parse_args()
    t0 = time.perf_counter()
    _random_table(args.cases)
    _named()
    _switching()
    print(f"total {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
