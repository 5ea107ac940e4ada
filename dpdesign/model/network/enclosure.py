"""Proven enclosures of the eigenvalues of one diagonal block of a directed Laplacian.

A block is the root component's Laplacian block (eigenvalue 0 once, null vector 1) or a
grounded block (a nonsingular M-matrix).  Its eigenvalues lie in ``conv(points) +
disc(radius)`` (:class:`Enclosure`), proven either from the computed eigenvectors
(Proposition D4 of the topologies notes: a Bauer-Fike type disc, :func:`eigvec_enclosure`)
or from a weighted numerical range cut by Gershgorin discs and, for the root, the
half-plane of Proposition D6 (Proposition D5, :func:`range_enclosure`).  Every formed
quantity's rounding is bounded with Higham's gamma_k.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.linalg import cho_solve, matrix_balance

from dpdesign.model.network.polygon import half_plane_polygon

__all__ = [
    "EIGVEC_LIMIT",
    "OSBORNE_LIMIT",
    "UNIT_ROUNDOFF",
    "Enclosure",
    "diag_error",
    "eigvec_enclosure",
    "gamma",
    "gershgorin_support",
    "osborne_scaling",
    "range_enclosure",
]

#: Unit roundoff of binary64.
UNIT_ROUNDOFF = np.finfo(float).eps / 2
# A block's computed eigenvectors prove its region when the Bauer-Fike type radius is at most this share of its scale
# (and keeps the disc off 0); the weighted numerical range that replaces it is much looser on Jordan-like blocks.
_EIGVEC_SHARE = 1e-3
# Largest block whose computed eigenvectors are used (LAPACK's eig of 2000 x 2000 takes ~5 s on one core, the proof
# ~2 s more); larger blocks (only when DENSE_SPECTRUM_LIMIT is raised) get the weighted numerical range.
EIGVEC_LIMIT = 2000
# Largest Jordan-like block that gets Osborne's balancing to convergence before the weighted numerical range.
OSBORNE_LIMIT = 500
# Largest block whose weighted numerical range is evaluated at 9 angles (complex Hermitian eigensolves); larger
# blocks get the real directions and the imaginary axis only.
_RANGE_FULL_LIMIT = 300
# Backward error assumed for LAPACK's symmetric eigen- and singular value solvers: the computed values are exact
# for a matrix within _SOLVER_C n u ||X||_F of X (a generous version of the textbook O(n u ||X||_2)).
_SOLVER_C = 10.0




def gamma(k: int) -> float:
    """Higham's ``gamma_k = k u / (1 - k u)``: relative error bound of a floating sum or dot product of k terms."""
    return k * UNIT_ROUNDOFF / (1 - k * UNIT_ROUNDOFF)


@dataclass(frozen=True)
class Enclosure:
    """Every eigenvalue of a block lies in ``conv(points) + disc(radius)``; ``how`` says why."""

    points: np.ndarray
    radius: float
    how: str

    def support(self, angles: np.ndarray) -> np.ndarray:
        """Upper bounds of ``max Re(e^(-i theta) lambda)`` over the block's eigenvalues, one per angle."""
        return np.max(np.real(np.exp(-1j * angles)[:, None] * self.points[None, :]), axis=1) + self.radius



def diag_error(adj: sp.csr_array, degrees: np.ndarray) -> np.ndarray:
    """Bound of ``|d_i - fl(d_i)|``: the stored degree is a floating sum of the row's weights."""
    return gamma(max(int(np.max(np.diff(adj.indptr))), 1)) * degrees


def osborne_scaling(M: np.ndarray, steps: int = 3000, tol: float = 1e-2) -> np.ndarray:
    """Powers of 2 ``s`` that nearly equalise the off-diagonal row and column norms of ``S^-1 M S`` (Osborne).

    LAPACK's balancing stops early on a cycle with one weak link (a Jordan-like block);
    iterated to convergence, Osborne's scaling spreads the weak link evenly around the
    cycle, which makes the block nearly normal.  Damped simultaneous updates
    ``s_i <- s_i (r_i / c_i)^(1/8)`` on the logarithms, rounded to powers of 2 (exact similarity).
    """
    off2 = np.abs(M) ** 2
    np.fill_diagonal(off2, 0.0)
    logs = np.zeros(len(M))
    for _ in range(steps):  # iterations of a vectorised update, not a loop over agents
        b2 = off2 * np.exp(2 * (logs[None, :] - logs[:, None]))
        gap = np.log(b2.sum(axis=1)) - np.log(b2.sum(axis=0))
        if np.max(np.abs(gap)) < tol:
            break
        logs += gap / 8
    return np.exp2(np.round(logs / np.log(2)))


