"""The deployable agent, the fleet over its transports, the fault policy and the secure noise.

References are independent of the runtime: :func:`dpdesign.simulate` (its own time loop over
all agents at once), the closed-form Laplace distribution, and OpenDP's own privacy map.
"""

import importlib.util
import sys

import networkx as nx
import numpy as np
import pytest

import dpdesign as dp

from .strategies import chain
from dpdesign.core.errors import DpdesignInputError
from dpdesign.model.protocol import protocol_matrices
from dpdesign.runtime import Agent, Fault, SimulationNoise


@pytest.fixture(scope="module")
def full5():
    """A full-order design on a directed 5-cycle with a chord (unstable A, two states)."""
    A = np.array([[1.05, 0.1], [0.0, 0.9]])
    B = np.eye(2)
    C = np.array([[1.0, 0.0]])
    G = nx.DiGraph([(0, 1), (1, 2), (2, 3), (3, 4), (4, 0), (0, 2)])
    return dp.design_gains(A, B, C, G, 5.0, c=1.0, m=1.0, alpha=0.5)


@pytest.fixture(scope="module")
def reduced5():
    A, B, C = chain(3)
    return dp.design_gains(A, B, C, nx.cycle_graph(5), 5.0, observer="reduced", c=1.0, m=1.0, alpha=0.5)


def same_to_rounding(got: np.ndarray, want: np.ndarray, rtol: float = 1e-9) -> bool:
    """Equal up to rtol relative to the array's magnitude (entries near zero are rounding-level)."""
    return bool(np.max(np.abs(got - want)) <= rtol * max(1.0, float(np.max(np.abs(want)))))


def assert_simulated(run, sim) -> None:
    for name in ("x", "xhat", "theta"):
        assert same_to_rounding(getattr(run, name), getattr(sim, name)[:, :, 0]), name


# -- the agent and the in-process fleet ---------------------------------------------------------


@pytest.mark.parametrize("which", ["full5", "reduced5"])
def test_inproc_fleet_reproduces_simulate(which, request):
    design = request.getfixturevalue(which)
    for rng in (0, 7):
        run = dp.run_fleet(design, 40, rng=rng)
        assert_simulated(run, dp.simulate(design, steps=40, trials=1, rng=rng, record="all"))
        assert run.certified_steps == 40 and run.missing == () and run.dead == ()


def test_given_x0_reproduces_simulate(full5):
    x0 = np.arange(10.0).reshape(5, 2) - 4
    run = dp.run_fleet(full5, 25, rng=np.random.default_rng(3), x0=x0)
    assert_simulated(run, dp.simulate(full5, steps=25, trials=1, rng=np.random.default_rng(3), x0=x0))
    assert np.array_equal(run.x[0], x0)


def test_simulation_noise_claims_no_deployed_privacy(full5):
    run = dp.run_fleet(full5, 5, rng=0)
    assert np.all(np.isinf(run.epsilon_i)) and np.allclose(run.design_epsilon_i, full5.epsilon_i)


def test_agent_alone_runs_the_observer_error_recursion(reduced5):
    """One agent fed its plant's outputs: the reduced observer's error obeys e(k+1) = F e(k) whatever it hears."""
    P = protocol_matrices(reduced5)
    agent = Agent(reduced5, 2, noise=SimulationNoise(5))
    x = np.array([1.0, -2.0, 0.5])
    agent.start(P.C @ x)
    e = x[: P.p] - agent.xhat[: P.p]
    rng = np.random.default_rng(0)
    for _ in range(15):
        agent.broadcast()
        u = agent.control({j: rng.normal(size=3) for j in agent.in_neighbours})
        x = P.A @ x + P.B @ u
        agent.advance(P.C @ x)
        e = P.F @ e
        assert np.allclose(x[: P.p] - agent.xhat[: P.p], e, atol=1e-12)
    assert agent.missing == []


