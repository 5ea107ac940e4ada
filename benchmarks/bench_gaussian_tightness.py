"""How far the Gaussian accountant's mu sits above the worst adjacent pair, by how slowly the secret fades (r = alpha / g).

Three claims, measured in one run: the vertex bound alone (``GaussianBound.vertex``, ``mu* <=
(W_J + tail) / (1 - r^J)``); the single-step l2-gain bound with it (the least of the two, the
accountant before block tails: :func:`~dpdesign.privacy.gaussian_gain.gain_bound` with
``blocks=False``); and the accountant (``GaussianBound.value``, block tails included).  Found:
the best real pair of three adversaries that do not use the accountant's bound, the
best-response ascent of :mod:`dpdesign.analysis.pairs.gaussian_ascent` (a horizon of thousands
of steps, priced by the protocol's run), every periodic vertex pattern of
``benchmarks/gaussian_periodic_adversary.py`` (at r >= 0.9, polished by best-response sweeps)
and the vertex search's own best sequence.  Each row is one (system, degree) at one r;
``found / claimed`` is a lower estimate of the bound's tightness (1 = exact).

The c-free table: at given gains and g, the least c of a design is proportional to its claimed
mu (the budget asks ``mu / c <= mu_star``), so the ratio of two claims is how much less noise
the tighter one needs.

Part 1, the benchmark class: ``dpdesign.bench.random_case`` systems (n in 2..3, 5 to 8 agents),
``method="riccati"`` gains, g halfway between the largest ``rho(F_i)`` of the degrees (the
accountant's domain) and 1, and alpha = r g.
Part 2, the named cases (Example 1's gains at alpha 0.89, g 0.9; the double integrator on
cycle(4) at alpha 0.97, g 0.98; Example 2's reduced observer, runs = 20, c free; the double
integrator with c free on path(4) and cycle(4) at alpha 0.9) with the noise c free designs need.
Part 3, switching agents whose degree changes (path/cycle(4), c free): the vertex bound against
the common l2-gain bound, and pairs of the adversary along constant and alternating signals.
Part 4, what the c-free designer makes: systems of Part 1's class designed by
``dp.design_gains(..., 5.0, c=None, noise="gaussian", delta=1e-6, method=...)`` (``"riccati"`` and
``"auto"``) at alpha 0.5 to 0.99.  Such a design puts g_i at ``max(rho(F_i), alpha) + 1e-3``, so
where alpha exceeds rho(F_i) it has r = alpha / (alpha + 1e-3), about 0.999, where the vertex
bound's ``1 / (1 - r^J)`` is largest.  Every degree with r >= 0.9 is a row: its vertex claim, the
accountant's claim and the best real pair (the same adversaries); "noise" is vertex / claimed,
how much less noise the design needs than with the vertex bound alone (the designer's g does
not depend on the accountant, and its least c is proportional to the claim).  The rows of
least found / claimed are searched again at about twice the horizon: a pair is never limited by
the horizon by more than ``r^K mu* <= 1e-7 mu*`` (the input after step K adds at most that to
mu, by the vertex bound's own split), and the longer search shows what the ascent itself gains.

Run: ``python benchmarks/bench_gaussian_tightness.py [--cases 8] [--parts 1234] [--cfree-cases 2]
[--cfree-seed 2026] [--methods riccati,auto] [--checks 3]``.
"""

from __future__ import annotations

import argparse
import time

import sys
from pathlib import Path

import networkx as nx
import numpy as np

import dpdesign as dp
from dpdesign.analysis.pairs.gaussian_ascent import ascend_gaussian_pair
from dpdesign.bench import random_case
from dpdesign.examples import example1, example2
from dpdesign.privacy.dynamics import gain_privacy
from dpdesign.privacy.gaussian import gaussian_bound
from dpdesign.privacy.gaussian_gain import gain_bound
from dpdesign.privacy.neighbouring import Neighbouring

sys.path.insert(0, str(Path(__file__).resolve().parent))
from gaussian_periodic_adversary import periodic_pair  # noqa: E402  (a sibling benchmark tool)

