"""The argument vocabulary of :func:`~dpdesign.design.api.design_gains` and :func:`~dpdesign.design.api.analyze`.

The names each option accepts, and the checks the request (:mod:`dpdesign.design.request`)
applies to groups of arguments that must agree; each raises a
:class:`~dpdesign.core.errors.DpdesignInputError` that names the fix.
"""

from __future__ import annotations

from typing import Any

from dpdesign.core.errors import DpdesignInputError, explain
from dpdesign.model.system import System
from dpdesign.privacy.mechanism import MECHANISMS, Laplace, Mechanism

__all__ = ["ACCOUNTANTS", "ACCOUNTANT_ALIASES", "METHODS", "NOISES", "OBSERVERS", "RECORD_METHODS", "consensus_pair", "gain_shapes",
           "is_statespace", "require_transform", "split_model", "switching_options", "switching_runs"]

METHODS = ("auto", "paper", "riccati", "lmi")


#: Methods a record may carry besides METHODS: "given" for gains priced by :func:`analyze`.
RECORD_METHODS = ("given",)


#: The accountants, the sound one first; ACCOUNTANT_ALIASES maps earlier names to them.
ACCOUNTANTS = ("sound", "paper")


#: "tight" is the sound accountant's earlier name, still accepted (records and calls that use it).
ACCOUNTANT_ALIASES = {"tight": "sound"}


OBSERVERS = ("full", "reduced")


#: Noise mechanisms, the default first: Laplace (pure epsilon-DP, the paper's) and Gaussian ((epsilon, delta)-DP).
NOISES = MECHANISMS


def is_statespace(value: Any) -> bool:
    return all(hasattr(value, name) for name in ("A", "B", "C", "dt"))


def split_model(A: Any, B: Any, C: Any, graph: Any, rest: Any = None) -> tuple[Any, Any, Any, Any, Any]:
    """Accept ``f(A, B, C, graph, ...)`` and the python-control style ``f(sys, graph, ...)``.

    With a StateSpace first, the positional slots shift: ``f(sys, graph, eps_star)`` puts
    the graph in ``B`` and the budget in ``C``.
    """
    if not is_statespace(A):
        return A, B, C, graph, rest
    if graph is not None and (B is not None or C is not None):
        raise DpdesignInputError(explain("B, C", "None when the first argument is a control.StateSpace",
                                         f"B = {type(B).__name__}, C = {type(C).__name__}, graph given",
                                         "Call design_gains(sys, graph, eps_star, ...) or design_gains(A, B, C, graph, eps_star, ...)."))
    if graph is None:
        graph, rest, B, C = B, (C if rest is None else rest), None, None
    return A, None, None, graph, rest


def gain_shapes(system: System, observer: str) -> tuple[tuple[int, int], tuple[int, int]]:
    n, r, q = system.n, system.r, system.q
    return (r, n), ((n, q) if observer == "full" else (n - q, q))


def require_transform(observer: str, T: Any, given: list[str]) -> None:
    """Reduced-order gains only mean something in the coordinates they were written in."""
    if observer == "reduced" and given and T is None:
        raise DpdesignInputError(
            explain("T", f"the transform xbar = T x that the given {' and '.join(given)} act(s) in", "T=None",
                    "Pass T (e.g. the paper's Example 2 uses T = [[1, 1], [1, 0]], or T=design.T of an earlier design); "
                    "dpdesign's own default T is only used when it designs every gain itself.")
        )


def switching_options(accountant: str) -> None:
    """The switching accountant is dpdesign's own: the paper's formulas do not apply."""
    if accountant == "paper":
        raise DpdesignInputError(explain("accountant", "'sound' for switching graphs", "'paper'",
                                         "The paper's formulas assume one fixed graph; use accountant='sound' (sound for every switching signal)."))


def switching_runs(mechanism: Mechanism, runs: int) -> None:
    """Several runs on switching graphs: Gaussian designs price them (sensitivity mu sqrt(runs)); Laplace ones do not."""
    if runs > 1 and isinstance(mechanism, Laplace):
        raise DpdesignInputError(explain("runs", "1 on switching graphs with noise='laplace'", repr(runs),
                                         "Design for eps_star / runs, use dpdesign.compose(design, runs=R) on the one-run design, "
                                         "or pass noise='gaussian' (which prices R runs)."))


def consensus_pair(system: System, observer: str, T: Any):
    if observer == "full":
        return system.A, system.B
    coords = system.reduced(T)
    return coords.Abar, coords.Bbar
