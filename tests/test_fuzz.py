"""Fuzz every public entry point: the only exceptions are DpdesignErrors, nothing hangs, no NaN or uncertified design escapes.

Each example starts from a valid call and replaces one or two arguments by hostile values
(wrong types, shapes, NaN/inf, extreme magnitudes, complex numbers, strings, booleans).
A call either returns a correct result or raises a :class:`dpdesign.DpdesignError`; a raw
numpy/scipy exception, a hang (a 60 s alarm) or a returned design that is not certified or
has a non-finite epsilon fails the test.
"""

from __future__ import annotations

import contextlib
import signal
import warnings

import networkx as nx
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import dpdesign as dp
from dpdesign.cli import main
from dpdesign.examples import example1

EX = example1()
GRAPH = nx.cycle_graph(5)
CALL_SECONDS = 60

HOSTILE = st.one_of(
    st.none(), st.booleans(), st.text(max_size=4), st.just("5"),
    st.sampled_from([0, -1, 1, 2, 10**9, 10**30]),
    st.sampled_from([0.0, -1.0, 1.0, 1.5, np.nan, np.inf, -np.inf, 1e300, 1e-300, 0.5 + 0.5j]),
    st.just([]), st.just([[1.0, 2.0, 3.0]]), st.just(np.full((2, 2), np.nan)), st.just(np.ones((2, 5))),
    st.just({"a": 1}), st.just(np.eye(2) * 1e200), st.just(np.eye(2, dtype=complex) * (1 + 1j)),
)


@contextlib.contextmanager
def deadline(seconds: int = CALL_SECONDS):
    """Turn a hang into a test failure (SIGALRM: the suite runs on Linux)."""
    def hang(*_):
        raise AssertionError(f"call did not return within {seconds} s")

    old = signal.signal(signal.SIGALRM, hang)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def contract(result):
    """What a successful call may return: a certified, finite design (or anything else that is not a Design)."""
    if isinstance(result, dp.Design) and result.method != "given":
        assert result.certified, result.failing
        assert np.all(np.isfinite(result.epsilon_i)) and np.all(np.isfinite(result.c)) and np.all(np.isfinite(result.g))
    if isinstance(result, dp.Design):
        assert not np.any(np.isnan(result.epsilon_i)), "a divergent epsilon must be inf, never NaN"
        if not result.certified:
            assert result.failing


def attempt(fn, *args, **kwargs):
    with deadline(), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            result = fn(*args, **kwargs)
        except dp.DpdesignError as exc:
            assert str(exc), "an error must say why"
            return None
    contract(result)
    return result


def mutate(base: dict, data, names: list[str]) -> dict:
    kwargs = dict(base)
    for name in data.draw(st.lists(st.sampled_from(names), min_size=1, max_size=2, unique=True), label="mutated"):
        kwargs[name] = data.draw(HOSTILE, label=name)
    return kwargs


SETTINGS = settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

DESIGN_BASE = {"A": EX.A, "B": EX.B, "C": EX.C, "graph": GRAPH, "eps_star": 5.0, "c": 1.2, "m": 0.5, "alpha": 0.5,
               "method": "riccati", "observer": "full"}


@SETTINGS
@given(data=st.data())
def test_fuzz_design_gains(data):
    kwargs = mutate(DESIGN_BASE, data, ["A", "B", "C", "graph", "eps_star", "c", "m", "alpha", "method", "observer",
                                        "accountant", "K", "L", "T", "poles", "max_onset"])
    attempt(dp.design_gains, **kwargs)


ANALYZE_BASE = {"A": EX.A, "B": EX.B, "C": EX.C, "graph": EX.graph, "K": EX.K, "L": EX.L, "g": EX.g, "c": EX.c, "m": 0.5,
                "alpha": 0.5}