DELTA = 1e-6
RATIOS = (0.5, 0.8, 0.9, 0.95, 0.98, 0.99)
#: From this r on the periodic adversary runs too (below it the vertex search's own pair is the worst to 0.1%).
PERIODIC_FROM = 0.9
#: Part 4: the c-free designer's alphas, its budget, and the least r = alpha / g_i of the rows kept.
CFREE_ALPHAS = (0.5, 0.8, 0.9, 0.95, 0.99)
EPS_STAR = 5.0
CFREE_FROM = 0.9
A2 = np.array([[1.0, 0.1], [0.0, 1.0]])
B2 = np.array([[0.0], [1.0]])


def _per_degree(d, *, least_r: float = 0.0) -> list[tuple[int, float, float, float, float]]:
    """(agent, vertex, single-step, after, found) at c = 1 for one agent of each distinct degree of a fixed-graph design.

    Degrees whose ``alpha / g_i`` is below ``least_r`` are left out (nothing is computed for them).
    """
    priv = gain_privacy(d.system, d.network, d.K, d)
    dyn = priv.norms.dyn
    rows = []
    for j in np.unique(priv.idx):
        agent = int(np.flatnonzero(priv.idx == j)[0])
        g = float(np.asarray(d.g)[agent])
        c = float(np.asarray(d.c)[agent])
        if d.alpha / g < least_r:
            continue
        b = gaussian_bound(priv.norms, int(j), g, Neighbouring(d.m, d.alpha))
        single = gain_bound(dyn.F[j], dyn.G[j], dyn.E[j], dyn.released, g, d.alpha, blocks=False)
        single = min(b.vertex, d.m * single.value if single is not None else np.inf)
        found = max(ascend_gaussian_pair(d, agent, rng=0).mu * c, b.lower)
        if d.alpha / g >= PERIODIC_FROM:
            found = max(found, d.m * periodic_pair(dyn.F[j], dyn.G[j], dyn.E[j], dyn.released, g, d.alpha)[0])
        rows.append((agent, b.vertex, single, b.value, found))
    return rows


def _benchmark_systems(cases: int, seed: int = 2026) -> list[tuple]:
    """The first ``cases`` systems of the benchmark class (from ``seed``) whose Riccati gains leave every rho(F_i) below 0.97."""
    rng = np.random.default_rng(seed)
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
    return systems


def _random_table(cases: int) -> None:
    systems = _benchmark_systems(cases)
    print(f"part 1: {cases} random systems of the benchmark class, every degree; found / claimed mu")
    print(f"{'r = alpha/g':>11} {'rows':>5} {'vertex med':>11} {'vertex min':>11} {'1-step med':>11} {'1-step min':>11} "
          f"{'1-step >= .95':>14} {'blocks med':>11} {'blocks min':>11} {'blocks >= .95':>14}")
    claims = {}
    for r in RATIOS:
        rows = []
        for A, B, C, G, K, L, rate in systems:
            g = 0.5 * (rate + 1.0)
            d = dp.analyze(A, B, C, G, K=K, L=L, g=g, c=1.0, m=1.0, alpha=r * g, noise="gaussian", delta=DELTA)
            rows.extend(row[1:] for row in _per_degree(d))
        vertex, single, value, found = np.array(rows).T
        claims[r] = (vertex, single, value)
        cells = []
        for claim in (vertex, single, value):
            ratio = found / claim
            cells.append(f"{np.median(ratio):>11.4f} {ratio.min():>11.4f}")
            if claim is not vertex:
                cells.append(f"{np.mean(ratio >= 0.95):>14.2f}")
        print(f"{r:>11.2f} {found.size:>5d} " + " ".join(cells))
    print("\nc-free effect on the benchmark class (least c at the same gains and g is proportional to the claimed mu):")
    print(f"{'r = alpha/g':>11} {'vertex / 1-step':>24} {'vertex / blocks':>24} {'1-step / blocks':>24}")
    print(f"{'':>11} {'(median, min, max)':>24} {'(median, min, max)':>24} {'(median, min, max)':>24}")
    for r, (vertex, single, value) in claims.items():
        if r < 0.9:
            continue
        cells = [f"{np.median(x):>8.3f} {x.min():>7.3f} {x.max():>7.3f}" for x in (vertex / single, vertex / value, single / value)]
        print(f"{r:>11.2f} " + " ".join(cells))


