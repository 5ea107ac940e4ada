"""Every figure dpdesign draws lays out: no title, axis label or legend overlaps another, all inside the figure.

The checks read the drawn text extents (``get_window_extent`` with the figure's renderer after
``fig.canvas.draw()``), so they test what a reader sees, not the calls that were made.  Legends
are also checked to cover no plotted point.  The figures are every public plot function of
:mod:`dpdesign.plots`, the ``plot()`` of the accuracy and trade-off results, and every figure
the CLI writes (``dpdesign demo``'s figures folder and ``dpdesign tradeoff --figure``), captured
at ``savefig``.
"""

from __future__ import annotations

import itertools

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import networkx as nx  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

import dpdesign as dp  # noqa: E402
from dpdesign import plots  # noqa: E402
from dpdesign.cli import main  # noqa: E402
from dpdesign.examples import example1, example2  # noqa: E402
from dpdesign.tradeoff import RateTradeoff, accuracy_tradeoff, amplitude_tradeoff, rate_tradeoff  # noqa: E402

#: Pixels two boxes may share (antialiasing) and a box may stick out of the figure.
SLACK = 1.0


def _boxes(fig: Figure) -> list[tuple[str, object]]:
    """(name, display bbox) of every title, axis label, figure text and legend, drawn."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    found = []
    for a, ax in enumerate(_all_axes(fig)):
        if not ax.get_visible() or not ax.axison and not ax.get_legend():
            continue
        texts = [(f"axes {a} title", t) for t in (ax.title, ax._left_title, ax._right_title)]
        texts += [(f"axes {a} xlabel", ax.xaxis.label), (f"axes {a} ylabel", ax.yaxis.label)]
        texts += [(f"axes {a} text {k}", t) for k, t in enumerate(ax.texts) if t.get_transform() is ax.transAxes]
        for name, t in texts:
            if t.get_visible() and t.get_text().strip():
                found.append((f"{name} {t.get_text()[:40]!r}", t.get_window_extent(renderer)))
        if ax.get_legend() is not None:
            found.append((f"axes {a} legend", ax.get_legend().get_window_extent(renderer)))
    for k, leg in enumerate(fig.legends):
        found.append((f"figure legend {k}", leg.get_window_extent(renderer)))
    if fig._suptitle is not None and fig._suptitle.get_text():
        found.append(("suptitle", fig._suptitle.get_window_extent(renderer)))
    return found


def _overlap(a, b) -> bool:
    return min(a.x1, b.x1) - max(a.x0, b.x0) > SLACK and min(a.y1, b.y1) - max(a.y0, b.y0) > SLACK


def _points_under_legends(fig: Figure) -> list[str]:
    """Plotted points (line vertices and markers) that a legend of their axes covers."""
    renderer = fig.canvas.get_renderer()
    hidden = []
    for a, ax in enumerate(fig.axes):
        legend = ax.get_legend()
        if legend is None:
            continue
        box = legend.get_window_extent(renderer)
        for line in ax.get_lines():
            if not isinstance(line, Line2D) or not line.get_visible() or line.get_label().startswith("_"):
                continue
            xy = np.column_stack([np.asarray(v, float) for v in line.get_data()]) if np.size(line.get_xdata()) else np.zeros((0, 2))
            xy = xy[np.all(np.isfinite(xy), axis=1)]
            if not xy.size:
                continue
            pts = line.get_transform().transform(xy)
            inside = (pts[:, 0] > box.x0) & (pts[:, 0] < box.x1) & (pts[:, 1] > box.y0) & (pts[:, 1] < box.y1)
            if np.any(inside):
                hidden.append(f"axes {a} legend covers {int(inside.sum())} points of {line.get_label()!r}")
    return hidden


def _all_axes(fig: Figure) -> list:
    """The figure's axes and the axes inset in them (a switching strip is one)."""
    return [*fig.axes, *(child for ax in fig.axes for child in ax.child_axes)]


def _legends_larger_than_their_axes(fig: Figure) -> list[str]:
    """A legend taller than its axes, or much wider, dwarfs the plot it explains."""
    renderer = fig.canvas.get_renderer()
    found = []
    for a, ax in enumerate(fig.axes):
        legend = ax.get_legend()
        if legend is None or not ax.axison:
            continue
        box, frame = legend.get_window_extent(renderer), ax.get_window_extent(renderer)
        if box.height > frame.height + SLACK or box.width > 1.25 * frame.width + SLACK:
            found.append(f"axes {a} legend ({box.width:.0f} x {box.height:.0f}) larger than its axes "
                         f"({frame.width:.0f} x {frame.height:.0f})")
    return found


