"""The ZeroMQ fleet: :func:`run_zmq` starts one ``dpdesign agent`` program per agent and gathers their rows.

Each agent is its own operating-system process, started as ``sys.executable -m dpdesign agent
--design SPEC --id I --peers PEERS ...`` (:mod:`dpdesign.runtime.node` is its body), so
nothing of the caller's module is imported again and a plain script can run a fleet.  The
agents bind the endpoints of PEERS (loopback ports by default, any local address when given)
and talk to each other directly; the calling process only receives their rows, in batches,
on a ROUTER on 127.0.0.1.

Ending.  The run stops when every agent has finished or died; it fails with
:class:`~dpdesign.core.errors.DpdesignError` when an agent fails or the run passes its
deadline (the start timeout until the first step is done, then ``steps`` timeouts, each
plus a grace).  In a ``finally`` (also
on Ctrl-C) every agent process still running is terminated, then killed, and waited for.
The agents run in a session of their own (Ctrl-C in a terminal reaches the coordinator, which
ends them) and each stops by itself when the coordinator's process is gone.
"""

from __future__ import annotations

import json
import os
import pickle
import subprocess
import sys
import tempfile
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dpdesign.core.errors import DpdesignError
from dpdesign.runtime.peers import make_keys, peers_record
from dpdesign.runtime.spec import FleetSpec
from dpdesign.runtime.trace import Fault, Trace

__all__ = ["ZmqRun", "loopback_endpoints", "run_zmq"]

#: Seconds every agent gets to start and hear (from its neighbours) that every other agent is up.
START_TIMEOUT = 60.0
# Seconds beyond the schedule before the run is declared stuck, and to let agents leave.
_GRACE = 10.0
_BYE = 5.0


@dataclass
class ZmqRun:
    """The traces of a ZeroMQ run and what its agents refused."""

    traces: list[Trace]
    rejected: list[tuple[int, int, int, str]] = field(default_factory=list)  # (receiver, step, claimed sender, why)
    refused: int = 0  # connections the members-only check refused
    start_seconds: float = float("nan")
    run_seconds: float = 0.0  # the slowest agent's time from step 0 to its last step


def _ephemeral_ports() -> tuple[int, int]:
    """The range the system takes outgoing connections' ports from (Linux's default when unknown)."""
    try:
        with open("/proc/sys/net/ipv4/ip_local_port_range", encoding="ascii") as fh:
            lo, hi = (int(v) for v in fh.read().split())
        return lo, hi
    except (OSError, ValueError):
        return 32768, 60999


def loopback_endpoints(N: int, hosts: Sequence[str] = ("127.0.0.1",), rng: Any = None) -> dict[int, str]:
    """Free TCP ports on loopback, one endpoint per agent (agent i on ``hosts[i % len(hosts)]``).

    The ports are drawn outside the system's ephemeral range: the agents' own outgoing
    connections take ports from that range, and one could take a port chosen here before its
    agent binds it (seen with 10 agents).
    """
    import random
    import socket

    lo, hi = _ephemeral_ports()
    low, high = (20000, lo - 1) if lo > 21000 else (hi + 1, 65535)
    draw = random.Random(rng)
    out, held = {}, []
    try:
        for i in range(N):
            host = hosts[i % len(hosts)]
            for _ in range(1000):
                s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
                try:
                    s.bind((host, draw.randint(low, high)))
                except OSError:
                    s.close()
                    continue
                held.append(s)  # held until all are chosen, so no two agents get one port
                out[i] = f"tcp://{host}:{s.getsockname()[1]}"
                break
            else:
                raise DpdesignError(f"no free port on {host} in {low}..{high}; pass endpoints= to choose them.")
    finally:
        for s in held:
            s.close()
    return out


def run_zmq(spec: FleetSpec, steps: int, *, x0: np.ndarray, plants: Sequence[Any] | None, noise: str, entropy: int,
            endpoints: Mapping[int, str], curve: bool, faults: Sequence[Fault], timeout: float, start_timeout: float = START_TIMEOUT,
            fraction: float = 1e-3, bound: float = 2.0**20, allow_uncertified: bool = False) -> ZmqRun:
    """Run the fleet with one ``dpdesign agent`` process per agent; every process has ended when this returns or raises."""
    import zmq

    N, n = spec.N, spec.n
    run = ZmqRun([Trace.empty(steps, n) for _ in range(N)])
    ctx = zmq.Context()
    router = ctx.socket(zmq.ROUTER)
    router.setsockopt(zmq.LINGER, 0)
    procs: list[subprocess.Popen] = []
    logs: list[Any] = []
    finished = False
    with tempfile.TemporaryDirectory(prefix="dpdesign-fleet-") as tmp:
        try:
            port = router.bind_to_random_port("tcp://127.0.0.1")
            common = _write_inputs(tmp, spec, endpoints, curve)
            t_launch = time.monotonic()
            for i in range(N):
                argv = [*common["argv"], "--id", str(i), "--steps", str(steps), "--noise", noise, "--timeout", repr(float(timeout)),
                        "--start-timeout", repr(float(start_timeout)), "--report", f"tcp://127.0.0.1:{port}",
                        "--parent", str(os.getpid()), "--fraction", repr(float(fraction)), "--bound", repr(float(bound))]
                if noise == "simulation":
                    argv += ["--entropy", str(entropy)]
                if curve:
                    argv += ["--key", common["secret"][i]]
                else:
                    argv += ["--plaintext"]
                if plants is None:
                    argv += ["--x0", json.dumps([float(v) for v in x0[i]])]
                else:
                    path = os.path.join(tmp, f"plant-{i}.pkl")
                    with open(path, "wb") as fh:
                        pickle.dump(plants[i], fh)
                    argv += ["--plant", path]
                mine = [f for f in faults if f.agent == i]
                if mine:
                    argv += ["--faults", json.dumps([[f.kind, f.step, f.delay] for f in mine])]
                if allow_uncertified:
                    argv += ["--allow-uncertified"]
                log = open(os.path.join(tmp, f"agent-{i}.log"), "w+b")
                logs.append(log)
                procs.append(subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=log, stderr=log, start_new_session=True))
            _gather(router, procs, logs, run, steps, (start_timeout, steps * timeout), t_launch)
            finished = True
        finally:
            _end(procs, graceful=finished)
            router.close(0)
            ctx.term()
            for log in logs:
                log.close()
    return run