def _cfree_table(cases: int, methods: tuple[str, ...], checks: int, seed: int) -> None:
    """Part 4: the designs the c-free designer makes on the benchmark class, every degree with r = alpha / g_i >= 0.9."""
    systems = _benchmark_systems(cases, seed)
    print(f"\npart 4: c-free designs of {cases} benchmark-class systems of seed {seed} (design_gains(..., {EPS_STAR}, c=None, "
          f"noise='gaussian', delta={DELTA:g})), every degree with r = alpha/g >= {CFREE_FROM}; found / claimed mu, "
          "noise = vertex / claimed")
    print(f"{'method':>8} {'alpha':>6} {'designs':>8} {'rows':>5} {'r min':>7} {'r max':>7} {'f/c med':>8} {'f/c min':>8} "
          f"{'>= .95':>7} {'noise med':>10} {'noise min':>10} {'noise max':>10}")
    worst = []
    for method in methods:
        for alpha in CFREE_ALPHAS:
            rows, designs = [], 0
            for A, B, C, G, *_ in systems:
                try:
                    d = dp.design_gains(A, B, C, G, EPS_STAR, c=None, noise="gaussian", delta=DELTA, method=method, m=1.0,
                                        alpha=alpha)
                except dp.DpdesignError:
                    continue
                designs += 1
                for agent, vertex, _, value, found in _per_degree(d, least_r=CFREE_FROM):
                    rows.append((alpha / float(np.asarray(d.g)[agent]), vertex, value, found))
                    worst.append((found / value, method, alpha, d, agent))
            if not rows:
                print(f"{method:>8} {alpha:>6.2f} {designs:>8d} {0:>5d}   (no degree with r >= {CFREE_FROM})")
                continue
            r, vertex, value, found = np.array(rows).T
            tight, noise = found / value, vertex / value
            print(f"{method:>8} {alpha:>6.2f} {designs:>8d} {r.size:>5d} {r.min():>7.4f} {r.max():>7.4f} {np.median(tight):>8.4f} "
                  f"{tight.min():>8.4f} {np.mean(tight >= 0.95):>7.2f} {np.median(noise):>10.3f} {noise.min():>10.3f} "
                  f"{noise.max():>10.3f}")
    worst.sort(key=lambda row: row[0])
    print(f"\nhorizon check of the {checks} least found / claimed rows: both adversaries again with about twice the horizon "
          "(ascent r^K <= 1e-14, periodic r^K <= 1e-12)")
    for tight, method, alpha, d, agent in worst[:checks]:
        g, c = float(np.asarray(d.g)[agent]), float(np.asarray(d.c)[agent])
        priv = gain_privacy(d.system, d.network, d.K, d)
        dyn, j = priv.norms.dyn, int(priv.idx[agent])
        ascent = ascend_gaussian_pair(d, agent, rng=0, tol=1e-14, most_steps=60_000)
        periodic = d.m * periodic_pair(dyn.F[j], dyn.G[j], dyn.E[j], dyn.released, g, d.alpha, tol=1e-12)[0]
        value = gaussian_bound(priv.norms, j, g, Neighbouring(d.m, d.alpha)).value
        print(f"{method:>8} alpha {alpha:.2f} agent {agent} r {d.alpha / g:.5f}: found / claimed {tight:.4f}; at the longer "
              f"horizon ({ascent.horizon} ascent steps) ascent {ascent.mu * c / value:.4f}, periodic {periodic / value:.4f}")


