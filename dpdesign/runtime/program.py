"""The ``dpdesign agent`` program: read the design, PEERS and the key, build the agent and its plant, run the node.

Everything the command line passes is checked here, at the door, before a socket is opened:
the design record (a :class:`~dpdesign.runtime.spec.FleetSpec` record, or a design record of
``Design.to_dict()``, which is re-certified), the agent id, PEERS, the secret key (which must
match the agent's public key in PEERS), the initial state or the plant, the steps (with the
memory the trace takes) and the staged faults.  An uncertified design is refused with its
failing conditions unless ``allow_uncertified``, and then every line the program prints says
NOT CERTIFIED.  SIGTERM (a service manager's stop) closes the node's sockets and exits with
status 2.
"""

from __future__ import annotations

import json
import pickle
import signal
import threading
from dataclasses import dataclass
from typing import Any

import numpy as np

from dpdesign.core.errors import DpdesignInputError, explain
from dpdesign.core.validation import describe, integer
from dpdesign.runtime.spec import SPEC_KIND, FleetSpec, check_certified
from dpdesign.runtime.trace import Fault

__all__ = ["AgentOptions", "agent_program", "load_spec"]

#: Bytes of trace a single agent program may keep (x, xhat, theta: 3 (steps + 1) n floats).
AGENT_MAX_MEMORY = 2**30


@dataclass(frozen=True)
class AgentOptions:
    """The ``dpdesign agent`` command line, as parsed."""

    design: str
    id: int
    peers: str
    steps: int
    noise: str = "secure"
    entropy: int | None = None
    x0: str | None = None
    plant: str | None = None
    key: str | None = None
    plaintext: bool = False
    timeout: float = 1.0
    start_timeout: float = 60.0
    report: str | None = None
    parent: int | None = None
    faults: str | None = None
    fraction: float = 1e-3
    bound: float = 2.0**20
    output: str | None = None
    allow_uncertified: bool = False
    quiet: bool = False


def load_spec(path: str, name: str = "--design") -> FleetSpec:
    """A fleet record, or a design record (rebuilt and re-certified by :func:`dpdesign.load_design`), from a JSON file."""
    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
    except (OSError, ValueError) as exc:
        raise DpdesignInputError(explain(name, "a readable JSON file of design.to_dict() (or a fleet record)", repr(path),
                                         f"Save one with json.dump(design.to_dict(), f) ({type(exc).__name__}).")) from None
    if isinstance(data, dict) and data.get("kind") == SPEC_KIND:
        return FleetSpec.from_dict(data, name)
    from dpdesign.design.record import load_design

    return FleetSpec.from_design(load_design(data))


def _faults(text: str | None, i: int, steps: int) -> tuple[Fault, ...]:
    if text is None:
        return ()
    try:
        items = json.loads(text)
        faults = tuple(Fault(str(kind), i, int(step), float(delay)) for kind, step, delay in items)
    except (ValueError, TypeError) as exc:
        raise DpdesignInputError(explain("--faults", "JSON [[kind, step, delay], ...]", describe(text), f"({exc})")) from None
    if any(f.step >= steps for f in faults):
        raise DpdesignInputError(explain("--faults", f"steps in 0..{steps - 1}", describe(text), "Stage faults inside the run."))
    return faults


def _plant(opts: AgentOptions, spec: FleetSpec) -> Any:
    from dpdesign.runtime.plant import LinearPlant

    if (opts.x0 is None) == (opts.plant is None):
        raise DpdesignInputError(explain("--x0, --plant", "exactly one of them", "both" if opts.x0 else "neither",
                                         "Pass --x0 '[...]' (a linear plant from that state) or --plant FILE.pkl."))
    if opts.plant is not None:
        try:
            with open(opts.plant, "rb") as fh:
                return pickle.load(fh)
        except (OSError, pickle.UnpicklingError, AttributeError, ImportError, EOFError) as exc:
            raise DpdesignInputError(explain("--plant", "a pickled plant whose class the agent can import", repr(opts.plant),
                                             f"Define the plant's class in an importable module ({type(exc).__name__}: {exc}).")) from None
    try:
        x0 = np.asarray(json.loads(opts.x0))
    except ValueError:
        x0 = np.asarray(None)
    if x0.dtype.kind not in "iuf" or x0.shape != (spec.n,) or not np.all(np.isfinite(x0)):
        raise DpdesignInputError(explain("--x0", f"a JSON list of {spec.n} finite real numbers", describe(opts.x0),
                                         f"Pass e.g. --x0 '{json.dumps([0.0] * spec.n)}'."))
    return LinearPlant(spec.P, x0.astype(float))


