"""The displays of dpdesign's results: a ``repr`` under 400 characters, a ``summary()`` of a few lines, a
``_repr_html_`` that is well-formed HTML holding the verdict and the whole report, and a ``report()`` whose
lines are at most 100 characters and that keeps every number of the unwrapped text."""

from __future__ import annotations

import html
import re
from html.parser import HTMLParser

import networkx as nx
import numpy as np
import pytest

import dpdesign as dp
from dpdesign.core.display import REPORT_WIDTH, REPR_LIMIT, wrap_report
from dpdesign.examples import example1, example2

#: Elements HTML writes without a closing tag.
VOID = {"br", "hr", "img", "meta", "link", "input", "col", "wbr"}


class _Balance(HTMLParser):
    """Fails on a closing tag that does not match the open one, and remembers what stays open."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.stack: list[str] = []
        self.errors: list[str] = []
        self.text: list[str] = []

    def handle_starttag(self, tag, attrs):
        if tag not in VOID:
            self.stack.append(tag)

    def handle_endtag(self, tag):
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"</{tag}> closes {self.stack[-1:] or 'nothing'}")
        else:
            self.stack.pop()

    def handle_data(self, data):
        self.text.append(data)


def well_formed(markup: str) -> str:
    """The text of ``markup`` after checking that every element it opens is closed in order."""
    parser = _Balance()
    parser.feed(markup)
    parser.close()
    assert not parser.errors, parser.errors[:5]
    assert not parser.stack, f"left open: {parser.stack}"
    return "".join(parser.text)


@pytest.fixture(scope="module")
def designs() -> dict:
    ex1, ex2 = example1(), example2()
    ring = nx.cycle_graph(6)
    chord = nx.compose(ring, nx.Graph([(0, 3)]))
    A, B, C = [[1.2, 0.0], [0.0, 0.5]], np.eye(2), [[1.0, 0.0]]
    named = nx.relabel_nodes(nx.petersen_graph(), {i: f"a rather long agent name number {i}" for i in range(10)})
    return {
        "full": dp.design_gains(ex1.A, ex1.B, ex1.C, ex1.graph, 5.0, c=1.2, m=ex1.m, alpha=ex1.alpha),
        "gaussian": dp.design_gains(ex1.A, ex1.B, ex1.C, ex1.graph, 2.0, noise="gaussian", delta=1e-6, m=ex1.m, alpha=ex1.alpha),
        "reduced paper": dp.analyze(ex2.A, ex2.B, ex2.C, ex2.graph, K=ex2.K, L=ex2.L, g=ex2.g, c=ex2.c, m=ex2.m, alpha=ex2.alpha,
                                    observer="reduced", T=ex2.T, accountant="paper"),
        "switching": dp.design_gains(A, B, C, [ring, chord], 5.0, c=1.2, m=0.5, alpha=0.5),
        "named": dp.design_gains(A, B, C, named, 5.0, c=1.2, m=0.5, alpha=0.5),
    }


def _numbers(text: str) -> list[str]:
    return re.findall(r"-?\d+(?:\.\d+)?(?:e[-+]?\d+)?", text)


def test_wrap_report_keeps_every_word_and_short_lines():
    long = "  rate:      holds; " + " ".join(f"word{k}" for k in range(60))
    table = "    agents  degree   g_i\n         0       3  0.63"
    wrapped = wrap_report(long + "\n" + table, width=50)
    assert all(len(line) <= 50 for line in wrapped.splitlines())
    assert wrapped.split() == (long + "\n" + table).split()
    assert wrapped.endswith(table)
    assert all(line.startswith(" " * 13) for line in wrapped.splitlines()[1:-2])  # continuations under the label


@pytest.mark.parametrize("name", ["full", "gaussian", "reduced paper", "switching", "named"])
def test_design_displays(designs, name):
    d = designs[name]
    assert len(repr(d)) < REPR_LIMIT and repr(d).startswith("Design(") and "\n" not in repr(d)
    assert f"certified={d.certified}" in repr(d)
    summary = d.summary()
    assert 2 <= len(summary.splitlines()) <= 8 and max(map(len, summary.splitlines())) <= REPORT_WIDTH
    assert f"{d.epsilon:.5g}" in summary
    report = d.report()
    assert max(map(len, report.splitlines())) <= REPORT_WIDTH
    assert str(d) == report
    flat = " ".join(report.split())
    for cond in d.conditions:
        assert " ".join(cond.name.split()) in flat
    text = well_formed(d._repr_html_())
    assert ("certified: every required condition holds" if d.certified else "NOT certified") in text
    assert html.unescape(text).count(report.splitlines()[0]) >= 1  # the whole report is folded in
    assert " ".join(report.split()) in " ".join(html.unescape(text).split())


def test_design_report_wrapping_keeps_every_number(designs):
    """The wrapped report holds the same numbers, in the same order, as its lines joined back."""
    report = designs["gaussian"].report()
    assert "sensitivity mu" in report and "zCDP rho" in report
    assert _numbers(report) == _numbers(" ".join(report.split()))


def test_agent_classes_in_the_html_count_every_agent(designs):
    from dpdesign.design.display import agent_classes

    d = designs["reduced paper"]  # the paper's random c_i, g_i: every agent its own class
    classes = agent_classes(d)
    assert len(classes) == d.network.N
    assert sorted(e for *_, e in classes) == sorted(d.epsilon_i.tolist())


@pytest.fixture(scope="module")
def verified(designs) -> dict:
    return {name: dp.verify(designs[name], trials=40, steps=30, rng=0, progress=False, audit_trials=2000)
            for name in ("full", "gaussian")}


@pytest.mark.parametrize("name", ["full", "gaussian"])
def test_verification_displays(verified, name):
    r = verified[name]
    assert len(repr(r)) < REPR_LIMIT and repr(r).startswith("VerificationReport(") and f"holds={r.holds}" in repr(r)
    summary = r.summary()
    assert 3 <= len(summary.splitlines()) <= 8 and max(map(len, summary.splitlines())) <= REPORT_WIDTH
    assert summary.splitlines()[0] == r.report().splitlines()[0]
    report = r.report()
    assert max(map(len, report.splitlines())) <= REPORT_WIDTH
    assert "rate:" in report and "tightness:" in report and "privacy:" in report
    text = html.unescape(well_formed(r._repr_html_()))
    assert ("HOLDS" if r.holds else "FAILS") in text
    assert f"{r.privacy.worst_loss:.5g}" in text and f"{r.privacy.claimed_epsilon:.5g}" in text
    assert " ".join(report.split()) in " ".join(text.split())


def test_accuracy_displays(designs):
    a = dp.accuracy(designs["full"])
    assert len(repr(a)) < REPR_LIMIT and repr(a).startswith("Accuracy(")
    assert f"{a.offset.mean_square:.4g}" in a.summary() and len(a.summary().splitlines()) <= 6
    assert max(map(len, a.report().splitlines())) <= REPORT_WIDTH
    text = html.unescape(well_formed(a._repr_html_()))
    assert "amplify" in text and f"{a.deviation:.5g}" in text  # Example 1's A is unstable


def test_tradeoff_displays(designs):
    ex = example1()
    rt = dp.rate_tradeoff(ex.A, ex.B, ex.C, ex.graph, [2.0, 5.0], methods=("auto", "paper"), c=1.2, m=ex.m, alpha=ex.alpha)
    at = dp.amplitude_tradeoff(designs["full"], [2.0, 5.0], count=3)
    for curve in (rt, at):
        assert len(repr(curve)) < REPR_LIMIT
        assert max(map(len, curve.report().splitlines())) <= REPORT_WIDTH
        assert len(curve.summary().splitlines()) <= 6
        text = html.unescape(well_formed(curve._repr_html_()))
        assert "eps*" in text
    # the rate table: every designed rate printed, and the verdict compares the methods where both design
    for m in ("auto", "paper"):
        for value in rt.rate[m]:
            assert f"{value:.4f}" in rt.report()
    faster = int(np.sum(rt.rate["auto"] < rt.rate["paper"]))
    assert f"auto is faster than paper at {faster} of the 2 budgets" in " ".join(rt.summary().split())
    # the amplitude verdict reads the slowest decay's column at both ends of the budgets
    j = int(np.argmax(at.decay))
    assert f"{at.amplitude[j, 0]:.4g} at eps* = 2" in " ".join(at.summary().split())
