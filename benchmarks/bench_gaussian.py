"""Gaussian against Laplace noise at equal (eps_star, delta = 1e-6), for one run and for R = 10 and 100 runs on the same data.

Every design is ``design_gains(..., runs=R)``: it stays within eps_star over R runs
(Laplace: R epsilon, basic composition; Gaussian: one mechanism of sensitivity mu sqrt(R)).
Two columns per noise:

* ``dev`` -- the agreement deviation of ``dp.accuracy(design)`` with c free (``c=None``: the
  fastest decay the gains allow and the least c there, so both noises have the same rate and
  the deviation measures the noise amplitude each needs);
* ``rate`` -- the certified rate with a fixed amplitude ``c = C_FIXED`` (the budget then sets g).

Rows: the paper's Examples 1 and 2 (reduced observer) and the medians over the random class
of ``dpdesign bench`` (``random_case``: n in 2..3, 5 to 10 agents, m = 1, alpha = 0.5), with the
share of random systems where Gaussian noise wins.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import dpdesign as dp
from dpdesign.bench import random_case
from dpdesign.examples import example1, example2

DELTA = 1e-6
RUNS = (1, 10, 100)
C_FIXED = 2.0


def _pair(A, B, C, graph, eps_star, runs, **kw) -> dict:
    """Deviation (c free) and rate (c fixed) of the Laplace and the Gaussian design, or nan where no design exists."""
    out = {}
    for noise, extra in (("laplace", {}), ("gaussian", {"noise": "gaussian", "delta": DELTA})):
        for key, c in (("dev", None), ("rate", C_FIXED)):
            try:
                d = dp.design_gains(A, B, C, graph, eps_star, c=c, runs=runs, **extra, **kw)
                out[noise, key] = dp.accuracy(d).deviation if key == "dev" else d.rate
            except dp.DpdesignError:
                out[noise, key] = np.nan
    return out


def _row(label: str, runs: int, values: dict, wins: str = "") -> str:
    lap_d, gau_d = values["laplace", "dev"], values["gaussian", "dev"]
    return (f"{label:>12} {runs:>5d} {lap_d:>12.4g} {gau_d:>12.4g} {gau_d / lap_d:>9.3g} "
            f"{values['laplace', 'rate']:>9.4f} {values['gaussian', 'rate']:>9.4f} {wins}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=12, help="random systems (default 12)")
    parser.add_argument("--eps-star", type=float, default=5.0, help="budget over all R runs (default 5)")
    args = parser.parse_args()
    t0 = time.perf_counter()
    print(f"eps_star = {args.eps_star:g} over R runs, delta = {DELTA:g}; dev: c free, rate: c = {C_FIXED:g}")
    print(f"{'system':>12} {'R':>5} {'Laplace dev':>12} {'Gauss dev':>12} {'G/L dev':>9} {'L rate':>9} {'G rate':>9}")
    for label, ex, observer in (("Example 1", example1(), "full"), ("Example 2", example2(), "reduced")):
        kw = {"m": ex.m, "alpha": ex.alpha, "observer": observer}
        for runs in RUNS:
            print(_row(label, runs, _pair(ex.A, ex.B, ex.C, ex.graph, args.eps_star, runs, **kw)))
    rng = np.random.default_rng(2026)
    cases = [random_case(rng, n_range=(2, 3), agents_range=(5, 10)) for _ in range(args.cases)]
    for runs in RUNS:
        results = [_pair(A, B, C, G, args.eps_star, runs, m=1.0, alpha=0.5) for A, B, C, G in cases]
        keys = results[0].keys()
        med = {k: float(np.nanmedian([r[k] for r in results])) for k in keys}
        ratio = np.array([r["gaussian", "dev"] / r["laplace", "dev"] for r in results])
        rate_win = np.array([r["gaussian", "rate"] < r["laplace", "rate"] for r in results
                             if np.isfinite(r["gaussian", "rate"]) and np.isfinite(r["laplace", "rate"])])
        med_ratio = float(np.nanmedian(ratio))
        found = {noise: int(np.sum([np.isfinite(r[noise, "rate"]) for r in results])) for noise in ("laplace", "gaussian")}
        wins = (f"Gaussian dev lower in {int(np.sum(ratio < 1))}/{int(np.sum(np.isfinite(ratio)))}; at c = {C_FIXED:g} "
                f"designs found L {found['laplace']}, G {found['gaussian']} of {len(results)}, "
                f"G faster in {int(rate_win.sum())}/{rate_win.size} found by both; median G/L dev {med_ratio:.3g}")
        med_row = _row("random (med)", runs, med, wins)
        print(med_row)
    print(f"total {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
