"""Figure helpers shared by every layer that draws (matplotlib is imported only when one draws)."""

from __future__ import annotations

from typing import Any

__all__ = ["legend_below", "new_axes", "titled"]


def new_axes(ax: Any = None, *, figsize: tuple[float, float] = (6.4, 4.0)) -> Any:
    """The given Axes, or the Axes of a new figure laid out by matplotlib's constrained layout."""
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=figsize, layout="constrained")
    return ax


def _points_below_axes(tick_lines: int = 1, label_lines: int = 1) -> float:
    """Height in points of the x tick labels and the x label under an axes (from the rc settings).

    ``tick_lines`` and ``label_lines`` count the lines of the tallest tick label and of the x label
    (a tick label "10 agents\n(from 0)" is two lines high and pushes the x label down).
    """
    import matplotlib as mpl
    from matplotlib.font_manager import FontProperties

    rc = mpl.rcParams
    size = lambda key: FontProperties(size=rc[key]).get_size_in_points()
    return (rc["xtick.major.size"] + rc["xtick.major.pad"] + 1.3 * size("xtick.labelsize") * tick_lines
            + rc["axes.labelpad"] + 1.3 * size("axes.labelsize") * label_lines + 4.0)


def legend_below(ax: Any, handles: list | None = None, labels: list[str] | None = None, *, fontsize: float = 8,
                 **kwargs: Any) -> Any:
    """A legend under the axes' x label: it covers no data, and constrained layout makes room for it.

    Labels are wrapped to the axes' width and set in two columns only when they fit, so the
    legend stays inside the figure.

    Parameters
    ----------
    ax : matplotlib Axes
    handles, labels : optional
        As for ``ax.legend``; the axes' labelled artists by default.
    fontsize : float, default 8
    **kwargs : passed to ``ax.legend`` (e.g. ``title``).

    Returns
    -------
    matplotlib.legend.Legend
    """
    import textwrap

    from matplotlib.transforms import offset_copy

    if handles is None:
        handles, labels = ax.get_legend_handles_labels()
    width = ax.figure.get_figwidth() * ax.get_position().width * 72  # points
    chars = max(24, int(width / (0.52 * fontsize)) - 6)  # characters of this size that fit in one row
    labels = [textwrap.fill(t, chars) for t in labels]
    longest = max((len(line) for t in labels for line in t.splitlines()), default=0)
    ncol = 2 if len(labels) > 1 and 2 * longest + 8 < chars else 1
    ticks = [t.get_text() for t in ax.xaxis.get_ticklabels()] if ax.xaxis.get_tick_params().get("labelbottom", True) else []
    tick_lines = max((t.count("\n") + 1 for t in ticks if t), default=1)
    drop = _points_below_axes(tick_lines, ax.get_xlabel().count("\n") + 1) if ax.get_xlabel() or ticks else 4.0
    anchor = offset_copy(ax.transAxes, fig=ax.figure, y=-drop, units="points")
    return ax.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.0), bbox_transform=anchor,
                     fontsize=fontsize, ncol=ncol, **kwargs)


def titled(ax: Any, main: str, detail: str = "") -> None:
    """A bold title and, above the axes, a smaller wrapped line saying what was run and what it shows.

    Both are wrapped to the axes' width, so neither runs off the figure or into a
    neighbouring panel's title.
    """
    import textwrap

    width = max(30, int(16 * ax.figure.get_figwidth() * ax.get_position().width))  # characters that fit at 8 pt
    main = textwrap.fill(main, max(24, int(width * 0.8)))  # at 10 pt
    lines = len(textwrap.wrap(detail, width)) if detail else 0
    ax.set_title(main, fontsize=10, loc="left", pad=4 + 11 * (1 + lines) if detail else 6)
    if detail:
        ax.text(0.0, 1.02, textwrap.fill(detail, width), transform=ax.transAxes, fontsize=8, va="bottom", ha="left")
