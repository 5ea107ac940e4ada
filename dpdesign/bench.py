"""``dpdesign bench``: design random systems with several methods and summarise.

Random systems are Gaussian (A, B, C) with A scaled to a spectral radius drawn from
a range, on random connected graphs.  Every record says
whether a certified design was found, why not, its epsilon, rate and time.
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from dpdesign.core.errors import DpdesignError, DpdesignInputError, explain
from dpdesign.core.linalg import spectral_radius
from dpdesign.core.parallel import as_executor, spawn_seeds
from dpdesign.core.records import dump as strict_dump
from dpdesign.core.validation import require_module, writable_path

if TYPE_CHECKING:
    import networkx as nx

__all__ = ["BenchRecord", "random_case", "run_case", "run_bench", "summarise", "failure_reasons", "connect_scheduler",
           "bench_command", "print_summary", "GRAPHS", "METHODS"]

METHODS = ("auto", "paper", "riccati", "lmi")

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
    import networkx as nx  # here, not at import: ``dpdesign --help`` builds this module's parser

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
    from dpdesign.design.api import design_gains
    from dpdesign.analysis.verification.api import verify

    rng = np.random.default_rng(seed)  # seed: this case's child of SeedSequence(opts seed).spawn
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
        except (DpdesignError, ValueError, RuntimeError) as exc:
            ok, reason, verified = False, f"{type(exc).__name__}: {str(exc)[:160]}", None
            eps = rate = paper = tight = float("nan")
        out.append(BenchRecord(system=index, n=A.shape[0], r=B.shape[1], q=C.shape[0], agents=G.number_of_nodes(),
                               graph=opts["graph"], method=method, observer=opts["observer"], success=bool(ok), reason=reason,
                               epsilon=float(eps), paper_epsilon=paper, tight_epsilon=tight, rate=float(rate),
                               seconds=time.perf_counter() - t0, verified=verified))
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


def failure_reasons(records: list[BenchRecord], method: str) -> list[tuple[str, int]]:
    """Why ``method`` failed, most frequent first: the error class and what was expected, counted.

    Messages carry numbers (``found ...``), so they are grouped on the part before ``; found``.
    """
    def key(reason: str) -> str:
        head = reason.split("; found")[0]
        return head if len(head) <= 160 else head[:157] + "..."

    counts = Counter(key(r.reason) or "not certified" for r in records if r.method == method and not r.success)
    return counts.most_common()


def run_bench(opts: dict, *, jobs: int = 1, progress: bool = True, executor: Any = None) -> dict:
    """Run ``opts['systems']`` random cases and return ``{"records": [...], "summary": {...}}``.

    Parameters
    ----------
    opts : the options of ``dpdesign bench`` (see ``dpdesign bench --help``).
    jobs : local worker processes when no ``executor`` is given (1: serial, in process).
    progress : tqdm bar over the systems.
    executor : None, a :class:`concurrent.futures.Executor` or a ``dask.distributed.Client``.

    Each case draws from its own child of ``SeedSequence(opts["seed"]).spawn(systems)``,
    so the records are identical whatever the executor and the number of workers.
    """
    cpus = os.cpu_count() or 1
    if isinstance(jobs, bool) or not isinstance(jobs, (int, np.integer)) or not 1 <= jobs <= cpus:
        raise DpdesignInputError(explain("jobs", f"an integer in 1..{cpus} (at most the CPU count)", repr(jobs),
                                         "Pass jobs=1 (serial) or at most os.cpu_count() processes."))
    if executor is not None and jobs > 1:
        raise DpdesignInputError(explain("jobs, executor", "one of them", f"jobs={jobs} and an executor",
                                         "Pass either jobs (a local process pool) or executor."))
    seeds = spawn_seeds(opts["seed"], opts["systems"])
    tasks = [((i, seed, opts),) for i, seed in enumerate(seeds)]
    from tqdm.auto import tqdm

    own_pool = ProcessPoolExecutor(max_workers=int(jobs)) if executor is None and jobs > 1 else None
    pool = as_executor(executor) if own_pool is None else own_pool
    try:
        with tqdm(total=len(tasks), desc="bench", unit="system", disable=not progress) as bar:
            def case(task):
                out = run_case(task)
                bar.update()
                return out

            results = [case(*t) for t in tasks] if pool is None else _gather(pool, tasks, bar)
    finally:
        if own_pool is not None:
            own_pool.shutdown()
    records = sorted((r for recs in results for r in recs), key=lambda r: (r.system, r.method))
    return {"records": [asdict(r) for r in records], "summary": summarise(records, opts["eps_star"]),
            "failures": {m: failure_reasons(records, m) for m in sorted({r.method for r in records})},
            "options": {k: v for k, v in opts.items()}}


def _gather(pool: Any, tasks: list, bar) -> list:
    futures = [pool.submit(run_case, *t) for t in tasks]
    out = []
    for future in futures:  # in order: the records do not depend on which worker finished first
        out.append(future.result())
        bar.update()
    return out


#: Seconds :func:`connect_scheduler` waits for a scheduler to answer before it gives up.
SCHEDULER_TIMEOUT = 10.0


def _scheduler_problem(address: str, timeout: float) -> str | None:
    """Why ``address`` is not a Dask scheduler answering within ``timeout`` seconds, or None.

    The probe opens a connection and asks the scheduler's identity, each step under the
    timeout, in a daemon thread with its own event loop: dask's own ``Client`` start waits
    forever on a server that never answers the handshake (an HTTP server), and reads a
    garbage answer's first bytes as a frame length (allocating exabytes).
    """
    import asyncio
    import threading

    async def probe() -> str | None:
        from distributed.comm import connect

        comm = await asyncio.wait_for(connect(address, timeout=timeout), timeout)
        try:
            await asyncio.wait_for(comm.write({"op": "identity"}), timeout)
            reply = await asyncio.wait_for(comm.read(), timeout)
        finally:
            comm.abort()
        if not (isinstance(reply, dict) and reply.get("type") == "Scheduler"):
            return f"it answered {str(reply)[:60]!r}, not a scheduler's identity"
        return None

    outcome: list[str | None] = []

    def run() -> None:
        try:
            outcome.append(asyncio.run(probe()))
        except BaseException as exc:  # noqa: BLE001 - any failure of the probe is the answer
            silent = isinstance(exc, (TimeoutError, asyncio.TimeoutError)) and not str(exc)
            outcome.append(f"no answer within {timeout:g} s" if silent else f"{type(exc).__name__}: {str(exc)[:80]}")

    thread = threading.Thread(target=run, daemon=True, name="dpdesign-scheduler-probe")
    thread.start()
    thread.join(3 * timeout + 1.0)
    return outcome[0] if outcome else f"no answer within {timeout:g} s"


def connect_scheduler(address: str, timeout: float = SCHEDULER_TIMEOUT) -> Any:
    """A ``dask.distributed.Client`` connected to a running scheduler (dask is an optional extra).

    Fails with a ``--scheduler`` message after at most about ``3 * timeout`` seconds
    (default ``SCHEDULER_TIMEOUT``, 10 s, per step of the connection) when nothing
    answers, when the address is not a Dask scheduler, or when it answers garbage.
    """
    require_module("dask.distributed", "dask", "--scheduler", "a scheduler address")
    from dask.distributed import Client
    expected = "the address of a running Dask scheduler (e.g. tcp://127.0.0.1:8786)"
    fix = "Start one with: dask scheduler --host 127.0.0.1, and dask worker ADDRESS."
    if not isinstance(address, str):
        raise DpdesignInputError(explain("--scheduler", expected, type(address).__name__, fix))
    problem = _scheduler_problem(address, timeout)
    if problem is None:
        try:
            return Client(address, timeout=timeout)
        except Exception as exc:  # noqa: BLE001 - dask raises OSError, TimeoutError, ValueError and more
            problem = f"{type(exc).__name__}: {str(exc)[:80]}"
    raise DpdesignInputError(explain("--scheduler", expected, f"{address!r} ({problem})", fix))


def _cell(value: float, fmt: str, width: int) -> str:
    """A number, or 'n/a' (explained under the table) when nothing was designed."""
    return f"{'n/a':>{width}s}" if not np.isfinite(value) else f"{value:>{width}{fmt}}"


def print_summary(result: dict, verify_trials: int, out=None) -> None:
    """The summary table, what its 'n/a' and '-' mean, and why each method failed (counted)."""
    out = sys.stdout if out is None else out
    print(f"{'method':8s} {'designed':>9s} {'sound':>7s} {'median s':>9s} {'median rate':>12s} {'paper eps/sound':>16s} {'verified':>9s}", file=out)
    for method, s in result["summary"].items():
        ver = "-" if s["verified_share"] is None else f"{100 * s['verified_share']:.0f}%"
        print(f"{method:8s} {100 * s['designed_share']:>8.1f}% {100 * s['sound_share']:>6.1f}% {s['median_seconds']:>9.3f} "
              f"{_cell(s['median_rate'], '.4f', 12)} {_cell(s['median_paper_to_tight_epsilon'], '.3f', 16)} {ver:>9s}", file=out)
    notes = []
    if any(not np.isfinite(s["median_rate"]) for s in result["summary"].values()):
        notes.append("n/a in 'median rate': the method designed no system")
    if any(not np.isfinite(s["median_paper_to_tight_epsilon"]) for s in result["summary"].values()):
        notes.append("n/a in 'paper eps/sound': no design with a finite paper epsilon (none designed, or the paper's formula does not apply)")
    if any(s["verified_share"] is None for s in result["summary"].values()):
        notes.append("- in 'verified': " + ("not requested (pass --verify TRIALS)" if not verify_trials else "no certified design to verify"))
    notes.insert(0, "paper eps/sound: the paper's epsilon over the sound one for the same design (above 1: the paper "
                    "overstates the privacy loss; below 1: its claim is beaten)")
    for note in notes:
        print(f"  {note}", file=out)
    for method, reasons in result["failures"].items():
        if reasons:
            total = sum(n for _, n in reasons)
            print(f"{method} failed on {total} system{'s' if total > 1 else ''} (grouped by what was expected; each "
                  "system's whole message, with its numbers and fix, is in the --json records):", file=out)
            for reason, n in reasons:
                print(f"  {n:>4d} x {reason}", file=out)


def bench_command(args: argparse.Namespace) -> int:
    """``dpdesign bench``: run the sweep its options describe, print the summary, write --json and --csv."""
    opts = {
        "systems": args.systems, "seed": args.seed, "n_range": args.n, "radius_range": args.radius,
        "agents_range": args.agents, "graph": args.graph, "observer": args.observer, "eps_star": args.eps_star,
        "c": args.c, "m": args.m, "alpha": args.alpha, "methods": args.methods, "verify": args.verify,
    }
    progress = not args.no_progress and sys.stderr.isatty()
    writable_path("--json", args.json)
    writable_path("--csv", args.csv)
    if args.scheduler:
        client = connect_scheduler(args.scheduler)
        try:
            result = run_bench(opts, progress=progress, executor=client)
        finally:
            client.close()
    else:
        result = run_bench(opts, jobs=args.jobs, progress=progress)
    print_summary(result, args.verify)
    if args.json:
        with open(args.json, "w") as fh:
            strict_dump(result, fh, indent=1, default=float)  # no NaN in the file: nulls with their reason
    if args.csv:
        with open(args.csv, "w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=list(result["records"][0].keys()))
            writer.writeheader()
            writer.writerows(result["records"])
    return 0
