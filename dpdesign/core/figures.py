"""Figure helpers shared by every layer that draws (matplotlib is imported only when one draws)."""

from __future__ import annotations

from typing import Any

__all__ = ["new_axes"]


def new_axes(ax: Any = None, *, figsize: tuple[float, float] = (6.4, 4.0)) -> Any:
    """The given Axes, or the Axes of a new figure laid out by matplotlib's constrained layout."""
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=figsize, layout="constrained")
    return ax
