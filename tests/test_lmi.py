"""The LMI layer (dpdesign.synthesis.lmi): Clarabel's conic form, infeasibility apart from solver failure."""

import clarabel
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import dpdesign as dp
from dpdesign.synthesis.lmi import MARGIN_TOL, PrivacyObserverProgram, consensus_program, lyapunov_program


def _rho(M):
    return float(np.max(np.abs(np.linalg.eigvals(M))))


class FakePanic(BaseException):
    """Stands in for pyo3_runtime.PanicException, which derives from BaseException, not Exception."""


@pytest.fixture
def panicking_clarabel(monkeypatch):
    class Solver:
        def __init__(self, *args, **kwargs):
            raise FakePanic("thread '<unnamed>' panicked at 'index out of bounds'")

    monkeypatch.setattr(clarabel, "DefaultSolver", Solver)


@settings(max_examples=15)
@given(F=arrays(np.float64, (3, 3), elements=st.floats(-2, 2)))
def test_lyapunov_margin_sign_is_the_spectral_radius(F):
    """One matrix has a Lyapunov P with F'PF < rho^2 P iff rho > rho(F) (numpy eigenvalues as reference)."""
    r = _rho(F)
    if not 0.05 < r < 5:
        return
    program = lyapunov_program((F,))
    assert program.margin(1.1 * r, what="test") > MARGIN_TOL
    assert program.margin(0.9 * r, what="test") <= MARGIN_TOL


def test_consensus_program_certificate_holds_on_the_interval(rng):
    """A positive margin at rho gives K with rho(A - lambda BK) < rho for every lambda in [l2, lN]."""
    A = np.array([[1.1, 0.3], [0.0, 0.8]])
    B = np.array([[0.0], [1.0]])
    program = consensus_program(A, B, np.array([1.0, 3.0]))
    assert program.margin(0.95, what="test") > MARGIN_TOL
    Q, W = program.solution["Q"], program.solution["W"]
    K = W @ np.linalg.inv(Q)
    assert max(_rho(A - lam * B @ K) for lam in np.linspace(1.0, 3.0, 201)) < 0.95


def test_observer_program_infeasible_is_none():
    """Without outputs (C = 0) the error dynamics are A itself: a target below rho(A) is proven infeasible."""
    A = np.array([[0.9, 0.2], [0.0, 0.7]])
    C = np.zeros((1, 2))
    prog = PrivacyObserverProgram(A, np.zeros((2, 2)), C, np.zeros_like(C), (1.0, 2.0))
    assert prog.gain(0.5) is None
    L = prog.gain(0.95)
    assert L is not None and _rho(A - L @ C) < 0.95


def test_solver_panic_is_a_solver_failure_not_infeasibility(panicking_clarabel):
    A, C = np.array([[0.9, 0.2], [0.0, 0.7]]), np.array([[1.0, 0.0]])
    prog = PrivacyObserverProgram(A, np.zeros((2, 2)), C, np.zeros_like(C), (1.0, 2.0))
    with pytest.raises(dp.SolverFailedError, match="FakePanic"):
        prog.gain(0.9)
    with pytest.raises(dp.SolverFailedError, match="Clarabel"):
        lyapunov_program((A,)).margin(0.95, what="test")


def test_keyboard_interrupt_is_not_swallowed(monkeypatch):
    class Solver:
        def __init__(self, *args, **kwargs):
            raise KeyboardInterrupt

    monkeypatch.setattr(clarabel, "DefaultSolver", Solver)
    with pytest.raises(KeyboardInterrupt):
        lyapunov_program((np.eye(2) * 0.5,)).margin(0.9, what="test")
