"""Argument checks shared by the modules that meet user input.

Each function either returns a clean value or raises a :mod:`dpdesign.errors` error
whose message names the argument; nothing from numpy reaches the user.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .errors import DpdesignInputError, explain

__all__ = [
    "as_matrix",
    "positive_finite",
    "open_unit_interval",
    "per_agent",
    "choice",
    "as_rng",
]


def _describe(value: Any) -> str:
    if isinstance(value, np.ndarray):
        return f"array of shape {value.shape} and dtype {value.dtype}"
    text = repr(value)
    return text if len(text) < 60 else text[:57] + "..."


def as_matrix(name: str, value: Any, *, rows: int | None = None, cols: int | None = None) -> np.ndarray:
    """Return ``value`` as a finite 2-D float array, checking its shape.

    A 1-D input is read as a column for ``B``/``L``-like arguments only when
    ``cols == 1``; scalars become 1 x 1 matrices.
    """
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise DpdesignInputError(
            explain(name, "a numeric matrix", _describe(value), f"Pass {name} as a list of lists or a numpy array of numbers.")
        ) from None
    if arr.ndim == 0:
        arr = arr.reshape(1, 1)
    elif arr.ndim == 1:
        arr = arr.reshape(-1, 1) if cols == 1 else arr.reshape(1, -1)
    if arr.ndim != 2:
        raise DpdesignInputError(
            explain(name, "a 2-D matrix", f"an array with {arr.ndim} dimensions", f"Reshape {name} to rows x columns.")
        )
    if arr.size == 0:
        raise DpdesignInputError(explain(name, "a non-empty matrix", f"shape {arr.shape}", f"Give {name} at least one entry."))
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise DpdesignInputError(
            explain(name, "finite entries", f"{arr[tuple(bad)]} at index {tuple(int(i) for i in bad)}", f"Replace NaN/inf entries of {name}.")
        )
    if rows is not None and arr.shape[0] != rows:
        raise DpdesignInputError(explain(name, f"{rows} rows", f"shape {arr.shape}", f"Give {name} {rows} rows."))
    if cols is not None and arr.shape[1] != cols:
        raise DpdesignInputError(explain(name, f"{cols} columns", f"shape {arr.shape}", f"Give {name} {cols} columns."))
    return arr


def positive_finite(name: str, value: Any) -> float:
    """Return ``value`` as a positive finite float."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise DpdesignInputError(explain(name, "a positive finite number", _describe(value), f"Pass {name} as a number > 0.")) from None
    if not np.isfinite(x) or x <= 0:
        raise DpdesignInputError(explain(name, "a positive finite number", repr(x), f"Pass {name} > 0 and finite."))
    return x


def open_unit_interval(name: str, value: Any) -> float:
    """Return ``value`` as a float strictly inside (0, 1)."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise DpdesignInputError(explain(name, "a number in (0, 1)", _describe(value), f"Pass {name} strictly between 0 and 1.")) from None
    if not (0.0 < x < 1.0):
        raise DpdesignInputError(explain(name, "a number in (0, 1)", repr(x), f"Pass {name} strictly between 0 and 1."))
    return x


def per_agent(name: str, value: Any, n_agents: int, *, check=positive_finite) -> np.ndarray:
    """Broadcast a scalar or length-N sequence to a length-N float array, each entry checked."""
    if np.ndim(value) == 0:
        return np.full(n_agents, check(name, value))
    try:
        arr = np.asarray(value, dtype=float).ravel()
    except (TypeError, ValueError):
        raise DpdesignInputError(explain(name, f"a number or {n_agents} numbers", _describe(value), f"Pass {name} as a scalar or a length-{n_agents} list.")) from None
    if arr.size != n_agents:
        raise DpdesignInputError(
            explain(name, f"a number or {n_agents} numbers (one per agent)", f"{arr.size} values", f"Pass {name} as a scalar or a length-{n_agents} list.")
        )
    for i, x in enumerate(arr):
        check(f"{name}[{i}]", x)
    return arr


def choice(name: str, value: Any, options: Sequence[str]) -> str:
    """Check that ``value`` is one of ``options``."""
    if not isinstance(value, str) or value not in options:
        raise DpdesignInputError(
            explain(name, "one of " + ", ".join(repr(o) for o in options), _describe(value), f"Pick one of the listed values for {name}.")
        )
    return value


def as_rng(rng: Any) -> np.random.Generator:
    """Return a Generator from None, an int seed, a SeedSequence or a Generator (scikit-learn habit)."""
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None or isinstance(rng, (int, np.integer, np.random.SeedSequence)):
        if isinstance(rng, (int, np.integer)) and rng < 0:
            raise DpdesignInputError(explain("rng", "None, a non-negative int or a numpy Generator", repr(rng), "Pass a seed >= 0."))
        return np.random.default_rng(rng)
    raise DpdesignInputError(explain("rng", "None, an int seed or a numpy Generator", _describe(rng), "Pass rng=0 or rng=np.random.default_rng(0)."))
