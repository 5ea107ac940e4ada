"""The ZeroMQ transport: one operating-system process per agent, broadcasts over loopback.

Every socket binds or connects on 127.0.0.1 only, on ports the system picks, with LINGER 0.
The coordinator (the calling process) holds a ROUTER; each agent process a DEALER to it, an
XPUB it publishes its broadcasts on and a SUB connected to its in-neighbours' XPUBs.

Start (the slow-joiner problem).  A SUB that connects late misses what was published before
its subscription arrived, so the fleet is synchronised before step 0: every agent reports
its XPUB port ("ready"); the coordinator sends each agent its in-neighbours' ports; each
agent connects and waits until its XPUB has seen one subscription per out-neighbour
(XPUB_VERBOSE passes each one up), then reports "subscribed"; once all have, the coordinator
sends "go".  An agent that does not join within the start timeout fails the run.

A step.  Agent i publishes ``theta_i(k)`` tagged with (i, k), then waits for its
in-neighbours' broadcasts of step k until the step closes, ``(k + 1) timeout`` seconds after
"go" at the latest (a time-triggered schedule, so one agent's wait does not push back the
deadlines of the agents that hear it).  A link that delivered nothing by then is down for that step (:meth:`~dpdesign.runtime.agent.Agent.control`); a message of an
earlier step is stale and discarded, one of a later step (a neighbour ahead) is kept for
its step.  After the step the agent reports its row (state, estimate, broadcast, missing
links) to the coordinator, so the rows of an agent that dies are kept up to its death.

Ending.  The coordinator stops when every agent has finished or died, and in a ``finally``
(also on an error or Ctrl-C) terminates, then kills, every agent process still running and
closes its sockets.  An agent whose coordinator vanished stops by itself: every wait has a
timeout and the number of steps is finite.
"""

from __future__ import annotations

import json
import os
import struct
import time
import traceback
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from dpdesign.core.errors import DpdesignError
from dpdesign.runtime.agent import Agent
from dpdesign.runtime.trace import Fault, Trace

__all__ = ["AgentJob", "agent_main", "run_zmq"]

_HOST = "tcp://127.0.0.1"
_TAG = struct.Struct("<iq")  # (sender, step)
# Seconds to join, and to let an agent's last report reach the coordinator.
START_TIMEOUT = 120.0
_BYE_TIMEOUT = 10.0
# Seconds a staged crash leaves ZeroMQ's I/O thread to send what the agent had queued.
_FLUSH = 0.3


@dataclass(frozen=True)
class AgentJob:
    """What one agent process needs (pickled into it by the spawn start method)."""

    agent: Agent
    plant: Any
    steps: int
    port: int
    timeout: float
    start_timeout: float
    faults: tuple[Fault, ...]


def _socket(ctx: Any, kind: int) -> Any:
    import zmq

    sock = ctx.socket(kind)
    sock.setsockopt(zmq.LINGER, 0)
    return sock


def _recv(sock: Any, seconds: float) -> list[bytes] | None:
    """One multipart message within ``seconds``, else None."""
    if sock.poll(max(0, int(seconds * 1000))):
        return sock.recv_multipart()
    return None


def agent_main(job: AgentJob) -> None:
    """The body of one agent process: join, run every step, report each row, leave."""
    import zmq

    agent, plant, i = job.agent, job.plant, job.agent.i
    ctx = zmq.Context()
    dealer, pub, sub = _socket(ctx, zmq.DEALER), _socket(ctx, zmq.XPUB), _socket(ctx, zmq.SUB)
    try:
        dealer.setsockopt(zmq.SNDTIMEO, int(1000 * max(job.timeout, 1.0)))
        dealer.setsockopt(zmq.IDENTITY, str(i).encode())
        dealer.connect(f"{_HOST}:{job.port}")
        pub.setsockopt(zmq.XPUB_VERBOSE, 1)
        pub_port = pub.bind_to_random_port(_HOST)
        sub.setsockopt(zmq.SUBSCRIBE, b"")
        try:
            if not _join(job, dealer, pub, sub, pub_port):
                return
            _run_steps(job, agent, plant, dealer, pub, sub)
            _recv(dealer, _BYE_TIMEOUT)  # the coordinator's "bye": every report has arrived
        except zmq.Again:  # the coordinator is gone: stop
            return
        except Exception:  # a failure in the agent is the run's, not a dead agent's
            dealer.send_multipart([b"error", traceback.format_exc().encode()], flags=zmq.NOBLOCK)
            _recv(dealer, 1.0)
            raise
    finally:
        for sock in (dealer, pub, sub):
            sock.close(0)
        ctx.term()


