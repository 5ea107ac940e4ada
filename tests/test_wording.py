"""What a reader sees says what the code does: the command line's defaults and why they differ from the API's,
the subcommands the user guide lists, the demo's words on the paper's numbers, the fleet's consensus line, and
the paper's column only where the paper's own hypotheses hold."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import numpy as np
import pytest

import dpdesign as dp
from dpdesign.cli import build_parser, main
from dpdesign.design.display import paper_applies
from dpdesign.examples import example1

ROOT = Path(__file__).resolve().parents[1]


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


@pytest.mark.parametrize("command", ["demo", "tradeoff", "bench"])
def test_each_help_states_its_defaults_and_why_they_differ_from_the_api(command):
    sub = _subparsers()[command]
    help_text = " ".join(sub.format_help().split())
    assert "Defaults:" in help_text and "design_gains(..., c=1.0" in help_text
    defaults = {a.dest: a.default for a in sub._actions}
    api = {"c": 1.0, "m": 1.0, "alpha": 0.5}
    ex = example1()
    own = {"c": defaults.get("c"), "m": defaults.get("m", ex.m), "alpha": defaults.get("alpha", ex.alpha)}
    stated = help_text.split("Defaults:", 1)[1]
    for name, value in own.items():
        assert re.search(rf"\b{name} = {value:g}\b", stated), (command, name, value)
    assert own != api  # they differ from the API's, which is why the help says so


def test_the_user_guide_lists_every_subcommand():
    guide = (ROOT / "docs" / "user_guide.rst").read_text(encoding="utf-8")
    section = guide.split("The command line\n----------------", 1)[1].split("\n-----", 1)[0]
    listed = set(re.findall(r"^``dpdesign ([a-z0-9]+)``", section, flags=re.M))
    assert listed == set(_subparsers()), listed ^ set(_subparsers())
    assert not re.search(r"\b(two|three|four|five|six|seven|eight) subcommands", guide)


def test_the_demo_says_why_the_paper_prints_23_4(capsys):
    assert main(["demo", "--no-verify"]) == 0
    out = capsys.readouterr().out
    first = out.split("\n2. ", 1)[0]
    assert "epsilon = 23.4" in first and "do not give" in first and "Corollary 5" in first
    # part 2's design has l_i < alpha: the paper's closed form does not apply, so no "eps paper" number is printed
    table = [line.split() for line in out.split("\n2. ", 1)[1].splitlines() if re.match(r"^\s+\d+\s+3\s", line)]
    assert len(table) == 10 and all(row[-1] == "n/a" for row in table)


def test_fleet_prints_each_consensus_error_once(tmp_path, capsys):
    assert main(["fleet", "--steps", "20", "--output", str(tmp_path / "run.npz")]) == 0
    line = next(line for line in capsys.readouterr().out.splitlines() if "consensus error" in line)
    numbers = re.findall(r"\d+\.\d+(?:e[-+]?\d+)?", line)
    assert len(numbers) == len(set(numbers)) == 2, line
    assert "at step 20" in line


def _l_inf(design) -> np.ndarray:
    """l_i = ||A - LC - d_i BK||_1 with numpy's induced 1-norm (the paper's Corollary 5)."""
    s = design.system
    return np.array([np.linalg.norm(s.A - design.L @ s.C - d * s.B @ design.K, 1) for d in design.network.degrees])


def test_paper_column_only_where_its_hypotheses_hold():
    ex = example1()
    given = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha)
    assert np.allclose(_l_inf(given), 0.61) and paper_applies(given).all()  # l_i = |0.7 - 0.18 * 3| + 0.45
    auto = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 5.0, c=1.2, m=ex.m, alpha=ex.alpha)
    applies = paper_applies(auto)
    assert np.array_equal(applies, np.isfinite(auto.epsilon_i_paper) & (_l_inf(auto) > auto.alpha))
    fails = next(c for c in auto.conditions if c.name.startswith("paper: alpha - min_i"))
    assert (not fails.holds) == (not applies.all())
    if not applies.all():
        assert "alpha < l_i" in " ".join(auto.report().split())


def test_a_gaussian_design_says_why_an_epsilon_meets_a_sensitivity():
    ex = example1()
    g = dp.design_gains(ex.A, ex.B, ex.C, ex.graph, 2.0, noise="gaussian", delta=1e-6, c=1.0, m=ex.m, alpha=ex.alpha)
    text = " ".join(g.report().split())
    assert "Laplace epsilon <= mu*" in text and "bounds its Gaussian sensitivity mu" in text
