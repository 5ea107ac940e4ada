"""The notebooks' saved outputs hold no warning: a reader of a committed notebook sees what the code says, not
a library complaining (``stderr`` streams, or a ``...Warning:`` line in any text output)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
WARNING = re.compile(r"\b[A-Z]\w*Warning\b|^\s*warnings\.warn", re.M)


def _texts(output: dict) -> list[str]:
    """Every text an output cell shows: a stream, or the plain-text form of a result or display."""
    if output.get("output_type") == "stream":
        return ["".join(output.get("text", ""))]
    data = output.get("data", {})
    return ["".join(data[key]) for key in ("text/plain", "text/html") if key in data]


def warnings_in(nb: dict) -> list[str]:
    """Where a notebook's outputs hold a warning, in words."""
    found = []
    code = [c for c in nb.get("cells", []) if c.get("cell_type") == "code"]
    for k, cell in enumerate(code, start=1):
        for output in cell.get("outputs", []):
            if output.get("output_type") == "stream" and output.get("name") == "stderr":
                found.append(f"code cell {k} writes to stderr: {''.join(output.get('text', ''))[:120]!r}")
                continue
            for text in _texts(output):
                hit = WARNING.search(text)
                if hit:
                    found.append(f"code cell {k} shows a warning: {text[max(0, hit.start() - 40):hit.end() + 60]!r}")
    return found


def test_the_scan_finds_a_warning():
    """The check can fail: a stderr stream and a warning inside stdout are both found."""
    nb = {"cells": [{"cell_type": "code", "outputs": [
        {"output_type": "stream", "name": "stderr", "text": ["/tmp/x.py:4: UserWarning: The figure layout has changed to tight\n"]},
        {"output_type": "stream", "name": "stdout", "text": ["ok\n", "RuntimeWarning: overflow encountered\n"]},
        {"output_type": "execute_result", "data": {"text/plain": ["3.0"]}}]}]}
    found = warnings_in(nb)
    assert len(found) == 2 and "stderr" in found[0] and "RuntimeWarning" in found[1]
    assert warnings_in({"cells": [{"cell_type": "code", "outputs": [{"output_type": "stream", "name": "stdout",
                                                                      "text": ["no warning here\n"]}]}]}) == []


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_saved_outputs_hold_no_warning(path):
    nb = json.loads(path.read_text(encoding="utf-8"))
    found = warnings_in(nb)
    assert not found, f"{path.name}:\n" + "\n".join(found)
