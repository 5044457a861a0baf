"""Polygon predicates the case files' checks and scenes need: area and centroid, convexity,
containment in a convex polygon, degenerate area and crossing edges.

Polygons are ``(n, 2)`` arrays of vertices, closed implicitly (the last vertex joins the first).
"""

from __future__ import annotations

import numpy as np

# Slack for points on a polygon's boundary (a probe on the wall line is allowed).
GEOMETRY_TOL_M = 1e-9
# A region's polygon is checked for crossing edges pair by pair: bounded so that a hostile file
# cannot make that quadratic check run for hours.
MAX_POLYGON_VERTICES = 10_000


def _signed_turns(poly: np.ndarray) -> np.ndarray:
    edges = np.roll(poly, -1, axis=0) - poly
    following = np.roll(edges, -1, axis=0)
    return edges[:, 0] * following[:, 1] - edges[:, 1] * following[:, 0]


def is_convex(poly: np.ndarray) -> bool:
    """Every turn of the closed polygon has the same sense (straight corners allowed)."""
    turns = _signed_turns(poly)
    return bool(np.any(turns != 0.0) and (np.all(turns >= 0.0) or np.all(turns <= 0.0)))


def inside_convex(poly: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Points on or inside a convex polygon of either orientation."""
    sense = 1.0 if area_centroid(poly)[0] > 0.0 else -1.0
    a = poly
    edge = np.roll(poly, -1, axis=0) - a
    rel = pts[:, None, :] - a[None, :, :]
    cross = edge[None, :, 0] * rel[:, :, 1] - edge[None, :, 1] * rel[:, :, 0]
    return np.all(sense * cross >= -GEOMETRY_TOL_M * np.hypot(*edge.T), axis=1)


def area_centroid(poly: np.ndarray) -> tuple[float, np.ndarray]:
    """Signed area (positive counter-clockwise) and centroid of a simple polygon (shoelace)."""
    x, y = poly[:, 0], poly[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = 0.5 * float(cross.sum())
    if area == 0.0:  # degenerate: no centroid (and no division warnings)
        return area, poly.mean(axis=0)
    centroid = np.array([((x + xn) * cross).sum(), ((y + yn) * cross).sum()]) / (6.0 * area)
    return area, centroid


def degenerate_area(poly: np.ndarray, area: float) -> bool:
    """Zero area, or an area round-off small against the bounding box (collinear points)."""
    span = poly.max(axis=0) - poly.min(axis=0)
    return not abs(area) > 1e-12 * max(float(span[0] * span[1]), float(span @ span))


def self_crossing(poly: np.ndarray) -> tuple[int, int] | None:
    """The first pair of non-adjacent edges of the closed polygon that cross, else None."""
    a = poly
    b = np.roll(poly, -1, axis=0)
    n = len(a)

    def orient(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
        return (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (
            r[..., 0] - p[..., 0]
        )

    for i in range(n):
        j = np.arange(i + 2, n)
        if i == 0:
            j = j[j != n - 1]  # the last edge shares vertex 0 with the first
        if len(j) == 0:
            continue
        d1 = orient(a[i], b[i], a[j])
        d2 = orient(a[i], b[i], b[j])
        d3 = orient(a[j], b[j], a[i][None, :])
        d4 = orient(a[j], b[j], b[i][None, :])
        hit = (d1 * d2 < 0.0) & (d3 * d4 < 0.0)
        if np.any(hit):
            return i, int(j[np.argmax(hit)])
    return None
