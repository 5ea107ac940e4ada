"""Strict JSON for every record dpdesign writes: no ``NaN`` or ``Infinity``, a null with its reason instead.

Python's :mod:`json` writes ``NaN`` and ``Infinity`` by default, which ``jq`` accepts and
JavaScript's ``JSON.parse`` (and most other readers) refuse.  Every ``to_dict`` and every
``--json`` file goes through :func:`strict`: a non-finite number becomes ``null`` and a
sibling key ``"<key>_why"`` says why (the caller's reason, or what the number was), and
:func:`dump` writes the result with ``allow_nan=False``, so a missed case fails loudly
instead of writing invalid JSON.

Examples
--------
>>> strict({"epsilon": float("inf"), "rate": [0.5, float("nan")]}, why={"rate": "no design at that budget"})
{'epsilon': None, 'epsilon_why': 'infinite (no finite value exists or none was proven)', 'rate': [0.5, None], 'rate_why': 'no design at that budget'}
"""

from __future__ import annotations

import json
import math
from typing import Any, Mapping

import numpy as np

__all__ = ["strict", "dump", "dumps", "finite_or_none", "WHY_SUFFIX"]

#: The sibling key that explains a null: ``"rate"`` -> ``"rate_why"``.
WHY_SUFFIX = "_why"

_DEFAULT_WHY = {"inf": "infinite (no finite value exists or none was proven)",
                "-inf": "minus infinity (unbounded below)",
                "nan": "not a number (the quantity is undefined here)"}


def finite_or_none(x: Any) -> float | None:
    """``float(x)`` when finite, else None."""
    x = float(x)
    return x if math.isfinite(x) else None


def _kind(x: float) -> str:
    return "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf")


def _clean(value: Any, found: list[str], why: Mapping[str, str], inherited: str | None) -> Any:
    """``value`` with numpy types made plain and non-finite floats replaced by None (their kinds appended to ``found``)."""
    if isinstance(value, Mapping):
        return _strict(value, why, inherited, True, found)
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        return [_clean(v, found, why, inherited) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        if math.isfinite(value):
            return float(value)
        found.append(_kind(float(value)))
        return None
    return value


def strict(record: Mapping[str, Any], *, why: Mapping[str, str] | None = None, nulls: str | None = None) -> dict:
    """A copy of ``record`` that strict JSON can hold: non-finite numbers as null, each explained.

    Parameters
    ----------
    record : mapping
        Nested dicts, lists, numbers (numpy ones too), strings, None.
    why : mapping, optional
        key -> the reason a null at that key (or inside its list) means, e.g.
        ``{"epsilon_i_paper": "the paper's corollary does not apply"}``.  Keys without a
        reason get what the number was (infinite, or not a number).
    nulls : str, optional
        For records whose nested keys are data (e.g. method names), where a sibling key would
        read as one more entry: no sibling keys; instead one top-level ``"null_why"`` holding
        this text, added when any null was written.

    Returns
    -------
    dict
        For every key whose value held a non-finite number, ``key`` holds None in its place
        and ``key + "_why"`` the reason (unless the record already explains it).  Keys of a
        nested mapping without a reason of their own take the reason of the key holding it.
    """
    if nulls is None:
        return _strict(record, why or {}, None, True, [])
    found: list[str] = []
    out = _strict(record, why or {}, None, False, found)
    if found:
        out["null" + WHY_SUFFIX] = nulls
    return out


def _strict(record: Mapping[str, Any], why: Mapping[str, str], inherited: str | None, siblings: bool,
            seen: list[str]) -> dict:
    """:func:`strict`; a nested mapping's keys inherit the reason of the key that holds it."""
    out: dict = {}
    for key, value in record.items():
        found: list[str] = []
        reason = why.get(key, inherited)
        out[key] = (_strict(value, why, reason, siblings, found) if isinstance(value, Mapping)
                    else _clean(value, found, why, reason))
        seen.extend(found)
        if found and siblings and not isinstance(value, Mapping) and f"{key}{WHY_SUFFIX}" not in record:
            out[f"{key}{WHY_SUFFIX}"] = reason or "; ".join(_DEFAULT_WHY[k] for k in dict.fromkeys(found))
    return out


def dumps(record: Mapping[str, Any], **kwargs: Any) -> str:
    """``json.dumps`` of :func:`strict` ``(record)`` with ``allow_nan=False``."""
    return json.dumps(strict(record), allow_nan=False, **kwargs)


def dump(record: Mapping[str, Any], fh: Any, **kwargs: Any) -> None:
    """``json.dump`` of :func:`strict` ``(record)`` to an open text file, with ``allow_nan=False``."""
    json.dump(strict(record), fh, allow_nan=False, **kwargs)
