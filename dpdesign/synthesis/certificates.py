"""What a consensus gain is worth: its radius over the spectrum and its Lyapunov certificate.

Consensus holds iff ``rho(A - lambda B K) < 1`` at every nonzero Laplacian eigenvalue
(Theorem 1 (consensus, full order) and Theorem 2 (mean-square rate, full order)),
with complex lambda for a directed graph (its Laplacian is similar to a block-triangular
Jordan form).  A certificate is a real Lyapunov matrix P and a radius ``rho_c`` with
``(A - lambda B K)^* P (A - lambda B K) <= rho_c^2 P`` at ``lambda_2`` and ``lambda_N``
(undirected), or at the vertices of the network's region (directed: a convex polygon
proven to hold every nonzero eigenvalue).  The map
``lambda -> ||P^1/2 (A - lambda BK) P^-1/2||`` is convex, so the bound holds on the
whole interval or polygon, which is what lets large graphs use only their extreme
eigenvalues or region.

References
----------
Zong et al., the mean-square rate theorem; Hengster-Movric, You, Lewis, Xie, Automatica 2013.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TypeVar

import numpy as np
import scipy.linalg as sla

from dpdesign.core.errors import DpdesignInputError, NotConsensusableError, SolverFailedError, explain
from dpdesign.core.linalg import ALMOST_ONE, spectral_radius
from dpdesign.model.network.graph import Network
from dpdesign.synthesis.lmi import MARGIN_TOL, lyapunov_program

__all__ = ["as_points", "spectrum", "certificate_points", "is_proven", "consensus_radius", "lyapunov_radius", "interval_certificate",
           "checked_lyapunov", "angle_degrees", "best_design", "INTERVAL_GRID", "SYMMETRY_RTOL"]

#: Points on [lambda_2, lambda_N] at which the radius is sampled when the full spectrum is unknown.
INTERVAL_GRID = 64
#: Relative asymmetry tolerated in a user's Lyapunov matrix.
SYMMETRY_RTOL = 1e-9

Gain = TypeVar("Gain")


def _region_sample(region: np.ndarray, count: int = INTERVAL_GRID) -> np.ndarray:
    """Points of a convex polygon with ``Im >= 0``: its vertices, its boundary and two inner rings.

    A sample only (``rho(A - lambda BK)`` is not convex in lambda): the proof comes from
    the Lyapunov certificate at the vertices.
    """
    verts = np.asarray(region, dtype=complex)
    per_edge = max(2, count // (2 * max(len(verts), 1)))
    t = np.linspace(0.0, 1.0, per_edge, endpoint=False)
    edges = verts[:, None] + t[None, :] * (np.roll(verts, -1)[:, None] - verts[:, None])
    boundary = edges.ravel()
    centre = verts.mean()
    rings = [centre + scale * (boundary - centre) for scale in (0.5, 0.0)]
    pts = np.concatenate([boundary, *rings])
    return np.unique(np.round(pts[pts.imag >= -1e-15].real + 1j * np.abs(pts[pts.imag >= -1e-15].imag), 14))


def spectrum(network: Network) -> np.ndarray:
    """The nonzero eigenvalues (complex for digraphs), else a sample of the interval or region."""
    if network.eigenvalues is not None:
        return network.consensus_eigenvalues
    if network.directed:
        return _region_sample(network.region)
    return np.linspace(network.lambda_2, network.lambda_N, INTERVAL_GRID)


def certificate_points(network: Network) -> tuple[complex, ...]:
    """Where certificates are checked: lambda_2 and lambda_N, or a directed graph's region vertices with Im >= 0."""
    if network.directed:
        return tuple(complex(z) for z in network.region_vertices)
    return (network.lambda_2, network.lambda_N)