def _tick_label_overlaps(fig: Figure) -> list[str]:
    """Tick labels of one axis that run into each other (unreadable ticks), inset axes included."""
    renderer = fig.canvas.get_renderer()
    found = []
    for a, ax in enumerate(_all_axes(fig)):
        if not ax.get_visible() or not ax.axison:
            continue
        for name, axis in (("x", ax.xaxis), ("y", ax.yaxis)):
            labels = [t for t in axis.get_ticklabels() if t.get_visible() and t.get_text().strip()]
            boxes = [t.get_window_extent(renderer) for t in labels]
            found += [f"axes {a} {name} tick labels {t1.get_text()!r} and {t2.get_text()!r} overlap"
                      for (t1, b1), (t2, b2) in itertools.combinations(zip(labels, boxes), 2) if _overlap(b1, b2)]
    return found


def _point_label_overlaps(fig: Figure) -> list[str]:
    """Texts placed at data points (annotations) that overlap each other."""
    renderer = fig.canvas.get_renderer()
    found = []
    for a, ax in enumerate(fig.axes):
        texts = [t for t in ax.texts if t.get_visible() and t.get_text().strip() and t.get_transform() is not ax.transAxes]
        boxes = [t.get_window_extent(renderer) for t in texts]
        found += [f"axes {a} point labels {t1.get_text()!r} and {t2.get_text()!r} overlap"
                  for (t1, b1), (t2, b2) in itertools.combinations(zip(texts, boxes), 2) if _overlap(b1, b2)]
    return found


def _truncated_texts(fig: Figure) -> list[str]:
    """Legend entries and titles cut short ("[...]" or a trailing ellipsis): a reader cannot finish them."""
    texts = [(f"axes {a} legend", t) for a, ax in enumerate(fig.axes) if ax.get_legend() for t in ax.get_legend().get_texts()]
    texts += [(f"axes {a} title", ax.get_title(loc=loc)) for a, ax in enumerate(fig.axes) for loc in ("left", "center", "right")]
    found = []
    for name, t in texts:
        text = t if isinstance(t, str) else t.get_text()
        if "[...]" in text or text.rstrip().endswith("..."):
            found.append(f"{name} {text[-60:]!r} is cut short")
    return found


def layout_problems(fig: Figure) -> list[str]:
    """Everything wrong with a figure's layout, in words (empty when it lays out)."""
    boxes = _boxes(fig)
    page = fig.bbox
    problems = [f"{name} outside the figure ({box.x0:.0f}..{box.x1:.0f} x {box.y0:.0f}..{box.y1:.0f} "
                f"in {page.width:.0f} x {page.height:.0f})"
                for name, box in boxes
                if box.x0 < page.x0 - SLACK or box.y0 < page.y0 - SLACK or box.x1 > page.x1 + SLACK or box.y1 > page.y1 + SLACK]
    problems += [f"{n1} overlaps {n2}" for (n1, b1), (n2, b2) in itertools.combinations(boxes, 2) if _overlap(b1, b2)]
    problems += _points_under_legends(fig)
    problems += _legends_larger_than_their_axes(fig) + _tick_label_overlaps(fig) + _point_label_overlaps(fig)
    problems += _truncated_texts(fig)
    return problems


# --------------------------------------------------------------------------- what is drawn