def _cholesky_sigma_min_lower(T: np.ndarray) -> float:
    """A proven lower bound of the smallest singular value of a real T from Cholesky (0.0 when none is found).

    ``lambda_min(T'T) >= s^2`` once the floating-point Cholesky factorisation of
    ``fl(T'T) - (s^2 + c) I`` runs to completion, with c covering the rounding of
    ``T'T`` (``gamma_n ||T||_F^2``) and of the factorisation (twice Rump's
    ``gamma_(n+1) tr`` shift, BIT 46, 2006).  s^2 is a fraction of the Rayleigh quotient
    after inverse iteration with the Cholesky factor of ``T'T``.
    """
    n = T.shape[1]
    G = T.T @ T
    shift = gamma(n) * float(np.sum(T * T)) + 2 * gamma(n + 1) * float(np.trace(G)) + 1e-300
    try:
        factor = (np.linalg.cholesky(G), True)
    except np.linalg.LinAlgError:
        return 0.0
    x = np.random.default_rng(0).standard_normal(n)
    for _ in range(8):  # inverse iteration towards the smallest eigenvalue of T'T (an estimate is enough)
        x = cho_solve(factor, x)
        x /= np.sqrt(float(x @ x))
    estimate = float(x @ (G @ x))
    eye = np.eye(n)
    for share in (0.9, 0.5, 0.1, 0.01):
        try:
            np.linalg.cholesky(G - (share * estimate + shift) * eye)
        except np.linalg.LinAlgError:
            continue
        return float(np.sqrt(share * estimate))
    return 0.0


#: Blocks up to this order whose Cholesky certificate fails (T'T squares kappa(T)) get an SVD one.
_SVD_SIGMA_LIMIT = 500


def _sigma_min_lower(T: np.ndarray) -> float:
    """A proven lower bound of the smallest singular value of a real T (0.0 when none is found).

    First the Cholesky certificate (:func:`_cholesky_sigma_min_lower`), which works on
    ``T'T`` and so fails once ``kappa(T)^2`` reaches ``1/eps`` (a nearly defective
    eigenvalue, e.g. a double in-degree with a Jordan-like block).  Then, for blocks up to
    _SVD_SIGMA_LIMIT, the singular values themselves: the SVD is backward stable, its values
    are exact for ``T + dT`` with ``||dT||_2 <= p(n) u ||T||_2``, and Weyl's inequality gives
    ``sigma_min(T) >= sigma_min_computed - ||dT||_2``; ``p(n) = 10 n`` is the margin taken.
    """
    lower = _cholesky_sigma_min_lower(T)
    if lower > 0 or T.shape[1] > _SVD_SIGMA_LIMIT:
        return lower
    try:
        sigma = np.linalg.svd(T, compute_uv=False)
    except np.linalg.LinAlgError:
        return 0.0
    margin = 10 * T.shape[1] * np.finfo(float).eps * float(np.linalg.norm(T))
    return max(float(sigma[-1]) - margin, 0.0)


