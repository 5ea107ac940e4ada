"""Figures (matplotlib) that say what they show.

Every function takes ``ax=None`` (a new figure when None) and returns the Axes.  The
paper's Figs 2-7 come from a :class:`~dpdesign.analysis.verification.VerificationReport`: observation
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

from typing import Any

import numpy as np

from dpdesign.core.citations import for_observer
from dpdesign.core.figures import legend_below, new_axes, titled
from dpdesign.core.errors import DpdesignInputError, explain
from dpdesign.privacy.mechanism import Gaussian

__all__ = ["plot_observer_errors", "plot_consensus_errors", "plot_histograms", "plot_rate_fit", "plot_privacy_loss", "plot_tightness",
           "plot_spectrum", "plot_trajectories", "plot_paths"]

RATE_THEOREM = for_observer("Theorem", 2, "full", name=False)  # the paper's mean-square rate; Theorem 7 for the reduced observer


def _title(ax, main: str, detail: str) -> None:
    """A bold title and a smaller line that says what was run and what it shows (both wrapped to the axes)."""
    titled(ax, main, detail)


def _design_text(design: Any) -> str:
    if design is None:
        return ""
    return (f"{design.observer}-order observer, N = {design.network.N}, method = {design.method}, "
            f"claimed epsilon = {design.epsilon:.4g}; ")


def _rate_theorem(design: Any) -> str:
    return RATE_THEOREM if design is None else for_observer("Theorem", 2, design.observer, name=False)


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
    ax = new_axes(ax)
    err = np.asarray(report.consensus.observer_error, float)
    k = np.arange(err.size)
    ax.semilogy(k, err, color="C0", lw=2, label=f"Monte Carlo mean of {report.trials} runs")
    if design is not None:
        rho = float(design.rate_parts["observer"])
        _reference(ax, k, 10 * err[0], rho, f"slope rho_obs^(2k), rho_obs = {rho:.4g} (drawn x10 above)", color="k", ls="--", lw=1)
    ax.set(xlabel="step k", ylabel="E sum_i ||x_i(k) - xhat_i(k)||^2")
    _title(ax, "Observation error", f"{_design_text(design)}{report.trials} runs x {report.steps} steps; "
                                     "the estimates converge to the states")
    legend_below(ax)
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
    ax = new_axes(ax)
    c = report.consensus
    err = np.asarray(c.ms_error, float)
    k = np.arange(err.size)
    ax.semilogy(k, err, color="C0", lw=2, label=f"Monte Carlo mean of {report.trials} runs")
    if np.isfinite(c.theoretical_rate):
        _reference(ax, k, 10 * err[0], float(c.theoretical_rate),
                   f"slope rate^(2k), certified rate {c.theoretical_rate:.4g} ({_rate_theorem(design)}, drawn x10 above)",
                   color="k", ls="--", lw=1)
    else:  # runs on graphs the design was not certified for: nothing to compare with
        ax.plot([], [], " ", label="no certified rate for these graphs (measured only)")
    ax.set(xlabel="step k", ylabel="E sum_i ||x_i(k) - mean_j x_j(k)||^2")
    verdict = ("consensus holds" if c.holds else "consensus NOT shown") + (
        "; " + _rate_verdict(c) if np.isfinite(c.theoretical_rate) else "")
    _title(ax, "Consensus error", f"{_design_text(design)}{report.trials} runs x {report.steps} steps; {verdict}, "
                                   f"{100 * c.as_share:.0f}% of runs below {c.tolerance:.2g} at the end")
    legend_below(ax)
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
    ax = new_axes(ax)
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
    legend_below(ax)  # under the axes: inside, it would cover a peak
    return ax


def _rate_verdict(c: Any) -> str:
    """The report's own rate verdict (``c.rate_holds``), in words, with the transient allowance it used."""
    factor = float(getattr(c, "transient_factor", 1.0))
    allowance = f"claim x{factor:.4f} (transient bias) + {c.rate_tolerance:g}"
    return f"rate holds: fit's CI starts below {allowance}" if c.rate_holds else f"rate FAILS: fit's CI lies above {allowance}"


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
    ax = new_axes(ax)
    c = report.consensus
    ms = np.asarray(c.ms_error, float)
    k = np.arange(ms.size)
    first, end = (int(v) for v in getattr(c, "fit_steps", (0, 0)))
    if end <= first:  # a report without its fit window: verify's rule, second half up to the error's minimum
        end = int(np.argmin(np.where(np.isfinite(ms), ms, np.inf)))
        end = ms.size - 1 if end < 20 else end
        first = max(1, end // 2)
    window = k[first: end + 1]
    k0 = int(window[0])
    lo, hi = c.rate_interval
    ax.semilogy(k, ms, color="C0", lw=1.5, alpha=0.7, label=f"Monte Carlo mean of {report.trials} runs")
    ax.semilogy(window, ms[k0] * c.empirical_rate ** (2.0 * (window - k0)), color="C3", lw=2.5,
                label=f"fit on k = {k0}..{end} (log-linear, the verdict): rate {c.empirical_rate:.4f} (95% CI {lo:.4f}..{hi:.4f})")
    certified = bool(np.isfinite(c.theoretical_rate))
    if certified:
        ax.semilogy(window, 4 * ms[k0] * c.theoretical_rate ** (2.0 * (window - k0)), color="k", ls="--", lw=1.5,
                    label=f"certified rate {c.theoretical_rate:.4f} ({_rate_theorem(design)}), shifted x4")
    ax.set(xlabel="step k", ylabel="E sum_i ||x_i(k) - mean_j x_j(k)||^2")
    verdict = _rate_verdict(c)
    if not certified:
        verdict = "no certified rate for these graphs: measured only"
    _title(ax, "Convergence rate: fit against the certified rate",
           f"{_design_text(design)}{report.trials} runs x {report.steps} steps; {verdict}")
    legend_below(ax)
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
    ax = new_axes(ax)
    N = design.network.N
    i = np.arange(N)
    tight = np.asarray(design.epsilon_i_tight, float)
    paper = np.asarray(design.epsilon_i_paper, float)
    applies = np.isfinite(paper)
    extra = []  # legend entries without an artist in the axes
    ax.bar(i - 0.2, tight, width=0.4, color="C0", label=f"sound accountant (max {np.max(tight):.4g})")
    missing = "" if applies.all() else f"; not applicable to {int(np.sum(~applies))} of {N} agents"
    paper_label = f"paper's {for_observer('Corollary', 5, design.observer, name=False)}"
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
    marked, so a claim below the interval's left end is beaten by a pair.  For a Gaussian
    design every epsilon is at the design's delta (the pairs are ranked by their mu), and the
    title gives the median ``found mu / sound mu``.
    """
    ax = new_axes(ax)
    gaussian = isinstance(report.privacy.mechanism, Gaussian)
    rows = report.privacy.tightness
    x = np.arange(len(rows))
    lo = np.array([r.worst_found for r in rows])
    hi = np.array([r.sound_epsilon for r in rows])
    ax.vlines(x, lo, hi, lw=6, alpha=0.5, label="[worst pair found, sound epsilon]")
    # side by side: the three values are often equal to the eye, and would hide each other stacked
    ax.plot(x - 0.15, lo, "v", label="worst pair found")
    ax.plot(x + 0.15, hi, "^", label="sound epsilon (epsilon_i_tight)")
    ax.plot(x, [r.claimed_epsilon for r in rows], "k_", ms=22, mew=1.5, label="claimed epsilon_i")
    ax.set_xlim(-0.6, len(rows) - 0.4)
    ax.set_xticks(x, [f"agent {r.agents[0]}" if len(r.agents) == 1 else f"{len(r.agents)} agents\n(from {r.agents[0]})"
                      for r in rows])
    gaps = np.array([r.gap for r in rows])
    n = report.privacy.total_classes
    # Start the axis at 0 and drop matplotlib's offset notation: a 1e-9 gap drawn over the
    # whole axis would look like a wide interval.
    top = float(np.nanmax(np.r_[hi, [r.claimed_epsilon for r in rows]]))
    ax.set_ylim(0.0, 1.25 * top if np.isfinite(top) and top > 0 else 1.0)
    ax.ticklabel_format(axis="y", useOffset=False)
    if gaussian:
        ylabel = f"epsilon at delta = {report.privacy.delta:g} (privacy loss)"
        spread = f"median found/sound mu {np.median([r.mu_ratio for r in rows]):.4g}"
    else:
        ylabel, spread = "epsilon (privacy loss)", f"median gap {100 * np.median(gaps):.2g}%"
    ax.set(xlabel="agent class (agents that share one epsilon)", ylabel=ylabel,
           title=f"Tightness: the exact worst pair lies in [found, sound]\n{len(rows)} of {n} classes searched, {spread}")
    if len(rows) <= TIGHTNESS_TEXT_CLASSES:
        # Few classes: the three numbers are often equal to the eye, so they are also written out.
        import textwrap

        width = max(30, int(14 * ax.figure.get_figwidth() * ax.get_position().width))  # characters that fit at 8 pt
        ax.text(0.01, 0.98, "\n".join(textwrap.fill(_tightness_sentence(r, gaussian), width) for r in rows),
                transform=ax.transAxes, fontsize=8, va="top", ha="left")
    legend_below(ax)
    return ax


#: Up to this many agent classes, :func:`plot_tightness` also writes each class's numbers in the axes.
TIGHTNESS_TEXT_CLASSES = 3


def _tightness_sentence(row: Any, gaussian: bool) -> str:
    """One class in words: its agents, the claim, the pair found, the sound bound and the gap."""
    names = ", ".join(str(a) for a in row.agents[:4]) + (", ..." if len(row.agents) > 4 else "")
    who = f"agent {row.agents[0]}" if len(row.agents) == 1 else f"{len(row.agents)} agents ({names})"
    sound = f"sound mu {row.sound_mu:.5g} vs found mu {row.found_mu:.5g}" if gaussian else f"sound {row.sound_epsilon:.5g}"
    return (f"{who}: claimed {row.claimed_epsilon:.5g}, pair found {row.worst_found:.5g}, {sound}; "
            f"gap {100 * row.gap:.2g}% (how far the bound can lie above the truth)")


# --------------------------------------------------------------------------- spectrum and trajectories

#: Grid points per axis of the stability contour in :func:`plot_spectrum`.
STABILITY_GRID = 160


def _graphs_of(network: Any) -> list:
    """The graphs of a Network (one) or a SwitchingNetwork (all)."""
    return list(network.graphs) if hasattr(network, "graphs") else [network]


def _closed_polygon(region: np.ndarray) -> np.ndarray:
    """The region's vertices in angular order around their centre, closed (first vertex repeated)."""
    z = np.asarray(region, complex)
    z = z[np.argsort(np.angle(z - z.mean()))]
    return np.r_[z, z[:1]]


def plot_spectrum(design: Any, ax=None, *, contour: bool = True):
    """Nonzero Laplacian eigenvalues in the complex plane, the proven region, and where K makes consensus.

    Undirected graphs put their eigenvalues on the real axis and their region is the
    segment ``[lambda_2, lambda_N]``; directed graphs have complex eigenvalues and a
    polygon region.  A switching network draws every graph in its own colour.  With
    ``contour`` the curve ``rho(A - lambda B K) = 1`` (protocol coordinates) bounds the
    lambdas at which the consensus gain contracts: every region should lie inside it.

    Parameters
    ----------
    design : Design, Network or SwitchingNetwork
        A design (adds the stability contour of its K) or just a graph.
    ax : matplotlib Axes, optional
        Where to draw; a new figure when None.
    contour : bool, default True
        Draw the stability boundary of the design's K.

    Returns
    -------
    matplotlib.axes.Axes

    Raises
    ------
    DpdesignInputError
        ``design`` is neither a Design nor a graph.

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import networkx as nx
    >>> import dpdesign as dp
    >>> G = nx.DiGraph([(0, 1), (1, 2), (2, 0), (0, 2)])
    >>> ax = plot_spectrum(dp.as_network(G))
    >>> ax.get_xlabel(), ax.get_ylabel()
    ('Re lambda', 'Im lambda')
    """
    network = getattr(design, "network", design)
    if not (hasattr(network, "graphs") or hasattr(network, "region")):
        raise DpdesignInputError(explain("design", "a Design, Network or SwitchingNetwork", type(design).__name__,
                                         "Pass the result of dp.design_gains(...) or dp.as_network(graph)."))
    from matplotlib.legend_handler import HandlerTuple

    ax = new_axes(ax)
    graphs = _graphs_of(network)
    points, handles, labels = [], [], []
    for l, net in enumerate(graphs):
        colour = f"C{l % 10}"
        name = f"graph {l}: " if len(graphs) > 1 else ""
        eig = net.consensus_eigenvalues if net.eigenvalues is not None else np.zeros(0)
        eig = np.asarray(eig, complex)
        drawn = []
        # each line's gid names what it draws (the legend entries are per graph, so labels cannot)
        if eig.size:
            drawn += ax.plot(eig.real, eig.imag, "o", color=colour, ms=5, gid=f"{name}eigenvalues")
        region = np.asarray(net.region, complex)
        if net.directed:
            poly = _closed_polygon(region)
            drawn += ax.plot(poly.real, poly.imag, "-", color=colour, lw=1.2, gid=f"{name}region")
            shape = f"region of {region.size} vertices"
        else:
            drawn += ax.plot(region.real, np.zeros(region.size), "|-", color=colour, lw=2, ms=12, gid=f"{name}region")
            span = f"[{region.real.min():.3g}, {region.real.max():.3g}]"
            shape = span if len(graphs) > 1 else f"[lambda_2, lambda_N] = {span}"  # a switching set names it once, in the title
        # one legend entry per graph (its eigenvalues and its region together), so that the legend of a
        # switching set stays smaller than the plot
        handles.append(tuple(drawn))
        count = f"{eig.size} eigenvalues" + (" (computed)" if net.directed else "") if eig.size else ""
        labels.append(f"{name}{shape}" + (f", {count}" if count and len(graphs) == 1 else f" ({eig.size})" if count else ""))
        points.append(np.r_[eig, region])
    re, im = _box(np.concatenate(points))
    if contour and hasattr(design, "K"):
        _stability_contour(ax, design, re, im)
    ax.axhline(0, color="0.7", lw=0.6)
    ax.set(xlabel="Re lambda", ylabel="Im lambda", xlim=(re[0], re[-1]), ylim=(im[0], im[-1]))
    kind = "switching among %d graphs" % len(graphs) if len(graphs) > 1 else ("directed" if graphs[0].directed else "undirected")
    _title(ax, "Laplacian spectrum and consensus region", f"{_design_text(design) if hasattr(design, 'K') else ''}"
           f"N = {graphs[0].N}, {kind}; consensus needs every nonzero eigenvalue inside rho(A - lambda BK) < 1")
    # below the axes: inside, it would hide the top of a region
    extra_h, extra_l = ax.get_legend_handles_labels()  # the stability contour's entry, when drawn
    title = ("per graph: [lambda_2, lambda_N] (nonzero eigenvalues)" if len(graphs) > 1 and not graphs[0].directed else
             "per graph: region (nonzero eigenvalues)" if len(graphs) > 1 else None)
    legend_below(ax, handles + extra_h, labels + extra_l, handler_map={tuple: HandlerTuple(ndivide=None)}, title=title,
                 title_fontsize=8)
    return ax


def _box(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Grids of Re and Im covering the origin and every drawn point with a margin."""
    lo_re, hi_re = min(0.0, float(pts.real.min())), float(pts.real.max())
    width = hi_re - lo_re + 1e-9
    half = max(float(np.abs(pts.imag).max()), 0.3 * width)
    return (np.linspace(lo_re - 0.2 * width, hi_re + 0.3 * width, STABILITY_GRID),
            np.linspace(-1.3 * half, 1.3 * half, STABILITY_GRID))


def _stability_contour(ax, design: Any, re: np.ndarray, im: np.ndarray) -> None:
    """The level set ``rho(A - lambda B K) = 1`` over the box."""
    from dpdesign.model.protocol import protocol_pair

    A, B, _ = protocol_pair(design.system, design.coordinates if design.observer == "reduced" else None)
    BK = B @ np.asarray(design.K, float)
    lam = re[None, :] + 1j * im[:, None]
    stack = A[None] - lam.reshape(-1, 1, 1) * BK[None]
    rho = np.max(np.abs(np.linalg.eigvals(stack)), axis=-1).reshape(lam.shape)
    if rho.min() < 1 < rho.max():
        ax.contour(re, im, rho, levels=[1.0], colors="k", linestyles="--", linewidths=1)
        ax.plot([], [], "k--", lw=1, label="rho(A - lambda BK) = 1 (inside: consensus mode stable)")


def plot_trajectories(sim: Any, ax=None, *, trial: int = 0, coordinate: int = 0, design: Any = None):
    """Every recorded agent's state coordinate over time in one run, with the switching signal below it.

    Parameters
    ----------
    sim : Simulation
        From :func:`dpdesign.simulate` with ``record="all"``.
    ax : matplotlib Axes, optional
        Where to draw; a new figure when None.  When the run switched, a strip showing
        the active graph ``sigma(k)`` is added below it (sharing the step axis).
    trial, coordinate : int
        Which run and which state coordinate.
    design : Design, optional
        Names the design in the title.

    Returns
    -------
    matplotlib.axes.Axes
        The trajectory axes (the strip, when drawn, is ``ax.switching_strip``).

    Raises
    ------
    DpdesignInputError
        No recorded states (``record="stats"``), or a trial or coordinate out of range.

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import networkx as nx
    >>> import dpdesign as dp
    >>> from dpdesign.examples import example1
    >>> from dpdesign.model.switching import as_switching_network
    >>> ex = example1()
    >>> d = dp.analyze(ex.A, ex.B, ex.C, ex.graph, K=ex.K, L=ex.L, g=ex.g, c=ex.c, m=ex.m, alpha=ex.alpha)
    >>> sim = dp.simulate(d, steps=20, trials=1, rng=0, switching=as_switching_network([ex.graph, nx.complete_graph(10)]))
    >>> ax = plot_trajectories(sim)
    >>> ax.switching_strip.get_ylabel()
    'sigma(k)'
    """
    x = getattr(sim, "x", None)
    if x is None:
        raise DpdesignInputError(explain("sim", "a Simulation with recorded states (record='all')",
                                         "no states" if hasattr(sim, "consensus_ms") else type(sim).__name__,
                                         "Run dp.simulate(design, record='all', ...)."))
    steps1, Na, T, n = x.shape
    for name, value, size in (("trial", trial, T), ("coordinate", coordinate, n)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 0 <= value < size:
            raise DpdesignInputError(explain(name, f"an integer in 0..{size - 1}", repr(value), f"Pass {name}=0."))
    ax = new_axes(ax)
    k = np.arange(steps1)
    for i in range(Na):
        ax.plot(k, x[:, i, trial, coordinate], lw=1, color=f"C{i % 10}", label=f"agent {i}" if i < 8 else None)
    ax.set(xlabel="step k", ylabel=f"x_i(k), coordinate {coordinate}")
    seq = getattr(sim, "switching", None)
    detail = f"{_design_text(design)}run {trial} of {T}, {Na} agents recorded"
    if seq is not None:
        sigma = np.asarray(seq)[trial]
        count = sim.graphs.count if getattr(sim, "graphs", None) is not None else int(sigma.max()) + 1
        # tall enough for one readable tick label per graph (about 0.06 of the axes each)
        height = 0.06 * count + 0.04
        strip = ax.inset_axes([0.0, -0.05 - height, 1.0, height], sharex=ax)
        strip.step(np.arange(sigma.size), sigma, where="post", color="k", lw=1)
        strip.set_yticks(range(count))
        strip.set_ylim(-0.5, count - 0.5)
        strip.set_ylabel("sigma(k)", fontsize=8)
        strip.tick_params(labelsize=7)
        ax.tick_params(labelbottom=False)
        ax.set_xlabel("")
        strip.set_xlabel("step k")
        ax.switching_strip = strip
        detail += f"; switching among {count} graphs (strip: the active graph sigma(k))"
    _title(ax, "State trajectories", detail)
    # beside the axes: below them sits the switching strip, inside they would cover a trajectory
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return ax


def plot_paths(positions: Any, graph: Any, ax=None, *, design: Any = None):
    """Planar paths of the agents in one run (x at the start, o at the end) and the graph's edges at the end.

    Parameters
    ----------
    positions : array_like, (steps + 1, N, 2)
        Each agent's planar position over time (e.g. a formation's slot plus its agreed state).
    graph : networkx.Graph or networkx.DiGraph
        Drawn between the final positions; a directed edge ``j -> i`` (i hears j) as an arrow.
    ax : matplotlib Axes, optional
        Where to draw; a new figure when None.
    design : Design, optional
        Names the design in the title.

    Returns
    -------
    matplotlib.axes.Axes

    Raises
    ------
    DpdesignInputError
        ``positions`` is not a (steps + 1, N, 2) array of finite numbers.

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import networkx as nx
    >>> ax = plot_paths(np.zeros((3, 4, 2)) + np.arange(4)[None, :, None], nx.cycle_graph(4))
    >>> ax.get_xlabel()
    'position 1'
    """
    xy = np.asarray(positions, dtype=float)
    if xy.ndim != 3 or xy.shape[2] != 2 or not np.all(np.isfinite(xy)):
        raise DpdesignInputError(explain("positions", "a (steps + 1, N, 2) array of finite positions", f"shape {xy.shape}",
                                         "Pass one planar position per agent and step, e.g. run.x[:, :, 0, [0, 2]]."))
    ax = new_axes(ax)
    N = xy.shape[1]
    for i in range(N):
        colour = f"C{i % 10}"
        ax.plot(xy[:, i, 0], xy[:, i, 1], lw=1, color=colour)
        ax.plot(*xy[-1, i], "o", ms=7, color=colour)
        ax.plot(*xy[0, i], "x", color="0.5")
    arrow = "->" if graph.is_directed() else "-"
    for j, i in graph.edges:
        ax.annotate("", xy=xy[-1, i], xytext=xy[-1, j], arrowprops=dict(arrowstyle=arrow, color="0.6", lw=0.8))
    ax.set_aspect("equal", adjustable="datalim")
    ax.set(xlabel="position 1", ylabel="position 2")
    edges = "sensing edges j -> i (i hears j)" if graph.is_directed() else "links"
    _title(ax, "Paths of one noisy run", f"{_design_text(design)}{N} agents: x start, o end; grey: {edges} at the end")
    return ax
