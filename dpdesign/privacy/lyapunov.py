"""A closed-form geometric tail for impulse-response sums, from a Lyapunov (weighted) norm.

For a stable ``F`` and any ``r`` with ``rho(F) < r``, the Stein equation
``(F/r)' P (F/r) - P = -I`` has a solution ``P > 0``, and then ``F' P F = r^2 (P - I) <= r^2 P``:
in the norm ``|x|_P = sqrt(x' P x)`` every step contracts by ``r``, ``|F x|_P <= r |x|_P``.
With ``c1 = max_{||x||_1 <= 1} |x|_P = max_i sqrt(P_ii)`` (a convex function peaks at a
vertex of the l1 ball) and ``c2 = max_{|x|_P <= 1} ||x||_1 = max_sigma sqrt(sigma' P^-1 sigma)``
over sign vectors sigma,

    ``||F^j y||_1 <= c2 |F^j y|_P <= c2 r^j |y|_P <= c1 c2 r^j ||y||_1``  for every y, j >= 0.

Hence for any sequence ``s(t) = ||F^(t-1) X||_1`` (X any matrix, induced norms taken
column by column) and ``g > r``:

    ``sum_{t >= a} s(t) g^-t <= kappa s(a) g^-a / (1 - r/g)``,  ``kappa = c1 c2``.

This holds at every ``a`` without any horizon, so it removes the need for a p with
``||F^p||_1 < g^p`` inside a finite horizon, which does not exist near the singular
point (g just above rho(F), Jordan blocks).  :func:`lyapunov_tail` applies the middle
inequality to the actual matrix ``Y = F^(a-1) X`` (so only c2 is paid, not c1 c2) and
tries several r in (rho(F), g), keeping the best.
"""

from __future__ import annotations

from itertools import product

import numpy as np
import scipy.linalg

__all__ = ["lyapunov_tail"]

#: Fractions theta of the way from rho(F) to g at which r = rho + theta (g - rho) is tried.
_THETAS = (0.3, 0.5, 0.7, 0.85, 0.95)
#: Up to this dimension c2 is the exact maximum over sign vectors; above, a bound.
_EXACT_SIGNS = 12


def _weighted_norm(F: np.ndarray, r: float) -> tuple[np.ndarray, float] | None:
    """P with ``F' P F <= r^2 P`` (checked) and ``c2 = max_{|x|_P <= 1} ||x||_1``, or None."""
    n = F.shape[0]
    try:
        P = scipy.linalg.solve_discrete_lyapunov((F / r).T, np.eye(n))
        P = 0.5 * (P + P.T)
        eig = np.linalg.eigvalsh(P)
        if not np.all(np.isfinite(P)) or eig[0] <= 0:
            return None
        if np.linalg.eigvalsh(r * r * P - F.T @ P @ F)[0] < -1e-9 * eig[-1]:
            return None
        Pinv = np.linalg.inv(P)
    except (np.linalg.LinAlgError, ValueError):
        return None
    if n <= _EXACT_SIGNS:
        signs = np.array([(1.0,) + s for s in product((1.0, -1.0), repeat=n - 1)])
        c2 = float(np.sqrt(np.max(np.einsum("ki,ij,kj->k", signs, Pinv, signs))))
    else:
        c2 = float(np.sqrt(np.sum(np.abs(Pinv))))
    return P, c2 * (1.0 + 1e-9 * n)


def lyapunov_tail(F: np.ndarray, rho: float, g: float, Y: np.ndarray) -> float:
    """Bound of ``sum_{j >= 0} ||F^j Y||_1 g^-j`` (induced 1-norm, column by column), or inf.

    ``||F^j Y e_i||_1 <= c2 |F^j Y e_i|_P <= c2 r^j |Y e_i|_P``, so the sum is at most
    ``c2 max_i |Y e_i|_P / (1 - r/g)``; the least value over the trial rates r in
    (rho, g) is returned.  Using the actual Y (not ``||Y||_1``) avoids the factor c1.
    """
    if not (np.isfinite(g) and g > rho):
        return float("inf")
    best = float("inf")
    for theta in _THETAS:
        r = rho + theta * (g - rho)
        if r <= 0:
            continue
        found = _weighted_norm(F, r)
        if found is None:
            continue
        P, c2 = found
        yP = float(np.sqrt(np.max(np.einsum("ij,ik,kj->j", Y, P, Y))))
        best = min(best, c2 * yP / (1.0 - r / g))
    return best