def eigvec_enclosure(M: np.ndarray, derr: np.ndarray, root: bool,
                      scaling: np.ndarray | None = None) -> tuple[np.ndarray, Enclosure | None]:
    """Computed eigenvalues of a block and, when its eigenvectors are well conditioned, a proven enclosure.

    The block is first balanced, ``M <- S^-1 M S`` with S a diagonal of powers of 2 (exact,
    same diagonal, root null vector ``S^-1 1``; LAPACK's balancing, or ``scaling``).  In
    real form, a complex pair ``a +- ib`` with eigenvector ``x + iy`` gives the columns
    ``x, y`` and the block ``[[a, b], [-b, a]]`` (normal, numerical range the segment
    between ``a +- ib``).  Let ``T`` be the real eigenvector matrix (grounded block) or
    ``[c S^-1 1, V_2]`` (root block: the exact null vector and the other eigenvectors),
    ``Lambda_2`` the real block-diagonal form and ``E = M V_2 - V_2 Lambda_2`` the exact
    residual of the exact block (whose diagonal differs from the stored one by at most
    ``derr``; ``M S^-1 1 = 0`` exactly for the root).  Then ``T^-1 M T = Lambda + T^-1 [0, E]``
    (block upper-triangular for the root, the zero eigenvalue split off exactly), so by
    ``W(Lambda + F) in W(Lambda) + W(F)`` and ``W(Lambda) = conv(eigenvalues)`` (Lambda
    normal) every other eigenvalue lies in ``conv(Lambda_2) + disc(||E||_F / sigma_min(T))``.
    ``||E||_F`` is bounded by the computed residual's plus ``2 gamma_(n+2) (||M||_F ||V||_F
    + || |V||Lambda| ||_F) + || derr |V| ||_F``; sigma_min(T) from below by :func:`_sigma_min_lower`.
    """
    n = M.shape[0]
    if n > EIGVEC_LIMIT:
        w = np.linalg.eigvals(M)
        return (np.concatenate([[0.0], np.delete(w, int(np.argmin(np.abs(w))))]) if root else w), None
    # Balancing by powers of 2 (LAPACK gebal, or the given Osborne scaling) is an exact similarity B = S^-1 M S;
    # the root's null vector is S^-1 1.
    if scaling is None:
        M, (scaling, _) = matrix_balance(M, permute=False, separate=True)
    else:
        M = (M * scaling[None, :]) / scaling[:, None]
    w, V = np.linalg.eig(M)
    zero = int(np.argmin(np.abs(w)))
    eig = np.concatenate([[0.0], np.delete(w, zero)]) if root else w
    pos = np.flatnonzero(w.imag > 0)
    if (not np.all(np.isfinite(V)) or np.any(pos + 1 >= n) or not np.array_equal(w[np.minimum(pos + 1, n - 1)],
                                                                                  np.conj(w[pos]))
            or (root and w[zero].imag != 0)):
        return eig, None
    Vr = V.real.copy()
    Vr[:, pos + 1] = V[:, pos].imag
    b = w[pos].imag
    VL = Vr * w.real[None, :]
    VL[:, pos] -= Vr[:, pos + 1] * b
    VL[:, pos + 1] += Vr[:, pos] * b
    absV = np.abs(Vr)
    absVL = absV * np.abs(w.real)[None, :]
    absVL[:, pos] += absV[:, pos + 1] * b
    absVL[:, pos + 1] += absV[:, pos] * b
    keep = np.arange(n) != zero if root else np.ones(n, bool)
    # ||E||_F <= ||computed residual||_F + 2 gamma_(n+2) (|| |M||V| ||_F + || |V||Lambda| ||_F) + ||derr |V| ||_F,
    # and || |M||V| ||_F <= ||M||_F ||V||_F (cheaper than the product |M| |V|)
    resid = float(np.linalg.norm((M @ Vr - VL)[:, keep]))
    rounding = 2 * gamma(n + 2) * (float(np.linalg.norm(M)) * float(np.linalg.norm(absV[:, keep]))
                                    + float(np.linalg.norm(absVL[:, keep])))
    bound = (resid + rounding + float(np.linalg.norm(derr[:, None] * absV[:, keep]))) * (1 + 1e-10)
    if root:
        w2 = w[keep]
        null = 1 / scaling
        T = np.column_stack([null / np.sqrt(float(null @ null)), Vr[:, keep]])  # a float times S^-1 1: exact
    else:
        w2, T = w, Vr
    smin = _sigma_min_lower(T)
    scale = max(float(np.max(np.abs(w2))), float(np.max(np.abs(np.diag(M)))))
    if smin <= 0:
        return eig, None
    radius = bound / smin * (1 + 1e-8)
    if radius > _EIGVEC_SHARE * scale or float(np.min(w2.real)) <= radius:
        return eig, None
    return eig, Enclosure(w2, radius, "computed eigenvectors (Bauer-Fike type disc of radius "
                                       f"{radius:.1e} around the computed eigenvalues)")


