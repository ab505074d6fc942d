"""Ordered boundaries of point clouds on the Nichols plane (templates reduced to their edge).

Boundaries of non-convex clouds (:func:`nichols_boundary`): an alpha shape on the Nichols plane
(each axis scaled to unit spread): the Delaunay triangles whose circumradius is below ``alpha``
are kept; edges used by exactly one kept triangle form the boundary; the outer loop (largest
area) is returned in order. Without a given ``alpha`` the smallest value from a geometric ladder
is taken for which the kept triangles form a single loop enclosing every point.

Note on reducing templates to their boundary for bounds: every spec function is holomorphic in
the plant value away from the closed-loop pole ``L = -1``, so by the maximum-modulus principle the
boundary points give the same bound as the whole template wherever the template, mapped to
``L0 P/P0``, does not enclose ``-1``; where it does, intersect with
:func:`~trilayer.runtime.qft.horowitz.enclosure_bound` of the same boundary, which forbids exactly
those loops. The same holds for tracking bounds, whose O(n**2) cost makes boundaries the
practical input.
"""

from __future__ import annotations

import numpy as np
import scipy.spatial
from matplotlib.path import Path


__all__ = ["nichols_boundary"]


def nichols_boundary(phase_deg: np.ndarray, mag_db: np.ndarray, alpha: float | None = None) -> np.ndarray:
    """Ordered boundary of a (possibly non-convex) point cloud on the Nichols plane.

    Parameters
    ----------
    phase_deg, mag_db : array_like
        Coordinates of the points, shape (n,).
    alpha : float, optional
        Alpha-shape circumradius limit in coordinates scaled to unit spread per axis. Default:
        the smallest of a geometric ladder giving one loop that encloses every point.

    Returns
    -------
    numpy.ndarray
        Indices of the boundary points, counter-clockwise (phase right, magnitude up). Fewer
        than 4 distinct points, or collinear points, give their convex hull / extreme points.
    """
    x = np.asarray(phase_deg, dtype=float).ravel()
    y = np.asarray(mag_db, dtype=float).ravel()
    if x.size != y.size or x.size == 0 or not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError("phase_deg and mag_db must be finite arrays of the same non-zero length")
    sx, sy = np.ptp(x), np.ptp(y)
    if sx == 0 or sy == 0:  # collinear along an axis: the two extremes
        key = y if sx == 0 else x
        return np.unique([int(np.argmin(key)), int(np.argmax(key))])
    pts = np.column_stack([(x - x.min()) / sx, (y - y.min()) / sy])
    uniq, first = np.unique(pts, axis=0, return_index=True)
    if uniq.shape[0] < 4:
        hull = scipy.spatial.ConvexHull(uniq) if uniq.shape[0] == 3 else None
        return first[hull.vertices] if hull is not None else first
    try:
        tri = scipy.spatial.Delaunay(uniq)
    except scipy.spatial.QhullError:  # all points collinear
        order = np.argsort(uniq[:, 0] + uniq[:, 1])
        return first[[order[0], order[-1]]]
    radius = _circumradius(uniq[tri.simplices])
    if alpha is not None:
        if not alpha > 0:
            raise ValueError(f"alpha must be > 0, got {alpha!r}")
        loop = _alpha_loop(tri.simplices, radius <= alpha, uniq)
        return first[loop]
    hull_loop = scipy.spatial.ConvexHull(uniq).vertices
    edge = np.linalg.norm(uniq[tri.simplices] - np.roll(uniq[tri.simplices], 1, axis=1), axis=-1)
    for a in np.median(edge) * 1.5 ** np.arange(0, 30):
        if a >= radius.max():
            break
        loop = _alpha_loop(tri.simplices, radius <= a, uniq)
        if loop.size >= 3:
            path = Path(uniq[loop])
            inside = path.contains_points(uniq, radius=1e-9) | path.contains_points(uniq, radius=-1e-9)
            outside = ~inside
            outside[loop] = False
            # (only the points neither inside nor on a vertex need the distance to every edge)
            if not np.any(outside) or np.all(_near_path(uniq[outside], uniq[loop], 1e-9)):
                return first[loop]
    return first[hull_loop]


