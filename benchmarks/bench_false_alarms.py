"""How often ``verify`` fails a certified design, per check and per trial count (false alarms).

Every design here is certified by ``design_gains``, so a failed check is a false alarm.  The
designs are the protocol-shape matrix of ``tests/test_protocol_matrix.py`` (its fast slice:
full and reduced observers, n - q = 1 and 2, undirected, directed and switching graphs) and the
reduced-observer design with n = 3, q = 2 on a 6-cycle at c = 50 whose agreement deviation is
heavy-tailed.  Each is verified at ``--trials`` (default 10, 20, 40, 80) with ``--seeds`` seeds
(default 5), and the share of failed verdicts is reported per check (rate, consensus,
accuracy, privacy with its audit) and per trial count.

Usage: ``python benchmarks/bench_false_alarms.py [--seeds 5] [--trials 10 20 40 80] [--audit-trials 1000]``
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import networkx as nx
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import dpdesign as dp  # noqa: E402
from tests.test_protocol_matrix import SLICE, random_system, slice_draw  # noqa: E402

CHECKS = ("rate", "consensus", "accuracy", "privacy")


def designs() -> list[tuple[str, dp.Design]]:
    """The certified designs: the matrix's fast slice and the heavy-tailed reduced-observer case."""
    out = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for (observer, gap, kind), seed_ in SLICE.items():
            A, B, C, graph = slice_draw(observer, gap, kind, seed_)
            d = dp.design_gains(A, B, C, graph, 8.0, observer=observer, method="riccati", c=None, m=0.5, alpha=0.4)
            out.append((f"{observer}-gap{gap}-{kind}", d))
        A, B, C = random_system(np.random.default_rng(1), 3, 2, 1)
        d = dp.design_gains(A, B, C, nx.cycle_graph(6), 8.0, observer="reduced", c=50.0, m=0.5, alpha=0.4)
        out.append(("reduced-n3-q2-cycle6-c50", d))
    return [(name, d) for name, d in out if d.certified]


def verdicts(design, trials: int, seed: int, audit_trials: int) -> dict[str, bool]:
    """Which checks fail (True) in one verify run."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = dp.verify(design, trials=trials, rng=seed, audit_trials=audit_trials, search_agents=1)
    acc = r.accuracy
    return {"rate": not r.consensus.rate_holds, "consensus": not r.consensus.holds,
            "accuracy": acc is not None and not acc.holds, "privacy": not r.privacy.holds}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--trials", type=int, nargs="+", default=[10, 20, 40, 80])
    parser.add_argument("--audit-trials", type=int, default=1000)
    args = parser.parse_args()
    start = time.perf_counter()
    cases = designs()
    print(f"{len(cases)} certified designs, seeds 0..{args.seeds - 1}, audit {args.audit_trials} samples per hypothesis")
    print(f"{'trials':>6} {'verdicts':>8} " + " ".join(f"{c:>10}" for c in CHECKS) + "  failed (design, seed, check)")
    total = {c: 0 for c in CHECKS}
    runs = 0
    for trials in args.trials:
        fails = {c: 0 for c in CHECKS}
        which = []
        for name, d in cases:
            for seed in range(args.seeds):
                v = verdicts(d, trials, seed, args.audit_trials)
                for c in CHECKS:
                    fails[c] += v[c]
                    total[c] += v[c]
                which += [(name, seed, c) for c in CHECKS if v[c]]
        count = len(cases) * args.seeds
        runs += count
        print(f"{trials:>6} {count:>8} " + " ".join(f"{fails[c] / count:>10.3f}" for c in CHECKS) + "  "
              + ", ".join(f"{n} s{s} {c}" for n, s, c in which), flush=True)
    print(f"{'all':>6} {runs:>8} " + " ".join(f"{total[c] / runs:>10.3f}" for c in CHECKS)
          + f"  ({time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    main()
