"""LMI programs (cvxpy with Clarabel) behind the critical value and the LMI consensus gain.

Clarabel is called only through :func:`solve`, which turns every solver failure,
including the ``pyo3_runtime.PanicException`` that derives from ``BaseException``,
into :class:`~dpdesign.errors.SolverFailedError`.  All programs are written as
"maximise a margin t" with bounded variables, which Clarabel solves reliably where a
zero-objective feasibility problem does not (measured, DESIGN.md section 7).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from ..errors import SolverFailedError, explain

__all__ = ["solve", "MarginProgram", "critical_gamma_program", "consensus_program", "PrivacyObserverProgram", "MARGIN_TOL"]

#: A margin program is feasible when its optimal margin exceeds this value.
MARGIN_TOL = 1e-7
#: Bound on the entries of free matrix variables (keeps the programs compact).
VARIABLE_BOUND = 1e4


def solve(problem: cp.Problem, *, what: str) -> float:
    """Solve with Clarabel and return the optimal value, or raise SolverFailedError."""
    try:
        with warnings.catch_warnings():
            # "Solution may be inaccurate": every gain is re-certified from its matrices afterwards.
            warnings.filterwarnings("ignore", message="Solution may be inaccurate", category=UserWarning)
            problem.solve(solver=cp.CLARABEL)
    except BaseException as exc:  # noqa: BLE001 - Clarabel panics derive from BaseException
        if isinstance(exc, (KeyboardInterrupt, SystemExit)):
            raise
        raise SolverFailedError(
            explain(what, "Clarabel to solve the LMI", f"{type(exc).__name__}: {str(exc)[:200]}",
                    "Rescale A and B, or use method='paper' (Riccati) which needs no LMI solver.")
        ) from None
    if problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or problem.value is None:
        raise SolverFailedError(
            explain(what, "an optimal LMI solution", f"status {problem.status!r}",
                    "Rescale A and B, or use method='paper' (Riccati) which needs no LMI solver.")
        )
    return float(problem.value)


def _sym(M: cp.Expression) -> cp.Expression:
    return (M + M.T) / 2


@dataclass
class MarginProgram:
    """A compiled margin LMI with one scalar parameter, re-solved across a bisection (DPP)."""

    problem: cp.Problem
    parameter: cp.Parameter
    variables: dict

    def margin(self, value: float, *, what: str) -> float:
        self.parameter.value = value
        return solve(self.problem, what=what)


def critical_gamma_program(A: np.ndarray, B: np.ndarray) -> MarginProgram:
    """Sinopoli et al. 2004, Theorem 5, in control (dual) form: ``A -> A'``, ``C -> B'``.

    Feasible with margin > 0 iff ``gamma`` exceeds the critical value of the modified
    Riccati equation.  The parameter is ``sqrt(gamma)``; ``sqrt(1 - gamma)`` enters
    through a second parameter tied to it.
    """
    n, r = B.shape
    At, Ct = A.T, B.T
    Y = cp.Variable((n, n), symmetric=True)
    Z = cp.Variable((n, r))
    t = cp.Variable()
    sg = cp.Parameter(nonneg=True)
    sc = cp.Parameter(nonneg=True)
    zero = np.zeros((n, n))
    M = cp.bmat([
        [Y, sg * (Y @ At + Z @ Ct), sc * (Y @ At)],
        [sg * (Y @ At + Z @ Ct).T, Y, zero],
        [sc * (Y @ At).T, zero, Y],
    ])
    cons = [_sym(M) >> t * np.eye(3 * n), Y << np.eye(n), cp.abs(Z) <= VARIABLE_BOUND, t <= 1]
    prob = cp.Problem(cp.Maximize(t), cons)

    class _Program(MarginProgram):
        def margin(self, value: float, *, what: str) -> float:
            sg.value = np.sqrt(value)
            sc.value = np.sqrt(max(0.0, 1.0 - value))
            return solve(self.problem, what=what)

    return _Program(prob, sg, {"Y": Y, "Z": Z, "t": t})


def consensus_program(A: np.ndarray, B: np.ndarray, lambdas: np.ndarray,
                      extra: tuple[tuple[np.ndarray, np.ndarray], ...] = ()) -> MarginProgram:
    """Common Lyapunov LMI for ``A - lambda B K`` at the given Laplacian eigenvalues.

    With ``Q = P^-1`` and ``W = K Q``,
    ``[[rho Q, A Q - lambda B W], [*, rho Q]] > 0`` is affine in lambda, so holding at
    ``lambda_2`` and ``lambda_N`` certifies ``rho(A - lambda B K) < rho`` on the whole
    interval between them.  The parameter is the target radius ``rho``.

    ``extra`` adds families ``(F0, mus)``: ``rho(F0 - mu B K) < rho`` for mu in mus with
    the same Q.  The privacy-aware design uses ``F0 = A - L C`` and the extreme degrees,
    which makes the estimate-difference dynamics ``A - LC - d BK`` stable for a fixed L.
    """
    n, r = B.shape
    Q = cp.Variable((n, n), symmetric=True)
    W = cp.Variable((r, n))
    t = cp.Variable()
    rho = cp.Parameter(nonneg=True)
    cons = [Q << np.eye(n), cp.abs(W) <= VARIABLE_BOUND, t <= 1, Q >> t * np.eye(n)]
    for F0, mus in ((A, lambdas), *extra):
        for mu in mus:
            off = F0 @ Q - mu * (B @ W)
            M = cp.bmat([[rho * Q, off], [off.T, rho * Q]])
            cons.append(_sym(M) >> t * np.eye(2 * n))
    prob = cp.Problem(cp.Maximize(t), cons)
    return MarginProgram(prob, rho, {"Q": Q, "W": W, "t": t})


class PrivacyObserverProgram:
    """Observer gain for the privacy-aware design: one LMI in ``(P, W = P L)`` per target rate.

    The estimate-difference dynamics of an agent of degree d are
    ``F(d) = (A0 - d A1) - L (C0 - d C1)`` (full order: ``A0 = A``, ``A1 = BK``,
    ``C0 = C``, ``C1 = 0``; reduced order: ``A0 = A11``, ``A1 = B1 K1``, ``C0 = A21``,
    ``C1 = B2 K1``), and ``F(0)`` is the observer error matrix.  With a common P,

    * ``[[P - I, (P F(d) / r)'], [P F(d) / r, P]] >= 0`` at ``d_min`` and ``d_max``
      gives ``rho(F(d)) < r`` on the whole degree interval and
      ``sum_t ||(F(d)/r)^t L||_F^2 <= trace(L' P L)`` (an observability-Gramian bound);
    * ``[[r P, (P F(0))'], [P F(0), r P]] > 0`` gives ``rho(F(0)) < r``;
    * ``[[Z, W'], [W, P]] >= 0`` gives ``Z >= L' P L``.

    Every block is affine in ``(P, W, Z)`` and in d, so the program is convex; it
    minimises ``trace Z``, a smooth surrogate of the impulse-response sum that the
    sound accountant charges (``||M^t L||_1 <= sqrt(n) ||M^t L||_F``).  The result is
    only a candidate: the design is re-certified from its matrices.
    """

    def __init__(self, A0: np.ndarray, A1: np.ndarray, C0: np.ndarray, C1: np.ndarray, degrees: tuple[float, float]):
        n, q = A0.shape[0], C0.shape[0]
        eye = np.eye(n)
        self._P = cp.Variable((n, n), symmetric=True)
        self._W = cp.Variable((n, q))
        Z = cp.Variable((q, q), symmetric=True)
        self._inv_rate = cp.Parameter(nonneg=True)
        self._rate = cp.Parameter(nonneg=True)
        P, W = self._P, self._W
        cons = [P << VARIABLE_BOUND * eye, cp.abs(W) <= VARIABLE_BOUND]
        for d in sorted(set(degrees)):
            off = self._inv_rate * (P @ (A0 - d * A1) - W @ (C0 - d * C1))
            cons.append(_sym(cp.bmat([[P - eye, off.T], [off, P]])) >> 0)
        err = P @ A0 - W @ C0
        cons.append(_sym(cp.bmat([[self._rate * P, err.T], [err, self._rate * P]])) >> MARGIN_TOL * np.eye(2 * n))
        cons.append(_sym(cp.bmat([[Z, W.T], [W, P]])) >> 0)
        self._problem = cp.Problem(cp.Minimize(cp.trace(Z)), cons)

    def gain(self, rate: float) -> np.ndarray | None:
        """The surrogate-optimal L for target rate ``rate``, or None when the LMI is infeasible there."""
        self._rate.value = rate
        self._inv_rate.value = 1.0 / rate
        try:
            solve(self._problem, what="privacy-aware observer LMI")
        except SolverFailedError:
            return None
        P, W = self._P.value, self._W.value
        if P is None or W is None:
            return None
        try:
            L = np.linalg.solve((P + P.T) / 2, W)
        except np.linalg.LinAlgError:
            return None
        return L if np.all(np.isfinite(L)) else None