@SETTINGS
@given(data=st.data())
def test_fuzz_analyze(data):
    kwargs = mutate(ANALYZE_BASE, data, ["A", "B", "C", "graph", "K", "L", "g", "c", "m", "alpha", "observer", "accountant",
                                         "T", "eps_star", "max_onset", "lyapunov"])
    attempt(dp.analyze, **kwargs)


@SETTINGS
@given(data=st.data())
def test_fuzz_model_and_synthesis(data):
    which = data.draw(st.sampled_from(["critical_gamma", "solve_mare", "as_system", "as_network"]))
    if which == "critical_gamma":
        kwargs = mutate({"A": EX.A, "B": EX.B}, data, ["A", "B"])
        attempt(dp.critical_gamma, kwargs["A"], kwargs["B"])
    elif which == "solve_mare":
        kwargs = mutate({"A": EX.A, "B": EX.B, "gamma": 0.5}, data, ["A", "B", "gamma"])
        attempt(dp.solve_mare, kwargs["A"], kwargs["B"], kwargs["gamma"])
    elif which == "as_system":
        kwargs = mutate({"A": EX.A, "B": EX.B, "C": EX.C}, data, ["A", "B", "C"])
        attempt(dp.as_system, kwargs["A"], kwargs["B"], kwargs["C"])
    else:
        attempt(dp.as_network, data.draw(HOSTILE))


SWITCH_GRAPHS = [nx.cycle_graph(5), nx.complete_graph(5)]
DIGRAPH = nx.DiGraph([(0, 1), (1, 2), (2, 3), (3, 4), (4, 0), (0, 2)])
TOPOLOGY_HOSTILE = st.one_of(
    HOSTILE, st.just([nx.cycle_graph(5), nx.cycle_graph(4)]), st.just([nx.cycle_graph(5), None]), st.just([[]]),
    st.just([nx.cycle_graph(5), nx.DiGraph([(0, 1), (2, 1), (3, 4)])]), st.just(nx.DiGraph([(0, 1), (2, 1)])),
    st.just(np.triu(np.ones((4, 4)), 1)), st.just([np.ones((3, 3))]), st.just([nx.empty_graph(5), nx.cycle_graph(5)]),
)


@SETTINGS
@given(data=st.data())
def test_fuzz_topologies(data):
    """Switching sets and digraphs: bad graphs, signals and chains are DpdesignErrors; good ones give certified designs."""
    which = data.draw(st.sampled_from(["as_switching_network", "design", "analyze"]))
    if which == "as_switching_network":
        kwargs = mutate({"graphs": SWITCH_GRAPHS, "signal": [0, 1], "transition": None, "initial": None}, data,
                        ["graphs", "signal", "transition", "initial"])
        attempt(dp.as_switching_network, kwargs.pop("graphs"), **kwargs)
    elif which == "design":
        graph = data.draw(st.one_of(st.just(SWITCH_GRAPHS), st.just(DIGRAPH), TOPOLOGY_HOSTILE), label="graph")
        kwargs = mutate({**DESIGN_BASE, "graph": graph, "method": "lmi"}, data, ["eps_star", "c", "method", "accountant", "K", "L"])
        attempt(dp.design_gains, **kwargs)
    else:
        graph = data.draw(st.one_of(st.just(SWITCH_GRAPHS), st.just(DIGRAPH), TOPOLOGY_HOSTILE), label="graph")
        kwargs = mutate({**ANALYZE_BASE, "graph": graph}, data, ["K", "g", "c", "lyapunov", "eps_star"])
        attempt(dp.analyze, **kwargs)


