"""Figures (matplotlib) that say what they show.

Every function takes ``ax=None`` (a new figure when None) and returns the Axes.  The
paper's Figs 2-7 come from a :class:`~dpdesign.verify.VerificationReport`: observation
errors, consensus errors and histograms of agent 0's broadcasts under adjacent outputs;
dpdesign adds the rate fit and the per-agent privacy loss.  Each title names what was
run (the design, when given as ``design=``, and the number of Monte Carlo runs) and each
legend entry names the data it draws, with its numbers, so a figure read alone still
says what it proves.

Examples
--------
>>> import matplotlib
>>> matplotlib.use("Agg")
>>> import dpdesign as dp
>>> from dpdesign.examples import example1
>>> from dpdesign import plots
>>> ex = example1(rng=0)
>>> design = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha)
>>> ax = plots.plot_privacy_loss(design)
>>> ax.get_ylabel()
'privacy loss epsilon_i'
"""

from __future__ import annotations

import textwrap
from typing import Any

import numpy as np

from .errors import DpdesignInputError, explain

__all__ = ["plot_observer_errors", "plot_consensus_errors", "plot_histograms", "plot_rate_fit", "plot_privacy_loss", "plot_tightness"]

RATE_THEOREM = "Theorem 2"  # the paper's mean-square rate (Theorem 7 for the reduced observer)


def _axes(ax=None):
    """The given Axes, or a new figure's."""
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=(6.4, 4.0))
    return ax


def _title(ax, main: str, detail: str) -> None:
    """A bold title and a smaller line that says what was run and what it shows."""
    width = max(40, int(16 * ax.figure.get_figwidth() * ax.get_position().width))  # characters that fit at 8 pt
    ax.set_title(main, fontsize=10, loc="left", pad=4 + 11 * (1 + len(textwrap.wrap(detail, width))) if detail else 6)
    if detail:
        ax.text(0.0, 1.02, textwrap.fill(detail, width), transform=ax.transAxes, fontsize=8, va="bottom", ha="left")


def _design_text(design: Any) -> str:
    if design is None:
        return ""
    return (f"{design.observer}-order observer, N = {design.network.N}, method = {design.method}, "
            f"claimed epsilon = {design.epsilon:.4g}; ")


def _rate_theorem(design: Any) -> str:
    return "Theorem 7" if design is not None and design.observer == "reduced" else RATE_THEOREM


def _require_report(report: Any, design: Any = None) -> Any:
    """Check the report at the door; return the design to name (given, or the report's own if it keeps one)."""
    if not hasattr(report, "consensus") or not hasattr(report, "trials"):
        raise DpdesignInputError(explain("report", "a VerificationReport from dpdesign.verify", type(report).__name__,
                                         "Pass the result of dp.verify(design, ...)."))
    return design if design is not None else getattr(report, "design", None)


def _reference(ax, k: np.ndarray, start: float, rate: float, label: str, **style) -> None:
    """The line ``start * rate^(2k)``: the slope a mean-square error with that rate has."""
    ax.semilogy(k, start * rate ** (2.0 * k), **style, label=label)


def plot_observer_errors(report: Any, ax=None, *, design: Any = None):
    """Mean-square observation error ``E sum_i ||x_i - xhat_i||^2`` per step (the paper's Figs 2 and 5).

    Parameters
    ----------
    report : VerificationReport
        From :func:`dpdesign.verify`.
    ax : matplotlib Axes, optional
        Where to draw; a new figure when None.
    design : Design, optional
        The verified design: adds the slope ``rho_obs^(2k)`` of the observer's radius and
        names the design in the title.

    Returns
    -------
    matplotlib.axes.Axes
    """
    design = _require_report(report, design)
    ax = _axes(ax)
    err = np.asarray(report.consensus.observer_error, float)
    k = np.arange(err.size)
    ax.semilogy(k, err, color="C0", lw=2, label=f"Monte Carlo mean of {report.trials} runs")
    if design is not None:
        rho = float(design.rate_parts["observer"])
        _reference(ax, k, 10 * err[0], rho, f"slope rho_obs^(2k), rho_obs = {rho:.4g} (drawn x10 above)", color="k", ls="--", lw=1)
    ax.set(xlabel="step k", ylabel="E sum_i ||x_i(k) - xhat_i(k)||^2")
    _title(ax, "Observation error", f"{_design_text(design)}{report.trials} runs x {report.steps} steps; "
                                     "the estimates converge to the states")
    ax.legend(fontsize=8, loc="lower left")
    return ax


