import control
import numpy as np
import pytest

import dpdesign as dp
from dpdesign.model.system import as_system


def test_statespace_and_arrays_agree():
    A, B, C = np.array([[1.2, 0], [0, 0.5]]), np.eye(2), np.array([[1.0, 0]])
    s1 = as_system(A, B, C)
    s2 = as_system(control.ss(A, B, C, 0, dt=True))
    assert np.array_equal(s1.A, s2.A) and (s2.n, s2.r, s2.q) == (2, 2, 1)


@pytest.mark.parametrize(
    "args, match",
    [
        (([[1, 2, 3]], [[1]], [[1]]), "square"),
        (([[1.0]], [[1], [2]], [[1]]), "1 rows"),
        (([[1.0]], [[1]], [[1, 2]]), "1 columns"),
        (([[np.nan]], [[1]], [[1]]), "finite"),
        (([["a"]], [[1]], [[1]]), "numeric"),
        (([], [[1]], [[1]]), "non-empty"),
    ],
)
def test_bad_matrices_are_named(args, match):
    with pytest.raises(dp.DpdesignInputError, match=match):
        as_system(*args)


def test_continuous_statespace_refused():
    with pytest.raises(dp.DpdesignInputError, match="discrete-time"):
        as_system(control.ss([[1.0]], [[1.0]], [[1.0]], 0))


def test_pbh_uncontrollable_mode_constructed():
    # mode 1.5 is decoupled from the input: PBH rank [1.5 I - A, B] = 1 < 2
    with pytest.raises(dp.NotStabilizableError, match="1.5"):
        as_system(np.diag([0.3, 1.5]), [[1.0], [0.0]], [[1.0, 1.0]])


def test_pbh_unobservable_mode_constructed():
    with pytest.raises(dp.NotDetectableError, match="1.1"):
        as_system(np.diag([1.1, 0.2]), np.eye(2), [[0.0, 1.0]])


def test_stable_unobservable_mode_is_detectable():
    s = as_system(np.diag([1.2, 0.5]), np.eye(2), [[1.0, 0.0]])
    assert s.is_detectable() and s.is_stabilizable()


def test_reduced_coordinates_paper_transform():
    s = as_system(np.diag([1.2, 0.5]), np.eye(2), [[1.0, 0.0]])
    co = s.reduced([[1, 1], [1, 0]])
    # Erratum: the paper prints Abar = [[0.5, 1], [0, 1.5]]; P A P^-1 is [[0.5, 0.7], [0, 1.2]].
    assert np.allclose(co.Abar, [[0.5, 0.7], [0.0, 1.2]])
    assert np.allclose(s.C @ np.linalg.inv(co.T), [[0.0, 1.0]])
    with pytest.raises(dp.DpdesignInputError, match="C @ inv"):
        s.reduced(np.eye(2))


def test_default_reduced_transform(rng):
    A, B, C = rng.standard_normal((4, 4)), rng.standard_normal((4, 2)), rng.standard_normal((2, 4))
    co = as_system(A, B, C, check=False).reduced()
    assert np.allclose(C @ np.linalg.inv(co.T), np.hstack([np.zeros((2, 2)), np.eye(2)]))