@pytest.fixture(scope="module")
def drawn():
    """The figures, by name (module scope: the designs and runs are shared)."""
    ex = example1(rng=0)
    design = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha, eps_star=3.5)
    report = dp.verify(design, trials=40, steps=60, rng=0, audit_trials=200, search_agents=1)
    e2 = example2()
    reduced = dp.analyze(e2.A, e2.B, e2.C, e2.graph, K=e2.K, L=e2.L, g=e2.g, c=e2.c, m=e2.m, alpha=e2.alpha,
                         observer="reduced", T=e2.T)
    ring = nx.DiGraph([(i, (i + 1) % 6) for i in range(6)] + [(0, 3)])
    directed = dp.design_gains(ex.A, ex.B, ex.C, ring, 8.0, c=1.2, m=ex.m, alpha=ex.alpha)
    switching = dp.design_gains(ex.A, ex.B, ex.C, [nx.cycle_graph(5), nx.path_graph(5)], 8.0, c=1.2, m=ex.m, alpha=ex.alpha)
    sim = dp.simulate(design, steps=30, trials=2, rng=0, record="all")
    sim_switching = dp.simulate(switching, steps=30, trials=2, rng=0, record="all")
    budgets = np.geomspace(1.0, 10.0, 4)
    rt = rate_tradeoff(ex.A, ex.B, ex.C, ex.graph, budgets, methods=("auto", "paper"), c=ex.c, m=ex.m, alpha=ex.alpha)
    at = amplitude_tradeoff(design, budgets)
    acc_t = accuracy_tradeoff(ex.A, ex.B, ex.C, ex.graph, budgets[1:3], methods=("riccati",), c=1.2, m=ex.m, alpha=ex.alpha)
    # The notebooks' figures, composed as the notebooks compose them (constrained layout, panels side by side).
    slots = 3.0 * np.stack([np.cos(2 * np.pi * np.arange(6) / 6), np.sin(2 * np.pi * np.arange(6) / 6)], axis=1)
    planar = dp.simulate(directed, steps=30, trials=1, rng=2, record="all")
    positions = planar.x[:, :, 0, :] + slots[None]  # (steps + 1, N, 2): the state as a planar offset from each slot
    check_directed = dp.verify(directed, trials=20, steps=40, rng=1, audit_trials=200, search_agents=1)
    loop = nx.cycle_graph(6)  # four graphs, as notebook 5's platoon: the strip's ticks and the legend must still read
    links = [loop, *(nx.compose(loop, nx.Graph([chord])) for chord in ((0, 3), (1, 4), (2, 5)))]
    platoon = dp.design_gains(ex.A, ex.B, ex.C, links, 8.0, c=1.2, m=ex.m, alpha=ex.alpha)
    check_platoon = dp.verify(platoon, trials=20, steps=40, rng=3, audit_trials=200, search_agents=1)
    sim_platoon = dp.simulate(platoon, steps=40, trials=1, rng=4, record="all")
    acc_wide = accuracy_tradeoff(ex.A, ex.B, ex.C, ex.graph, np.geomspace(0.5, 20, 5), methods=("riccati",), c=1.2, m=ex.m,
                                 alpha=ex.alpha, max_rate=0.95)
    refusal = ("BudgetInfeasibleError: eps_star: expected m ||L||_1 < eps_star c_i (1 - alpha)(1 - l_i) (Theorem 5 (design for a "
               "privacy budget, full order), eq. (21)); found violated for 10 agent(s). l_i = ||A - LC - d_i BK||_1 >= 1 for "
               "agents [0, 1, 2] (max 1.997): no c works for them under the paper's accountant; or use accountant='tight'.")
    no_paper = RateTradeoff(eps_star=budgets, rate={"auto": rt.rate["auto"], "paper": np.full(budgets.size, np.nan)},
                            parts={"auto": rt.parts["auto"], "paper": {}}, reasons={"paper": (refusal,) * budgets.size})

    def panels(width: float, *draw):
        fig, axes = plt.subplots(1, len(draw), figsize=(width, 4.6), layout="constrained")
        for ax, one in zip(axes, draw):
            one(ax)
        return axes

    figures = {
        "notebook 3 rate fit and privacy loss": lambda: panels(12, lambda ax: plots.plot_rate_fit(report, ax=ax, design=design),
                                                               lambda ax: plots.plot_privacy_loss(design, ax=ax, report=report)),
        "notebook 3 a method without any design": lambda: no_paper.plot(),
        "notebook 4 accuracy trade-off": lambda: acc_wide.plot(),
        "notebook 5 formation": lambda: panels(16, lambda ax: plots.plot_spectrum(directed, ax=ax),
                                               lambda ax: plots.plot_paths(positions, ring, ax=ax, design=directed),
                                               lambda ax: plots.plot_consensus_errors(check_directed, ax=ax, design=directed)),
        "notebook 5 platoon": lambda: panels(16, lambda ax: plots.plot_spectrum(platoon, ax=ax),
                                             lambda ax: plots.plot_trajectories(sim_platoon, ax=ax, design=platoon),
                                             lambda ax: plots.plot_consensus_errors(check_platoon, ax=ax, design=platoon)),
        "observer_errors": lambda: plots.plot_observer_errors(report, design=design),
        "consensus_errors": lambda: plots.plot_consensus_errors(report, design=design),
        "histograms": lambda: plots.plot_histograms(report, design=design),
        "rate_fit": lambda: plots.plot_rate_fit(report, design=design),
        "privacy_loss": lambda: plots.plot_privacy_loss(design, report=report),
        "privacy_loss reduced": lambda: plots.plot_privacy_loss(reduced),
        "tightness": lambda: plots.plot_tightness(report),
        "spectrum undirected": lambda: plots.plot_spectrum(design),
        "spectrum directed": lambda: plots.plot_spectrum(directed),
        "spectrum switching": lambda: plots.plot_spectrum(switching),
        "paths": lambda: plots.plot_paths(positions, ring, design=directed),
        "trajectories": lambda: plots.plot_trajectories(sim, design=design),
        "trajectories switching": lambda: plots.plot_trajectories(sim_switching, design=switching),
        "Accuracy.plot": lambda: dp.accuracy(design).plot(),
        "RateTradeoff.plot": lambda: rt.plot(),
        "AmplitudeTradeoff.plot": lambda: at.plot(),
        "AccuracyTradeoff.plot": lambda: acc_t.plot(),
    }
    return figures