def agent_program(opts: AgentOptions) -> int:
    """Run one agent as ``dpdesign agent`` does; returns the exit status."""
    from dpdesign.core.validation import require_module
    from dpdesign.runtime.agent import Agent
    from dpdesign.runtime.noise import SecureNoise, SimulationNoise
    from dpdesign.runtime.peers import curve_default, load_peers, load_secret_key

    require_module("zmq", "fleet", "dpdesign agent", "the ZeroMQ transport")
    spec = load_spec(opts.design)
    banner = check_certified(spec.failing, opts.allow_uncertified, "--allow-uncertified")
    i = integer("--id", opts.id, minimum=0, maximum=spec.N - 1, fix=f"Pass an agent id in 0..{spec.N - 1}.")
    steps = integer("--steps", opts.steps, minimum=1)
    needed = 3 * (steps + 1) * spec.n * 8
    if needed > AGENT_MAX_MEMORY:
        raise DpdesignInputError(explain("--steps", f"a trace within the memory limit of {AGENT_MAX_MEMORY / 2**30:g} GiB",
                                         f"{steps} steps need {needed / 2**30:.3g} GiB", "Run fewer steps per program run."))
    peers = load_peers(opts.peers, spec.N)
    keyed = peers[i].public_key is not None
    if keyed and opts.plaintext:
        raise DpdesignInputError(explain("--plaintext", "no public keys in PEERS", "PEERS with keys",
                                         "Drop --plaintext (PEERS lists keys), or use PEERS without keys."))
    if not keyed and not opts.plaintext and curve_default({j: p.endpoint for j, p in peers.items()}):
        raise DpdesignInputError(explain("--peers", "public keys for endpoints off loopback (members only)", "no keys",
                                         "Write keys with dpdesign.runtime.peers.make_keys, or pass --plaintext on a trusted network."))
    keys = load_secret_key(opts.key, peers[i]) if keyed else None
    if opts.noise == "simulation":
        if opts.entropy is None:
            raise DpdesignInputError(explain("--entropy", "an integer with --noise simulation", "none", "Pass --entropy 12345."))
        noise: Any = SimulationNoise(int(opts.entropy))
    else:
        noise = SecureNoise(steps, opts.fraction, opts.bound)
    agent = Agent(spec, i, noise=noise)
    plant = _plant(opts, spec)
    faults = _faults(opts.faults, i, steps)
    import zmq  # noqa: F401  (imported before the stop handler: a signal during an import would be wrapped by it)

    from dpdesign.runtime.node import NodeStopped, run_node

    def stop(signum: int, frame: Any) -> None:  # a service manager's stop: close the sockets, then exit
        raise NodeStopped(f"agent {i}: stopped by signal {signum}")

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, stop)
    tag = f" [{banner}]" if banner else ""
    if not opts.quiet:
        print(f"dpdesign agent {i}: {spec.N} agents, {steps} steps, noise {opts.noise} ({spec.describe_mechanism()}), "
              f"{'CURVE members only' if keys else 'plaintext'}, binding {peers[i].endpoint}{tag}", flush=True)
    result = run_node(agent, plant, peers, steps=steps, timeout=opts.timeout, start_timeout=opts.start_timeout, keys=keys,
                      report=opts.report, faults=faults, parent=opts.parent, allow_uncertified=opts.allow_uncertified)
    if opts.output is not None:
        tr = result.trace
        np.savez(opts.output, x=tr.x, xhat=tr.xhat, theta=tr.theta, epsilon_i=agent.epsilon_i, certified=not banner,
                 missing=json.dumps(tr.missing), rejected=json.dumps(result.rejected), refused=result.refused)
    if not opts.quiet:
        eps = "inf (simulation noise)" if not agent.certified_noise else f"{agent.epsilon_i:.6g} ({spec.describe_mechanism()})"
        print(f"dpdesign agent {i}: done; deployed epsilon_i {eps}; links down in {len(result.trace.missing)} steps; "
              f"messages refused {len(result.rejected)}; connections refused {result.refused}{tag}", flush=True)
    return 0