@pytest.fixture(scope="module")
def small_design():
    return dp.analyze(EX.A, EX.B, EX.C, EX.graph, K=EX.K, L=EX.L, g=EX.g, c=EX.c, m=0.5, alpha=0.5)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_fuzz_simulate_and_verify(small_design, data):
    which = data.draw(st.sampled_from(["simulate", "verify"]))
    if which == "simulate":
        kwargs = mutate({"design": small_design, "steps": 5, "trials": 3, "rng": 0}, data,
                        ["design", "steps", "trials", "rng", "x0", "record", "outputs"])
        attempt(dp.simulate, kwargs.pop("design"), **kwargs)
    else:
        kwargs = mutate({"design": small_design, "steps": 20, "trials": 20, "rng": 0, "audit_trials": 50}, data,
                        ["design", "steps", "trials", "rng", "tolerance", "search_agents", "audit_trials"])
        attempt(dp.verify, kwargs.pop("design"), **kwargs)


@SETTINGS
@given(data=st.data())
def test_fuzz_tradeoffs(small_design, data):
    if data.draw(st.booleans(), label="rate"):
        kwargs = mutate({"eps_stars": [2.0, 5.0], "methods": ("riccati",)}, data, ["eps_stars", "methods"])
        attempt(dp.rate_tradeoff, EX.A, EX.B, EX.C, GRAPH, kwargs["eps_stars"], methods=kwargs["methods"], c=1.2, m=0.5)
    else:
        kwargs = mutate({"eps_stars": [2.0, 5.0], "decays": None, "count": 3}, data, ["eps_stars", "decays", "count"])
        attempt(dp.amplitude_tradeoff, small_design, kwargs["eps_stars"], decays=kwargs["decays"], count=kwargs["count"])


@SETTINGS
@given(data=st.data())
def test_fuzz_load_design(small_design, data):
    record = small_design.to_dict()
    key = data.draw(st.sampled_from(sorted(record)), label="key")
    record[key] = data.draw(HOSTILE, label="value")
    attempt(dp.load_design, record)


BAD_OPTIONS = {
    "demo": {"--eps-star": ["-1", "0", "nan", "inf", "abc"], "--trials": ["0", "-1", "1.5", "abc"], "--seed": ["-1", "abc"]},
    "example2": {"--seed": ["-1", "abc"]},
    "tradeoff": {"--eps": ["5:2", "abc", "1:2:100000", "0:1"], "--methods": ["auto,foo", ""], "--c": ["-1", "0", "nan"],
                 "--m": ["0", "-1"], "--alpha": ["1.5", "0", "-1"], "--example": ["3"]},
    "bench": {"--systems": ["0", "-1", "abc"], "--seed": ["-1"], "--n": ["5:2", "0:3", "abc"], "--agents": ["5:2", "1:3"],
              "--eps-star": ["-1", "0"], "--c": ["0", "-1"], "--alpha": ["1.5", "0"], "--methods": ["auto,foo"],
              "--jobs": ["0", "-1"], "--verify": ["-5"]},
}
CLI_CASES = [(command, option, value) for command, options in BAD_OPTIONS.items() for option, values in options.items()
             for value in values]


@pytest.mark.parametrize("command, option, value", CLI_CASES)
def test_bad_cli_option_exits_2_naming_it(command, option, value, capsys):
    """Every bad option fails at the door: exit code 2, the option named, no traceback, no work done."""
    with deadline(30):
        try:
            code = main([command, f"{option}={value}"])
        except SystemExit as exc:
            code = exc.code
    captured = capsys.readouterr()
    assert code == 2, (command, option, value, captured.out[-300:])
    assert option in captured.err and "Traceback" not in captured.err


# --------------------------------------------------------------------------- the outside campaign's reproductions


def refused(argument: str, fn, *args, **kwargs) -> str:
    """The call raises a DpdesignError whose message names ``argument``; the message."""
    with deadline(), warnings.catch_warnings():
        warnings.simplefilter("error")  # a warning instead of a refusal (ComplexWarning) fails too
        with pytest.raises(dp.DpdesignError) as info:
            fn(*args, **kwargs)
    assert str(info.value).startswith(argument + ":"), str(info.value)
    return str(info.value)


class NoFutures:
    """An executor whose submit returns None."""

    def submit(self, fn, *args):
        return None


