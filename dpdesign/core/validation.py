"""Argument checks shared by the modules that meet user input.

Each function either returns a clean value or raises a :mod:`dpdesign.core.errors` error
whose message names the argument; nothing from numpy reaches the user.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Sequence
from typing import Any

import numpy as np

from dpdesign.core.errors import DpdesignInputError, explain

__all__ = [
    "as_matrix",
    "describe",
    "positive_finite",
    "open_unit_interval",
    "per_agent",
    "choice",
    "integer",
    "readonly",
    "as_rng",
    "writable_path",
    "require_module",
]


def describe(value: Any) -> str:
    """A short description of a value for an error's 'found' part (an array by its shape and dtype)."""
    if isinstance(value, np.ndarray):
        return f"array of shape {value.shape} and dtype {value.dtype}"
    text = repr(value)
    return text if len(text) < 60 else text[:57] + "..."


def as_matrix(name: str, value: Any, *, rows: int | None = None, cols: int | None = None) -> np.ndarray:
    """Return ``value`` as a finite 2-D float array, checking its shape.

    A 1-D input is read as a column for ``B``/``L``-like arguments only when
    ``cols == 1``; scalars become 1 x 1 matrices.
    """
    arr = _real_array(name, value, "a numeric matrix", f"Pass {name} as a list of lists or a numpy array of numbers.")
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


def _real_array(name: str, value: Any, expected: str, fix: str) -> np.ndarray:
    """``value`` as a float array; strings, None, objects, ragged nests and complex numbers are refused.

    Complex input is refused even with a zero imaginary part (``2 + 0j``), as a complex
    networkx weight is: dpdesign's models are real, and a complex value is a slip upstream.
    """
    if value is None or isinstance(value, (str, bytes)):
        raise DpdesignInputError(explain(name, expected, describe(value), fix))
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):  # ValueError: a ragged nest of lists
        raise DpdesignInputError(explain(name, expected + " (rows of equal length)", describe(value), fix)) from None
    if arr.dtype.kind == "c":
        raise DpdesignInputError(explain(name, expected + " (real)", f"complex {describe(value)}",
                                         f"Pass the real {name} (e.g. its .real); dpdesign's models are real."))
    if arr.dtype.kind not in "biuf":
        raise DpdesignInputError(explain(name, expected, describe(value), fix))
    arr = np.array(arr, dtype=float)
    return arr


def _real_scalar(name: str, value: Any, expected: str, fix: str) -> float:
    """A real number: a 0-d value, never a one-element list or array (those are refused)."""
    if isinstance(value, (bool, np.bool_)):
        raise DpdesignInputError(explain(name, expected, repr(value), fix))
    arr = _real_array(name, value, expected, fix)
    if arr.ndim != 0:
        raise DpdesignInputError(explain(name, expected + " (a single number, not a list)", describe(value), fix))
    return float(arr)


def positive_finite(name: str, value: Any) -> float:
    """Return ``value`` as a positive finite float (strings, booleans and complex numbers are refused)."""
    x = _real_scalar(name, value, "a positive finite number", f"Pass {name} as a number > 0.")
    if not np.isfinite(x) or x <= 0:
        raise DpdesignInputError(explain(name, "a positive finite number", repr(x), f"Pass {name} > 0 and finite."))
    return x


def open_unit_interval(name: str, value: Any) -> float:
    """Return ``value`` as a float strictly inside (0, 1)."""
    x = _real_scalar(name, value, "a number in (0, 1)", f"Pass {name} strictly between 0 and 1.")
    if not (0.0 < x < 1.0):
        raise DpdesignInputError(explain(name, "a number in (0, 1)", repr(x), f"Pass {name} strictly between 0 and 1."))
    return x


