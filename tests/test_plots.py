"""Every figure of dpdesign.plots: labels and legends match the data drawn."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import dpdesign as dp  # noqa: E402
from dpdesign import plots  # noqa: E402
from dpdesign.examples import example1  # noqa: E402


@pytest.fixture(scope="module")
def verified():
    ex = example1(rng=0)
    design = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha, eps_star=3.5)
    report = dp.verify(design, trials=40, steps=60, rng=0, audit_trials=200, search_agents=1)
    return design, report


@pytest.fixture
def ax():
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    yield ax
    plt.close(fig)


def _legend(ax) -> dict[str, object]:
    """Legend text -> the artist it stands for."""
    legend = ax.get_legend()
    assert legend is not None, "figure has no legend"
    handles, labels = ax.get_legend_handles_labels()
    # the legend wraps long labels to the axes' width: the same words, maybe on several lines
    assert [" ".join(t.get_text().split()) for t in legend.get_texts()] == [" ".join(label.split()) for label in labels]
    return dict(zip(labels, handles))


def _line(ax, prefix: str):
    lines = [ln for ln in ax.get_lines() if ln.get_label().startswith(prefix)]
    assert len(lines) == 1, f"one line labelled {prefix!r} expected, found {[ln.get_label() for ln in ax.get_lines()]}"
    return lines[0]


def _rate_of(line) -> float:
    """The rate r of a line y = a r^(2k), read from its data."""
    k, y = (np.asarray(v, float) for v in line.get_data())
    slope = np.polyfit(k, np.log(y), 1)[0]
    return float(np.exp(slope / 2))


def _common_checks(ax, trials: int, unit: str = "runs") -> None:
    assert ax.get_xlabel() and ax.get_ylabel() and ax.get_title(loc="left")
    subtitle = " ".join(t.get_text() for t in ax.texts).replace("\n", " ")
    assert f"{trials} {unit}" in subtitle, "the figure must state its sample size"
    for label, handle in _legend(ax).items():
        if hasattr(handle, "get_ydata"):
            assert np.all(np.isfinite(np.asarray(handle.get_ydata(), float))), f"legend entry {label!r} has no finite data"


def test_observer_errors_plot_the_simulated_errors_and_the_observer_slope(verified, ax):
    design, report = verified
    plots.plot_observer_errors(report, ax=ax, design=design)
    _common_checks(ax, report.trials)
    mc = _line(ax, "Monte Carlo")
    np.testing.assert_allclose(mc.get_ydata(), report.consensus.observer_error)
    assert f"mean of {report.trials} runs" in mc.get_label()
    ref = _line(ax, "slope")
    assert _rate_of(ref) == pytest.approx(design.rate_parts["observer"], rel=1e-9)
    assert f"{design.rate_parts['observer']:.4g}" in ref.get_label()
    assert "k" in ax.get_xlabel() and "xhat" in ax.get_ylabel()


def test_consensus_errors_state_the_verdict_and_the_certified_slope(verified, ax):
    design, report = verified
    plots.plot_consensus_errors(report, ax=ax, design=design)
    _common_checks(ax, report.trials)
    np.testing.assert_allclose(_line(ax, "Monte Carlo").get_ydata(), report.consensus.ms_error)
    ref = _line(ax, "slope")
    assert _rate_of(ref) == pytest.approx(report.consensus.theoretical_rate, rel=1e-9)
    assert "Theorem 2" in ref.get_label()
    assert ("consensus holds" if report.consensus.holds else "NOT") in ax.texts[0].get_text()


def test_rate_fit_lines_have_the_rates_their_labels_give_and_stay_apart(verified, ax):
    design, report = verified
    c = report.consensus
    plots.plot_rate_fit(report, ax=ax, design=design)
    _common_checks(ax, report.trials)
    fit, theory = _line(ax, "fit"), _line(ax, "certified")
    assert _rate_of(fit) == pytest.approx(c.empirical_rate, rel=1e-9)
    assert _rate_of(theory) == pytest.approx(c.theoretical_rate, rel=1e-9)
    assert f"{c.empirical_rate:.4f}" in fit.get_label() and f"{c.rate_interval[0]:.4f}" in fit.get_label()
    assert f"{c.theoretical_rate:.4f}" in theory.get_label() and "x4" in theory.get_label()
    # the fit line lies on the data at the start of its window; the certified one is visibly apart
    k_fit, y_fit = fit.get_data()
    assert y_fit[0] == pytest.approx(c.ms_error[int(k_fit[0])])
    assert np.all(theory.get_ydata() / y_fit >= 3.0 * np.minimum(1.0, (c.theoretical_rate / c.empirical_rate) ** (2 * (k_fit - k_fit[0]))))
    assert "mscr" not in " ".join(ln.get_label() for ln in ax.get_lines()), "a raw LaTeX label in a legend"


def test_histograms_count_their_samples_and_use_typeset_labels(verified, ax):
    design, report = verified
    plots.plot_histograms(report, ax=ax, design=design, bins=30)
    a, b = report.audit_samples
    _common_checks(ax, len(a), "broadcasts")
    legend = _legend(ax)
    assert any(f"under y ({len(a)} samples)" == text for text in legend)
    assert any(text.startswith("under y'") and f"({len(b)} samples)" in text for text in legend)
    assert "$" in ax.get_xlabel(), "the broadcast is typeset, not raw text"
    assert f"k = {report.privacy.audit_step}" in ax.get_xlabel()
    assert len(ax.patches) == 60
    widths = {round(p.get_width(), 12) for p in ax.patches}
    assert len(widths) == 1, "both samples share the same bins"


def test_privacy_loss_bars_are_the_design_numbers_and_the_legend_covers_none(verified, ax):
    design, report = verified
    plots.plot_privacy_loss(design, ax=ax, report=report)
    ax.figure.canvas.draw()
    containers = ax.containers
    assert len(containers) == 2
    np.testing.assert_allclose([p.get_height() for p in containers[0]], design.epsilon_i_tight)
    np.testing.assert_allclose([p.get_height() for p in containers[1]], design.epsilon_i_paper[np.isfinite(design.epsilon_i_paper)])
    legend = _legend(ax)
    assert f"budget eps_star = {design.eps_star:g}" in legend
    assert any("Corollary 5" in text for text in legend)
    assert any(f"{report.privacy.worst_loss:.4g}" in text for text in legend)
    box = ax.get_legend().get_window_extent()
    for bars in containers:
        for bar in bars:
            assert not box.overlaps(bar.get_window_extent()), "the legend covers a bar"
    assert ax.get_ylabel() == "privacy loss epsilon_i" and ax.get_xlabel() == "agent i"


def test_privacy_loss_says_where_the_paper_does_not_apply(ax):
    ex = example1(rng=0)
    design = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=0.55, c=ex.c, m=ex.m, alpha=ex.alpha)
    assert not np.any(np.isfinite(design.epsilon_i_paper))  # l_i = 0.61 > g: the paper's corollary is silent
    plots.plot_privacy_loss(design, ax=ax)
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any("not applicable to any agent" in text for text in texts)
    assert len(ax.containers) == 1  # no paper bar is drawn


def test_figures_refuse_what_they_cannot_draw(ax):
    with pytest.raises(dp.DpdesignInputError):
        plots.plot_rate_fit({}, ax=ax)
    with pytest.raises(dp.DpdesignInputError):
        plots.plot_privacy_loss(object(), ax=ax)


def test_figures_name_the_design_a_report_carries(verified, ax):
    from types import SimpleNamespace

    design, report = verified
    carrying = SimpleNamespace(**vars(report), design=design)
    plots.plot_rate_fit(carrying, ax=ax)
    assert f"N = {design.network.N}, method = {design.method}" in ax.texts[0].get_text().replace("\n", " ")
