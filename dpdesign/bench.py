"""``dpdesign bench``: design random systems with several methods and summarise.

Random systems follow issue #4's recipe: Gaussian (A, B, C) with A scaled to a
spectral radius drawn from a range, on random connected graphs.  Every record says
whether a certified design was found, why not, its epsilon, rate and time.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass

import networkx as nx
import numpy as np

from .linalg import spectral_radius

__all__ = ["BenchRecord", "random_case", "run_case", "run_bench", "add_bench_parser", "GRAPHS"]

GRAPHS = ("erdos-renyi", "watts-strogatz", "random-regular", "ring")


@dataclass(frozen=True)
class BenchRecord:
    system: int
    n: int
    r: int
    q: int
    agents: int
    graph: str
    method: str
    observer: str
    success: bool
    reason: str
    epsilon: float
    paper_epsilon: float
    tight_epsilon: float
    rate: float
    seconds: float
    verified: bool | None


def _graph(kind: str, N: int, rng: np.random.Generator) -> nx.Graph:
    seed = int(rng.integers(2**31))
    for attempt in range(100):
        if kind == "erdos-renyi":
            G = nx.gnp_random_graph(N, min(1.0, 2.5 * np.log(N) / N), seed=seed + attempt)
        elif kind == "watts-strogatz":
            G = nx.connected_watts_strogatz_graph(N, 4, 0.3, seed=seed + attempt)
        elif kind == "random-regular":
            G = nx.random_regular_graph(3 if N % 2 == 0 else 4, N, seed=seed + attempt)
        else:
            G = nx.cycle_graph(N)
        if nx.is_connected(G):
            return G
    raise RuntimeError(f"could not draw a connected {kind} graph with {N} agents")


def random_case(rng: np.random.Generator, *, n_range=(2, 5), radius_range=(0.9, 1.15), agents_range=(8, 30), graph="erdos-renyi"):
    """One random (A, B, C, graph): Gaussian entries, rho(A) scaled into radius_range."""
    n = int(rng.integers(n_range[0], n_range[1] + 1))
    r = int(rng.integers(1, max(1, n - 1) + 1))
    q = int(rng.integers(1, max(1, n - 1) + 1))
    A = rng.standard_normal((n, n))
    A *= rng.uniform(*radius_range) / spectral_radius(A)
    B = rng.standard_normal((n, r))
    C = rng.standard_normal((q, n))
    N = int(rng.integers(agents_range[0], agents_range[1] + 1))
    return A, B, C, _graph(graph, N, rng)


def run_case(args: tuple) -> list[BenchRecord]:
    """Design one case with every method (a top-level function so processes can run it)."""
    index, seed, opts = args
    from .design import design_gains
    from .verify import verify

    rng = np.random.default_rng([seed, index])
    A, B, C, G = random_case(rng, n_range=opts["n_range"], radius_range=opts["radius_range"],
                             agents_range=opts["agents_range"], graph=opts["graph"])
    out = []
    for method in opts["methods"]:
        t0 = time.perf_counter()
        try:
            d = design_gains(A, B, C, G, opts["eps_star"], c=opts["c"], m=opts["m"], alpha=opts["alpha"],
                             method=method, observer=opts["observer"])
            ok, reason = d.certified, "" if d.certified else "; ".join(c.name for c in d.conditions if not c.holds)
            eps, rate = d.epsilon, d.rate
            paper = float(np.nanmax(d.epsilon_i_paper)) if np.any(np.isfinite(d.epsilon_i_paper)) else float("nan")
            tight = float(np.max(d.epsilon_i_tight))
            verified = None
            if ok and opts["verify"]:
                verified = verify(d, trials=opts["verify"], rng=rng, progress=False).holds
        except (ValueError, RuntimeError) as exc:
            ok, reason, verified = False, f"{type(exc).__name__}: {str(exc)[:160]}", None
            eps = rate = paper = tight = float("nan")
        out.append(BenchRecord(index, A.shape[0], B.shape[1], C.shape[0], G.number_of_nodes(), opts["graph"], method, opts["observer"],
                               bool(ok), reason, float(eps), paper, tight, float(rate), time.perf_counter() - t0, verified))
    return out


def summarise(records: list[BenchRecord], eps_star: float) -> dict:
    """Per method: share designed, share designed with a sound epsilon <= eps_star, median time, rate, epsilon ratio."""
    summary = {}
    for method in sorted({r.method for r in records}):
        rs = [r for r in records if r.method == method]
        good = [r for r in rs if r.success]
        ratios = [r.paper_epsilon / r.epsilon for r in good if np.isfinite(r.paper_epsilon) and r.epsilon > 0]
        summary[method] = {
            "systems": len(rs),
            "designed_share": len(good) / len(rs) if rs else 0.0,
            "median_seconds": float(np.median([r.seconds for r in rs])) if rs else float("nan"),
            "median_rate": float(np.median([r.rate for r in good])) if good else float("nan"),
            "median_paper_to_tight_epsilon": float(np.median(ratios)) if ratios else float("nan"),
            # Designed AND sound: the sound epsilon also meets the budget (the paper's reduced-order claim may not).
            "sound_share": sum(r.tight_epsilon <= eps_star * (1 + 1e-9) for r in good) / len(rs) if rs else 0.0,
            "verified_share": (float(np.mean([r.verified for r in good if r.verified is not None]))
                               if any(r.verified is not None for r in good) else None),
        }
    return summary


def run_bench(opts: dict, *, jobs: int = 1, progress: bool = True) -> dict:
    """Run ``opts['systems']`` random cases and return ``{"records": [...], "summary": {...}}``."""
    tasks = [(i, opts["seed"], opts) for i in range(opts["systems"])]
    records: list[BenchRecord] = []
    from tqdm.auto import tqdm

    bar = tqdm(total=len(tasks), desc="bench", unit="system", disable=not progress)
    if jobs > 1:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            for recs in pool.map(run_case, tasks):
                records.extend(recs)
                bar.update()
    else:
        for task in tasks:
            records.extend(run_case(task))
            bar.update()
    bar.close()
    records.sort(key=lambda r: (r.system, r.method))
    return {"records": [asdict(r) for r in records], "summary": summarise(records, opts["eps_star"]), "options": {k: v for k, v in opts.items()}}


def _range(text: str) -> tuple[int, int] | tuple[float, float]:
    lo, _, hi = text.partition(":")
    cast = float if "." in text else int
    return (cast(lo), cast(hi or lo))


def _bench(args: argparse.Namespace) -> int:
    opts = {
        "systems": args.systems, "seed": args.seed, "n_range": _range(args.n), "radius_range": _range(args.radius),
        "agents_range": _range(args.agents), "graph": args.graph, "observer": args.observer, "eps_star": args.eps_star,
        "c": args.c, "m": args.m, "alpha": args.alpha, "methods": args.methods.split(","), "verify": args.verify,
    }
    result = run_bench(opts, jobs=args.jobs, progress=not args.no_progress and sys.stderr.isatty())
    print(f"{'method':8s} {'designed':>9s} {'sound':>7s} {'median s':>9s} {'median rate':>12s} {'paper/tight eps':>16s} {'verified':>9s}")
    for method, s in result["summary"].items():
        ver = "-" if s["verified_share"] is None else f"{100 * s['verified_share']:.0f}%"
        print(f"{method:8s} {100 * s['designed_share']:>8.1f}% {100 * s['sound_share']:>6.1f}% {s['median_seconds']:>9.3f} {s['median_rate']:>12.4f} "
              f"{s['median_paper_to_tight_epsilon']:>16.3f} {ver:>9s}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=1, default=float)
    if args.csv:
        with open(args.csv, "w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=list(result["records"][0].keys()))
            writer.writeheader()
            writer.writerows(result["records"])
    return 0


def add_bench_parser(sub) -> None:
    p = sub.add_parser("bench", help="design random systems with several methods and summarise",
                       description="Generate random systems and graphs, design each with every method, verify a sample, report.")
    p.add_argument("--systems", type=int, default=20, help="number of random systems (default 20)")
    p.add_argument("--seed", type=int, default=0, help="seed; results are reproducible from it")
    p.add_argument("--n", default="2:5", help="state dimension range LO:HI (default 2:5); inputs and outputs are drawn in 1..n-1")
    p.add_argument("--radius", default="0.9:1.15", help="spectral radius range of A (default 0.9:1.15)")
    p.add_argument("--agents", default="8:30", help="number of agents range LO:HI (default 8:30)")
    p.add_argument("--graph", choices=GRAPHS, default="erdos-renyi", help="random graph family (default erdos-renyi)")
    p.add_argument("--observer", choices=("full", "reduced"), default="full", help="observer order (default full)")
    p.add_argument("--eps-star", type=float, default=5.0, help="privacy budget (default 5)")
    p.add_argument("--c", type=float, default=10.0, help="noise amplitude c_i (default 10)")
    p.add_argument("--m", type=float, default=1.0, help="adjacency amplitude m (default 1)")
    p.add_argument("--alpha", type=float, default=0.5, help="adjacency decay alpha (default 0.5)")
    p.add_argument("--methods", default="auto,paper", help="comma-separated methods: auto, paper, riccati, lmi (default auto,paper)")
    p.add_argument("--verify", type=int, default=0, metavar="TRIALS", help="verify each certified design with TRIALS Monte Carlo runs (default 0: off)")
    p.add_argument("--jobs", type=int, default=1, help="parallel processes (default 1)")
    p.add_argument("--json", metavar="FILE", help="write records and summary as JSON")
    p.add_argument("--csv", metavar="FILE", help="write records as CSV")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_bench)
