"""The one door: a frozen DesignRequest, parsed once per public call from a declared table of constraints."""

from __future__ import annotations

import dataclasses

import networkx as nx
import numpy as np
import pytest

import dpdesign as dp
import dpdesign.design.api as api
from dpdesign.design.request import (
    PARAMETER_CONSTRAINTS,
    DesignRequest,
    DirectedGraph,
    SwitchingGraphs,
    UndirectedGraph,
    analysis_request,
    design_request,
)
from dpdesign.examples import example1
from dpdesign.privacy.mechanism import LAPLACE, Gaussian

EX = example1()
OPTIONS = {"observer": "full", "m": EX.m, "alpha": EX.alpha, "c": 1.2, "method": "riccati", "accountant": None, "K": None, "L": None,
           "T": None, "poles": None, "max_onset": None, "objective": "rate", "max_rate": None, "noise": "laplace", "delta": None, "runs": 1}


def _request(graph=EX.graph, **changes) -> DesignRequest:
    return design_request(EX.A, EX.B, EX.C, graph, 5.0, **{**OPTIONS, **changes})


def test_the_request_is_frozen_and_typed():
    r = _request(noise="gaussian", delta=1e-6)
    assert r.mechanism == Gaussian(1e-6) and r.accountant == "sound" and isinstance(r.topology, UndirectedGraph)
    assert r.relation.m == EX.m and r.relation.alpha == EX.alpha and r.neighbouring == "output" and r.c.shape == (10,)
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.method = "auto"


def test_the_topology_is_a_type():
    assert isinstance(_request(graph=nx.cycle_graph(5, create_using=nx.DiGraph)).topology, DirectedGraph)
    assert isinstance(_request(graph=[nx.cycle_graph(5), nx.complete_graph(5)], method="lmi").topology, SwitchingGraphs)
    assert isinstance(_request(graph=nx.cycle_graph(5)).topology, UndirectedGraph)


@pytest.mark.parametrize("given, canonical", [(None, "sound"), ("sound", "sound"), ("tight", "sound"), ("paper", "paper")])
def test_sound_is_the_accountant_s_name_and_tight_an_alias(given, canonical):
    assert _request(accountant=given).accountant == canonical
    assert _request(accountant=None, method="paper").accountant == "paper"


@pytest.mark.parametrize("name, bad, expected", [
    ("method", "magic", "one of 'auto', 'paper', 'riccati', 'lmi'"),
    ("observer", "half", "one of 'full', 'reduced'"),
    ("accountant", "loose", "one of 'sound', 'paper'"),
    ("m", -1.0, "a positive finite number"),
    ("alpha", 1.5, "in (0, 1)"),
    ("max_onset", 0, "None or an integer >= 1"),
    ("objective", "speed", "one of 'rate', 'accuracy'"),
    ("max_rate", 2.0, "in (0, 1)"),
    ("runs", 0, "an integer in [1, "),
])
def test_every_declared_constraint_names_argument_expected_found_and_fix(name, bad, expected):
    """Each row of the table refuses a bad value with the four parts of every dpdesign message."""
    assert name in PARAMETER_CONSTRAINTS
    changes = {name: bad, **({"objective": "accuracy", "c": None} if name == "max_rate" else {})}
    with pytest.raises(dp.DpdesignInputError) as info:
        _request(**changes)
    message = str(info.value)
    assert message.startswith(f"{name}: expected ") and "; found " in message and expected in message, message
    assert message.rstrip().endswith(".") and message.split("; found ", 1)[1].count(". ") >= 1, message


@pytest.mark.parametrize("changes, start", [
    ({"noise": "gaussian", "delta": None}, "delta: expected a probability in (0, 1) with noise='gaussian'"),
    ({"delta": 1e-6}, "delta: expected None with noise='laplace'"),
    ({"noise": "gaussian", "delta": 1e-6, "accountant": "paper"}, "accountant: expected 'sound' with noise='gaussian'"),
    ({"noise": "gaussian", "delta": 1e-6, "objective": "accuracy", "c": None}, "objective: expected 'rate' with noise='gaussian'"),
    ({"max_rate": 0.9}, "max_rate: expected None unless objective='accuracy'"),
    ({"max_onset": 3, "accountant": "paper"}, "max_onset: expected a sound accountant"),
    ({"T": np.eye(2)}, "T: expected None for the full-order observer"),
])
def test_joint_rules_refuse_arguments_that_do_not_agree(changes, start):
    with pytest.raises(dp.DpdesignInputError, match="^" + start.replace("(", r"\(").replace(")", r"\)")):
        _request(**changes)


