"""``method="auto"`` before and after the search speed-ups, on the same systems in one process.

The "before" package is the tree of a git revision (default: the commit the speed-ups
started from), extracted with ``git archive`` into a temporary directory and imported
under another name, so both versions design the same random systems (the benchmark recipe,
as ``dpdesign bench``: eps* = 5, c = 10, m = 1, alpha = 0.5) back to back, in alternating
order, under the same machine load.  Printed: median and 90th-percentile seconds per
system, certified share, median rate over the certified designs, and how the rates of
the systems both certified compare.

Usage: ``python benchmarks/bench_search.py --systems 100 --seed 0 [--before REV] [--json FILE]``
"""

from __future__ import annotations

import argparse
import importlib
import io
import json
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import numpy as np

import dpdesign
from dpdesign.bench import random_case

#: The commit the search speed-ups branched from.
BEFORE = "21294dd59deb30d277f737357b09af914efab2a2"
NAME = "dpdesign_before"


def load_before(rev: str, where: Path):
    """Import the ``dpdesign`` package of git revision ``rev`` as the module ``dpdesign_before``."""
    repo = Path(dpdesign.__file__).resolve().parent.parent
    blob = subprocess.run(["git", "-C", str(repo), "archive", rev, "dpdesign"], check=True, capture_output=True).stdout
    with tarfile.open(fileobj=io.BytesIO(blob)) as tar:
        tar.extractall(where, filter="data")
    (where / "dpdesign").rename(where / NAME)
    sys.path.insert(0, str(where))
    return importlib.import_module(NAME)


def design_once(package, case, opts: dict) -> tuple[float, bool, float]:
    """Seconds, certified, rate (nan when no certified design) of one auto design."""
    A, B, C, G = case
    t0 = time.perf_counter()
    try:
        d = package.design_gains(A, B, C, G, opts["eps_star"], c=opts["c"], m=opts["m"], alpha=opts["alpha"], method="auto")
        ok, rate = bool(d.certified), float(d.rate)
    except (ValueError, RuntimeError):  # both versions' errors derive from these
        ok, rate = False, float("nan")
    return time.perf_counter() - t0, ok, rate if ok else float("nan")


def summary(rows: np.ndarray) -> dict:
    seconds, ok, rate = rows[:, 0], rows[:, 1].astype(bool), rows[:, 2]
    return {"median_seconds": float(np.median(seconds)), "p90_seconds": float(np.percentile(seconds, 90)),
            "certified_share": float(np.mean(ok)), "median_rate": float(np.median(rate[ok])) if ok.any() else float("nan")}


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--systems", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--before", default=BEFORE, help="git revision of the 'before' package")
    parser.add_argument("--json", help="write per-system rows and the summary")
    args = parser.parse_args(argv)
    opts = {"eps_star": 5.0, "c": 10.0, "m": 1.0, "alpha": 0.5}
    with tempfile.TemporaryDirectory() as tmp:
        before = load_before(args.before, Path(tmp))
        rows = {"before": [], "after": []}
        for i in range(args.systems):
            # The same draw as `dpdesign bench --seed S` (system i uses default_rng([S, i])).
            case = random_case(np.random.default_rng([args.seed, i]))
            order = (("before", before), ("after", dpdesign)) if i % 2 == 0 else (("after", dpdesign), ("before", before))
            for name, package in order:
                rows[name].append(design_once(package, case, opts))
            b, a = rows["before"][-1], rows["after"][-1]
            print(f"system {i:3d}: before {b[0]:6.2f} s rate {b[2]:.4f} | after {a[0]:6.2f} s rate {a[2]:.4f}", flush=True)
    arrays = {k: np.array(v, dtype=float) for k, v in rows.items()}
    out = {k: summary(v) for k, v in arrays.items()}
    both = arrays["before"][:, 1].astype(bool) & arrays["after"][:, 1].astype(bool)
    diff = arrays["after"][both, 2] - arrays["before"][both, 2]
    out["rates"] = {"both_certified": int(both.sum()), "faster_rate": int(np.sum(diff < -1e-6)), "slower_rate": int(np.sum(diff > 1e-6)),
                    "median_change": float(np.median(diff)) if diff.size else float("nan"),
                    "worst_change": float(np.max(diff)) if diff.size else float("nan")}
    out["speedup_median"] = out["before"]["median_seconds"] / out["after"]["median_seconds"]
    print(f"\n{args.systems} systems, seed {args.seed}, before = {args.before[:10]}")
    print(f"{'':8s} {'median s':>9s} {'p90 s':>7s} {'certified':>10s} {'median rate':>12s}")
    for name in ("before", "after"):
        s = out[name]
        print(f"{name:8s} {s['median_seconds']:9.3f} {s['p90_seconds']:7.3f} {100 * s['certified_share']:9.1f}% {s['median_rate']:12.4f}")
    r = out["rates"]
    print(f"median time ratio before/after: {out['speedup_median']:.2f}x; of {r['both_certified']} systems certified by both, "
          f"rate faster in {r['faster_rate']}, slower in {r['slower_rate']} (median change {r['median_change']:+.2e}, "
          f"worst {r['worst_change']:+.2e})")
    if args.json:
        Path(args.json).write_text(json.dumps({"summary": out, "rows": {k: v.tolist() for k, v in arrays.items()}}, indent=1))
    return out


if __name__ == "__main__":
    main()