def _near_path(p: np.ndarray, poly: np.ndarray, tol: float) -> np.ndarray:
    a, b = poly, np.roll(poly, -1, axis=0)
    ab = b - a
    t = np.clip(np.einsum("pkd,kd->pk", p[:, None, :] - a[None], ab) / np.maximum(np.sum(ab * ab, -1), 1e-300), 0, 1)
    d = np.linalg.norm(p[:, None, :] - (a[None] + t[..., None] * ab[None]), axis=-1)
    return d.min(axis=1) <= tol


def _circumradius(tri: np.ndarray) -> np.ndarray:
    a = np.linalg.norm(tri[:, 1] - tri[:, 2], axis=1)
    b = np.linalg.norm(tri[:, 0] - tri[:, 2], axis=1)
    c = np.linalg.norm(tri[:, 0] - tri[:, 1], axis=1)
    d1, d2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    area2 = np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(area2 > 0, a * b * c / (2.0 * area2), np.inf)


def _alpha_loop(simplices: np.ndarray, keep: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Outer boundary loop (largest area, counter-clockwise) of the kept triangles; empty if
    the boundary edges do not form simple loops."""
    kept = simplices[keep]
    if kept.size == 0:
        return np.array([], int)
    # orient every kept triangle counter-clockwise so boundary edges chain head to tail
    d1, d2 = pts[kept[:, 1]] - pts[kept[:, 0]], pts[kept[:, 2]] - pts[kept[:, 0]]
    cw = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0] < 0
    kept = np.where(cw[:, None], kept[:, [0, 2, 1]], kept)
    edges = np.concatenate([kept[:, [0, 1]], kept[:, [1, 2]], kept[:, [2, 0]]])
    key = np.sort(edges, axis=1)
    key = key[:, 0].astype(np.int64) * pts.shape[0] + key[:, 1]  # one integer per undirected edge
    _, inv, counts = np.unique(key, return_inverse=True, return_counts=True)  # (1-D: 5x np.unique(axis=0))
    boundary = edges[counts[inv.ravel()] == 1]
    if np.unique(boundary[:, 0]).size < boundary.shape[0]:  # a vertex where two loops touch: not simple
        return np.array([], int)
    nxt = dict(boundary.tolist())  # (Python ints: the walk below is a chain of dict lookups)
    loops, seen = [], set()
    for start in nxt:
        if start in seen:
            continue
        loop, u = [], start
        while u not in seen:
            seen.add(u)
            loop.append(u)
            u = nxt.get(u, -1)
            if u < 0:
                return np.array([], int)
        loops.append(np.array(loop))
    if len(loops) != 1:
        # holes are allowed: keep the loop with the largest signed area (outer, counter-clockwise)
        best = int(np.argmax(_signed_areas(pts, loops)))
        others_inside = all(
            Path(pts[loops[best]]).contains_points(pts[lp[:1]])[0] for i, lp in enumerate(loops) if i != best
        )
        if not others_inside:
            return np.array([], int)
        return loops[best]
    return loops[0]


def _signed_areas(pts: np.ndarray, loops: list[np.ndarray]) -> np.ndarray:
    """Signed area of each closed loop of ``pts`` (shoelace; counter-clockwise positive)."""
    index = np.concatenate(loops)
    sizes = np.array([lp.size for lp in loops])
    ends = np.cumsum(sizes)
    starts = ends - sizes
    after = np.arange(1, index.size + 1)
    after[ends - 1] = starts  # each loop's last vertex is followed by its first
    x, y = pts[index, 0], pts[index, 1]
    return 0.5 * np.add.reduceat(x * y[after] - x[after] * y, starts)