def is_proven(network: Network, radius: float, certified_radius: float) -> bool:
    """Exact radius over a proven (exactly computed) spectrum, or a Lyapunov certificate on the interval or region.

    A directed graph's eigenvalues are computed, not proven (``spectrum_exact`` is
    False), so only its certificate proves consensus.
    """
    exact = network.eigenvalues is not None and network.spectrum_exact and radius < 1
    return bool(exact or (np.isfinite(certified_radius) and certified_radius < 1))


def as_points(lambdas) -> np.ndarray:
    """Real array for real points (the undirected path, unchanged), complex otherwise."""
    pts = np.asarray(lambdas).ravel()
    if np.iscomplexobj(pts) and np.all(pts.imag == 0):
        return pts.real.astype(float)
    return pts if np.iscomplexobj(pts) else pts.astype(float)


def consensus_radius(A: np.ndarray, B: np.ndarray, K: np.ndarray, lambdas: np.ndarray) -> float:
    """``max_lambda rho(A - lambda B K)``, i.e. ``rho(I (x) A - Lambda (x) BK)`` for Lambda = diag(lambdas).

    Parameters
    ----------
    A, B, K : the pair and the gain.
    lambdas : real or complex Laplacian eigenvalues (complex for directed graphs, whose
        Laplacian is similar to a block-triangular Jordan form, so the closed loop's
        spectrum is the union of those of ``A - lambda BK``).

    Returns
    -------
    float
        The largest spectral radius.

    Examples
    --------
    >>> A, B, K = np.array([[1.1]]), np.array([[1.0]]), np.array([[0.5]])
    >>> round(consensus_radius(A, B, K, np.array([1.0 + 1.0j, 2.0])), 6)  # |1.1 - 0.5 - 0.5j|
    0.781025
    """
    BK = B @ K
    stack = A[None] - as_points(lambdas)[:, None, None] * BK[None]
    return float(np.max(spectral_radius(stack)))


def lyapunov_radius(A: np.ndarray, B: np.ndarray, K: np.ndarray, P: np.ndarray, ends: tuple[complex, ...]) -> float:
    """Smallest ``rho_c`` with ``(A - lambda BK)^* P (A - lambda BK) <= rho_c^2 P`` at the given lambdas (P > 0 real symmetric).

    Complex lambdas (directed graphs) use the Hermitian form.  The map
    ``lambda -> ||P^1/2 (A - lambda BK) P^-1/2||_2`` is convex (a norm of an affine
    function), so the value at a polygon's vertices bounds it on the whole polygon,
    and with it ``rho(A - lambda BK)`` at every eigenvalue inside.

    Parameters
    ----------
    A, B, K : the pair and the gain.
    P : (n, n) real symmetric positive definite.
    ends : the points (real or complex), e.g. lambda_2 and lambda_N or region vertices.

    Returns
    -------
    float
        ``max_lambda sqrt(lambda_max((A - lambda BK)^* P (A - lambda BK), P))``.

    Examples
    --------
    >>> A, B, K = np.array([[1.1]]), np.array([[1.0]]), np.array([[0.5]])
    >>> round(lyapunov_radius(A, B, K, np.eye(1), (1.0 + 1.0j, 2.0)), 6)  # max(|0.6 - 0.5j|, |0.1|)
    0.781025
    """
    worst = 0.0
    for lam in as_points(ends):
        Acl = A - lam * B @ K
        M = Acl.conj().T @ P @ Acl
        worst = max(worst, float(np.max(sla.eigvalsh((M + M.conj().T) / 2, P))))
    return float(np.sqrt(max(worst, 0.0)))


def angle_degrees(z: complex) -> float:
    """``|arg z|`` in degrees, as the error messages quote the widest eigenvalue."""
    return float(np.degrees(abs(np.angle(z))))