def gershgorin_support(centres: np.ndarray, radii: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Support of the union of discs ``|z - c_i| <= r_i`` (real centres) at each angle."""
    return np.max(np.cos(angles)[:, None] * centres[None, :] + radii[None, :], axis=1)


def range_enclosure(M: np.ndarray, derr: np.ndarray, root: bool, r: np.ndarray | None) -> Enclosure:
    """A proven enclosure of a block from a weighted numerical range, Gershgorin discs and a half-plane.

    With a positive diagonal ``G`` every eigenvalue of M lies in the numerical range of
    ``K = G M G^-1`` (similar to M), whose support at angle theta is ``lambda_max`` of the
    Hermitian part of ``e^(-i theta) K``, and in the union of the Gershgorin discs of ``K``.  Grounded
    block: ``G = diag(sqrt(x / y))``, ``x = M^-T 1``, ``y = M^-1 1`` (the weight that makes
    ``H M + M' H`` positive definite for an M-matrix), and discs scaled by ``y`` (radius
    ``d_i - 1 / y_i``).  Root block: ``G = diag(v)``, ``v = sqrt(r)``, and the half-plane
    ``Re z >= mu``: a left eigenvector y of a nonzero eigenvalue has ``1'y = 0`` exactly, so
    ``w = G^-1 y`` is orthogonal to v and ``Re lambda = w* sym(K) w / w* w >= min over v-perp``,
    which is at least ``lambda_min(sym(K) + tau v v')``.  Any positive weights are valid (the
    computed ones only make the bounds tight).  Margins: the rounding of K (``2u |K|``), of
    its Hermitian parts (2 gamma_4 ||K||_F), the eigensolver (``_SOLVER_C n u ||.||_F``) and
    the stored diagonal (``max derr``).
    """
    n = M.shape[0]
    one = np.ones(n)
    if root:
        g = np.sqrt(np.maximum(r, 0))
        scaling = "sqrt(r)"
    else:
        x, y = np.linalg.solve(M.T, one), np.abs(np.linalg.solve(M, one))
        y = np.where(np.isfinite(y) & (y > 0), y, 1.0)
        g = np.sqrt(np.abs(x) / y)
        scaling = "sqrt(x / y), x = M^-T 1, y = M^-1 1"
    g = np.where(np.isfinite(g) & (g > 0), g, 1.0)
    K = (g[:, None] * M) / g[None, :]
    normK = float(np.linalg.norm(K))
    kerr = 2 * gamma(2) * normK + float(np.max(derr))
    margin = kerr + (2 * gamma(4) + _SOLVER_C * n * UNIT_ROUNDOFF) * normK
    angles = np.arange(16) * np.pi / 8
    sym = (K + K.T) / 2
    if root:
        # B >= sym(K), and w' B w = w' sym(K) w on v-perp: one eigensolve bounds both real directions
        v = g
        tau = float(np.max(np.diag(M))) / float(v @ v)
        B = sym + tau * np.outer(v, v)
        ev = np.linalg.eigvalsh(B)
        lift = kerr + 2 * gamma(3) * tau * float(v @ v) + (2 * gamma(4) + _SOLVER_C * n * UNIT_ROUNDOFF) * float(np.linalg.norm(B))
        mu = float(ev[0]) - lift
        upper = {0: float(ev[-1]) + lift, 8: -mu}
    else:
        ev = np.linalg.eigvalsh(sym)
        upper = {0: float(ev[-1]) + margin, 8: -float(ev[0]) + margin}
    if n <= _RANGE_FULL_LIMIT:
        for k in range(1, 8):
            herm = (np.exp(-1j * angles[k]) * K + np.exp(1j * angles[k]) * K.T) / 2
            upper[k] = float(np.linalg.eigvalsh(herm)[-1]) + margin
    else:
        # Hermitian part of -i K is -i S, S = (K - K') / 2 real skew: its top eigenvalue is ||S||_2 = sqrt(lambda_max(S'S))
        skew = (K - K.T) / 2
        gram = skew.T @ skew
        top = float(np.linalg.eigvalsh(gram)[-1]) + (gamma(n) + _SOLVER_C * n * UNIT_ROUNDOFF) * float(np.sum(skew * skew))
        upper[4] = float(np.sqrt(max(top, 0.0))) + kerr + gamma(2) * normK
    h_range = np.full(16, np.inf)
    for k, val in upper.items():
        h_range[k] = h_range[(16 - k) % 16] = val  # real K: the range is closed under conjugation
    off = np.abs(K - np.diag(np.diag(K)))
    radii = off.sum(axis=1) * (1 + gamma(n + 2)) + derr  # K's entries (2 roundings) and their sum
    h_gersh = gershgorin_support(np.diag(M), radii, angles)
    how = f"the numerical range of G M G^-1 with G = diag({scaling}) and its Gershgorin discs"
    if root:
        how += f", cut by Re z >= {mu:.6g} (left eigenvectors of nonzero eigenvalues are orthogonal to 1)"
    else:
        offy = (np.abs(M - np.diag(np.diag(M))) @ y) / y * (1 + gamma(n + 2))
        h_gersh = np.minimum(h_gersh, gershgorin_support(np.diag(M), offy + derr, angles))
    verts = half_plane_polygon(angles, np.minimum(h_range, h_gersh))
    return Enclosure(verts, 0.0, how)