def test_agent_with_a_link_down_couples_over_the_links_it_heard(full5):
    agent = Agent(full5, 2, noise=SimulationNoise(1))
    assert agent.in_neighbours == (0, 1)
    agent.start([0.3])
    xhat = agent.xhat
    theta1 = np.array([1.0, 2.0])
    u = agent.control({1: theta1})
    w = dict(zip(agent.in_neighbours, agent.weights))
    assert np.allclose(u, full5.K @ (w[1] * (theta1 - xhat)))
    assert agent.missing == [(0, (0,))]


def test_agent_refuses_a_step_out_of_order(full5):
    agent = Agent(full5, 0, noise=SimulationNoise(1))
    with pytest.raises(DpdesignInputError):
        agent.broadcast()
    agent.start([0.0])
    with pytest.raises(DpdesignInputError):
        agent.advance([0.0])
    with pytest.raises(DpdesignInputError):
        Agent(full5, 5, noise=SimulationNoise(1))


def test_faults_outside_the_run_are_refused(full5):
    with pytest.raises(DpdesignInputError):
        dp.run_fleet(full5, 5, faults=[Fault("drop", 5, 1)])
    with pytest.raises(DpdesignInputError):
        dp.run_fleet(full5, 5, faults=[Fault("kill", 0, 5)])
    with pytest.raises(DpdesignInputError):
        Fault("crash", 0, 1)


def test_inproc_dropped_message_is_reported_and_bounds_the_certificate(full5):
    run = dp.run_fleet(full5, 10, rng=0, faults=[Fault("drop", 0, 4)])
    # agent 0 broadcasts to 1 and 2; they miss it at step 4 only
    assert run.missing == ((4, 1, (0,)), (4, 2, (0,)))
    assert run.certified_steps == 4
    sim = dp.simulate(full5, steps=10, trials=1, rng=0)
    assert same_to_rounding(run.x[:5], sim.x[:5, :, 0]) and not same_to_rounding(run.x, sim.x[:, :, 0])


# -- the ZeroMQ transport: one process per agent on loopback ------------------------------------

needs_zmq = pytest.mark.skipif(importlib.util.find_spec("zmq") is None or importlib.util.find_spec("psutil") is None,
                               reason="the fleet extra (pyzmq) and psutil are not installed")

# Every ZeroMQ run ends by itself (its start, steps and shutdown have deadlines); this bounds it.
ZMQ_RUN_SECONDS = 180.0


def agent_processes() -> set[int]:
    """The pids of this process's children that are not multiprocessing's resource tracker."""
    import psutil

    out = set()
    for child in psutil.Process().children(recursive=True):
        try:
            if "resource_tracker" not in " ".join(child.cmdline()):
                out.add(child.pid)
        except (psutil.NoSuchProcess, psutil.AccessDenied):
            pass
    return out


def zmq_run(design, steps, **kwargs):
    """run_fleet over ZeroMQ, checking it ends in time and leaves no agent process behind."""
    import time

    before = agent_processes()
    t0 = time.monotonic()
    run = dp.run_fleet(design, steps, transport="zmq", **kwargs)
    assert time.monotonic() - t0 < ZMQ_RUN_SECONDS
    assert agent_processes() - before == set(), "an agent process outlived the run"
    return run


@needs_zmq
@pytest.mark.parametrize("which", ["full5", pytest.param("reduced5", marks=pytest.mark.slow)])
def test_zmq_fleet_one_process_per_agent_reproduces_simulate(which, request):
    design = request.getfixturevalue(which)
    run = zmq_run(design, 30, rng=4)
    assert_simulated(run, dp.simulate(design, steps=30, trials=1, rng=4, record="all"))
    assert run.missing == () and run.dead == () and run.certified_steps == 30 and run.transport == "zmq"