def _named() -> None:
    ex, e2 = example1(), example2()
    fixed = [
        ("Example 1 gains, a 0.89, g 0.9", dict(A=ex.A, B=ex.B, C=ex.C, graph=ex.graph, K=ex.K, L=ex.L, g=0.9, m=ex.m,
                                               alpha=0.89)),
        ("double integrator cycle(4), a 0.97, g 0.98", dict(A=A2, B=B2, C=np.eye(2), graph=nx.cycle_graph(4), K=[[0.1, 0.3]],
                                                          L=0.5 * np.eye(2), g=0.98, m=1.0, alpha=0.97)),
    ]
    print("\npart 2: named cases (c = 1 for the fixed-g cases; c free: the design's least c), at the agent of largest mu")
    print(f"{'case':>46} {'r':>6} {'found':>10} {'vertex':>10} {'1-step':>10} {'blocks':>10} {'found/vertex':>13} "
          f"{'found/1-step':>13} {'found/blocks':>13}")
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
    agent, vertex, single, value, found = max(rows, key=lambda row: row[1])
    g, c = float(np.asarray(d.g)[agent]), float(np.asarray(d.c)[agent])
    print(f"{label:>46} {d.alpha / g:>6.3f} {found / c:>10.5g} {vertex / c:>10.5g} {single / c:>10.5g} {value / c:>10.5g} "
          f"{found / vertex:>13.4f} {found / single:>13.4f} {found / value:>13.4f}   noise vs vertex: 1-step "
          f"{vertex / single:.2f}x, blocks {vertex / value:.2f}x less")


def _switching() -> None:
    from dpdesign.privacy.gaussian_gain import switching_gain_bound
    from dpdesign.privacy.gaussian_switching import gaussian_switching_bound

    print("\npart 3: switching agents whose degree changes (double integrator, path/cycle(4); c free at eps* 4.2, "
          "or c = 1 at the g given)")
    print(f"{'alpha':>6} {'g':>6} {'degrees':>10} {'r':>6} {'found':>8} {'after':>8} {'gain alone':>11} {'found/after':>12}")
    graphs, gains = [nx.path_graph(4), nx.cycle_graph(4)], dict(K=[[0.1, 0.3]], L=0.5 * np.eye(2), m=1.0)
    for alpha, g_given in ((0.5, None), (0.9, None), (0.9, 0.95), (0.95, 0.99)):
        if g_given is None:
            d = dp.design_gains(A2, B2, np.eye(2), graphs, 4.2, c=None, alpha=alpha, noise="gaussian", delta=DELTA, **gains)
        else:
            d = dp.analyze(A2, B2, np.eye(2), graphs, g=g_given, c=1.0, alpha=alpha, noise="gaussian", delta=DELTA, **gains)
        for cl in d.switching_privacy.classes:
            if cl.fixed:
                continue
            agent = cl.agents[0]
            g, c = float(np.asarray(d.g)[agent]), float(np.asarray(d.c)[agent])
            sb = gaussian_switching_bound(cl, g, Neighbouring(1.0, alpha))
            gain = switching_gain_bound(cl.dyn.F, cl.dyn.G, cl.dyn.E[0], cl.dyn.released, g, alpha,
                                        lyapunov=cl.P if cl.lift == 1 else None)
            found = max(_switching_pair(d, agent, cl, g, alpha), sb.lower)
            print(f"{alpha:>6.2f} {g:>6.3f} {str(cl.degrees):>10} {alpha / g:>6.3f} {found / c:>8.4g} {sb.value / c:>8.4g} "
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
    parser.add_argument("--parts", default="1234", help="which parts to run (default 1234)")
    parser.add_argument("--cfree-cases", type=int, default=2, help="systems of part 4 (default 2: about 10 min of one core)")
    parser.add_argument("--cfree-seed", type=int, default=2026, help="seed of part 4's systems (default 2026, part 1's)")
    parser.add_argument("--methods", default="riccati,auto", help="design methods of part 4 (default riccati,auto)")
    parser.add_argument("--checks", type=int, default=3, help="part 4 rows re-checked at twice the horizon (default 3)")
    args = parser.parse_args()
    t0 = time.perf_counter()
    if "1" in args.parts:
        _random_table(args.cases)
    if "2" in args.parts:
        _named()
    if "3" in args.parts:
        _switching()
    if "4" in args.parts:
        _cfree_table(args.cfree_cases, tuple(args.methods.split(",")), args.checks, args.cfree_seed)
    print(f"total {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
