"""Every error dpdesign raises, in one place.

Every error derives from :class:`DpdesignError`.  Bad input and infeasible designs
also derive from :class:`ValueError`; solver failures also derive from
:class:`RuntimeError`.  Every message names the argument, what was
expected, what was found and what to change, in that order.
"""

from __future__ import annotations

__all__ = [
    "DpdesignError",
    "UnsoundClaimError",
    "DpdesignInputError",
    "GraphError",
    "NotStabilizableError",
    "NotDetectableError",
    "InfeasibleDesignError",
    "NotConsensusableError",
    "BudgetInfeasibleError",
    "SolverFailedError",
    "explain",
]


def explain(argument: str, expected: str, found: str, fix: str) -> str:
    """Format the four parts every dpdesign error message carries."""
    return f"{argument}: expected {expected}; found {found}. {fix}"


class DpdesignError(Exception):
    """Root of every error dpdesign raises: ``except dpdesign.DpdesignError`` catches them all."""


class DpdesignInputError(DpdesignError, ValueError):
    """An argument does not have the form, size or value dpdesign needs."""


class GraphError(DpdesignInputError):
    """The communication graph cannot carry consensus: bad weights, self-loops, disconnected, or (directed) no spanning tree."""


class NotStabilizableError(DpdesignInputError):
    """(A, B) fails the PBH stabilisability test."""


class NotDetectableError(DpdesignInputError):
    """(A, C) fails the PBH detectability test."""


class InfeasibleDesignError(DpdesignError, ValueError):
    """The inputs are valid but no design of the requested kind exists.

    When a design was built and then refused, ``design`` holds it (uncertified) for
    inspection; otherwise it is None.
    """

    design = None


class NotConsensusableError(InfeasibleDesignError):
    """No consensus gain of the requested kind stabilises every Laplacian mode."""


class BudgetInfeasibleError(InfeasibleDesignError):
    """No noise decay g_i < 1 meets the privacy budget eps_star for some agents.

    When even ``g_i -> 1`` misses the budget, ``least_eps_star`` is the least budget the same
    gains and amplitudes would meet (the number the message names); otherwise it is None.
    """

    least_eps_star: float | None = None


class SolverFailedError(DpdesignError, RuntimeError):
    """A numerical solver (Clarabel, an iteration) did not finish."""


class UnsoundClaimError(InfeasibleDesignError):
    """The claimed epsilon (the paper's formula) is below the sound accountant's: an adjacent pair may beat it."""