PUBLIC_PLOTS = {"observer_errors", "consensus_errors", "histograms", "rate_fit", "privacy_loss", "tightness", "spectrum undirected",
                "trajectories", "paths", "Accuracy.plot", "RateTradeoff.plot", "AmplitudeTradeoff.plot", "AccuracyTradeoff.plot"}
#: The notebooks' figures, drawn as the notebooks draw them.
NOTEBOOK_FIGURES = {"notebook 3 rate fit and privacy loss", "notebook 3 a method without any design", "notebook 4 accuracy trade-off",
                    "notebook 5 formation", "notebook 5 platoon"}
NAMES = sorted(PUBLIC_PLOTS | NOTEBOOK_FIGURES | {"privacy_loss reduced", "spectrum directed", "spectrum switching",
                                                  "trajectories switching"})


def test_every_public_plot_function_is_drawn():
    covered = {name.split()[0] for name in NAMES if name not in NOTEBOOK_FIGURES}
    assert {f"plot_{n}" for n in covered if not n[0].isupper()} >= set(plots.__all__)


def _figure_of(result) -> Figure:
    first = result[0] if isinstance(result, (list, tuple, np.ndarray)) else result
    return first.figure


@pytest.mark.parametrize("name", NAMES)
def test_plot_lays_out(drawn, name):
    fig = _figure_of(drawn[name]())
    try:
        assert fig.get_layout_engine() is not None, "no layout engine"
        problems = layout_problems(fig)
        assert not problems, "\n".join(problems)
    finally:
        plt.close(fig)


@pytest.fixture
def saved(monkeypatch):
    """Every figure the CLI saves, captured as it is written."""
    figures = []
    original = Figure.savefig

    def capture(self, *args, **kwargs):
        self.canvas.draw()
        figures.append((str(args[0]) if args else "", layout_problems(self), self.get_layout_engine() is not None))
        return original(self, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", capture)
    return figures


def test_demo_figures_lay_out(tmp_path, saved, capsys):
    assert main(["demo", "--trials", "40", "--figures", str(tmp_path / "figs")]) == 0
    capsys.readouterr()
    assert len(saved) >= 5, [p for p, _, _ in saved]
    for path, problems, engine in saved:
        assert engine, f"{path}: no layout engine"
        assert not problems, path + "\n" + "\n".join(problems)


@pytest.mark.parametrize("source", ["example", "system"])
def test_tradeoff_figure_lays_out(tmp_path, saved, capsys, source):
    argv = ["tradeoff", "--eps", "1:10:4"]
    if source == "example":
        argv += ["--example", "1"]
    else:  # a system of one's own: the left panel's legend used to run off the figure's edge
        ex = example1()
        path = tmp_path / "system.npz"
        np.savez(path, A=ex.A, B=ex.B, C=ex.C, adjacency=nx.to_numpy_array(nx.cycle_graph(6)))
        argv += ["--system", str(path)]
    assert main([*argv, "--figure", str(tmp_path / "t.png")]) == 0
    capsys.readouterr()
    assert len(saved) == 1
    path, problems, engine = saved[0]
    assert engine, "no layout engine"
    assert not problems, path + "\n" + "\n".join(problems)


def test_tightness_with_few_classes_writes_its_numbers(drawn):
    """With one class the bar [found, sound] is too thin to see: the claim, the pair found and the gap are written out."""
    ax = drawn["tightness"]()
    try:
        rows = [t.get_text() for t in ax.texts if t.get_transform() is ax.transAxes]
        text = " ".join(" ".join(rows).split())
        assert "claimed" in text and "pair found" in text and "gap" in text
        # the numbers written are those the markers show
        found = [line for line in ax.get_lines() if line.get_label() == "worst pair found"][0].get_ydata()
        claimed = [line for line in ax.get_lines() if line.get_label() == "claimed epsilon_i"][0].get_ydata()
        assert f"pair found {found[0]:.5g}" in text and f"claimed {claimed[0]:.5g}" in text
    finally:
        plt.close(ax.figure)