def _join(job: AgentJob, dealer: Any, pub: Any, sub: Any, pub_port: int) -> bool:
    """The start barrier, agent side; False if the coordinator does not answer in time."""
    dealer.send_multipart([b"ready", str(pub_port).encode()])
    msg = _recv(dealer, job.start_timeout)
    if msg is None or msg[0] != b"peers":
        return False
    peers = json.loads(msg[1])
    for port in peers["ports"]:
        sub.connect(f"{_HOST}:{port}")
    deadline, seen = time.monotonic() + job.start_timeout, 0
    while seen < peers["subscribers"]:
        event = _recv(pub, deadline - time.monotonic())
        if event is None:
            return False
        seen += event[0][:1] == b"\x01"
    dealer.send_multipart([b"subscribed"])
    msg = _recv(dealer, job.start_timeout)
    return msg is not None and msg[0] == b"go"


def _clock(timeout: float) -> Any:
    """Step k closes ``(k + 1) timeout`` seconds after "go" at the latest: waits do not add up along the graph."""
    t0 = time.monotonic()
    return lambda k: t0 + (k + 1) * timeout


def _run_steps(job: AgentJob, agent: Agent, plant: Any, dealer: Any, pub: Any, sub: Any) -> None:
    faults = {f.step: f for f in job.faults}
    n, pending, stale = agent.P.A.shape[0], {}, 0
    agent.start(plant.measure())
    closes = _clock(job.timeout)
    for k in range(job.steps):
        theta = agent.broadcast()
        fault = faults.get(k)
        if fault is not None and fault.kind == "kill":
            time.sleep(_FLUSH)  # what it sent before step k has left; nothing of step k will
            os._exit(1)  # abrupt, as a crash: no socket is closed, no report sent
        if theta is not None and not (fault is not None and fault.kind == "drop"):
            if fault is not None and fault.kind == "late":  # sent ``delay`` seconds after its step closed
                time.sleep(max(0.0, closes(k) + fault.delay - time.monotonic()))
            pub.send_multipart([_TAG.pack(agent.i, k), theta.tobytes()])
        heard, late = _collect(agent, sub, k, pending, closes(k)) if agent.broadcasting else ({}, 0)
        stale += late
        x, xhat, before = _state(plant, n), agent.xhat, len(agent.missing)
        plant.apply(agent.control(heard))
        agent.advance(plant.measure())
        missing = agent.missing[-1][1] if len(agent.missing) > before else ()
        sent = np.full(n, np.nan) if theta is None else theta
        dealer.send_multipart([b"row", str(k).encode(), x.tobytes(), xhat.tobytes(), sent.tobytes(), json.dumps(missing).encode()])
    dealer.send_multipart([b"row", str(job.steps).encode(), _state(plant, n).tobytes(), agent.xhat.tobytes(),
                           b"", b"[]"])
    dealer.send_multipart([b"done", str(stale).encode()])


def _collect(agent: Agent, sub: Any, k: int, pending: dict, deadline: float) -> tuple[dict, int]:
    """The in-neighbours' broadcasts of step k, waiting until ``deadline`` (what is queued is read even after it)."""
    wanted = set(agent.in_neighbours)
    heard = {j: t for j, t in pending.pop(k, {}).items() if j in wanted}
    stale = 0
    while not wanted <= heard.keys():
        msg = _recv(sub, deadline - time.monotonic())
        if msg is None:
            break
        j, step = _TAG.unpack(msg[0])
        theta = np.frombuffer(msg[1], dtype=float).copy()
        if step == k:
            heard[j] = theta
        elif step > k:
            pending.setdefault(step, {})[j] = theta
        else:
            stale += 1
    return heard, stale


def _state(plant: Any, n: int) -> np.ndarray:
    state = getattr(plant, "state", None)
    return np.full(n, np.nan) if state is None else np.ascontiguousarray(state, dtype=float).reshape(n)