def plot_consensus_errors(report: Any, ax=None, *, design: Any = None):
    """Mean-square consensus error ``E sum_i ||x_i - mean x||^2`` per step (the paper's Figs 3 and 6).

    Parameters
    ----------
    report : VerificationReport
        From :func:`dpdesign.verify`.
    ax : matplotlib Axes, optional
        Where to draw; a new figure when None.
    design : Design, optional
        Names the design in the title.

    Returns
    -------
    matplotlib.axes.Axes
    """
    design = _require_report(report, design)
    ax = _axes(ax)
    c = report.consensus
    err = np.asarray(c.ms_error, float)
    k = np.arange(err.size)
    ax.semilogy(k, err, color="C0", lw=2, label=f"Monte Carlo mean of {report.trials} runs")
    _reference(ax, k, 10 * err[0], float(c.theoretical_rate),
               f"slope rate^(2k), certified rate {c.theoretical_rate:.4g} ({_rate_theorem(design)}, drawn x10 above)",
               color="k", ls="--", lw=1)
    ax.set(xlabel="step k", ylabel="E sum_i ||x_i(k) - mean_j x_j(k)||^2")
    verdict = "consensus holds" if c.holds else "consensus NOT shown"
    _title(ax, "Consensus error", f"{_design_text(design)}{report.trials} runs x {report.steps} steps; {verdict}, "
                                   f"{100 * c.as_share:.0f}% of runs below {c.tolerance:.2g} at the end")
    ax.legend(fontsize=8, loc="lower left")
    return ax


def plot_histograms(report: Any, ax=None, bins: int = 40, *, design: Any = None):
    """Histograms of agent 0's first broadcast coordinate under adjacent outputs (the paper's Figs 4 and 7).

    Parameters
    ----------
    report : VerificationReport
        From :func:`dpdesign.verify`, with the audit's broadcast samples.
    ax : matplotlib Axes, optional
        Where to draw; a new figure when None.
    bins : int, default 40
        Histogram bins (shared by both samples).
    design : Design, optional
        Names the design in the title.

    Returns
    -------
    matplotlib.axes.Axes

    Raises
    ------
    DpdesignInputError
        The report carries no broadcast samples.
    """
    design = _require_report(report, design)
    samples = getattr(report, "audit_samples", ())
    if len(samples) != 2:
        raise DpdesignInputError(explain("report", "a VerificationReport with audit_samples (two arrays)",
                                         f"{len(samples)} arrays", "Run dp.verify with its default audit."))
    ax = _axes(ax)
    a, b = (np.asarray(s, float).ravel() for s in samples)
    step = getattr(report.privacy, "audit_step", None)
    at = "" if step is None else f" at k = {step}"
    edges = np.histogram_bin_edges(np.r_[a, b], bins=bins)
    ax.hist(a, bins=edges, alpha=0.55, density=True, color="C0", label=f"under y ({a.size} samples)")
    ax.hist(b, bins=edges, alpha=0.55, density=True, color="C1",
            label=f"under y' = y + m alpha^k on agent 0 ({b.size} samples)")
    ax.set(xlabel=rf"broadcast $\theta_0^a(k)$ (first coordinate of agent 0){at}", ylabel="density")
    p = report.privacy
    _title(ax, "Broadcasts under adjacent outputs",
           f"{_design_text(design)}{a.size} broadcasts under each; audit lower bound {p.audit_lower:.3g} <= claimed epsilon {p.claimed_epsilon:.4g}: "
           "the two distributions overlap")
    ax.legend(fontsize=8, loc="upper right")
    return ax