def test_switching_rules_are_checked_at_the_door():
    graphs = [nx.cycle_graph(5), nx.complete_graph(5)]
    with pytest.raises(dp.DpdesignInputError, match="^method: expected 'auto', 'riccati' or 'lmi' for switching graphs"):
        _request(graph=graphs, method="paper")
    with pytest.raises(dp.DpdesignInputError, match="^runs: expected 1 on switching graphs with noise='laplace'"):
        _request(graph=graphs, method="lmi", runs=3)


def test_analysis_request_checks_the_given_gains():
    base = {"K": EX.K, "L": EX.L, "g": EX.g, "c": EX.c, "m": EX.m, "alpha": EX.alpha, "observer": "full", "accountant": "tight",
            "T": None, "eps_star": None, "max_onset": None, "lyapunov": None, "noise": "laplace", "delta": None, "runs": 1}
    r = analysis_request(EX.A, EX.B, EX.C, EX.graph, **base)
    assert r.method == "given" and r.accountant == "sound" and r.mechanism is LAPLACE and r.g.shape == (10,)
    with pytest.raises(dp.DpdesignInputError, match="^K: "):
        analysis_request(EX.A, EX.B, EX.C, EX.graph, **{**base, "K": np.ones((3, 3))})
    with pytest.raises(dp.DpdesignInputError, match="^g: "):
        analysis_request(EX.A, EX.B, EX.C, EX.graph, **{**base, "g": 1.5})


def test_each_public_call_parses_once_and_internals_take_the_request(monkeypatch):
    """design_gains parses one request and hands that same object to its designer."""
    calls, seen = [], []
    parse, designed = api.design_request, api._designed

    def counting_parse(*args, **kwargs):
        calls.append(1)
        return parse(*args, **kwargs)

    def spying(topology, request):
        seen.append(request)
        return designed(topology, request)

    monkeypatch.setattr(api, "design_request", counting_parse)
    monkeypatch.setattr(api, "_designed", spying)
    d = dp.design_gains(EX.A, EX.B, EX.C, EX.graph, 5.0, c=1.2, m=EX.m, alpha=EX.alpha, method="riccati")
    assert len(calls) == 1 and len(seen) == 1 and isinstance(seen[0], DesignRequest)
    assert d.accountant == "sound" and d.certified


def test_a_mechanism_object_designs_what_its_name_designs():
    kw = {"m": EX.m, "alpha": EX.alpha, "c": 1.2, "method": "riccati"}
    by_name = dp.design_gains(EX.A, EX.B, EX.C, EX.graph, 5.0, noise="laplace", **kw)
    by_object = dp.design_gains(EX.A, EX.B, EX.C, EX.graph, 5.0, noise=LAPLACE, **kw)
    np.testing.assert_array_equal(by_name.g, by_object.g)
    np.testing.assert_array_equal(by_name.epsilon_i, by_object.epsilon_i)


def test_a_record_written_with_the_old_accountant_name_loads_as_sound():
    """Records saved before the rename say "tight": they load, re-certify, and report "sound"; the epsilon is the same."""
    d = dp.design_gains(EX.A, EX.B, EX.C, EX.graph, 5.0, c=1.2, m=EX.m, alpha=EX.alpha, method="riccati")
    record = d.to_dict()
    assert record["accountant"] == "sound"
    old = {**record, "accountant": "tight"}
    loaded = dp.load_design(old)
    assert loaded.accountant == "sound" and loaded.certified
    np.testing.assert_array_equal(loaded.epsilon_i, d.epsilon_i)
    assert dp.load_design(record).to_dict() == record


def test_no_call_in_the_design_layer_passes_ten_or_more_arguments_by_position():
    """A swapped argument in a long positional call is a silent wrong design: the design layer calls by keyword."""
    import ast
    import pathlib

    root = pathlib.Path(dp.__file__).parent / "design"
    long_calls = []
    for path in sorted(root.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call) and len(node.args) >= 10:
                long_calls.append(f"{path.name}:{node.lineno} {ast.unparse(node.func)}")
    assert long_calls == []


def test_a_design_is_built_by_keyword_only():
    d = dp.design_gains(EX.A, EX.B, EX.C, EX.graph, 5.0, c=1.2, m=EX.m, alpha=EX.alpha, method="riccati")
    fields = [getattr(d, f.name) for f in dataclasses.fields(d) if f.init]
    with pytest.raises(TypeError):
        type(d)(*fields)
