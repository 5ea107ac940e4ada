"""The Examples sections of dpdesign's docstrings run as doctests in the suite (they are documentation that must work)."""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import dpdesign

MODULES = sorted(m.name for m in pkgutil.walk_packages(dpdesign.__path__, "dpdesign.") if not m.name.endswith("__main__"))


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples_run(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, report=False)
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