def plot_rate_fit(report: Any, ax=None, *, design: Any = None):
    """Mean-square consensus error with the fitted rate and the certified rate, kept apart.

    The fitted line is drawn over the fit window in the data; the certified-rate line has
    the same anchor shifted up by a factor 4 so that two nearly equal slopes stay visible
    side by side (the legend says so and gives both numbers with the fit's 95% interval).

    Parameters
    ----------
    report : VerificationReport
        From :func:`dpdesign.verify`.
    ax : matplotlib Axes, optional
        Where to draw; a new figure when None.
    design : Design, optional
        Names the design in the title.

    Returns
    -------
    matplotlib.axes.Axes
    """
    design = _require_report(report, design)
    ax = _axes(ax)
    c = report.consensus
    ms = np.asarray(c.ms_error, float)
    k = np.arange(ms.size)
    end = int(np.argmin(np.where(np.isfinite(ms), ms, np.inf)))
    end = ms.size - 1 if end < 20 else end  # the fit window of verify: second half, up to the error's minimum
    window = k[end // 2: end + 1]
    k0 = int(window[0])
    lo, hi = c.rate_interval
    ax.semilogy(k, ms, color="C0", lw=1.5, alpha=0.7, label=f"Monte Carlo mean of {report.trials} runs")
    ax.semilogy(window, ms[k0] * c.empirical_rate ** (2.0 * (window - k0)), color="C3", lw=2.5,
                label=f"fit on k = {k0}..{end}: rate {c.empirical_rate:.4f} (95% CI {lo:.4f}..{hi:.4f})")
    ax.semilogy(window, 4 * ms[k0] * c.theoretical_rate ** (2.0 * (window - k0)), color="k", ls="--", lw=1.5,
                label=f"certified rate {c.theoretical_rate:.4f} ({_rate_theorem(design)}), shifted x4")
    ax.set(xlabel="step k", ylabel="E sum_i ||x_i(k) - mean_j x_j(k)||^2")
    inside = lo <= c.theoretical_rate <= hi
    verdict = "certified rate inside the fit's interval" if inside else (
        "measured faster than certified" if hi < c.theoretical_rate else "measured SLOWER than certified")
    _title(ax, "Convergence rate: fit against the certified rate",
           f"{_design_text(design)}{report.trials} runs x {report.steps} steps; {verdict}")
    ax.legend(fontsize=8, loc="lower left")
    return ax


def plot_privacy_loss(design: Any, ax=None, *, report: Any = None):
    """Per-agent epsilon_i under the sound accountant and the paper's closed form.

    The top of the axes is kept free for the legend, so it never hides a bar; agents
    where the paper's corollary does not apply get no paper bar and are counted in its
    legend entry.

    Parameters
    ----------
    design : Design
        From :func:`dpdesign.design_gains` or :func:`dpdesign.analyze`.
    ax : matplotlib Axes, optional
        Where to draw; a new figure when None.
    report : VerificationReport, optional
        Adds the loss of the worst adjacent pair the verifier found, at its agent.

    Returns
    -------
    matplotlib.axes.Axes
    """
    if not hasattr(design, "epsilon_i_tight"):
        raise DpdesignInputError(explain("design", "a Design", type(design).__name__, "Pass the result of dp.design_gains(...)."))
    ax = _axes(ax)
    N = design.network.N
    i = np.arange(N)
    tight = np.asarray(design.epsilon_i_tight, float)
    paper = np.asarray(design.epsilon_i_paper, float)
    applies = np.isfinite(paper)
    extra = []  # legend entries without an artist in the axes
    ax.bar(i - 0.2, tight, width=0.4, color="C0", label=f"sound accountant (max {np.max(tight):.4g})")
    missing = "" if applies.all() else f"; not applicable to {int(np.sum(~applies))} of {N} agents"
    paper_label = f"paper's Corollary {'5' if design.observer == 'full' else '10'}"
    if applies.any():
        ax.bar(i[applies] + 0.2, paper[applies], width=0.4, color="C1",
               label=f"{paper_label} (max {np.max(paper[applies]):.4g}){missing}")
    else:  # no bar to draw: a hatched proxy in the legend says why
        from matplotlib.patches import Patch

        extra.append((Patch(facecolor="white", edgecolor="C1", hatch="///", lw=1), f"{paper_label}: not applicable to any agent"))
    if design.eps_star:
        ax.axhline(design.eps_star, color="k", ls="--", lw=1, label=f"budget eps_star = {design.eps_star:g}")
    if report is not None:
        p = report.privacy
        ax.plot([p.worst_agent - 0.2], [p.worst_loss], "kv", ms=7,
                label=f"worst adjacent pair found: {p.worst_loss:.4g} (agent {p.worst_agent})")
    ax.set(xlabel="agent i", ylabel="privacy loss epsilon_i")
    ax.set_xticks(i if N <= 30 else np.linspace(0, N - 1, 11).round().astype(int))
    shown = [tight, paper[applies], [design.eps_star or 0.0], [report.privacy.worst_loss if report is not None else 0.0]]
    top = max(float(np.max(np.concatenate([np.ravel(x) for x in shown]))), 1e-12)
    ax.set_ylim(0, top / 0.6)  # the top 40% stays free for the legend, so it never covers a bar
    handles, labels = ax.get_legend_handles_labels()
    wide = ax.figure.get_figwidth() * ax.get_position().width > 5.5  # inches: room for two columns
    ax.legend(handles + [h for h, _ in extra], labels + [t for _, t in extra], fontsize=8, loc="upper center",
              ncol=2 if wide else 1)
    _title(ax, "Privacy loss per agent", f"{_design_text(design)}accountant = {design.accountant}")
    return ax


def plot_tightness(report, ax=None):
    """The tightness certificate: per agent class, the interval [worst pair found, sound epsilon].

    The exact worst adjacent pair of each class lies in its interval; the claimed epsilon is
    marked, so a claim below the interval's left end is beaten by a pair.
    """
    ax = _axes(ax)
    rows = report.privacy.tightness
    x = np.arange(len(rows))
    lo = np.array([r.worst_found for r in rows])
    hi = np.array([r.sound_epsilon for r in rows])
    ax.vlines(x, lo, hi, lw=6, alpha=0.5, label="[worst pair found, sound epsilon]")
    ax.plot(x, lo, "v", label="worst pair found")
    ax.plot(x, hi, "^", label="sound epsilon (epsilon_i_tight)")
    ax.plot(x, [r.claimed_epsilon for r in rows], "k_", ms=14, label="claimed epsilon_i")
    ax.set_xticks(x, [f"{r.agents[0]}" + ("+" if len(r.agents) > 1 else "") for r in rows])
    gaps = np.array([r.gap for r in rows])
    n = report.privacy.total_classes
    # Start the axis at 0 and drop matplotlib's offset notation: a 1e-9 gap drawn over the
    # whole axis would look like a wide interval.
    top = float(np.nanmax(np.r_[hi, [r.claimed_epsilon for r in rows]]))
    ax.set_ylim(0.0, 1.25 * top if np.isfinite(top) and top > 0 else 1.0)
    ax.ticklabel_format(axis="y", useOffset=False)
    ax.set(xlabel="agent class (first agent)", ylabel="epsilon (privacy loss)",
           title=f"Tightness: the exact worst pair lies in [found, sound]\n"
                 f"{len(rows)} of {n} classes searched, median gap {100 * np.median(gaps):.2g}%")
    ax.legend(fontsize="small", loc="lower right")
    return ax
