"""The proven region of a directed graph's nonzero Laplacian eigenvalues (Propositions D3 to D6).

In a topological order of the strongly connected components L is block lower-triangular
(Proposition D3), so the region is the polygon circumscribing proven enclosures of the
diagonal blocks: Bauer-Fike type discs from the computed eigenvectors or weighted numerical
ranges (:mod:`dpdesign.model.network.enclosure`) for graphs up to the dense limit;
Gershgorin discs and the randomised half-plane of Proposition D6 for larger ones.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from dpdesign.core.errors import GraphError, explain
from dpdesign.model.network.enclosure import (
    EIGVEC_LIMIT, OSBORNE_LIMIT, UNIT_ROUNDOFF, Enclosure, diag_error, eigvec_enclosure, gamma, gershgorin_support,
    osborne_scaling, range_enclosure,
)
from dpdesign.model.network.lanczos import MAX_LANCZOS_STEPS, SPECTRUM_FAILURE_PROBABILITY, lanczos_top
from dpdesign.model.network.left_vector import left_null_vector, source_components
from dpdesign.model.network.polygon import MAX_REGION_VERTICES, half_plane_polygon, region_angles

__all__ = ["DirectedSpectrum", "directed_spectrum"]

# Relative widening of the final half-planes: covers every rounding in forming the polygons (< 1e-12 relative).
_WIDEN = 1e-10


@dataclass(frozen=True, eq=False)
class DirectedSpectrum:
    """The spectrum of a directed Laplacian and a proven region holding its nonzero part.

    Attributes
    ----------
    eigenvalues : (N,) complex, computed (not proven), ``eigenvalues[0] = 0``, sorted by real
        part; None for large graphs.  Agents outside the root component contribute their
        diagonal blocks' eigenvalues (exactly ``d_i`` for a singleton component).
    region : complex vertices of a convex polygon (counterclockwise, closed under
        conjugation, at most 32 vertices) proven to hold every nonzero eigenvalue.
    lambda_2, lambda_N : ``min Re`` and ``max |z|`` over the region.
    proof : how the region was proven (one sentence per kind of block).
    left_vector : ``r >= 0``, ``r' L = 0``, ``sum r = 1``, zero outside the root component.
    disc_radius : the largest radius of the blocks' enclosures: every nonzero eigenvalue lies
        within this distance of the convex hull of its block's enclosure points (the computed
        eigenvalues of a block proven by its eigenvectors, whose radius is the Bauer-Fike type
        ``||E||_F / sigma_min(T)`` with its rounding margins); None for large graphs, whose
        region comes from Gershgorin discs and a half-plane instead.
    rounding : how far the region reaches beyond the blocks' enclosures in each of its
        directions ``theta_k``: the widening of its half-planes (``1e-10`` of the largest
        support value) plus the most any vertex lies outside them (the polygon's tolerances).
        So ``min Re(region) >= min over blocks of (min Re(points) - radius) - rounding``.
    """

    eigenvalues: np.ndarray | None
    region: np.ndarray
    lambda_2: float
    lambda_N: float
    proof: str
    left_vector: np.ndarray | None
    disc_radius: float | None
    rounding: float


def _region(enclosures: list[Enclosure], angles: np.ndarray | None = None,
            support: np.ndarray | None = None) -> tuple[np.ndarray, float]:
    """The polygon circumscribing the union of the enclosures (and half-planes ``support`` at ``angles``).

    Also returns how far it reaches beyond their supports: the widening plus the largest
    excess of a vertex over a half-plane (see ``DirectedSpectrum.rounding``).
    """
    if angles is None:
        points = np.concatenate([e.points for e in enclosures])
        # discs of rounding size need no fill: then a segment of real eigenvalues (a tree) gets a thin rectangle
        tiny = max(e.radius for e in enclosures) <= 1e-9 * float(np.max(np.abs(points)))
        angles = region_angles(points, np.pi / 2 if tiny else np.pi / 8)
    h = np.full(len(angles), -np.inf) if support is None else support.copy()
    for e in enclosures:
        h = np.maximum(h, e.support(angles))
    h = np.maximum(h, h[(len(angles) - np.arange(len(angles))) % len(angles)])  # the spectrum of a real L is
    widening = _WIDEN * float(np.max(np.abs(h)))                                 # closed under conjugation
    region = half_plane_polygon(angles, h + widening)
    excess = np.real(np.exp(-1j * angles)[:, None] * region[None, :]) - (h + widening)[:, None]
    return region, widening + max(float(np.max(excess)), 0.0)


def _dense_directed(adj: sp.csr_array, degrees: np.ndarray, labels: np.ndarray, root: int,
                    left: np.ndarray) -> DirectedSpectrum:
    """Computed eigenvalues and a proven region block by block (see :func:`directed_spectrum`)."""
    derr = diag_error(adj, degrees)
    counts = np.bincount(labels)
    single = (counts[labels] == 1) & (labels != root)
    enclosures, eig, kinds, widest = [], [np.zeros(1, complex)], {}, 0.0
    if single.any():
        d = degrees[single]
        enclosures.append(Enclosure(d.astype(complex), float(np.max(derr[single])), "singleton components"))
        eig.append(d.astype(complex))
        kinds["a singleton component: its in-degree, exactly"] = int(single.sum())
    order = np.argsort(labels, kind="stable")
    for block in np.split(order, np.cumsum(counts)[:-1]):  # loop over components, not agents
        if len(block) == 1:
            continue
        is_root = bool(labels[block[0]] == root)
        M = np.diag(degrees[block]) - adj[block][:, block].toarray()
        vals, enc = eigvec_enclosure(M, derr[block], is_root)
        if enc is None and len(block) <= OSBORNE_LIMIT:
            vals, enc = eigvec_enclosure(M, derr[block], is_root, osborne_scaling(M))
        eig.append(vals[1:] if is_root else vals)
        if enc is None:
            enc = range_enclosure(M, derr[block], is_root, left[block] if is_root else None)
            kind = (f"a block with ill-conditioned eigenvectors (or over {EIGVEC_LIMIT} agents): " + enc.how)
        else:
            kind = ("a block with well-conditioned eigenvectors after exact balancing: the computed eigenvalues, each "
                    "within a disc of radius ||residual||_F / sigma_min(eigenvectors) (numerical range of the similar "
                    "matrix)")
            widest = max(widest, enc.radius)
        kinds[kind] = kinds.get(kind, 0) + 1
        enclosures.append(enc)
    rest = np.concatenate(eig[1:])
    eigenvalues = np.concatenate([[0.0], rest[np.lexsort((rest.imag, rest.real))]]).astype(complex)
    region, rounding = _region(enclosures)
    parts = "; ".join(f"{count} x {kind}" for kind, count in kinds.items())
    discs = f" (largest disc radius {widest:.1e})" if widest else ""
    proof = ("L is block lower-triangular in a topological order of the strongly connected components, so its "
             "nonzero eigenvalues are those of the diagonal blocks (the root block's zero split off exactly by its "
             f"null vector 1): {parts}{discs}; the region is a {len(region)}-gon circumscribing their union, its "
             f"half-planes widened by {_WIDEN:g} of the scale to cover rounding")
    return DirectedSpectrum(eigenvalues, region, float(region.real.min()), float(np.abs(region).max()), proof, left,
                            max(e.radius for e in enclosures), rounding)


def _sparse_directed(adj: sp.csr_array, degrees: np.ndarray, labels: np.ndarray, root: int, left: np.ndarray, *,
                     dense_limit: int, rng: int = 0, delta: float = SPECTRUM_FAILURE_PROBABILITY) -> DirectedSpectrum:
    """A proven region for a large sparse digraph without dense eigensolvers (see :func:`directed_spectrum`)."""
    angles = np.arange(MAX_REGION_VERTICES) * 2 * np.pi / MAX_REGION_VERTICES
    derr = diag_error(adj, degrees)
    counts = np.bincount(labels)
    in_root = labels == root
    single = (counts[labels] == 1) & ~in_root
    enclosures, proofs = [], []
    h = np.full(len(angles), -np.inf)
    if single.any():
        enclosures.append(Enclosure(degrees[single].astype(complex), float(np.max(derr[single])), "singletons"))
        proofs.append(f"{int(single.sum())} singleton components: their in-degrees, exactly")
    grounded = ~in_root & ~single
    if grounded.any():
        idx = np.flatnonzero(grounded)
        sub = sp.csr_array(adj[idx][:, idx])
        M = sp.csc_array(sp.diags_array(degrees[idx]) - sub)
        y = _grounded_solve(M)
        grow = 1 + gamma(int(np.max(np.diff(sub.indptr), initial=0)) + 2)
        plain = gershgorin_support(degrees[idx], np.asarray(sub.sum(axis=1)).ravel() * grow + derr[idx], angles)
        scaled = gershgorin_support(degrees[idx], (sub @ y) / y * grow + derr[idx], angles)
        h = np.maximum(h, np.minimum(plain, scaled))
        proofs.append(f"{len(idx)} agents in downstream components: the Gershgorin discs of Y^-1 M Y, Y = diag(M^-1 1) "
                      "(M the nonsingular M-matrix of their rows and columns; radius d_i - 1/y_i)")
    if in_root.sum() > 1:
        idx = np.flatnonzero(in_root)
        hr, proof = _sparse_root_support(sp.csr_array(adj[idx][:, idx]), degrees[idx], derr[idx], left[idx], angles,
                                         dense_limit=dense_limit, rng=rng, delta=delta)
        h = np.maximum(h, hr)
        proofs.append(proof)
    region, rounding = _region(enclosures, angles, h)
    proof = ("L is block lower-triangular in a topological order of the strongly connected components, so its "
             "nonzero eigenvalues are those of the root block (zero split off) and of the rest: " + "; ".join(proofs))
    return DirectedSpectrum(None, region, float(region.real.min()), float(np.abs(region).max()), proof, left, None,
                            rounding)


def _grounded_solve(M: sp.csc_array) -> np.ndarray:
    """A positive approximation of ``M^-1 1`` (sparse LU up to 50000 agents, else Jacobi-preconditioned GMRES).

    Any positive y gives valid scaled Gershgorin discs; the closer to ``M^-1 1``, the further
    they stay from 0.
    """
    n = M.shape[0]
    one = np.ones(n)
    if n <= 50_000:
        y = spla.splu(M).solve(one)
    else:
        jacobi = spla.LinearOperator(M.shape, matvec=lambda x: x / M.diagonal())
        y = spla.gmres(M, one, M=jacobi, rtol=1e-10, atol=0.0, restart=30, maxiter=20)[0]
    y = np.abs(y)
    return np.where(np.isfinite(y) & (y > 0), y, 1.0)


def _sparse_root_support(adj: sp.csr_array, degrees: np.ndarray, derr: np.ndarray, r: np.ndarray, angles: np.ndarray,
                         *, dense_limit: int, rng: int, delta: float) -> tuple[np.ndarray, str]:
    """Support of a proven region of the root block's nonzero eigenvalues: Gershgorin cut by ``Re z >= mu``.

    With ``v = sqrt(r) > 0`` and ``K = V L V^-1``: a left eigenvector y of a nonzero
    eigenvalue has ``1'y = 0`` exactly, so ``w = V^-1 y`` is orthogonal to v and
    ``Re lambda = w* sym(K) w / w* w >= mu = min over v-perp of sym(K)`` (any v > 0 is valid;
    ``v = sqrt(r)`` makes v the null vector of sym(K), so mu is its second eigenvalue).  mu is
    bounded below by Lanczos on ``sigma I - sym(K)`` over v-perp (sigma from Gershgorin) with
    the Kuczynski-Wozniakowski bound, as in :func:`dpdesign.model.network.undirected.spectral_bounds`.  The discs are those of
    the rows of L, of K and of the columns of L (out-weights).
    """
    n = adj.shape[0]
    v = np.sqrt(np.maximum(r, 0))
    v = np.where(v > 0, v, float(np.min(v[v > 0])))
    vhat = v / np.sqrt(np.sum(v * v))
    lap = sp.csr_array(sp.diags_array(degrees) - adj)
    lap_t = sp.csr_array(lap.T)
    scaled = sp.csr_array(sp.diags_array(v) @ adj @ sp.diags_array(1 / v))
    grow = 1 + gamma(int(np.max(np.diff(adj.indptr))) + 4)
    row_k = np.asarray(scaled.sum(axis=1)).ravel() * grow
    col_k = np.asarray(scaled.sum(axis=0)).ravel() * grow
    sigma = float(np.max(degrees + derr + (row_k + col_k) / 2)) * (1 + 1e-12)

    def apply(q: np.ndarray) -> np.ndarray:
        return sigma * q - (v * (lap @ (q / v)) + (lap_t @ (v * q)) / v) / 2

    theta, lower, steps = lanczos_top(apply, lambda w: w - vhat * np.sum(vhat * w), n, sigma,
                                       rng=rng, delta=delta, max_steps=MAX_LANCZOS_STEPS)
    mu = lower - float(np.max(derr)) - 10 * steps * UNIT_ROUNDOFF * sigma  # rounding of the Lanczos recurrence (Paige)
    if not mu > 0:
        raise GraphError(explain(
            "graph", "a directed graph whose root component's spectrum can be proven away from 0",
            f"a randomised bound of Re(lambda_2) that is not positive after {steps} Lanczos steps on {n} agents "
            f"(Ritz estimate {sigma - theta:.3g} against sigma = {sigma:.3g})",
            f"Add edges so that the graph mixes faster (a long cycle has Re(lambda_2) ~ 1/N^2, below what "
            f"{MAX_LANCZOS_STEPS} Lanczos steps certify); graphs of at most {dense_limit} agents get the "
            "deterministic dense proof instead."))
    col = np.asarray(adj.sum(axis=0)).ravel() * grow
    h = np.minimum.reduce([gershgorin_support(degrees, degrees * grow + derr, angles),
                           gershgorin_support(degrees, row_k + derr, angles),
                           gershgorin_support(degrees, col + derr, angles)])
    h[np.isclose(angles, np.pi)] = np.minimum(h[np.isclose(angles, np.pi)], -mu)
    proof = (f"root component ({n} agents): Gershgorin discs of L, of V L V^-1 (V = diag(sqrt(r))) and of L', cut by "
             f"Re z >= {mu:.6g}, the least eigenvalue of sym(V L V^-1) over sqrt(r)-perp (left eigenvectors of nonzero "
             f"eigenvalues are orthogonal to 1) by Lanczos ({steps} steps, seeded random start) with the "
             f"Kuczynski-Wozniakowski bound: holds with probability >= 1 - {delta:g} over the start vector")
    return h, proof


def directed_spectrum(adj: sp.csr_array, degrees: np.ndarray, *, dense_limit: int) -> DirectedSpectrum:
    """Eigenvalues of ``L = D - A`` for a directed graph and a proven region holding the nonzero ones.

    Proof.  In a topological order of the strongly connected components (upstream first), a
    row i has entries only in its own and upstream components, so L is block
    lower-triangular and its spectrum is the union of the diagonal blocks' spectra.  The
    root component hears no one outside: its block is a Laplacian with the simple
    eigenvalue 0 (eigenvector 1 exactly); every other block ``M = D_c - A_cc`` is a
    nonsingular M-matrix (its rows hear upstream), a singleton's block is ``[d_i]``: its
    eigenvalue is d_i exactly (every eigenvalue of a tree is exact).  Each other block gets a
    proven enclosure (below); the region is the polygon of half-planes
    ``Re(e^(-i theta_k) z) <= h_k`` with ``h_k`` the largest of the blocks' support bounds
    (the conjugate angle's too, as the spectrum of a real L is closed under conjugation),
    widened by 1e-10 of the scale to cover the rounding of the polygon.  Its directions
    are the normals of the hull of the blocks' enclosures (at most 32 of them, gaps filled
    to pi/8, or pi/2 when every disc is of rounding size) for small graphs, the 32
    directions ``k pi / 16`` for large ones.

    Blocks (N <= dense_limit): with computed eigenvectors V, a Bauer-Fike type
    disc around each computed eigenvalue of radius ``||E||_F / sigma_min(T)`` (see
    :func:`eigvec_enclosure`; the root block uses ``T = [1, V_2]``, splitting off the zero
    eigenvalue exactly) for blocks of at most 2000 agents when that radius is at most 1e-3
    of the block's scale, after LAPACK's
    balancing or else Osborne's balancing to convergence (:func:`osborne_scaling`: it
    makes a cycle with a weak link nearly normal); otherwise
    (Jordan-like blocks) a weighted numerical range with Gershgorin discs and, for the root,
    the half-plane ``Re z >= mu`` (see :func:`range_enclosure`).  Large graphs: Gershgorin
    discs (scaled by ``M^-1 1`` downstream) and, for the root component, the randomised
    half-plane of :func:`_sparse_root_support` (failure probability
    ``SPECTRUM_FAILURE_PROBABILITY``).  Rounding of every formed quantity is bounded with
    Higham's gamma_k; the smallest singular value of the eigenvectors is certified by a
    shifted Cholesky factorisation (Rump's criterion); the symmetric eigensolvers of the
    weighted numerical range are taken to be backward stable with constant ``_SOLVER_C n u``.

    Parameters
    ----------
    adj : sparse (N, N) adjacency, row i listing i's in-neighbours, with a directed spanning tree.
    degrees : its row sums.
    dense_limit : most agents that get the dense, deterministic proof (and the dense solve of
        the left null vector's root block).

    Returns
    -------
    DirectedSpectrum

    Raises
    ------
    GraphError
        When the region cannot be proven to exclude 0 (a large graph mixing too slowly for
        the randomised certificate).
    """
    labels, sources = source_components(adj)
    root = int(sources[0])  # the only source: the spanning tree is checked before
    left = left_null_vector(adj, degrees, labels == root, dense_limit=dense_limit)
    if adj.shape[0] > dense_limit:
        spec = _sparse_directed(adj, degrees, labels, root, left, dense_limit=dense_limit)
    else:
        spec = _dense_directed(adj, degrees, labels, root, left)
    if not spec.lambda_2 > 0:
        raise GraphError(explain("graph", "a directed graph whose nonzero eigenvalues can be proven to have Re > 0",
                                 f"a proven region reaching Re z = {spec.lambda_2:.3g}",
                                 "Strengthen the weakest edges; the spectrum is too ill-conditioned to separate from 0."))
    return spec

