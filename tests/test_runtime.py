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
from dpdesign.privacy.mechanism import Gaussian, Laplace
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
    sched = Schedule(i=0, N=5, n=n, c=np.asarray(full5.c, float), g=np.asarray(full5.g, float),
                     loss_i=np.asarray(full5.epsilon_i, float), mechanism=Laplace(), start=full5.noise_start)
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

    sched = Schedule(i=0, N=5, n=2, c=np.asarray(full5.c, float), g=np.asarray(full5.g, float),
                     loss_i=np.asarray(full5.epsilon_i, float), mechanism=Laplace(), start=full5.noise_start)
    exponents, _ = shared_grids(sched, steps, 1e-3, 2.0**20)
    spacing = np.spacing(2.0 * 2.0**20)
    assert np.all(2.0 ** exponents[H - 1].astype(float) >= spacing) and np.any(2.0 ** exponents[H].astype(float) < spacing)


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


# -- every input refused at the door ------------------------------------------------------------


@pytest.mark.parametrize("x0", ["abc", [[1.0, 2.0], [3.0]], np.ones((5, 2)) * (1 + 1j), np.full((5, 2), np.nan),
                                np.ones((4, 2)), 3.0, np.ones((5, 2), dtype=object)])
def test_x0_must_be_real_finite_and_of_shape_N_n(full5, x0):
    with pytest.raises(DpdesignInputError, match="x0"):
        dp.run_fleet(full5, 5, x0=x0)


@pytest.mark.parametrize("steps", [0, 2.0, "10", True, -3])
def test_steps_must_be_an_integer_at_least_one(full5, steps):
    with pytest.raises(DpdesignInputError, match="steps"):
        dp.run_fleet(full5, steps)


def test_steps_beyond_the_memory_or_time_limit_are_refused_before_anything_is_allocated(full5):
    from dpdesign.runtime.fleet import estimate_cost

    need, seconds = estimate_cost(5, 2, 10**9, "inproc", "simulation")
    assert need == 8 * 3 * (10**9 + 1) * 5 * 2  # x, xhat, theta of (steps + 1) x N x n floats
    with pytest.raises(DpdesignInputError, match="max_memory") as err:
        dp.run_fleet(full5, 10**9)
    assert "MiB" in str(err.value)
    with pytest.raises(DpdesignInputError, match="max_seconds"):
        dp.run_fleet(full5, 10**6, max_memory=2.0**40, max_seconds=1.0)
    # the same limits, raised, let the run through (the estimate is what refused it)
    assert dp.run_fleet(full5, 5, max_seconds=1.0).theta.shape == (5, 5, 2)


@pytest.mark.parametrize("y", ["abc", [0.1, 0.2], [1 + 2j], [np.nan], {"y": 1}, None])
def test_agent_refuses_a_malformed_measurement(full5, y):
    agent = Agent(full5, 0, noise=SimulationNoise(1))
    with pytest.raises(DpdesignInputError, match="y0"):
        agent.start(y)
    agent.start([0.5])
    agent.broadcast()
    agent.control({})
    with pytest.raises(DpdesignInputError, match="y"):
        agent.advance(y)


def test_agent_refuses_malformed_messages_and_couples_over_the_good_ones(full5):
    """Agent 2 hears 0 and 1: every malformed message from 0 is refused and reported, the control is 1's alone."""
    w = dict(zip(Agent(full5, 2, noise=SimulationNoise(1)).in_neighbours, Agent(full5, 2, noise=SimulationNoise(1)).weights))
    theta1 = np.array([1.0, 2.0])
    for bad in (np.ones(3), "abc", {"a": 1}, None, np.array([1 + 1j, 0]), np.array([np.nan, 0.0]), np.array([np.inf, 1.0]),
                [[1.0, 2.0]], True):
        agent = Agent(full5, 2, noise=SimulationNoise(1))
        agent.start([0.3])
        xhat = agent.xhat
        u = agent.control({0: bad, 1: theta1})
        assert np.all(np.isfinite(u))
        assert np.allclose(u, full5.K @ (w[1] * (theta1 - xhat)))
        assert agent.missing == [(0, (0,))]
        assert [(k, j) for k, j, _ in agent.rejected] == [(0, 0)]


def test_agent_refuses_a_second_control_in_one_step_and_heard_that_is_not_a_mapping(full5):
    agent = Agent(full5, 2, noise=SimulationNoise(1))
    agent.start([0.3])
    with pytest.raises(DpdesignInputError, match="heard"):
        agent.control([np.ones(2)])
    agent.control({})
    with pytest.raises(DpdesignInputError, match="one call per step"):
        agent.control({})
    assert agent.missing == [(0, (0, 1))]  # recorded once


