"""Accuracy against the budget: the agreement deviation of the rate and accuracy objectives.

For the paper's Example 1 (full order), Example 2 (reduced order) and a ten-vehicle platoon,
each budget eps* is designed twice on the sound budget curve ``c_i = eps_1,i(g_i) / eps*``
(``c=None``) with the same gains: ``objective="rate"`` (fastest decay) and
``objective="accuracy"`` (least deviation, here under a rate ceiling), and the deviation of
:func:`dpdesign.accuracy` is printed with the ratio between the two.  The deviation is
``E||zeta||^2``, the mean-square shift the noise adds to the agreement's initial condition on
the unstable and marginal modes (all three systems have some).  Times are for the pair of designs.
"""

from __future__ import annotations

import time

import control
import networkx as nx
import numpy as np

import dpdesign as dp
from dpdesign.examples import example1, example2

BUDGETS = (0.5, 1.0, 2.0, 5.0, 10.0, 20.0)


def platoon():
    """Ten vehicles: double integrator with engine lag tau = 0.5 s, Ts = 0.2 s; each talks to three ahead and three behind."""
    Ts, tau = 0.2, 0.5
    vehicle = control.ss([[0, 1, 0], [0, 0, 1], [0, 0, -1 / tau]], [[0], [0], [1 / tau]], [[1, 0, 0], [0, 1, 0]], 0)
    sysd = control.c2d(vehicle, Ts)
    graph = nx.Graph((i, j) for i in range(10) for j in range(i + 1, min(10, i + 4)))
    return np.asarray(sysd.A), np.asarray(sysd.B), np.asarray(sysd.C), graph


def cases():
    ex1, ex2 = example1(), example2()
    yield "Example 1 (full)", (ex1.A, ex1.B, ex1.C, ex1.graph), dict(m=ex1.m, alpha=ex1.alpha, method="riccati"), 0.95
    yield "Example 2 (reduced)", (ex2.A, ex2.B, ex2.C, ex2.graph), dict(m=ex2.m, alpha=ex2.alpha, method="riccati",
                                                                          observer="reduced", T=ex2.T), None
    yield "platoon (auto)", platoon(), dict(m=1.0, alpha=0.5), 0.99


def main() -> None:
    for name, system, opts, ceiling in cases():
        print(f"\n{name}: max_rate = {ceiling}")
        print(f"{'eps*':>6} {'rate obj: rate':>15} {'E||zeta||^2':>12} {'accuracy obj: rate':>19} {'E||zeta||^2':>12} "
              f"{'ratio':>9} {'seconds':>8}")
        for eps in BUDGETS:
            t0 = time.perf_counter()
            try:
                by_rate = dp.design_gains(*system, eps, c=None, **opts)
                by_acc = dp.design_gains(*system, eps, c=None, objective="accuracy", max_rate=ceiling, **opts)
            except dp.DpdesignError as exc:
                print(f"{eps:>6g} no design: {str(exc)[:90]}")
                continue
            dt = time.perf_counter() - t0
            a, b = dp.accuracy(by_rate, steps=1), dp.accuracy(by_acc, steps=1)
            print(f"{eps:>6g} {by_rate.rate:>15.4f} {a.deviation:>12.4g} {by_acc.rate:>19.4f} {b.deviation:>12.4g} "
                  f"{a.deviation / b.deviation:>9.3g} {dt:>8.2f}")
        print(f"  offset kind: {b.offset.kind}; deviation measure: {b.deviation_kind}")


if __name__ == "__main__":
    main()
