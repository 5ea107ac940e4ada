"""Run a fleet of agents over a transport: :func:`run_fleet` and its record, :class:`FleetRun`.

The in-process transport lives here (every agent in one loop, each step delivering every
broadcast); the ZeroMQ transport, one operating-system process per agent on loopback, is
:mod:`dpdesign.runtime.zeromq`.  Both drive the same :class:`~dpdesign.runtime.agent.Agent`.

What the certificate covers.  The design's epsilon_i (Theorems 3 and 8) holds for the
protocol on the design's graph.  A run in which every link delivered every step is that
protocol; a run in which some link was down at step k0 (a dropped or late message, an agent
that died) agrees with it up to step k0 - 1, and since the mechanism is causal its broadcasts
before k0 are a prefix of a certified release, which is at most as revealing as the whole:
:attr:`FleetRun.certified_steps` is that k0, and nothing is claimed after it.

References
----------
Zong et al., eqs. (3), (4); Theorems 1, 2 (consensus), 3 and 8 (privacy).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from dpdesign.core.errors import DpdesignInputError, explain
from dpdesign.core.validation import as_rng, choice, integer, readonly, require_module
from dpdesign.design.result import check_design
from dpdesign.model.protocol import protocol_matrices
from dpdesign.runtime.agent import Agent
from dpdesign.runtime.noise import SecureNoise, SimulationNoise
from dpdesign.runtime.plant import LinearPlant
from dpdesign.runtime.trace import Fault, Trace

__all__ = ["FleetRun", "run_fleet", "run_inproc"]


@dataclass(frozen=True, eq=False)
class FleetRun:
    """Record of :func:`run_fleet`.

    Attributes
    ----------
    x : (steps + 1, N, n) plant states (in ``xbar = T x`` for the reduced observer); NaN
        where an agent had died or did not report.
    xhat : (steps + 1, N, n) the agents' estimates.
    theta : (steps, N, n) the broadcasts; NaN for steps not sent (a dropped message, a
        dead agent, or past the horizon).
    epsilon_i : (N,) the deployed epsilon: the design's epsilon_i plus the grid's charge
        for secure noise; infinite for simulation noise (a seeded, replayable stream).
    design_epsilon_i : (N,) the design's epsilon_i.
    charge_i : (N,) what the secure noise's grid added (0 for simulation noise).
    horizon : the step from which nobody broadcasts (``steps`` when the noise never stops).
    missing : one ``(k, i, (j, ...))`` per step k in which agent i heard nothing from j, ...
    certified_steps : the first step whose link pattern was not the design's graph
        (``steps`` when none): the broadcasts before it are covered by epsilon_i, later ones not.
    dead : the agents that ended before the run did.
    stale : messages that arrived after their step had been closed (discarded).
    transport, noise : as passed.
    """

    x: np.ndarray
    xhat: np.ndarray
    theta: np.ndarray
    epsilon_i: np.ndarray
    design_epsilon_i: np.ndarray
    charge_i: np.ndarray
    horizon: int
    missing: tuple[tuple[int, int, tuple[int, ...]], ...]
    certified_steps: int
    dead: tuple[int, ...]
    stale: int
    transport: str
    noise: str

    @property
    def consensus(self) -> np.ndarray:
        """(steps + 1,) ``sum_i ||x_i - mean_j x_j||^2`` over the agents that reported that step."""
        out = np.empty(self.x.shape[0])
        for k, xk in enumerate(self.x):
            alive = np.all(np.isfinite(xk), axis=1)
            dev = xk[alive] - xk[alive].mean(axis=0) if np.any(alive) else np.zeros((0, xk.shape[1]))
            out[k] = float(np.sum(dev**2))
        return out

    @property
    def epsilon(self) -> float:
        """``max_i epsilon_i``."""
        return float(np.max(self.epsilon_i))


def run_inproc(agents: Sequence[Agent], plants: Sequence[Any], steps: int, faults: Sequence[Fault]) -> list[Trace]:
    """Drive the agents in one loop: every broadcast reaches every out-neighbour in its step.

    A "drop" or "late" fault loses that broadcast (in a synchronous loop a late message is a
    dropped one); a "kill" stops the agent and its plant from that step on.
    """
    n = agents[0].P.A.shape[0]
    traces = [Trace.empty(steps, n) for _ in agents]
    dropped = {(f.agent, f.step) for f in faults if f.kind in ("drop", "late")}
    killed = {f.agent: f.step for f in faults if f.kind == "kill"}
    for agent, plant in zip(agents, plants):
        agent.start(plant.measure())
    for k in range(steps + 1):
        alive = [a.i not in killed or k < killed[a.i] for a in agents]
        for a, plant, tr, up in zip(agents, plants, traces, alive):
            if up:
                tr.x[k], tr.xhat[k] = _state(plant, n), a.xhat
        if k == steps:
            break
        sent = {}
        for a, tr, up in zip(agents, traces, alive):
            theta = a.broadcast() if up else None
            if theta is not None:
                tr.theta[k] = theta
                if (a.i, k) not in dropped:
                    sent[a.i] = theta
        for a, plant, up in zip(agents, plants, alive):
            if up:
                plant.apply(a.control({j: sent[j] for j in a.in_neighbours if j in sent}))
                a.advance(plant.measure())
    for a, tr, up in zip(agents, traces, alive):
        tr.missing, tr.finished = list(a.missing), up
    return traces


def _state(plant: Any, n: int) -> np.ndarray:
    state = getattr(plant, "state", None)
    return np.full(n, np.nan) if state is None else np.asarray(state, float).reshape(n)


def run_fleet(design: Any, steps: int, *, transport: str = "inproc", noise: str = "simulation", rng: Any = None,
              x0: Any = None, plants: Sequence[Any] | None = None, timeout: float = 10.0,
              faults: Sequence[Fault] = (), fraction: float = 1e-3, bound: float = 2.0**20) -> FleetRun:
    """Run the protocol of ``design`` for ``steps`` steps, one :class:`~dpdesign.runtime.agent.Agent` per agent.

    Parameters
    ----------
    design : Design
        A design on one fixed graph.
    steps : int
        Number of steps (>= 1).
    transport : {"inproc", "zmq"}
        "inproc": all agents in this process.  "zmq": one operating-system process per agent,
        broadcasts over ZeroMQ on 127.0.0.1 (:mod:`dpdesign.runtime.zeromq`).
    noise : {"simulation", "secure"}
        "simulation": the variates ``simulate(design, trials=1, rng=rng)`` draws, so the run
        reproduces it to rounding (replayable: ``epsilon_i`` is infinite).  "secure":
        OpenDP's Laplace sampler from operating-system entropy on a grid that adds at most
        ``fraction`` to each epsilon_i (:class:`~dpdesign.runtime.noise.SecureNoise`).
    rng : None, int, SeedSequence or Generator
        Draws ``x0`` (when not given) and, for simulation noise, the noise's entropy, in the
        order :func:`dpdesign.simulate` draws them.
    x0 : (N, n) array, optional
        Initial plant states (``xbar`` coordinates for reduced designs); default N(0, I).
        Ignored with ``plants``.
    plants : sequence of N plants, optional
        Objects with ``measure() -> y``, ``apply(u)`` and a ``state`` attribute (recorded when
        present); picklable for "zmq".  Default: :class:`~dpdesign.runtime.plant.LinearPlant`.
    timeout : float
        Seconds per step of the time-triggered schedule ("zmq"): step k closes ``(k + 1)
        timeout`` seconds after the start at the latest, and a link that delivered nothing
        by then is down for that step.
    faults : sequence of Fault
        Faults to stage (rehearsing the fault policy).
    fraction, bound : float
        Secure noise only: the most the grid may add to epsilon_i (relative), and the public
        bound the estimates are clipped to.

    Returns
    -------
    FleetRun

    Examples
    --------
    >>> import dpdesign as dp
    >>> from dpdesign.examples import example1
    >>> ex = example1()
    >>> d = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha)
    >>> run = dp.run_fleet(d, 20, rng=0)
    >>> sim = dp.simulate(d, steps=20, trials=1, rng=0)
    >>> bool(abs(run.x - sim.x[:, :, 0]).max() < 1e-9)
    True
    """
    check_design(design)
    steps = integer("steps", steps, minimum=1)
    transport = choice("transport", transport, ("inproc", "zmq"))
    noise = choice("noise", noise, ("simulation", "secure"))
    if transport == "zmq":
        require_module("zmq", "fleet", "transport", "'zmq'")
    if not (isinstance(timeout, (int, float)) and 0 < timeout < float("inf")):
        raise DpdesignInputError(explain("timeout", "a finite number of seconds > 0", repr(timeout), "Pass e.g. timeout=5."))
    faults = tuple(faults)
    for f in faults:
        if not isinstance(f, Fault):
            raise DpdesignInputError(explain("faults", "Fault objects", type(f).__name__, "Pass e.g. faults=[Fault('drop', 0, 3)]."))
    P = protocol_matrices(design)
    N, n = design.network.N, P.A.shape[0]
    for f in faults:
        if f.agent >= N or f.step >= steps:
            raise DpdesignInputError(explain("faults", f"faults of agents 0..{N - 1} at steps 0..{steps - 1}", repr(f),
                                             "Stage faults inside the run."))
    gen = as_rng(rng)
    # the order simulate draws in: the initial states, then the noise's entropy
    start = gen.standard_normal((N, n)) if x0 is None else _initial(x0, N, n)
    entropy = int(gen.integers(2**63))
    source = SimulationNoise(entropy) if noise == "simulation" else SecureNoise(steps, fraction, bound)
    agents = [Agent(design, i, noise=source) for i in range(N)]
    if plants is None:
        plants = [LinearPlant(P, start[i]) for i in range(N)]
    elif len(plants) != N:
        raise DpdesignInputError(explain("plants", f"one plant per agent ({N})", f"{len(plants)} plants", f"Pass {N} plants."))
    if transport == "inproc":
        traces = run_inproc(agents, list(plants), steps, faults)
    else:
        from dpdesign.runtime.zeromq import run_zmq

        traces = run_zmq(agents, list(plants), steps, faults, timeout)
    return _assemble(design, agents, traces, steps, transport, noise)


def _initial(x0: Any, N: int, n: int) -> np.ndarray:
    arr = np.asarray(x0, dtype=float)
    if arr.shape != (N, n) or not np.all(np.isfinite(arr)):
        raise DpdesignInputError(explain("x0", f"a finite ({N}, {n}) array", f"shape {arr.shape}", f"Pass one initial state per agent, ({N}, {n})."))
    return arr


def _assemble(design: Any, agents: Sequence[Agent], traces: Sequence[Trace], steps: int, transport: str, noise: str) -> FleetRun:
    horizon = min((a.horizon for a in agents if a.horizon is not None), default=steps)
    missing = tuple(sorted((k, i, js) for i, tr in enumerate(traces) for k, js in tr.missing))
    dead = tuple(i for i, tr in enumerate(traces) if not tr.finished)
    first = [k for k, _, _ in missing]
    for i in dead:  # a dead agent's own link pattern ends at the first step it did not finish
        done = np.flatnonzero(np.all(np.isfinite(traces[i].xhat), axis=1))
        first.append(int(done[-1]) + 1 if done.size else 0)
    certified = min(first + [min(horizon, steps)])
    design_eps = np.asarray(design.epsilon_i, float)
    eps = np.array([a.epsilon_i for a in agents])
    stack = lambda name: readonly(np.stack([getattr(tr, name) for tr in traces], axis=1))
    return FleetRun(stack("x"), stack("xhat"), stack("theta"), readonly(eps), readonly(design_eps.copy()),
                    readonly(np.where(np.isfinite(eps), eps - design_eps, 0.0)), int(min(horizon, steps)), missing,
                    int(certified), dead, int(sum(tr.stale for tr in traces)), transport, noise)