def _write_inputs(tmp: str, spec: FleetSpec, endpoints: Mapping[int, str], curve: bool) -> dict:
    """The spec, PEERS and (for CURVE) the key files every agent program reads."""
    spec_path, peers_path = os.path.join(tmp, "spec.json"), os.path.join(tmp, "peers.json")
    with open(spec_path, "w", encoding="utf-8") as fh:
        json.dump(spec.to_dict(), fh)
    public, secret = make_keys(os.path.join(tmp, "keys"), spec.N) if curve else (None, {})
    with open(peers_path, "w", encoding="utf-8") as fh:
        json.dump(peers_record(endpoints, public), fh)
    argv = [sys.executable, "-m", "dpdesign", "agent", "--design", spec_path, "--peers", peers_path, "--quiet"]
    return {"argv": argv, "secret": secret}


def _log_tail(log: Any, lines: int = 12) -> str:
    log.flush()
    log.seek(0)
    text = log.read().decode(errors="replace").strip().splitlines()
    return "\n".join(text[-lines:])


def _gather(router: Any, procs: Sequence[subprocess.Popen], logs: Sequence[Any], run: ZmqRun, steps: int,
            budget: tuple[float, float], t_launch: float) -> None:
    """Every agent's rows until each has finished or died; an agent's failure or the deadline raises.

    ``budget`` is (start timeout, steps * timeout): the deadline is the start timeout after
    launch until a first row arrives, then the steps' schedule after it, each plus a grace.
    """
    open_ = set(range(len(procs)))
    seen: set[int] = set()
    deadline = t_launch + budget[0] + _GRACE
    while open_:
        if time.monotonic() > deadline:
            raise DpdesignError(f"the fleet did not finish by its deadline: agents {sorted(open_)} still running "
                                "(every agent process has been ended).")
        msg = router.recv_multipart() if router.poll(100) else None
        if msg is None:
            for i in sorted(open_):
                code = procs[i].poll()
                if code is None:
                    continue
                open_.discard(i)
                if i not in seen:  # it never reported a row: it did not start
                    raise DpdesignError(f"the fleet did not start: agent {i} exited (code {code}) before step 0:\n{_log_tail(logs[i])}")
            continue
        i, word = int(msg[0]), msg[1]
        tr = run.traces[i]
        if word == b"rows":
            if not seen:
                run.start_seconds = time.monotonic() - t_launch
                deadline = time.monotonic() + budget[1] + _GRACE
            seen.add(i)
            a, b = int(msg[2]), int(msg[3])
            n = tr.x.shape[1]
            tr.x[a:b] = np.frombuffer(msg[4]).reshape(b - a, n)
            tr.xhat[a:b] = np.frombuffer(msg[5]).reshape(b - a, n)
            tb = min(b, steps)
            if tb > a:
                tr.theta[a:tb] = np.frombuffer(msg[6]).reshape(tb - a, n)
            tr.missing.extend((int(k), tuple(js)) for k, js in json.loads(msg[7]))
        elif word == b"done":
            stats = json.loads(msg[2])
            tr.stale, tr.finished = int(stats["stale"]), True
            run.refused += int(stats["refused"])
            run.run_seconds = max(run.run_seconds, float(stats["seconds"]))
            run.rejected.extend((i, int(k), int(j), str(why)) for k, j, why in stats["rejected"])
            open_.discard(i)
        elif word == b"error":
            raise DpdesignError(f"agent {i} failed:\n{msg[2].decode(errors='replace')}")


def _end(procs: Sequence[subprocess.Popen], graceful: bool) -> None:
    """Terminate, then kill, every agent still running (after a short wait for those leaving if the run finished)."""
    deadline = time.monotonic() + _BYE
    for proc in procs if graceful else ():
        try:
            proc.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            break
    for proc in procs:
        if proc.poll() is None:
            proc.terminate()
    for proc in procs:
        try:
            proc.wait(timeout=3)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=3)
