"""The LMI consensus gain's search: bisection on the common-Lyapunov radius at a set of certificate points.

Each solve of :func:`~dpdesign.synthesis.lmi.consensus_program` gives ``K = W Q^-1`` and
``P = Q^-1``, a certified gain; the bisection keeps the one with the smallest spectral
radius over the spectrum.

References
----------
Boyd, El Ghaoui, Feron, Balakrishnan, *Linear Matrix Inequalities in System and Control Theory*, SIAM 1994.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from dpdesign.core.errors import DpdesignError, SolverFailedError, explain
from dpdesign.synthesis.certificates import consensus_radius, lyapunov_radius
from dpdesign.synthesis.lmi import MARGIN_TOL, consensus_program

__all__ = ["lmi_search", "LMI_RADIUS_TOL"]

#: The consensus LMI's bisection on its radius stops at this width.  The gain kept is the
#: feasible one with the smallest radius over the spectrum, computed from its eigenvalues.
LMI_RADIUS_TOL = 3e-3


def _family_radius(families: tuple[tuple[np.ndarray, np.ndarray], ...], B: np.ndarray, K: np.ndarray, P: np.ndarray) -> float:
    """Smallest rho at which (P, K) satisfies every family of the consensus program."""
    return max(lyapunov_radius(F0, B, K, P, tuple(mus)) for F0, mus in families)


def lmi_search(A: np.ndarray, B: np.ndarray, ends: np.ndarray, lambdas: np.ndarray, extra: tuple,
               infeasible: Callable[[], DpdesignError], *, lower: float = 0.0,
               upper: float | None = None) -> tuple[np.ndarray, np.ndarray, float]:
    """Bisection on the LMI radius at the certificate points ``ends``; returns ``(K, P, infeasible_below)``.

    Each feasible solve also lowers the bracket to its own (Q, W)'s radius.  ``lower``
    is a radius at or below the optimum (a program with fewer constraints gave it);
    ``upper`` one at which the program is known to be feasible (another gain's Lyapunov
    certificate).  The bisection runs to the end even when the LMI radius exceeds a
    caller's target: the spectral radius of K is often far below its Lyapunov radius
    (0.69 against 0.80 on one benchmark system).  ``infeasible()`` builds the error
    raised when no radius below 1 is feasible.

    Parameters
    ----------
    A, B : the consensus pair; ends : the certificate points (real or complex);
    lambdas : where the spectral radius of each candidate K is measured.
    extra : further ``(F0, mus)`` families of the program (see
        :func:`~dpdesign.synthesis.lmi.consensus_program`).

    Raises
    ------
    NotConsensusableError (or what ``infeasible`` builds)
        No common Lyapunov matrix with radius < 1.
    SolverFailedError
        Clarabel failed, or returned no usable Q.
    """
    families = ((A, ends), *extra)
    program = consensus_program(A, B, ends, extra)

    def scored(solution: dict) -> tuple[float, np.ndarray, np.ndarray]:
        K, P = _gain_of(solution)
        return consensus_radius(A, B, K, lambdas), K, P

    best = None
    if upper is not None and upper < 1.0 - 1e-6:
        hi = float(upper) + 1e-9
    else:
        hi = 1.0 - 1e-6
        if program.margin(hi, what="consensus LMI") <= MARGIN_TOL:
            raise infeasible()
        best = scored(program.solution)
        hi = min(hi, _family_radius(families, B, best[1], best[2]))
    lo = min(max(lower, 0.0), hi)
    # Every feasible solve gives a certified K; keep the one with the smallest radius over the
    # spectrum, which need not be the last (the Lyapunov radius is only an upper bound).
    for _ in range(40):
        if hi - lo <= LMI_RADIUS_TOL:
            break
        mid = (lo + hi) / 2
        if program.margin(mid, what="consensus LMI") > MARGIN_TOL:
            got = scored(program.solution)
            best = got if best is None else min(best, got, key=lambda item: item[0])
            # (Q, W) is feasible down to its own radius: a jump, not a halving.
            hi = min(mid, _family_radius(families, B, got[1], got[2]))
        else:
            lo = mid
    if best is None:  # every midpoint was infeasible: solve where feasibility is known
        if program.margin(hi, what="consensus LMI") <= MARGIN_TOL:
            # The certificate did not fit the program's variable bounds: search from scratch.
            return lmi_search(A, B, ends, lambdas, extra, infeasible, lower=lower)
        best = scored(program.solution)
    return best[1], best[2], lo


def _gain_of(solution: dict) -> tuple[np.ndarray, np.ndarray]:
    """K = W Q^-1 and P = Q^-1 from a consensus-program solution."""
    Q, W = solution.get("Q"), solution.get("W")
    if Q is None or W is None:
        raise SolverFailedError(explain("consensus LMI", "a solution", "no variable values", "Rescale A and B."))
    Q = (Q + Q.T) / 2
    try:
        K = np.linalg.solve(Q.T, W.T).T
        P = np.linalg.inv(Q)
    except np.linalg.LinAlgError:
        raise SolverFailedError(explain("consensus LMI", "a nonsingular Q", "a singular Q", "Rescale A and B.")) from None
    return K, (P + P.T) / 2
