"""The Examples sections of dpdesign's docstrings run as doctests in the suite (they are documentation that must work)."""

from __future__ import annotations

import doctest
import importlib
import importlib.util
import pkgutil
from pathlib import Path

import pytest

import dpdesign

ALL_MODULES = sorted(m.name for m in pkgutil.walk_packages(dpdesign.__path__, "dpdesign.") if not m.name.endswith("__main__"))


def _source(name: str) -> str:
    """A module's source text, read from its file without importing it."""
    spec = importlib.util.find_spec(name)
    return Path(spec.origin).read_text(encoding="utf-8")


#: Only the modules whose docstrings hold examples: a parametrisation that runs none would pass whatever the code does.
MODULES = [name for name in ALL_MODULES if ">>> " in _source(name)]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples_run(name):
    """Every example of the module runs and gives its printed output; at least one runs (so the test can fail)."""
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, report=False)
    assert result.attempted > 0, f"{name} has '>>> ' in its source but doctest found no example in its docstrings"
    assert result.failed == 0, f"{result.failed} of {result.attempted} doctest examples in {name} fail"


def test_the_main_entry_points_carry_examples():
    """The calls a new user starts with show a runnable example (python-control's docstring habit)."""
    for name in ("design_gains", "analyze", "simulate", "accuracy", "noisy_stabilizer"):
        assert "Examples\n    --------\n    >>>" in (getattr(dpdesign, name).__doc__ or ""), name


@pytest.mark.parametrize("name", sorted(dpdesign.__all__))
def test_public_docstrings_are_numpydoc(name):
    """Every public function documents Parameters, Returns and a runnable Example; every result class its Attributes.

    The same habit python-control enforces with its docstring test.
    """
    import inspect

    obj = getattr(dpdesign, name)
    doc = inspect.getdoc(obj) or ""
    assert doc.strip(), f"{name} has no docstring"
    if inspect.isclass(obj) and issubclass(obj, Exception):
        return  # the error classes: their one-line docstring says when they are raised
    if inspect.isclass(obj):
        assert "Attributes\n----------" in doc or "Parameters\n----------" in doc, f"{name}: no Attributes section"
    elif inspect.isfunction(obj):
        for section in ("Parameters", "Returns", "Examples"):
            assert f"{section}\n{'-' * len(section)}" in doc, f"{name}: no {section} section"