def per_agent(name: str, value: Any, n_agents: int, *, check=positive_finite) -> np.ndarray:
    """Broadcast a scalar or length-N sequence to a length-N float array, each entry checked."""
    arr = _real_array(name, value, f"a number or {n_agents} numbers", f"Pass {name} as a scalar or a length-{n_agents} list.")
    if arr.ndim == 0:
        return np.full(n_agents, check(name, value))
    arr = _real_array(name, value, f"a number or {n_agents} numbers", f"Pass {name} as a scalar or a length-{n_agents} list.")
    if arr.ndim != 1:
        raise DpdesignInputError(
            explain(name, f"a number or a 1-D list of {n_agents} numbers", f"an array of shape {arr.shape}", f"Pass {name} as a scalar or a length-{n_agents} list.")
        )
    if arr.size != n_agents:
        raise DpdesignInputError(
            explain(name, f"a number or {n_agents} numbers (one per agent)", f"{arr.size} values", f"Pass {name} as a scalar or a length-{n_agents} list.")
        )
    for i, x in enumerate(arr):
        check(f"{name}[{i}]", x)
    return arr


def integer(name: str, value: Any, *, minimum: int = 1, maximum: int | None = None, fix: str | None = None) -> int:
    """Return ``value`` as an int in [minimum, maximum]: the one integer check of dpdesign.

    Booleans, floats (even whole ones) and strings are refused with a message that names
    ``name``, the range expected and what was found; ``fix`` replaces the default advice.
    """
    ok = isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))
    if not ok or value < minimum or (maximum is not None and value > maximum):
        span = f">= {minimum}" if maximum is None else f"in [{minimum}, {maximum}]"
        raise DpdesignInputError(explain(name, f"an integer {span}", describe(value), fix or f"Pass {name} as an integer {span}."))
    return int(value)


def readonly(a: Any) -> np.ndarray:
    """A read-only float copy: arrays kept in a frozen result must keep describing what it certified."""
    out = np.array(a, dtype=float)
    out.setflags(write=False)
    return out


def choice(name: str, value: Any, options: Sequence[str]) -> str:
    """Check that ``value`` is one of ``options``."""
    if not isinstance(value, str) or value not in options:
        raise DpdesignInputError(
            explain(name, "one of " + ", ".join(repr(o) for o in options), describe(value), f"Pick one of the listed values for {name}.")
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
    raise DpdesignInputError(explain("rng", "None, an int seed or a numpy Generator", describe(rng), "Pass rng=0 or rng=np.random.default_rng(0)."))


def writable_path(option: str, path: str | None) -> None:
    """Refuse an output path that cannot be written, before the (long) computation starts.

    ``option`` names the argument or command-line option in the message; None is no path.
    """
    import os

    if path is None:
        return
    if not isinstance(path, (str, os.PathLike)):
        raise DpdesignInputError(explain(option, "a file path", describe(path), "Pass a path such as out/result.json."))
    folder = os.path.dirname(os.path.abspath(path))
    if os.path.isdir(path) or not os.path.isdir(folder) or not os.access(folder, os.W_OK) or (
            os.path.exists(path) and not os.access(path, os.W_OK)):
        raise DpdesignInputError(explain(option, "a writable file path", repr(path),
                                         "Pass a file in an existing folder you can write to."))


def require_module(module: str, extra: str, argument: str, found: str) -> None:
    """Refuse at the door when an optional dependency is missing, naming the extra that installs it.

    Parameters
    ----------
    module : the import name (``"zmq"``, ``"opendp"``).
    extra : the dpdesign extra that installs it (``"fleet"``).
    argument, found : what asked for it, for the message (``"transport"``, ``"'zmq'"``).

    Raises
    ------
    DpdesignInputError
        ``module`` cannot be imported.

    Examples
    --------
    >>> require_module("numpy", "test", "noise", "'secure'")  # installed: nothing happens
    """
    try:
        missing = importlib.util.find_spec(module) is None
    except (ImportError, ValueError):  # a parent package missing, or a module entry set to None
        missing = True
    if missing:
        raise DpdesignInputError(explain(argument, f"{module} installed (it comes with the {extra!r} extra)", f"{found} without {module}",
                                         f'Install it: python -m pip install "dpdesign[{extra}]".'))
