"""Convex polygons in the complex plane: hulls, half-plane intersections and the directions of a region.

A digraph's region (Proposition D3 of the topologies notes) is a convex polygon
``{z : Re(e^(-i a_k) z) <= h_k}`` closed under conjugation; this module builds it from its
half-planes and picks their directions (the outward normals of a hull of points).
"""

from __future__ import annotations

import numpy as np

__all__ = ["MAX_REGION_VERTICES", "convex_hull", "half_plane_polygon", "region_angles"]

#: Most vertices of a directed graph's region.
MAX_REGION_VERTICES = 32


def convex_hull(pts: np.ndarray) -> np.ndarray:
    """Vertices of the convex hull, counterclockwise, no collinear or repeated points (Andrew's monotone chain).

    Vertices within 1e-12 of the scale of their predecessor are merged (the callers widen
    their half-planes by far more than that).
    """
    p = np.unique(pts)  # sorts by real then imaginary part
    if len(p) <= 2:
        return p

    def cross(o: complex, a: complex, b: complex) -> float:
        return (a.real - o.real) * (b.imag - o.imag) - (a.imag - o.imag) * (b.real - o.real)

    lower: list[complex] = []
    upper: list[complex] = []
    for z in p:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], z) <= 0:
            lower.pop()
        lower.append(z)
    for z in p[::-1]:
        while len(upper) >= 2 and cross(upper[-2], upper[-1], z) <= 0:
            upper.pop()
        upper.append(z)
    hull = np.array(lower[:-1] + upper[:-1])
    close = np.abs(hull - np.roll(hull, 1)) <= 1e-12 * float(np.max(np.abs(hull)))
    close[0] = False
    return hull[~close]


def half_plane_polygon(angles: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Vertices of ``{z : Re(e^(-i a_k) z) <= h_k for all k}`` (bounded), counterclockwise, conjugate-symmetric.

    Every pairwise intersection of the boundary lines that satisfies all the constraints (up
    to 1e-9 of the scale, which can only add points) is a candidate; the vertices are their
    convex hull with its conjugate, so a (angles, h) closed under conjugation gives a
    polygon closed under conjugation.  Angles closer than 1e-3 rad are never both passed,
    so each 2 x 2 solve has condition below 2e3 and its rounding stays below 1e-12 of the scale.
    """
    c, s = np.cos(angles), np.sin(angles)
    i, j = np.triu_indices(len(angles), 1)
    det = c[i] * s[j] - s[i] * c[j]
    ok = np.abs(det) > 1e-4
    i, j, det = i[ok], j[ok], det[ok]
    pts = (h[i] * s[j] - s[i] * h[j]) / det + 1j * (c[i] * h[j] - h[i] * c[j]) / det
    scale = max(float(np.max(np.abs(h))), 1e-300)
    inside = np.all(c[:, None] * pts.real[None] + s[:, None] * pts.imag[None] <= h[:, None] + 1e-9 * scale, axis=0)
    hull = convex_hull(np.concatenate([pts[inside], pts[inside].conj()]))
    tol = 1e-12 * scale
    upper = hull[hull.imag > tol]
    real = np.unique(hull[np.abs(hull.imag) <= tol].real)
    # the upper chain of a convex polygon is monotone in Re: right to left, up a vertical edge on the right and
    # down one on the left (sorting by angle about a centre is ambiguous for thin polygons)
    centre = float(np.mean(hull.real))
    upper = upper[np.lexsort((np.where(upper.real > centre, upper.imag, -upper.imag), -upper.real))]
    right = real[real > centre].astype(complex)
    left = real[real <= centre].astype(complex)
    if len(upper):  # the chain's neighbours: the real end vertices, or the first and last vertices' mirrors
        ends = (right[-1:] if len(right) else upper[:1].conj(), left[:1] if len(left) else upper[-1:].conj())
        upper = _merge_clusters(np.concatenate([ends[0], upper, ends[1]]), 1e-8 * scale)[1:-1]
    return np.concatenate([left[:1], upper.conj()[::-1], right[-1:], upper, left[1:]])


def _merge_clusters(chain: np.ndarray, eta: float) -> np.ndarray:
    """Replace runs of consecutive vertices of a convex chain closer than eta by the meeting point of the edges around them.

    A corner widened by the final margin becomes a run of tiny edges whose directions are
    rounding noise.  The lines of the long edges entering and leaving the run meet at X,
    and the run lies in the triangle (first, X, last), so replacing it by X only enlarges
    the polygon; it is done only when those edges are longer than eta and X lies within
    100 eta of the run (not for the nearly flat ends of a thin polygon).  The chain's first and last points are kept.
    """
    out = list(chain)
    k = 1
    while k < len(out) - 2:
        end = k
        while end + 1 < len(out) - 1 and abs(out[end + 1] - out[k]) <= eta:
            end += 1
        if end > k:
            a, b, c, d = out[k - 1], out[k], out[end], out[end + 1]
            u, w = b - a, d - c
            det = u.real * w.imag - u.imag * w.real
            if abs(det) > 1e-3 * abs(u) * abs(w) and abs(u) > eta and abs(w) > eta:
                t = ((c - a).real * w.imag - (c - a).imag * w.real) / det
                x = a + t * u
                if abs(x - b) <= 100 * eta and abs(x - c) <= 100 * eta:
                    out[k:end + 1] = [x]
        k += 1
    return np.array(out)


def region_angles(points: np.ndarray, max_gap: float = np.pi / 8) -> np.ndarray:
    """Directions of the region's half-planes: the outward normals of the points' hull (at most 32, closed under conjugation).

    The normals of the hull's edges make the polygon hug the hull; gaps wider than max_gap
    are filled (a disc's radius grows a vertex by 1/cos(gap/2)); angles within 1e-3 rad
    merge.  With more than 32 edges the polygon is the regular 32-gon's directions (k pi / 16).
    """
    hull = convex_hull(np.concatenate([points, points.conj()]))
    normals = np.angle(-1j * (np.roll(hull, -1) - hull)) if len(hull) >= 3 else np.array([np.pi / 2])
    upper = np.concatenate([[0.0, np.pi], normals[(normals >= 0) & (normals <= np.pi)]])
    upper = np.sort(upper)
    upper = upper[np.concatenate([[True], np.diff(upper) > 1e-3])]
    if upper[-1] < np.pi - 1e-3:
        upper = np.append(upper, np.pi)
    else:
        upper[-1] = np.pi
    filled = [upper[0]]
    for a in upper[1:]:
        pieces = int(np.ceil((a - filled[-1]) / max_gap - 1e-9))
        filled.extend(filled[-1] + (a - filled[-1]) * np.arange(1, pieces + 1) / pieces)
    upper = np.array(filled)
    if 2 * (len(upper) - 1) > MAX_REGION_VERTICES:
        upper = np.arange(MAX_REGION_VERTICES // 2 + 1) * np.pi / (MAX_REGION_VERTICES // 2)
    return np.concatenate([upper, -upper[1:-1][::-1]])

