"""Small vectorised planar geometry used by the loader and the rasteriser."""

from __future__ import annotations

import numpy as np


def points_in_polygon(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Even-odd test of (n, 2) points against a (k, 2) polygon (open, either winding)."""
    x, y = points[:, 0:1], points[:, 1:2]
    x0, y0 = polygon[:, 0], polygon[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    crosses = (y0 > y) != (y1 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_at = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    return np.logical_and(crosses, x < x_at).sum(axis=1) % 2 == 1


def distance_to_polygon(point: np.ndarray, polygon: np.ndarray) -> float:
    """Distance from a point to the boundary of a polygon."""
    a = polygon
    b = np.roll(polygon, -1, axis=0)
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", point - a, ab) / np.maximum((ab**2).sum(1), 1e-12), 0, 1)
    return float(np.min(np.linalg.norm(a + t[:, None] * ab - point, axis=1)))


def close(p, q, atol: float) -> bool:
    """``numpy.allclose(p, q, atol=atol)`` for two short points of finite floats, without making
    arrays (the loader compares every wall's vertices)."""
    return all(abs(a - b) <= atol + 1e-5 * abs(b) for a, b in zip(p, q, strict=True))


def same_segment(p0, p1, q0, q1, tol: float = 1e-3) -> bool:
    """Whether two segments coincide, in either direction."""
    p0, p1, q0, q1 = map(np.asarray, (p0, p1, q0, q1))
    return bool(
        (np.allclose(p0, q0, atol=tol) and np.allclose(p1, q1, atol=tol))
        or (np.allclose(p0, q1, atol=tol) and np.allclose(p1, q0, atol=tol))
    )


def self_crossing(polygon: np.ndarray) -> tuple[int, int] | None:
    """Two edges of a closed polygon that properly cross each other (``(i, j)``, edge ``i`` runs
    from vertex ``i`` to ``i + 1``), or ``None`` when its outline is simple."""
    a = np.asarray(polygon, float)
    b = np.roll(a, -1, axis=0)
    n = len(a)

    def side(p, q, r):  # sign of the turn p -> q -> r, broadcast over edges
        return np.sign((q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1])
                       - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0]))

    for i in range(n):
        j = np.arange(i + 2, n) if i else np.arange(2, n - 1)  # edges not sharing a vertex
        if j.size == 0:
            continue
        crosses = ((side(a[i], b[i], a[j]) * side(a[i], b[i], b[j]) < 0)
                   & (side(a[j], b[j], a[i]) * side(a[j], b[j], b[i]) < 0))
        if crosses.any():
            return i, int(j[np.argmax(crosses)])
    return None