def checked_lyapunov(lyapunov: np.ndarray) -> np.ndarray:
    """A user's P must be symmetric (relative 1e-9) and positive definite; symmetrised on the way in."""
    P = np.asarray(lyapunov, dtype=float)
    scale = float(np.max(np.abs(P))) if P.size else 0.0
    asym = float(np.max(np.abs(P - P.T))) if P.size else 0.0
    if not np.all(np.isfinite(P)) or asym > SYMMETRY_RTOL * scale:
        raise DpdesignInputError(
            explain("lyapunov", f"a symmetric matrix (|P - P'| <= {SYMMETRY_RTOL:g} max|P|)",
                    f"max |P - P'| = {asym:.3g} with max |P| = {scale:.3g}", "Pass (P + P') / 2, or the P of your certificate.")
        )
    P = (P + P.T) / 2
    low = float(np.min(np.linalg.eigvalsh(P))) if P.size else 0.0
    if not low > 0:
        raise DpdesignInputError(
            explain("lyapunov", "a positive definite matrix", f"smallest eigenvalue {low:.3g}",
                    "A Lyapunov certificate needs P > 0; omit lyapunov= to let dpdesign look for one.")
        )
    return P


def interval_certificate(A: np.ndarray, B: np.ndarray, K: np.ndarray, ends: tuple[complex, ...]) -> tuple[np.ndarray | None, float]:
    """A P with ``rho_c < 1`` on the interval or polygon spanned by ``ends`` for a given K, or (None, nan).

    Stein-equation matrices at the ends and at their mean first (no solver; a complex
    point's Hermitian solution contributes its real part, the average of the solutions
    at the point and its conjugate, as a candidate); then a common-Lyapunov LMI at the
    ends, sound on the whole convex hull since the inequality is convex in lambda.
    Every candidate is checked from its matrices; one with ``rho_c >= 1`` proves
    nothing and is dropped.
    """
    found: list[tuple[float, np.ndarray]] = []
    pts = as_points(ends)
    centre = pts.mean().real if np.iscomplexobj(pts) else 0.5 * (pts[0] + pts[-1])
    candidates = (pts[0], centre, pts[-1]) if not np.iscomplexobj(pts) else (centre, *pts)
    for lam in candidates:
        Acl = A - lam * B @ K
        if spectral_radius(Acl) >= 1:
            return None, float("nan")  # unstable at lam: nothing can certify the interval or polygon
        try:
            P = sla.solve_discrete_lyapunov(Acl.conj().T, np.eye(A.shape[0]))
            P = np.real(P + P.conj().T) / 2
            found.append((lyapunov_radius(A, B, K, P, ends), P))
        except (np.linalg.LinAlgError, ValueError):
            continue
    if not any(cert < 1 for cert, _ in found):
        program = lyapunov_program(tuple(A - lam * B @ K for lam in ends))
        try:
            if program.margin(ALMOST_ONE, what="consensus certificate LMI") > MARGIN_TOL:
                P = program.solution["P"]
                P = (P + P.T) / 2
                found.append((lyapunov_radius(A, B, K, P, ends), P))
        except (SolverFailedError, np.linalg.LinAlgError, ValueError):
            pass
    good = [(cert, P) for cert, P in found if np.isfinite(cert) and cert < 1]
    if not good:
        return None, float("nan")
    cert, P = min(good, key=lambda item: item[0])
    return P, float(cert)


def best_design(designs: Sequence[Callable[[], Gain]], key: Callable[[Gain], object]) -> Gain:
    """Run each design in turn and keep the best by ``key``; the ones that do not apply are skipped.

    A design that raises :class:`~dpdesign.core.errors.NotConsensusableError` or
    :class:`~dpdesign.core.errors.SolverFailedError` does not apply (method "auto" tries
    the next); when none applies, their messages are joined in one error.

    Parameters
    ----------
    designs : callables without arguments, each returning a gain.
    key : the order on gains (the smallest is returned).

    Raises
    ------
    NotConsensusableError
        Every design failed (the messages, separated by ``|``).
    """
    found, errors = [], []
    for design in designs:
        try:
            found.append(design())
        except (NotConsensusableError, SolverFailedError) as exc:
            errors.append(str(exc))
    if not found:
        raise NotConsensusableError(" | ".join(errors))
    return min(found, key=key)