@pytest.mark.slow  # a ZeroMQ fleet of spawned processes: 15-20 s on two cores
@needs_zmq
def test_zmq_dropped_message(full5):
    """Agent 0's broadcast of step 3 never leaves: its out-neighbours 1 and 2 couple without it at step 3 only.

    The others go on; the run matches the certified protocol up to step 2, so the certificate
    covers the broadcasts of steps 0..2 and nothing after.
    """
    run = zmq_run(full5, 8, rng=0, timeout=1.0, faults=[Fault("drop", 0, 3)])
    assert run.missing == ((3, 1, (0,)), (3, 2, (0,)))
    assert run.certified_steps == 3 and run.dead == ()
    sim = dp.simulate(full5, steps=8, trials=1, rng=0)
    assert same_to_rounding(run.theta[:4], sim.theta[:4, :, 0])  # step 3's broadcasts left before anyone coupled
    assert not same_to_rounding(run.x[5:], sim.x[5:, :, 0])
    # the same fault in process gives the same run: the fault policy does not depend on the transport
    inproc = dp.run_fleet(full5, 8, rng=0, faults=[Fault("drop", 0, 3)])
    assert same_to_rounding(run.x, inproc.x) and inproc.missing == run.missing


@pytest.mark.slow  # a ZeroMQ fleet of spawned processes: 15-20 s on two cores
@needs_zmq
def test_zmq_late_agent(full5):
    """Agent 0 sends its step-3 broadcast after step 3 closed: 1 and 2 couple without it, then discard it as stale.

    It is in time again from step 4 on (it is late by less than a step), so only step 3 lost links.
    """
    run = zmq_run(full5, 8, rng=0, timeout=1.5, faults=[Fault("late", 0, 3, delay=0.3)])
    assert run.missing == ((3, 1, (0,)), (3, 2, (0,)))
    assert run.stale >= 1 and run.certified_steps == 3 and run.dead == ()
    inproc = dp.run_fleet(full5, 8, rng=0, faults=[Fault("late", 0, 3)])
    assert same_to_rounding(run.x, inproc.x)


@pytest.mark.slow  # a ZeroMQ fleet of spawned processes: 15-20 s on two cores
@needs_zmq
def test_zmq_killed_agent(full5):
    """Agent 1 crashes at step 3: its only out-neighbour, 2, couples without it from then on; the rest run to the end.

    Its rows stop at step 2; the certificate covers the broadcasts of steps 0..2.
    """
    run = zmq_run(full5, 8, rng=0, timeout=1.0, faults=[Fault("kill", 1, 3)])
    assert run.dead == (1,)
    assert run.missing == tuple((k, 2, (1,)) for k in range(3, 8))
    assert run.certified_steps == 3
    assert np.all(np.isfinite(run.x[:3, 1])) and np.all(np.isnan(run.x[3:, 1]))
    others = [0, 2, 3, 4]
    assert np.all(np.isfinite(run.x[:, others]))
    sim = dp.simulate(full5, steps=8, trials=1, rng=0)
    assert same_to_rounding(run.x[:4, others], sim.x[:4, others, 0])


# -- secure noise -------------------------------------------------------------------------------

needs_opendp = pytest.mark.skipif(importlib.util.find_spec("opendp") is None, reason="the fleet extra (opendp) is not installed")


@needs_opendp
def test_two_secure_runs_broadcast_different_values(full5):
    a = dp.run_fleet(full5, 10, noise="secure", rng=0)
    b = dp.run_fleet(full5, 10, noise="secure", rng=0)  # same x0; the noise has no seed to share
    assert np.array_equal(a.x[0], b.x[0])
    start = full5.noise_start  # the default schedule broadcasts the full-order observer's xhat(0) = 0 as it is
    assert start == 1 and np.all(a.theta[:start] == 0) and np.all(b.theta[:start] == 0)
    assert np.all(a.theta[start:] != b.theta[start:])