def test_an_executor_without_futures_is_named():
    d = dp.analyze(EX.A, EX.B, EX.C, EX.graph, K=EX.K, L=EX.L, g=EX.g, c=EX.c, m=EX.m, alpha=EX.alpha)
    refused("executor", dp.simulate, d, steps=3, trials=4, executor=NoFutures())
    from dpdesign.core.parallel import run_tasks

    refused("executor", run_tasks, abs, [(-1,), (2,)], NoFutures())


@pytest.mark.parametrize("max_iter", ["abc", 2.5, 0, True])
def test_solve_mare_max_iter_is_an_integer(max_iter):
    from dpdesign.synthesis.riccati import solve_mare

    refused("max_iter", solve_mare, EX.A, EX.B, 0.9, max_iter=max_iter)


def test_solve_mare_out_of_iterations_says_so_not_below_gamma_star():
    from dpdesign.synthesis.riccati import critical_gamma, solve_mare

    # A = 2, B = 1: gamma* = 1 - 1/4 (Sinopoli et al., scalar case); one step from P = I does not reach P(0.8)
    A, B = [[2.0]], [[1.0]]
    assert critical_gamma(A, B) == pytest.approx(0.75)
    assert "max_iter = 1" in refused("max_iter", solve_mare, A, B, 0.8, max_iter=1)
    assert solve_mare(A, B, 0.8).shape == (1, 1)
    # below gamma* the refusal stays about gamma, whatever max_iter
    refused("gamma", solve_mare, A, B, 0.7, max_iter=1)


@pytest.mark.parametrize("gamma", [[0.9], np.array([0.9]), 0.9 + 0j, np.complex128(0.9)])
def test_solve_mare_gamma_is_one_real_number(gamma):
    from dpdesign.synthesis.riccati import solve_mare

    refused("gamma", solve_mare, EX.A, EX.B, gamma)


def test_rate_tradeoff_refuses_unknown_and_swept_options():
    from dpdesign.tradeoff import accuracy_tradeoff, rate_tradeoff

    refused("foo", rate_tradeoff, EX.A, EX.B, EX.C, EX.graph, [2.0, 5.0], foo=1)
    refused("eps_star", rate_tradeoff, EX.A, EX.B, EX.C, EX.graph, [2.0, 5.0], eps_star=3.0)
    refused("method", rate_tradeoff, EX.A, EX.B, EX.C, EX.graph, [2.0, 5.0], method="paper")
    refused("objective", accuracy_tradeoff, EX.A, EX.B, EX.C, EX.graph, [2.0], objective="rate")
    refused("foo", accuracy_tradeoff, EX.A, EX.B, EX.C, EX.graph, [2.0], foo=1)


def test_rate_tradeoff_takes_one_method_name_as_that_method():
    from dpdesign.tradeoff import rate_tradeoff

    one = rate_tradeoff(EX.A, EX.B, EX.C, EX.graph, [5.0], methods="paper", c=1.2, m=0.5)
    both = rate_tradeoff(EX.A, EX.B, EX.C, EX.graph, [5.0], methods=("paper",), c=1.2, m=0.5)
    assert list(one.rate) == ["paper"] and np.array_equal(one.rate["paper"], both.rate["paper"])


def test_ragged_inputs_are_named():
    refused("c", dp.design_gains, EX.A, EX.B, EX.C, EX.graph, 5.0, c=[[1.2] * 5, [1.2] * 4])
    refused("B", dp.design_gains, EX.A, [[1.0], [1.0, 2.0]], EX.C, EX.graph, 5.0)
    refused("A", dp.design_gains, [[1.0, 0.0], [0.0]], EX.B, EX.C, EX.graph, 5.0)