# -- nothing uncertified ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def uncertified5(full5):
    """full5's plant and graph with K = 0: no consensus (A is unstable), so not certified."""
    s = full5.system
    G = nx.DiGraph([(0, 1), (1, 2), (2, 3), (3, 4), (4, 0), (0, 2)])
    return dp.analyze(s.A, s.B, s.C, G, K=np.zeros_like(full5.K), L=full5.L, g=full5.g, c=full5.c, m=1.0, alpha=0.5)


def test_run_fleet_refuses_an_uncertified_design_naming_its_failing_conditions(uncertified5):
    assert not uncertified5.certified
    with pytest.raises(DpdesignInputError) as err:
        dp.run_fleet(uncertified5, 5)
    for name in uncertified5.failing:
        assert name in str(err.value)
    assert "allow_uncertified" in str(err.value)


def test_an_allowed_uncertified_run_says_not_certified_everywhere(uncertified5):
    run = dp.run_fleet(uncertified5, 5, allow_uncertified=True, rng=0)
    assert not run.certified and run.failing == uncertified5.failing
    assert run.certified_steps == 0 and np.all(np.isinf(run.epsilon_i))
    assert run.report().startswith("NOT CERTIFIED")


def test_cli_fleet_refuses_an_uncertified_design_unless_allowed(uncertified5, tmp_path, capsys):
    import json

    from dpdesign.cli import main

    path = tmp_path / "d.json"
    path.write_text(json.dumps(uncertified5.to_dict()))
    out = tmp_path / "run.npz"
    assert main(["fleet", "--design", str(path), "--steps", "4", "--output", str(out)]) == 2
    err = capsys.readouterr().err
    assert all(name in err for name in uncertified5.failing) and "--allow-uncertified" in err
    assert main(["fleet", "--design", str(path), "--steps", "4", "--output", str(out), "--allow-uncertified"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert "NOT CERTIFIED" in lines[0] and "NOT CERTIFIED" in lines[-1]
    assert sum("NOT CERTIFIED" in line for line in lines) >= 4
    with np.load(out) as data:
        assert not bool(data["certified"]) and np.all(np.isinf(data["epsilon_i"]))


@pytest.mark.parametrize("argv", [["--example", "1", "--design", "f.json"], ["--example", "2", "--design", "f.json"]])
def test_cli_fleet_example_and_design_are_exclusive_whatever_their_values(argv, capsys):
    from dpdesign.cli import main

    assert main(["fleet", *argv, "--steps", "2"]) == 2
    assert "--example, --design" in capsys.readouterr().err


def test_cli_bench_jobs_is_capped_at_the_cpu_count_and_says_so(capsys):
    import os

    from dpdesign.cli import build_parser, main

    with pytest.raises(SystemExit):
        main(["bench", "--systems", "1", "--jobs", str(10 * (os.cpu_count() or 1) + 1)])
    assert "CPU" in capsys.readouterr().err
    bench = next(a for a in build_parser()._subparsers._group_actions[0].choices.items() if a[0] == "bench")[1]
    assert "CPU count" in bench.format_help().replace("\n", " ").replace("  ", " ")


# -- the fleet runs what is certified: Gaussian designs -----------------------------------------


@pytest.fixture(scope="module")
def gauss5():
    A = np.array([[1.05, 0.1], [0.0, 0.9]])
    G = nx.DiGraph([(0, 1), (1, 2), (2, 3), (3, 4), (4, 0), (0, 2)])
    return dp.design_gains(A, np.eye(2), np.array([[1.0, 0.0]]), G, 5.0, c=1.0, m=1.0, alpha=0.5, noise="gaussian", delta=1e-6)


def test_gaussian_design_simulation_noise_reproduces_simulate(gauss5):
    for rng in (0, 5):
        run = dp.run_fleet(gauss5, 30, rng=rng)
        assert_simulated(run, dp.simulate(gauss5, steps=30, trials=1, rng=rng, record="all"))
    assert "Gaussian" in run.mechanism and "simulation" in run.mechanism


def test_noise_scale_is_the_simulators_schedule(gauss5):
    from dpdesign.runtime.noise import noise_scale

    k = np.arange(40)
    b = noise_scale(gauss5.c, gauss5.g, k)
    assert b.shape == (40, 5)
    assert np.array_equal(b[7], noise_scale(np.asarray(gauss5.c), np.asarray(gauss5.g), 7))
    assert np.allclose(b, np.asarray(gauss5.c)[None] * np.asarray(gauss5.g)[None] ** k[:, None], rtol=1e-15, atol=0)


@needs_opendp
def test_secure_gaussian_noise_is_normal_of_the_designed_scale(gauss5):
    """KS against N(0, 1) of (theta - xhat) / sigma_i(k) on the noisy steps: the mechanism that ran is the design's Gaussian."""
    from scipy import stats

    early, samples = 30, []
    sigma = gauss5.noise_scale(early)  # the design's schedule: its noiseless first broadcast has a zero row
    noisy = np.flatnonzero(np.all(sigma > 0, axis=1))
    assert noisy[0] == 1 and noisy.size == early - 1  # the first broadcast hides nothing, so it carries no noise
    for _ in range(6):
        run = dp.run_fleet(gauss5, early, noise="secure", rng=1)
        # pooling the noiseless step's exact zeros in made the test fail about once in 60 runs
        assert np.array_equal(run.theta[0], run.xhat[0])
        samples.append(((run.theta[noisy] - run.xhat[noisy]) / sigma[noisy][:, :, None]).ravel())
    pooled = np.concatenate(samples)
    assert pooled.size == 6 * (early - 1) * 5 * 2
    assert stats.kstest(pooled, "norm").pvalue > 1e-3
    # not the Laplace noise it drew before, even at the normal's variance (the test has the power to tell)
    assert stats.kstest(pooled, "laplace", args=(0, 1 / np.sqrt(2))).pvalue < 1e-3
    assert "secure Gaussian" in run.mechanism and "delta = 1e-06" in run.mechanism


@needs_opendp
def test_secure_gaussian_epsilon_is_within_one_percent_and_its_charge_is_opendps(gauss5):
    """The grid's charge, in sensitivity: sqrt(sum_k (OpenDP's sqrt(2 rho_k(1)) - 1/sigma_k)^2), from OpenDP's own map."""
    import opendp.prelude as odp

    from dpdesign.budget.gaussian import gaussian_design_epsilon
    from dpdesign.runtime.noise import Schedule, shared_grids

    odp.enable_features("contrib")
    steps, n = 60, 2
    run = dp.run_fleet(gauss5, steps, noise="secure", rng=0)
    eps = np.asarray(gauss5.epsilon_i)
    assert np.all(run.epsilon_i > eps) and np.all(run.epsilon_i <= 1.01 * eps)
    sched = Schedule(i=0, N=5, n=n, c=np.asarray(gauss5.c, float), g=np.asarray(gauss5.g, float),
                     loss_i=np.asarray(gauss5.mu_i, float), mechanism=Gaussian(delta=1e-6), start=gauss5.noise_start)
    exponents, horizon = shared_grids(sched, steps, 1e-3, 2.0**20)
    assert horizon == run.horizon
    space = odp.vector_domain(odp.atom_domain(T=float, nan=False), size=n), odp.l2_distance(T=float)
    for i in range(5):
        extra = []
        for k in range(gauss5.noise_start, horizon):  # the noiseless first broadcast runs no mechanism and is charged nothing
            s = float(gauss5.c[i] * gauss5.g[i] ** k)
            m = odp.m.make_gaussian(*space, scale=s, k=int(exponents[k, i]))
            extra.append(np.sqrt(2 * m.map(1.0)) - 1.0 / s)
        mu = gauss5.mu_i[i] + np.sqrt(np.sum(np.square(extra)))
        assert mu <= 1.001 * gauss5.mu_i[i]
        assert run.epsilon_i[i] == pytest.approx(float(gaussian_design_epsilon(np.array([mu]), 1e-6)[0]), rel=1e-6)
    assert "at delta = 1e-06" in run.report() and run.delta == 1e-6


def test_cli_fleet_steps_beyond_the_memory_limit_are_refused_before_the_run(tmp_path, capsys):
    from dpdesign.cli import main

    assert main(["fleet", "--steps", "1000000000", "--output", str(tmp_path / "r.npz")]) == 2
    err = capsys.readouterr().err
    assert "steps" in err and "max_memory" in err and "MiB" in err


@pytest.mark.parametrize("extra, named", [(["--id", "5"], "--id"), (["--x0", "[1, 2, 3]"], "--x0"), (["--x0", "abc"], "--x0"),
                                          (["--x0", "[1, 2]", "--plant", "p.pkl"], "--x0, --plant"),
                                          (["--faults", "[[\"drop\", 99, 0]]"], "--faults"), (["--steps", "100000000"], "--steps")])
def test_cli_agent_refuses_bad_input_before_opening_a_socket(full5, tmp_path, extra, named, capsys):
    import json

    from dpdesign.cli import main

    (tmp_path / "d.json").write_text(json.dumps(full5.to_dict()))
    (tmp_path / "p.json").write_text(json.dumps({str(i): f"tcp://127.0.0.1:{45000 + i}" for i in range(5)}))
    argv = ["agent", "--design", str(tmp_path / "d.json"), "--peers", str(tmp_path / "p.json"), "--noise", "simulation",
            "--entropy", "1", "--id", "0", "--x0", "[0, 0]", "--start-timeout", "0.1"]
    if "--x0" in extra:  # replace the default initial state
        argv = argv[:-4] + argv[-2:]
    assert main([*argv, *extra]) == 2
    err = capsys.readouterr().err
    assert named in err and "Traceback" not in err


def test_fleet_spec_round_trips_and_refuses_a_broken_record(full5):
    import json

    from dpdesign.runtime.spec import FleetSpec

    spec = FleetSpec.from_design(full5)
    back = FleetSpec.from_dict(json.loads(json.dumps(spec.to_dict())))
    for name in ("A", "B", "C", "K", "L", "F"):
        assert np.array_equal(getattr(back.P, name), getattr(spec.P, name))
    assert back.in_neighbours == spec.in_neighbours and back.failing == () and back.noise == "laplace"
    assert [spec.out_neighbours(i) for i in range(5)] == [tuple(j for j in range(5) if i in spec.in_neighbours[j]) for i in range(5)]
    record = spec.to_dict()
    for key, value in (("kind", "x"), ("c", [1.0]), ("in_neighbours", [[7]] * 5), ("noise", "uniform"), ("A", "abc")):
        with pytest.raises(DpdesignInputError, match="spec"):
            FleetSpec.from_dict({**record, key: value})


def test_fleet_spec_carries_the_designs_mechanism_and_reads_it_back_from_its_record(full5, gauss5):
    import json

    from dpdesign.runtime.spec import FleetSpec

    for design, loss in ((full5, full5.epsilon_i), (gauss5, gauss5.mu_i)):
        spec = FleetSpec.from_design(design)
        assert spec.mechanism is design.mechanism and np.array_equal(spec.loss_i, np.asarray(loss, float))
        back = FleetSpec.from_dict(json.loads(json.dumps(spec.to_dict())))
        assert back.mechanism == design.mechanism and back.schedule(2).mechanism == design.mechanism
        assert back.describe_mechanism() == design.mechanism.describe()
    record = FleetSpec.from_design(gauss5).to_dict()
    # a Gaussian record needs a delta in (0, 1) and its mu_i; a Laplace one neither
    for changes in ({"delta": None}, {"delta": 1.5}, {"delta": True}, {"mu_i": None}, {"noise": "laplace"}):
        with pytest.raises(DpdesignInputError, match="spec"):
            FleetSpec.from_dict({**record, **changes})


def test_the_runs_mechanism_line_and_epsilon_come_from_the_designs_mechanism(gauss5):
    run = dp.run_fleet(gauss5, 5, rng=0)
    assert run.mechanism.startswith("simulation Gaussian") and run.delta == gauss5.mechanism.delta


# -- the step's stacked matrices, the noise drawn ahead, the secure grids' cost -----------------


@pytest.mark.parametrize("which", ["full5", "reduced5"])
def test_agent_step_is_the_protocols_control_and_observer_update(which, request):
    """Agent.control and Agent.advance against model.protocol's control and observer_step, step by step."""
    from dpdesign.model.protocol import control, estimate, observer_step

    design = request.getfixturevalue(which)
    P = protocol_matrices(design)
    agent = Agent(design, 1, noise=SimulationNoise(2))
    w = dict(zip(agent.in_neighbours, agent.weights))
    rng = np.random.default_rng(11)
    q = P.C.shape[0]
    y = rng.normal(size=q)
    agent.start(y)
    x1hat = np.zeros(P.p)
    for _ in range(8):
        heard = {j: rng.normal(size=P.A.shape[0]) for j in agent.in_neighbours}
        xhat = estimate(P, x1hat, y)
        assert np.allclose(agent.xhat, xhat, rtol=1e-12, atol=1e-12)
        agent.broadcast()
        u = agent.control(heard)
        want = control(P, sum(w[j] * heard[j] for j in heard) - agent.degree * xhat)
        assert np.allclose(u, want, rtol=1e-12, atol=1e-12)
        y_next = rng.normal(size=q)
        agent.advance(y_next)
        x1hat, y = observer_step(P, x1hat, y, y_next, want), y_next
    assert np.allclose(agent.xhat, estimate(P, x1hat, y), rtol=1e-12, atol=1e-12)


def test_simulation_noise_drawn_ahead_is_the_simulators_past_its_first_block(full5):
    """The noise is drawn 256 steps at a time: a run across that edge still reproduces simulate."""
    steps = 300
    run = dp.run_fleet(full5, steps, rng=5)
    sim = dp.simulate(full5, steps=steps, trials=1, rng=5, record="all")
    eta, want = run.theta - run.xhat[:-1], sim.theta[:, :, 0] - sim.xhat[:-1, :, 0]
    # the noise itself (theta - xhat) to rounding relative to the estimate's size at each step
    scale = np.maximum(1.0, np.abs(sim.xhat[:-1, :, 0]))
    assert np.all(np.abs(eta - want) <= 1e-9 * scale)


def test_simulation_noise_is_drawn_in_step_order(full5):
    from dpdesign.runtime.spec import FleetSpec

    sampler = SimulationNoise(entropy=3).for_agent(FleetSpec.from_design(full5), 0)
    sampler.theta(0, np.zeros(2))
    with pytest.raises(DpdesignInputError, match="step order"):
        sampler.theta(300, np.zeros(2))


def reference_exponents(c, g, loss, n, share, fraction, start, steps, norm):
    """The grid exponents step by step from the module's formulas (math.frexp per entry)."""
    import math

    out = np.empty((steps, len(c)), dtype=np.int64)
    for k in range(steps):
        for j in range(len(c)):
            if k < start:
                out[k, j] = np.iinfo(np.int64).max
                continue
            t = fraction * loss[j] * (c[j] * g[j] ** k) / (n * share if norm == 1 else math.sqrt(n * share))
            out[k, j] = math.frexp(t)[1] - 1
    return out


@pytest.mark.parametrize("norm", [1, 2])
def test_grid_exponents_are_the_per_step_formula(norm):
    from dpdesign.runtime.noise import Schedule, grid_exponents

    rng = np.random.default_rng(norm)
    c, g, loss = rng.uniform(0.1, 3.0, 4), rng.uniform(0.5, 0.99, 4), rng.uniform(0.5, 5.0, 4)
    mechanism = Laplace() if norm == 1 else Gaussian(delta=1e-6)
    sched = Schedule(i=0, N=4, n=3, c=c, g=g, loss_i=loss, mechanism=mechanism, start=1)
    got = grid_exponents(sched, 70, 1e-3, share=20)
    assert np.array_equal(got, reference_exponents(c, g, loss, 3, 20, 1e-3, 1, 70, norm))


@needs_opendp
def test_secure_grids_do_not_grow_with_the_runs_length(full5):
    """The horizon and grids of a 200-step run and of a 10^9-step run (its (10^9, N) grids alone would be 40 GB)."""
    from dpdesign.runtime.noise import shared_grids

    from dpdesign.runtime.spec import FleetSpec

    sched = FleetSpec.from_design(full5).schedule(0)
    short, h_short = shared_grids(sched, 200, 1e-3, 2.0**20)
    long, h_long = shared_grids(sched, 10**9, 1e-3, 2.0**20)
    assert 0 < h_short == h_long < 200
    assert long.shape == short.shape and np.array_equal(short, long)  # the grids up to the coarsest horizon, in both


@needs_opendp
@pytest.mark.parametrize("decay", [1.0, 0.9])
def test_secure_measurement_is_built_once_per_scale_and_grid(decay):
    """A constant scale (g = 1) builds OpenDP's measurement once; a decaying one, once per step (every scale differs)."""
    from dpdesign.runtime.noise import Schedule, SecureNoise

    sched = Schedule(i=0, N=2, n=2, c=np.ones(2), g=np.full(2, decay), loss_i=np.full(2, 2.0), mechanism=Laplace())
    sampler = SecureNoise(10, fraction=1e-2).for_schedule(sched)
    made = []
    make = sampler._make
    sampler._make = lambda *a, **kw: made.append(kw) or make(*a, **kw)
    for k in range(10):
        assert np.all(np.isfinite(sampler.theta(k, np.array([0.5, -0.5]))))
    assert len(made) == (1 if decay == 1.0 else 10)
    assert len({(kw["scale"], kw["k"]) for kw in made}) == len(made)