@needs_opendp
def test_secure_noise_over_its_scale_is_standard_laplace(full5):
    """KS against Laplace(0, 1) of (theta - xhat) / b_i(k) over the early steps, pooled over agents and runs."""
    from scipy import stats

    early, samples = 12, []
    start = full5.noise_start  # the noise starts at the first broadcast a neighbouring pair can move (k = 1, full order)
    k = np.arange(start, early)
    b = np.asarray(full5.c)[None, :] * np.asarray(full5.g)[None, :] ** k[:, None]
    for _ in range(4):
        run = dp.run_fleet(full5, 30, noise="secure", rng=1)
        assert np.all(run.theta[:start] == run.xhat[:start])
        samples.append(((run.theta[start:early] - run.xhat[start:early]) / b[:, :, None]).ravel())
    pooled = np.concatenate(samples)
    assert pooled.size == 4 * (early - start) * 5 * 2
    assert stats.kstest(pooled, "laplace").pvalue > 1e-3
    # the simulation noise passes the same test (a check of the test itself)
    run = dp.run_fleet(full5, 30, rng=1)
    assert stats.kstest(((run.theta[start:early] - run.xhat[start:early]) / b[:, :, None]).ravel(), "laplace").pvalue > 1e-3


@needs_opendp
def test_secure_epsilon_is_the_designs_plus_at_most_the_stated_fraction(full5):
    run = dp.run_fleet(full5, 60, noise="secure", rng=0)
    eps = np.asarray(full5.epsilon_i)
    assert np.all(np.isfinite(run.epsilon_i))
    assert np.all(run.epsilon_i >= eps) and np.all(run.epsilon_i <= 1.001 * eps) and np.all(run.epsilon_i <= 1.01 * eps)
    assert np.all(run.charge_i > 0)


@needs_opendp
def test_secure_charge_is_what_opendps_privacy_map_charges(full5):
    """OpenDP's own map of each step's mechanism, minus the exact Laplace loss 1 / b, summed: the run's charge."""
    import opendp.prelude as odp

    from dpdesign.runtime.noise import Schedule, shared_grids

    odp.enable_features("contrib")
    steps, n = 60, 2
    run = dp.run_fleet(full5, steps, noise="secure", rng=0)
    sched = Schedule(0, 5, n, np.asarray(full5.c, float), np.asarray(full5.g, float), np.asarray(full5.epsilon_i, float),
                     full5.noise_start)
    exponents, horizon = shared_grids(sched, steps, 1e-3, 2.0**20)
    assert horizon == run.horizon
    space = odp.vector_domain(odp.atom_domain(T=float, nan=False), size=n), odp.l1_distance(T=float)
    for i in range(5):
        total = 0.0
        for k in range(full5.noise_start, horizon):  # the noiseless first broadcast runs no mechanism and is charged nothing
            b = float(full5.c[i] * full5.g[i] ** k)
            m = odp.m.make_laplace(*space, scale=b, k=int(exponents[k, i]))
            total += m.map(1.0) - 1.0 / b
        assert run.charge_i[i] == pytest.approx(total, rel=1e-6)


@needs_opendp
def test_secure_broadcasts_end_at_the_horizon_and_the_plants_then_run_open_loop(full5):
    steps = 120
    run = dp.run_fleet(full5, steps, noise="secure", rng=0)
    H = run.horizon
    assert 0 < H < steps and run.certified_steps == H and run.missing == ()
    assert np.all(np.isfinite(run.theta[:H])) and np.all(np.isnan(run.theta[H:]))
    A = np.asarray(full5.system.A)
    assert np.allclose(run.x[H + 1:], run.x[H:-1] @ A.T, rtol=1e-12, atol=0)
    assert run.consensus[H] < 1e-3 * run.consensus[0]
    # the grid of the last broadcast step is still resolved by floats near 2 * bound
    from dpdesign.runtime.noise import Schedule, shared_grids

    sched = Schedule(0, 5, 2, np.asarray(full5.c, float), np.asarray(full5.g, float), np.asarray(full5.epsilon_i, float))
    exponents, _ = shared_grids(sched, steps, 1e-3, 2.0**20)
    spacing = np.spacing(2.0 * 2.0**20)
    assert np.all(2.0 ** exponents[H - 1].astype(float) >= spacing) and np.any(2.0 ** exponents[H].astype(float) < spacing)


@pytest.mark.slow  # a ZeroMQ fleet of spawned processes: 15-20 s on two cores
@needs_opendp
@needs_zmq
def test_secure_noise_over_zmq(full5):
    run = zmq_run(full5, 10, noise="secure", rng=0)
    inproc = dp.run_fleet(full5, 10, noise="secure", rng=0)
    assert np.array_equal(run.epsilon_i, inproc.epsilon_i) and np.all(np.isfinite(run.theta))
    assert not np.array_equal(run.theta, inproc.theta)


