"""The one bracketed root search: the least x in a bracket at which a decreasing function is <= 0.

Every budget solve in dpdesign (the noise decay ``g_i`` that meets eps_star, fixed or
switching graphs) and the rate bisection of the switching accountant's Lyapunov LMI asks
the same question: for a decreasing ``phi`` with ``phi(lo) > 0 >= phi(hi)``, find an x near
the crossing with ``phi(x) <= 0``.  Like ``dp_accounting``'s ``calibrate_dp_mechanism`` the
answer must lie on the accepted side: a budget solve returns a g whose epsilon meets the
budget, not one within tolerance of it on either side.  ``scipy.optimize.brentq`` and
``toms748`` return a point near the root without saying on which side, so they do not do
this job; :func:`bracketed_root` keeps the bracket and returns its accepted end.

Two methods share the bracket bookkeeping and the stopping rule:

* ``"illinois"``: regula falsi with the Illinois modification (the retained end's value is
  halved when the same end moves twice), clipped inside the bracket so that it always
  shrinks; for a smooth phi (``log epsilon(g) - log eps_star``) it converges superlinearly;
* ``"bisect"``: the midpoint, using only the sign of phi; for predicates (an LMI is feasible
  or not) and where the sequence of points must not depend on phi's values.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from dpdesign.core.errors import DpdesignInputError, explain

__all__ = ["METHODS", "bracketed_root"]

#: The root search's methods, the default first.
METHODS = ("illinois", "bisect")
#: An Illinois step is kept this fraction of the bracket's width away from its ends.
_INSIDE = 1e-3


def bracketed_root(phi: Callable, lo, hi, *, xtol: float, ftol: float = 0.0, method: str = "illinois",
                   steps: int = 100) -> float | np.ndarray:
    """The accepted end of a shrinking bracket around the crossing of a decreasing ``phi``.

    Parameters
    ----------
    phi : the function, decreasing on the bracket.  For scalar ``lo`` and ``hi`` it is called
        as ``phi(x)`` with a float and returns a float.  For arrays (one bracket per entry,
        searched side by side) it is called as ``phi(x, rows)``: the points of the brackets
        still open and their indices, and returns one value per point.
    lo, hi : the bracket, ``lo < hi``, with ``phi(lo) > 0`` and ``phi(hi) <= 0`` assumed
        ("bisect" never evaluates the ends; "illinois" does, and returns ``hi`` unchanged
        where ``phi(hi) > 0`` after all).
    xtol : a bracket is closed when ``hi - lo <= xtol * hi``.
    ftol : "illinois" also closes a bracket when ``-ftol <= phi(hi) <= 0``.
    method : "illinois" (default) or "bisect" (:data:`METHODS`).
    steps : at most this many evaluations of phi per bracket after the ends.

    Returns
    -------
    float or ndarray
        ``hi`` of each final bracket: ``phi(hi) <= 0`` (or the given ``hi``), within the
        tolerances of the crossing.

    Examples
    --------
    >>> x = bracketed_root(lambda x: 2.0 - x * x, 0.0, 2.0, xtol=1e-12)
    >>> bool(2.0 - x * x <= 0.0) and abs(x - 2.0 ** 0.5) < 1e-11
    True
    """
    if method not in METHODS:
        raise DpdesignInputError(explain("method", f"one of {METHODS}", repr(method), "Use method='illinois' or 'bisect'."))
    scalar = np.ndim(lo) == 0 and np.ndim(hi) == 0
    lo = np.atleast_1d(np.asarray(lo, dtype=float)).copy()
    hi = np.atleast_1d(np.asarray(hi, dtype=float)).copy()
    evaluate = (lambda x, rows: np.array([float(phi(float(x[0])))])) if scalar else \
        (lambda x, rows: np.asarray(phi(x, rows), dtype=float).reshape(-1))
    everything = np.arange(lo.size)
    if method == "bisect":
        f_lo = f_hi = None
        open_ = hi - lo > xtol * hi
    else:
        f_lo, f_hi = evaluate(lo, everything), evaluate(hi, everything)
        # f_hi > 0 cannot happen for a correct bracket; return hi as given rather than a point that fails
        open_ = (f_hi <= 0) & (f_hi < -ftol) & (hi - lo > xtol * hi)
        side = np.zeros(lo.size, dtype=int)
    for _ in range(steps):
        rows = np.flatnonzero(open_)
        if rows.size == 0:
            break
        a, b = lo[rows], hi[rows]
        if method == "bisect":
            mid = 0.5 * (a + b)
        else:
            fa, fb = f_lo[rows], f_hi[rows]
            secant = np.isfinite(fa) & (fa > fb)
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                mid = np.where(secant, b - fb * (b - a) / (fb - fa), 0.5 * (a + b))
            width = b - a
            mid = np.clip(mid, a + _INSIDE * width, b - _INSIDE * width)
        f_mid = evaluate(mid, rows)
        accept = f_mid <= 0
        hi[rows] = np.where(accept, mid, b)
        lo[rows] = np.where(accept, a, mid)
        if method == "bisect":
            open_[rows] = hi[rows] - lo[rows] > xtol * hi[rows]
            continue
        # Illinois: an end that stays twice in a row has its value halved, so the secant moves off it
        was = side[rows]
        f_lo[rows] = np.where(accept, np.where(was == -1, 0.5 * f_lo[rows], f_lo[rows]), f_mid)
        f_hi[rows] = np.where(accept, f_mid, np.where(was == 1, 0.5 * f_hi[rows], f_hi[rows]))
        side[rows] = np.where(accept, -1, 1)
        open_[rows] = (f_hi[rows] < -ftol) & (hi[rows] - lo[rows] > xtol * hi[rows])
    return float(hi[0]) if scalar else hi
