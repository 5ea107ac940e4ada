"""The argument checks of :func:`~dpdesign.design.api.design_gains` and :func:`~dpdesign.design.api.analyze`.

Each check turns one user argument (or a group that must agree) into the validated value the
design uses, or raises a :class:`~dpdesign.core.errors.DpdesignInputError` that names the fix.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from dpdesign.core.citations import for_observer
from dpdesign.core.errors import DpdesignInputError, explain
from dpdesign.core.validation import (
    choice,
    integer,
    open_unit_interval,
    positive_finite,
)
from dpdesign.design.composition import MAX_RUNS
from dpdesign.model.switching import as_topology
from dpdesign.model.system import System, as_system
from dpdesign.privacy.gaussian import check_delta
from dpdesign.privacy.neighbouring import NEIGHBOURINGS, SCHEDULES

__all__ = ["NEIGHBOURINGS", "SCHEDULES", "validate_relation", "ACCOUNTANTS", "METHODS", "NOISES", "OBSERVERS", "RECORD_METHODS", "check_objective", "consensus_pair", "gain_shapes",
           "is_statespace", "require_transform", "split_model", "switching_options", "switching_runs", "validate_common", "validate_noise"]

METHODS = ("auto", "paper", "riccati", "lmi")


#: Methods a record may carry besides METHODS: "given" for gains priced by :func:`analyze`.
RECORD_METHODS = ("given",)


ACCOUNTANTS = ("tight", "paper")


OBSERVERS = ("full", "reduced")


#: Noise mechanisms, the default first: Laplace (pure epsilon-DP, the paper's) and Gaussian ((epsilon, delta)-DP).
NOISES = ("laplace", "gaussian")


def validate_noise(noise: Any, delta: Any, runs: Any, accountant: str) -> tuple[str, float | None, int]:
    """The noise mechanism, its delta and the number of runs the budget covers."""
    noise = choice("noise", noise, NOISES)
    runs = integer("runs", runs, minimum=1, maximum=MAX_RUNS, fix="Pass the number of runs on the same data, e.g. runs=10.")
    if noise == "laplace":
        if delta is not None:
            raise DpdesignInputError(explain("delta", "None with noise='laplace' (pure epsilon-DP)", repr(delta),
                                             "Drop delta, or pass noise='gaussian'."))
        return noise, None, runs
    if delta is None:
        raise DpdesignInputError(explain("delta", "a probability in (0, 1) with noise='gaussian'", "None",
                                         "Pass e.g. noise='gaussian', delta=1e-6."))
    delta = check_delta(delta)
    if accountant == "paper":
        raise DpdesignInputError(explain("accountant", "'tight' with noise='gaussian'", "'paper'",
                                         "The paper's formulas are for Laplace noise; use accountant='tight' (or method='auto')."))
    return noise, delta, runs


def validate_relation(neighbouring: Any, schedule: Any, accountant: str, max_onset: int | None) -> tuple[str, str]:
    """The privacy relation (:data:`NEIGHBOURINGS`) and the schedule shape (:data:`SCHEDULES`), checked against the rest."""
    neighbouring = choice("neighbouring", neighbouring, NEIGHBOURINGS)
    schedule = choice("schedule", schedule, SCHEDULES)
    if neighbouring == "initial_state":
        if accountant == "paper":
            raise DpdesignInputError(explain("accountant", "'tight' with neighbouring='initial_state'", "'paper'",
                                             "The paper's formulas price output sequences; use accountant='tight' (or None)."))
        if max_onset:
            raise DpdesignInputError(explain("max_onset", "None with neighbouring='initial_state'", repr(max_onset),
                                             "The initial state is fixed at k = 0 and has no onset; drop max_onset."))
    return neighbouring, schedule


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


def validate_common(A, B, C, graph, observer, accountant, method, m, alpha, max_onset, T):
    system = as_system(A, B, C)
    if graph is None:
        raise DpdesignInputError(explain("graph", "a networkx graph or an adjacency matrix", "None", "Pass the communication graph."))
    network = as_topology(graph)
    observer = choice("observer", observer, OBSERVERS)
    if accountant is None:
        accountant = "paper" if method == "paper" else "tight"
    accountant = choice("accountant", accountant, ACCOUNTANTS)
    m = positive_finite("m", m)
    alpha = open_unit_interval("alpha", alpha)
    if max_onset is not None:
        if isinstance(max_onset, bool) or not isinstance(max_onset, (int, np.integer)) or max_onset < 1:
            raise DpdesignInputError(explain("max_onset", "None or an integer >= 1", repr(max_onset), "Pass the largest onset step to protect, e.g. 10."))
        if accountant == "paper":
            raise DpdesignInputError(explain("max_onset", "a sound accountant (accountant='tight')", "accountant='paper'",
                                             "The paper's corollaries drop the onset (their proof of "
                                             + for_observer("Theorem", 3, observer) + " is wrong there); use accountant='tight'."))
    if T is not None and observer == "full":
        raise DpdesignInputError(explain("T", "None for the full-order observer", "a transform",
                                         "T is the reduced-order coordinate change; drop it, or pass observer='reduced'."))
    return system, network, observer, accountant, m, alpha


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


def check_objective(objective: Any, max_rate: Any, accountant: str) -> tuple[str, float | None]:
    objective = choice("objective", objective, ("rate", "accuracy"))
    if max_rate is not None:
        if objective != "accuracy":
            raise DpdesignInputError(explain("max_rate", "None unless objective='accuracy'", repr(max_rate), "Pass objective='accuracy'."))
        max_rate = open_unit_interval("max_rate", max_rate)
    if objective == "accuracy" and accountant != "tight":
        raise DpdesignInputError(explain("objective", "'accuracy' with the sound accountant", f"accountant={accountant!r}",
                                         "Use accountant='tight' (the accuracy schedule lies on the sound budget curve)."))
    return objective, max_rate


def switching_options(accountant: str) -> None:
    """The switching accountant is dpdesign's own: the paper's formulas do not apply."""
    if accountant == "paper":
        raise DpdesignInputError(explain("accountant", "'tight' for switching graphs", "'paper'",
                                         "The paper's formulas assume one fixed graph; use accountant='tight' (sound for every switching signal)."))


def switching_runs(noise: str, runs: int) -> None:
    """Several runs on switching graphs: Gaussian designs price them (sensitivity mu sqrt(runs)); Laplace ones do not."""
    if runs > 1 and noise == "laplace":
        raise DpdesignInputError(explain("runs", "1 on switching graphs with noise='laplace'", repr(runs),
                                         "Design for eps_star / runs, use dpdesign.compose(design, runs=R) on the one-run design, "
                                         "or pass noise='gaussian' (which prices R runs)."))


def consensus_pair(system: System, observer: str, T: Any):
    if observer == "full":
        return system.A, system.B
    coords = system.reduced(T)
    return coords.Abar, coords.Bbar