# -- the command line ---------------------------------------------------------------------------


@needs_opendp
def test_cli_fleet_prints_consensus_and_deployed_epsilon_and_writes_the_run(tmp_path, capsys):
    from dpdesign.cli import main

    out = tmp_path / "run.npz"
    assert main(["fleet", "--steps", "12", "--noise", "secure", "--seed", "2", "--output", str(out)]) == 0
    text = capsys.readouterr().out
    assert "consensus error" in text and "deployed epsilon = " in text
    with np.load(out) as data:
        assert data["x"].shape == (13, 10, 2) and data["theta"].shape == (12, 10, 2)
        eps, design_eps = data["epsilon_i"], data["design_epsilon_i"]
        assert np.all(eps >= design_eps) and np.all(eps <= 1.001 * design_eps)
        assert f"{float(eps.max()):.6g}" in text


def test_cli_fleet_with_simulation_noise_says_it_is_not_deployable(tmp_path, capsys):
    from dpdesign.cli import main

    assert main(["fleet", "--steps", "5", "--output", str(tmp_path / "run.npz")]) == 0
    assert "deployed epsilon = inf" in capsys.readouterr().out


def test_cli_fleet_refuses_an_unwritable_output(capsys):
    from dpdesign.cli import main

    assert main(["fleet", "--steps", "5", "--output", "/nonexistent-folder/run.npz"]) == 2
    assert "--output" in capsys.readouterr().err



@pytest.mark.parametrize("argv, module", [(["--noise", "secure"], "opendp"), (["--transport", "zmq"], "zmq")])
def test_cli_fleet_without_the_fleet_extra_says_what_to_install(argv, module, monkeypatch, capsys):
    """No traceback when pyzmq or OpenDP is missing: the one-line error names the extra (a missing module is hidden here)."""
    from dpdesign.cli import main

    monkeypatch.setitem(sys.modules, module, None)  # import and find_spec both see it as not installed
    assert main(["fleet", "--steps", "5", *argv]) == 2
    err = capsys.readouterr().err
    assert f"{module} installed (it comes with the 'fleet' extra)" in err
    assert 'python -m pip install "dpdesign[fleet]"' in err and "Traceback" not in err

# -- every process ends, also on an error or Ctrl-C ---------------------------------------------


class FailingPlant:
    """A linear plant whose actuator fails at step 2 (module level, so a spawned agent can unpickle it)."""

    def __init__(self, P, x0):
        from dpdesign.runtime.plant import LinearPlant

        self._plant, self._k = LinearPlant(P, x0), 0
        self.state = self._plant.state

    def measure(self):
        return self._plant.measure()

    def apply(self, u):
        self._k += 1
        if self._k == 2:
            raise RuntimeError("actuator failed")
        self._plant.apply(u)
        self.state = self._plant.state


@pytest.mark.slow  # a ZeroMQ fleet of spawned processes: 15-20 s on two cores
@needs_zmq
def test_zmq_agent_failure_is_the_runs_error_and_ends_every_process(full5):
    P = protocol_matrices(full5)
    plants = [FailingPlant(P, np.ones(2)) for _ in range(5)]
    before = agent_processes()
    with pytest.raises(dp.DpdesignError, match="actuator failed"):
        dp.run_fleet(full5, 6, transport="zmq", plants=plants, timeout=1.0)
    assert agent_processes() - before == set()


@pytest.mark.slow  # a ZeroMQ fleet of spawned processes: 15-20 s on two cores
@needs_zmq
def test_zmq_interrupt_ends_every_process(full5, monkeypatch):
    from dpdesign.runtime import zeromq

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(zeromq, "_gather_rows", interrupted)
    before = agent_processes()
    with pytest.raises(KeyboardInterrupt):
        dp.run_fleet(full5, 6, transport="zmq", rng=0)
    assert agent_processes() - before == set()
