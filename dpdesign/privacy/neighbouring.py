"""The neighbouring relation and the noise schedules the sound accountant prices.

:class:`Neighbouring` is the explicit neighbouring relation (one agent's outputs differ by
``||dy(k)||_1 <= m h(k)``); the schedules are the Laplace scales ``b_i(k)`` of the
broadcast noise.  Each schedule knows its scale, the logarithm of its scale (the
accountant sums ``1 / b_i(k)`` in log space, so a scale that underflows gives ``inf``,
never NaN) and a bound on the one-step growth ``b(k) / b(k+1)`` of ``1 / b``, which the
accountant's tail bound needs.

References
----------
Zong et al., Definition 3 (adjacent outputs); Theorem 3 (differential privacy, full order); Corollaries 3 (privacy under polynomially decaying noise, full order), 4 (privacy under exponentially decaying noise, full order).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from dpdesign.core.errors import DpdesignInputError, explain

__all__ = ["Neighbouring", "ExponentialSchedule", "PolynomialSchedule", "GeneralSchedule"]


@dataclass(frozen=True)
class Neighbouring:
    """The neighbouring relation: one agent's outputs differ by ``||y(k) - y'(k)||_1 <= m h(k)`` (Definition 3 (adjacent outputs)).

    (Called the neighbouring relation, as in dp-accounting, so that it is not confused with
    the graph's adjacency matrix ``Network.adjacency``.)

    Parameters
    ----------
    m : envelope amplitude > 0.
    alpha : geometric decay of the default envelope ``h(k) = alpha^k``, in (0, 1).
    h : optional general envelope.  A finite table cannot prove anything about the
        envelope beyond it, so a general envelope needs the promise ``h_constant``.
    h_constant : the promise ``h(k) <= h_constant alpha^k`` for every k >= 0 (required
        with ``h``).  The accountant checks it on its whole evaluation horizon (a broken
        promise there is refused) and uses it for the tail beyond.
    max_onset : None for the absolute-time envelope; an integer K0 >= 1 to also cover
        every pair whose difference starts at an onset ``k0 <= K0`` with envelope
        ``m h(k - k0)``.

    Raises
    ------
    DpdesignInputError
        m not positive, alpha outside (0, 1), or h_constant not positive and finite.
    """

    m: float = 1.0
    alpha: float = 0.5
    h: Callable[[np.ndarray], np.ndarray] | None = None
    max_onset: int | None = None
    h_constant: float | None = None

    def __post_init__(self) -> None:
        if not (np.isfinite(self.m) and self.m > 0):
            raise DpdesignInputError(explain("m", "a finite envelope amplitude > 0", repr(self.m), "Pass e.g. m=1.0."))
        if not (0.0 < self.alpha < 1.0):
            raise DpdesignInputError(explain("alpha", "an envelope decay in (0, 1)", repr(self.alpha), "Pass e.g. alpha=0.5."))
        if self.h_constant is not None and not (np.isfinite(self.h_constant) and self.h_constant > 0):
            raise DpdesignInputError(explain("h_constant", "a finite constant C > 0 with h(k) <= C alpha^k", repr(self.h_constant),
                                             "State the envelope's geometric bound, e.g. h_constant=2.0."))

    def envelope(self, k: np.ndarray) -> np.ndarray:
        """``h(k)`` (without the factor m)."""
        k = np.asarray(k, dtype=float)
        return self.alpha**k if self.h is None else np.asarray(self.h(k), dtype=float)


@dataclass(frozen=True)
class ExponentialSchedule:
    """``b_i(k) = c_i g_i^k`` (Corollaries 4 (privacy under exponentially decaying noise, full order), 5 (closed-form epsilon, full order), 9 (privacy under exponentially decaying noise, reduced order), 10 (closed-form epsilon, reduced order))."""

    c: np.ndarray
    g: np.ndarray

    def scale(self, k: np.ndarray) -> np.ndarray:
        """``b_i(k)`` as an (N, len(k)) array."""
        return np.exp(self.log_scale(k))

    def log_scale(self, k: np.ndarray) -> np.ndarray:
        """``log b_i(k)`` as an (N, len(k)) array (exact where ``b_i(k)`` underflows)."""
        c, g = np.asarray(self.c, dtype=float), np.asarray(self.g, dtype=float)
        return np.log(c)[:, None] + np.log(g)[:, None] * np.asarray(k, dtype=float)[None, :]

    def growth_bound(self, start: int) -> float:
        """Bound on ``b(k) / b(k+1) = 1 / g`` for k >= start (every agent)."""
        return float(1.0 / np.min(self.g))


@dataclass(frozen=True)
class PolynomialSchedule:
    """``b_i(k) = c_i / (k + 1)^power`` (Corollaries 3 (privacy under polynomially decaying noise, full order), 8 (privacy under polynomially decaying noise, reduced order) use power 2)."""

    c: np.ndarray
    power: float = 2.0

    def scale(self, k: np.ndarray) -> np.ndarray:
        return np.exp(self.log_scale(k))

    def log_scale(self, k: np.ndarray) -> np.ndarray:
        return np.log(np.asarray(self.c, dtype=float))[:, None] - self.power * np.log(np.asarray(k, dtype=float) + 1.0)[None, :]

    def growth_bound(self, start: int) -> float:
        """Bound on ``p(k)/p(k+1)`` for k >= start."""
        return ((start + 2.0) / (start + 1.0)) ** self.power


@dataclass(frozen=True)
class GeneralSchedule:
    """``b_i(k) = c_i p(k)`` for a user function p (Theorem 3 (differential privacy, full order)).

    ``ratio`` is the user's promise ``p(k)/p(k+1) <= ratio`` for ``k >= horizon``; the
    sound accountant needs it to bound the tail.
    """

    c: np.ndarray
    p: Callable[[np.ndarray], np.ndarray]
    ratio: float
    horizon: int = 2000

    def scale(self, k: np.ndarray) -> np.ndarray:
        return self.c[:, None] * np.asarray(self.p(np.asarray(k, dtype=float)), dtype=float)[None, :]

    def log_scale(self, k: np.ndarray) -> np.ndarray:
        with np.errstate(divide="ignore"):
            return np.log(np.asarray(self.c, dtype=float))[:, None] + np.log(np.asarray(self.p(np.asarray(k, dtype=float)), dtype=float))[None, :]

    def growth_bound(self, start: int) -> float:
        """The given bound on ``p(k)/p(k+1)`` (the same for every start)."""
        return self.ratio
