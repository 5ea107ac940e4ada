"""Small numerical helpers every layer shares: spectral radius, induced 1-norm, "almost one".

Kept here, below every domain module, so that each radius and each norm in dpdesign is
computed by the same code and compared with the same constant.
"""

from __future__ import annotations

import numpy as np

__all__ = ["spectral_radius", "induced_1norm", "ALMOST_ONE"]

#: The largest decay (or radius) dpdesign treats as "below 1": budgets are probed at
#: g = ALMOST_ONE to tell "unreachable" from "reachable", and schedules are capped there.
ALMOST_ONE = 1.0 - 1e-9


def spectral_radius(M: np.ndarray) -> np.ndarray | float:
    """Largest eigenvalue modulus of a square matrix, or of each matrix in a stack (last two axes).

    Parameters
    ----------
    M : array_like, shape (..., n, n)

    Returns
    -------
    float or ndarray
        A float for one matrix, an array of shape ``M.shape[:-2]`` for a stack.

    Examples
    --------
    >>> spectral_radius(np.array([[0.5, 1.0], [0.0, -0.9]]))
    0.9
    """
    M = np.asarray(M)
    rho = np.max(np.abs(np.linalg.eigvals(M)), axis=-1)
    return float(rho) if M.ndim == 2 else rho


def induced_1norm(M: np.ndarray) -> np.ndarray | float:
    """Induced 1-norm (largest column sum of moduli) of a matrix or a stack of matrices.

    Examples
    --------
    >>> induced_1norm(np.array([[1.0, -2.0], [3.0, 0.5]]))
    4.0
    """
    M = np.asarray(M)
    norm = np.max(np.sum(np.abs(M), axis=-2), axis=-1)
    return float(norm) if M.ndim == 2 else norm
