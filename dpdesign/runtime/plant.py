"""The default plant of one agent: ``x(k+1) = A x(k) + B u(k)``, ``y(k) = C x(k)``.

The plant runs in the coordinates the protocol uses (``xbar = T x`` for a reduced-order
design, eq. (22)), as :func:`dpdesign.simulate` does, with the same row-vector products.

References
----------
Zong et al., eqs. (1), (22).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from dpdesign.model.protocol import ProtocolMatrices, matmul_rows

__all__ = ["LinearPlant", "Plant"]


class Plant(Protocol):
    """What a transport needs of a plant: its measurement, an input, and (to record it) its state."""

    state: np.ndarray

    def measure(self) -> np.ndarray:
        """The measured output ``y(k)`` (q,)."""

    def apply(self, u: np.ndarray) -> None:
        """Advance one step under the input ``u(k)`` (r,)."""


class LinearPlant:
    """``x(k+1) = A x + B u``, ``y = C x`` with the protocol's matrices (picklable, for agent processes).

    Parameters
    ----------
    P : the protocol's matrices (:func:`dpdesign.model.protocol.protocol_matrices`).
    x0 : (n,) initial state, in the protocol's coordinates.
    """

    def __init__(self, P: ProtocolMatrices, x0: np.ndarray):
        self._At, self._Bt, self._Ct = P.A.T, P.B.T, P.C.T
        self.state = np.array(x0, dtype=float)

    def measure(self) -> np.ndarray:
        """``y = C x``."""
        return _row_product(self.state, self._Ct)

    def apply(self, u: np.ndarray) -> None:
        """``x <- A x + B u`` (the simulator's order of operations)."""
        x_next = _row_product(self.state, self._At)
        x_next += _row_product(np.asarray(u, float), self._Bt)
        self.state = x_next


def _row_product(v: np.ndarray, M: np.ndarray) -> np.ndarray:
    """``v @ M`` for one state as the one-row product :func:`~dpdesign.model.protocol.matmul_rows` makes (same BLAS call)."""
    if v.ndim != 1:
        return matmul_rows(v, M)
    return np.matmul(v[None, :], M)[0]