def run_zmq(agents: Sequence[Agent], plants: Sequence[Any], steps: int, faults: Sequence[Fault], timeout: float,
            start_timeout: float = START_TIMEOUT) -> list[Trace]:
    """Run the fleet with one spawned process per agent; every process has ended when this returns or raises."""
    import multiprocessing as mp

    import zmq

    N, n = len(agents), agents[0].P.A.shape[0]
    traces = [Trace.empty(steps, n) for _ in range(N)]
    ctx = zmq.Context()
    router = _socket(ctx, zmq.ROUTER)
    procs: list[Any] = []
    finished = False
    try:
        port = router.bind_to_random_port(_HOST)
        spawn = mp.get_context("spawn")
        for agent, plant in zip(agents, plants):
            job = AgentJob(agent, plant, steps, port, timeout, start_timeout, tuple(f for f in faults if f.agent == agent.i))
            proc = spawn.Process(target=agent_main, args=(job,), name=f"dpdesign-agent-{agent.i}", daemon=True)
            proc.start()
            procs.append(proc)
        _start(router, procs, agents, start_timeout)
        _gather_rows(router, procs, traces, steps, deadline=time.monotonic() + 30.0 + (steps + 1) * timeout * N)
        finished = True
    finally:
        _end(procs, graceful=finished)
        router.close(0)
        ctx.term()
    return traces


def _await_all(router: Any, procs: Sequence[Any], word: bytes, seconds: float) -> dict[int, list[bytes]]:
    """One ``word`` message from every agent, or a DpdesignError naming the ones that did not come."""
    got: dict[int, list[bytes]] = {}
    deadline = time.monotonic() + seconds
    while len(got) < len(procs):
        msg = _recv(router, min(0.2, max(0.0, deadline - time.monotonic())))
        if msg is not None:
            i = int(msg[0])
            if msg[1] == b"error":
                raise DpdesignError(f"agent {i} failed while joining:\n{msg[2].decode()}")
            if msg[1] == word:
                got[i] = msg[2:]
        gone = [i for i, p in enumerate(procs) if i not in got and not p.is_alive()]
        if gone or time.monotonic() > deadline:
            late = gone or [i for i in range(len(procs)) if i not in got]
            raise DpdesignError(f"the fleet did not start: agents {late} did not report {word.decode()!r} "
                                f"({'they exited' if gone else f'within {seconds:g} s'}).")
    return got


def _start(router: Any, procs: Sequence[Any], agents: Sequence[Agent], seconds: float) -> None:
    """The start barrier, coordinator side (see the module's docstring)."""
    ready = _await_all(router, procs, b"ready", seconds)
    ports = {i: int(parts[0]) for i, parts in ready.items()}
    subscribers = [sum(a.i in b.in_neighbours for b in agents) for a in agents]
    for a in agents:
        peers = {"ports": [ports[j] for j in a.in_neighbours], "subscribers": subscribers[a.i]}
        router.send_multipart([str(a.i).encode(), b"peers", json.dumps(peers).encode()])
    _await_all(router, procs, b"subscribed", seconds)
    for a in agents:
        router.send_multipart([str(a.i).encode(), b"go"])


def _gather_rows(router: Any, procs: Sequence[Any], traces: list[Trace], steps: int, deadline: float) -> None:
    """Every agent's rows until each has finished or died (or the run's deadline passed)."""
    open_ = set(range(len(procs)))
    while open_ and time.monotonic() < deadline:
        msg = _recv(router, 0.1)
        if msg is None:
            # no message pending: an agent whose process has exited will send nothing more
            open_ -= {i for i in open_ if not procs[i].is_alive()}
            continue
        i, word = int(msg[0]), msg[1]
        tr = traces[i]
        if word == b"row":
            k = int(msg[2])
            tr.x[k], tr.xhat[k] = np.frombuffer(msg[3]), np.frombuffer(msg[4])
            if k < steps:
                tr.theta[k] = np.frombuffer(msg[5])
            missing = tuple(json.loads(msg[6]))
            if missing:
                tr.missing.append((k, missing))
        elif word == b"done":
            tr.stale, tr.finished = int(msg[2]), True
            open_.discard(i)
            router.send_multipart([msg[0], b"bye"])
        elif word == b"error":
            raise DpdesignError(f"agent {i} failed:\n{msg[2].decode()}")


def _end(procs: Sequence[Any], graceful: bool) -> None:
    """Terminate, then kill, every agent process still running (after a grace period if the run finished)."""
    if graceful:  # each agent has its "bye" and is closing its sockets
        deadline = time.monotonic() + _BYE_TIMEOUT
        for proc in procs:
            proc.join(timeout=max(0.0, deadline - time.monotonic()))
    for proc in procs:
        if proc.is_alive():
            proc.terminate()
    for proc in procs:
        proc.join(timeout=5)
        if proc.is_alive():
            proc.kill()
            proc.join(timeout=5)
