"""Design and verification time and peak memory against the number of agents (10^4 .. 10^6).

Two graph families, generated straight into scipy sparse matrices (networkx itself needs
minutes and gigabytes at 10^6 agents):

* random 6-regular: the union of six random perfect matchings, each redrawn until it adds no
  edge already present (a contiguous model of the uniform random 6-regular graph);
* random geometric: N points uniform in the unit square, linked within r = sqrt(2 log N / (pi N))
  (mean degree ~ 2 log N), its largest connected component.

The system is A = diag(1.2, 0.5), B = I, C = [1 0] on the regular graphs (lambda_2 ~ 1.5) and
A = diag(0.98, 0.5) on the geometric ones, whose lambda_2 is too small for an unstable A.
Every case runs in a fresh process so its peak resident memory (ru_maxrss, including the
graph) is its own.  Verification is `verify(design, trials=T)` with the audit recording agent
0 only (see the note printed with the table).  Usage:

    python benchmarks/bench_large_graph.py                  # the whole table
    python benchmarks/bench_large_graph.py --case regular 100000 --verify-trials 100
    python benchmarks/bench_large_graph.py --directed 2000 3000 100000   # as_network on random digraphs

The directed cases time `as_network` alone (its proven spectral region) on a random digraph: each agent hears
4 uniformly drawn agents (weights uniform in [0.5, 2]) and its ring predecessor (strongly connected, unbalanced).
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time

import numpy as np
import scipy.sparse as sp


def random_regular(N: int, degree: int, seed: int) -> sp.csr_array:
    rng = np.random.default_rng(seed)
    taken: set[int] = set()
    rows, cols = [], []
    for _ in range(degree):
        for _attempt in range(10_000):
            pairs = rng.permutation(N).reshape(-1, 2)
            lo, hi = pairs.min(axis=1), pairs.max(axis=1)
            code = lo.astype(np.int64) * N + hi
            if not taken.intersection(code.tolist()):
                break
        taken.update(code.tolist())
        rows.append(lo)
        cols.append(hi)
    r, c = np.concatenate(rows), np.concatenate(cols)
    adj = sp.coo_array((np.ones(2 * r.size), (np.r_[r, c], np.r_[c, r])), shape=(N, N))
    return sp.csr_array(adj)


def random_geometric(N: int, seed: int) -> sp.csr_array:
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    pts = np.random.default_rng(seed).random((N, 2))
    radius = np.sqrt(2 * np.log(N) / (np.pi * N))
    pairs = cKDTree(pts).query_pairs(radius, output_type="ndarray")
    adj = sp.csr_array(sp.coo_array((np.ones(2 * len(pairs)), (np.r_[pairs[:, 0], pairs[:, 1]], np.r_[pairs[:, 1], pairs[:, 0]])),
                                    shape=(N, N)))
    _, labels = connected_components(adj, directed=False)
    keep = np.flatnonzero(labels == np.argmax(np.bincount(labels)))
    return sp.csr_array(adj[keep][:, keep])


def random_digraph(N: int, k: int, seed: int) -> sp.csr_array:
    rng = np.random.default_rng(seed)
    rows, cols = np.repeat(np.arange(N), k), rng.integers(0, N, k * N)
    keep = rows != cols
    adj = sp.csr_array((rng.uniform(0.5, 2.0, keep.sum()), (rows[keep], cols[keep])), shape=(N, N))
    ring = sp.csr_array((np.ones(N), ((np.arange(N) + 1) % N, np.arange(N))), shape=(N, N))
    return sp.csr_array(adj + ring)


def directed_case(N: int) -> dict:
    import dpdesign as dp

    adj = random_digraph(N, 4, seed=1)
    t0, c0 = time.perf_counter(), time.process_time()
    net = dp.as_network(adj)
    return {"agents": N, "network_s": time.perf_counter() - t0, "network_cpu_s": time.process_time() - c0,
            "vertices": len(net.region), "lambda_2": net.lambda_2, "lambda_N": net.lambda_N, "peak_gib": peak_gib(),
            "proof": net.spectrum_proof}


def peak_gib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024**2  # Linux: KiB


def audit_one_agent() -> None:
    """verify's audit records all agents of 1000 runs (43 GB at 10^5 agents); record agent 0 only.

    This is the change proposed for verify.audit: pass ``agents=[agent]`` to simulate and read
    ``theta[k_star, 0]``.  The audit uses agent 0, so the wrapper gives the same samples.
    """
    from dpdesign.analysis.simulation import simulate

    verify_module = sys.modules["dpdesign.verify"]  # dpdesign.verify the attribute is the function

    def one_agent(design, **kw):
        return simulate(design, agents=[0], **kw) if kw.get("outputs") is not None else simulate(design, **kw)

    verify_module.simulate = one_agent


def run_case(family: str, N: int, verify_trials: int, audit_trials: int | None = None) -> dict:
    import dpdesign as dp

    t0 = time.perf_counter()
    adj = random_regular(N, 6, seed=1) if family == "regular" else random_geometric(N, seed=1)
    t1, c1 = time.perf_counter(), time.process_time()
    a = 1.2 if family == "regular" else 0.98
    d = dp.design_gains([[a, 0.0], [0.0, 0.5]], np.eye(2), [[1.0, 0.0]], adj, 5.0, c=1.2, m=0.5, alpha=0.5)
    t2, c2 = time.perf_counter(), time.process_time()
    out = {"family": family, "agents": adj.shape[0], "graph_s": t1 - t0, "design_s": t2 - t1, "design_cpu_s": c2 - c1,
           "design_peak_gib": peak_gib(),
           "lambda_2": d.network.lambda_2, "lambda_N": d.network.lambda_N, "rate": d.rate, "epsilon": d.epsilon,
           "certified": bool(d.certified), "proof": d.network.spectrum_proof}
    if verify_trials:
        audit_one_agent()
        t3, c3 = time.perf_counter(), time.process_time()
        rep = dp.verify(d, trials=verify_trials, rng=0, progress=False, audit_trials=audit_trials)
        out.update(verify_s=time.perf_counter() - t3, verify_cpu_s=time.process_time() - c3, verify_peak_gib=peak_gib(), verify_steps=rep.steps, verify_trials=verify_trials,
                   holds=bool(rep.holds), empirical_rate=rep.consensus.empirical_rate, audit_trials=audit_trials or max(verify_trials, 1000))
    return out


# The 10^5-agent verification (>= 100 trials) runs on its own: --case regular 100000 --verify-trials 100 --audit-trials 100
TABLE = [("regular", 10_000, 100), ("regular", 100_000, 0), ("regular", 1_000_000, 0),
         ("geometric", 10_000, 100), ("geometric", 100_000, 0), ("geometric", 1_000_000, 0)]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--case", nargs=2, metavar=("FAMILY", "N"))
    parser.add_argument("--verify-trials", type=int, default=0)
    parser.add_argument("--directed-one", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--directed", nargs="+", type=int, metavar="N", help="time as_network on random digraphs")
    parser.add_argument("--audit-trials", type=int, default=None, help="verify's audit_trials (default max(trials, 1000))")
    args = parser.parse_args()
    if args.directed:
        print(f"{'agents':>8} {'as_network s':>16} {'vertices':>8} {'Re >=':>8} {'|z| <=':>8} {'peak':>6}")
        for N in args.directed:
            res = subprocess.run([sys.executable, __file__, "--directed-one", str(N)], capture_output=True, text=True)
            r = json.loads(res.stdout.strip().splitlines()[-1])
            print(f"{N:>8} {r['network_s']:>7.2f} ({r['network_cpu_s']:>5.2f}) {r['vertices']:>8} {r['lambda_2']:>8.4g} "
                  f"{r['lambda_N']:>8.4g} {r['peak_gib']:>6.2f}", flush=True)
        return
    if args.directed_one:
        print(json.dumps(directed_case(args.directed_one)))
        return
    if args.case:
        print(json.dumps(run_case(args.case[0], int(args.case[1]), args.verify_trials, args.audit_trials)))
        return
    print("times: wall (CPU) seconds; peak: resident GiB of the case's process")
    print(f"{'graph':>9} {'agents':>8} {'graph s':>8} {'design s':>14} {'peak':>6} {'lambda_2 >=':>11} {'lambda_N <=':>11} "
          f"{'rate':>7} {'verify':>17} {'verify s':>15} {'peak':>6} holds")
    for family, N, trials in TABLE:
        res = subprocess.run([sys.executable, __file__, "--case", family, str(N), "--verify-trials", str(trials)],
                             capture_output=True, text=True)
        if res.returncode:
            print(f"{family:>9} {N:>8} failed: {res.stderr.strip().splitlines()[-1]}")
            continue
        r = json.loads(res.stdout.strip().splitlines()[-1])
        ver = (f"{r['verify_trials']} x {r['verify_steps']} steps" if trials else "design only")
        tail = f"{r['verify_s']:>7.1f} ({r['verify_cpu_s']:>5.1f}) {r['verify_peak_gib']:>6.2f} {r['holds']}" if trials else ""
        design = f"{r['design_s']:.2f} ({r['design_cpu_s']:.2f})"
        print(f"{family:>9} {r['agents']:>8} {r['graph_s']:>8.2f} {design:>14} {r['design_peak_gib']:>6.2f} {r['lambda_2']:>11.4g} "
              f"{r['lambda_N']:>11.4g} {r['rate']:>7.4f} {ver:>17} {tail}", flush=True)


if __name__ == "__main__":
    main()