@pytest.mark.parametrize("name", ["eps_star", "m", "c", "alpha"])
def test_complex_scalars_are_refused_even_when_real_valued(name):
    kwargs = {"eps_star": 5.0, "m": 1.0, "c": 2.0, "alpha": 0.5}
    kwargs[name] = complex(kwargs[name])
    eps = kwargs.pop("eps_star")
    refused(name, dp.design_gains, EX.A, EX.B, EX.C, EX.graph, eps, **kwargs)


def test_a_complex_adjacency_is_refused_as_a_complex_networkx_weight_is():
    W = nx.to_numpy_array(EX.graph)
    refused("graph", dp.design_gains, EX.A, EX.B, EX.C, W.astype(complex), 5.0)
    import scipy.sparse as sp

    refused("graph", dp.design_gains, EX.A, EX.B, EX.C, sp.csr_array(W.astype(complex)), 5.0)
    G = nx.cycle_graph(5)
    nx.set_edge_attributes(G, 1 + 0j, "weight")
    refused("graph", dp.design_gains, EX.A, EX.B, EX.C, G, 5.0)


def test_analyze_accountant_none_is_the_sound_one_as_documented():
    args = (EX.A, EX.B, EX.C, EX.graph)
    opts = {"K": EX.K, "L": EX.L, "g": EX.g, "c": EX.c, "m": EX.m, "alpha": EX.alpha}
    none, tight = dp.analyze(*args, accountant=None, **opts), dp.analyze(*args, accountant="tight", **opts)
    assert none.accountant == "sound" and np.array_equal(none.epsilon_i, tight.epsilon_i)
    assert "None" in dp.analyze.__doc__.split("accountant :")[1].split("T :")[0]


@pytest.mark.parametrize("time_limit", [-1.0, 0.0, np.inf, np.nan, "5"])
def test_exact_worst_pair_time_limit_is_positive(time_limit):
    from dpdesign.analysis.pairs.milp import exact_worst_pair

    d = dp.analyze(EX.A, EX.B, EX.C, EX.graph, K=EX.K, L=EX.L, g=EX.g, c=EX.c, m=EX.m, alpha=EX.alpha)
    refused("time_limit", exact_worst_pair, d, 0, steps=2, time_limit=time_limit)


def test_a_scalar_a_beside_a_matrix_b_blames_a():
    message = refused("A", dp.design_gains, 5.0, EX.B, EX.C, EX.graph, 5.0)
    assert "2 x 2" in message
    refused("B", dp.design_gains, EX.A, [[1.0], [0.0], [0.0]], EX.C, EX.graph, 5.0)
    refused("C", dp.design_gains, EX.A, EX.B, [[1.0, 0.0, 0.0]], EX.graph, 5.0)


def test_tradeoff_cli_refuses_two_sources_and_bad_figure_extension(tmp_path, capsys):
    path = tmp_path / "good.npz"
    np.savez(path, A=EX.A, B=EX.B, C=EX.C, adjacency=nx.to_numpy_array(EX.graph))
    for example in ("1", "2"):
        assert main(["tradeoff", "--example", example, "--system", str(path), "--no-progress"]) == 2
        assert "--example, --system" in capsys.readouterr().err
    assert main(["tradeoff", "--figure", str(tmp_path / "x.badext"), "--eps", "1:2:2", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "--figure" in err and "png" in err
    assert main(["tradeoff", "--figure", "/nonexistent/x.png", "--eps", "1:2:2", "--no-progress"]) == 2
    assert "--figure" in capsys.readouterr().err


@pytest.mark.parametrize("option", ["--json", "--csv"])
def test_bench_refuses_an_unwritable_output_before_running(option, capsys, monkeypatch):
    from dpdesign import bench

    def never(*args, **kwargs):
        raise AssertionError("the bench ran before its output path was checked")

    monkeypatch.setattr(bench, "run_bench", never)
    assert main(["bench", "--systems", "1", option, "/nonexistent/b.json", "--no-progress"]) == 2
    assert option in capsys.readouterr().err
