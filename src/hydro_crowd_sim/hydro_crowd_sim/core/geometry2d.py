"""Small 2-D geometry helpers shared by the world modules (numpy, vectorized)."""

from __future__ import annotations

import numpy as np

from hydro_crowd_sim.core.jit import kernel


def points_in_polygon(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """(N,) bool: even-odd rule point-in-polygon test of ``points`` (N, 2) in ``poly`` (V, 2)."""
    return _points_in_polygon(np.ascontiguousarray(points, dtype=np.float64),
                              np.ascontiguousarray(poly, dtype=np.float64))


@kernel
def _points_in_polygon(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Even-odd rule: count the polygon edges crossed by a ray towards +x (bounding box first)."""
    out = np.zeros(points.shape[0], dtype=np.bool_)
    box = _bounds(poly)
    for i in range(points.shape[0]):
        out[i] = _in_polygon(points[i, 0], points[i, 1], poly, box)
    return out


@kernel
def _bounds(poly: np.ndarray):
    """(x_lo, x_hi, y_lo, y_hi) of a polygon's vertices."""
    return poly[:, 0].min(), poly[:, 0].max(), poly[:, 1].min(), poly[:, 1].max()


@kernel
def _in_polygon(x: float, y: float, poly: np.ndarray, box) -> bool:
    """``_points_in_polygon`` of one point, the polygon's ``_bounds`` given."""
    if x < box[0] or x > box[1] or y < box[2] or y > box[3]:
        return False
    v = poly.shape[0]
    inside = False
    for k in range(v):
        x1, y1 = poly[k, 0], poly[k, 1]
        x2, y2 = poly[(k + 1) % v, 0], poly[(k + 1) % v, 1]
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            inside = not inside
    return inside


def first_polygon(points: np.ndarray, vertices: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """(N,) index of the first polygon containing each of ``points`` (N, 2), -1 for none;
    polygon k is ``vertices[starts[k]:starts[k + 1]]`` (``points_in_polygon``'s test)."""
    return _first_polygon(np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 2),
                          vertices, starts)


@kernel
def _first_polygon(points: np.ndarray, vertices: np.ndarray, starts: np.ndarray) -> np.ndarray:
    out = np.full(points.shape[0], -1, dtype=np.int64)
    for k in range(starts.shape[0] - 1):
        poly = vertices[starts[k]:starts[k + 1]]
        box = _bounds(poly)
        for i in range(points.shape[0]):
            if out[i] < 0 and _in_polygon(points[i, 0], points[i, 1], poly, box):
                out[i] = k
    return out


def polyline_arclength(points: np.ndarray) -> np.ndarray:
    """(K,) cumulative arc length of a polyline (K, 2), starting at 0."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(seg)])


def point_at_arclength(points: np.ndarray, cum: np.ndarray, s: np.ndarray):
    """Points (M, 2) and unit tangents (M, 2) at arc lengths ``s`` (M,) along a polyline."""
    return point_on_segment(points, cum, *arclength_segment(cum, s))


def arclength_segment(cum: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Arc lengths ``s`` (M,) clipped to a polyline of cumulative lengths ``cum`` (K,), and
    the index (M,) of the segment each lies on."""
    # np.minimum / np.maximum: np.clip's values at half its cost on these short arrays
    s = np.minimum(np.maximum(np.asarray(s, dtype=np.float64), 0.0), cum[-1])
    return s, np.minimum(np.maximum(np.searchsorted(cum, s, side='right') - 1, 0), len(cum) - 2)


def point_on_segment(points: np.ndarray, cum: np.ndarray, s: np.ndarray, k: np.ndarray):
    """Points (M, 2) and unit tangents (M, 2) at arc lengths ``s`` (M,) on the segments
    ``k`` (M,) (points[k] to points[k + 1], at arc lengths cum[k] to cum[k + 1])."""
    seg = points[k + 1] - points[k]
    length = np.maximum(cum[k + 1] - cum[k], 1e-12)
    u = ((s - cum[k]) / length)[:, None]
    tangent = seg / length[:, None]
    return points[k] + u * seg, tangent


def project_on_polyline(points: np.ndarray, cum: np.ndarray, p: np.ndarray) -> float:
    """Arc length of the point of the polyline nearest to ``p`` (2,)."""
    a, b = points[:-1], points[1:]
    ab = b - a
    t = np.clip(np.einsum('ij,ij->i', p - a, ab) / np.maximum((ab**2).sum(1), 1e-12), 0, 1)
    d = np.linalg.norm(a + t[:, None] * ab - p, axis=1)
    k = int(np.argmin(d))
    return float(cum[k] + t[k] * (cum[k + 1] - cum[k]))


def box_corners(center: np.ndarray, yaw: np.ndarray, half: np.ndarray) -> np.ndarray:
    """(N, 4, 2) corners of oriented boxes: centers (N, 2), yaw (N,), half extents (N, 2)."""
    c, s = np.cos(yaw), np.sin(yaw)
    ux = np.stack([c, s], axis=-1) * half[:, 0:1]
    uy = np.stack([-s, c], axis=-1) * half[:, 1:2]
    signs = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], dtype=np.float64)
    return (center[:, None, :] + signs[None, :, 0:1] * ux[:, None]
            + signs[None, :, 1:2] * uy[:, None])


def obb_overlap(
    c1: np.ndarray, yaw1: np.ndarray, h1: np.ndarray,
    c2: np.ndarray, yaw2: np.ndarray, h2: np.ndarray,
) -> np.ndarray:
    """Separating-axis test of oriented boxes, broadcast over leading dims; True = overlap.

    Centers (..., 2), yaws (...), half extents (..., 2) (half depth along yaw, half width).
    """
    a1 = np.stack([np.cos(yaw1), np.sin(yaw1)], -1)
    b1 = np.stack([-np.sin(yaw1), np.cos(yaw1)], -1)
    a2 = np.stack([np.cos(yaw2), np.sin(yaw2)], -1)
    b2 = np.stack([-np.sin(yaw2), np.cos(yaw2)], -1)
    d = c2 - c1
    separated = np.zeros(np.broadcast_shapes(d.shape[:-1], a1.shape[:-1], a2.shape[:-1]), bool)
    for axis in (a1, b1, a2, b2):
        r1 = h1[..., 0] * np.abs((axis * a1).sum(-1)) + h1[..., 1] * np.abs((axis * b1).sum(-1))
        r2 = h2[..., 0] * np.abs((axis * a2).sum(-1)) + h2[..., 1] * np.abs((axis * b2).sum(-1))
        separated |= np.abs((axis * d).sum(-1)) > r1 + r2
    return ~separated


def crossing_edges(poly: np.ndarray) -> tuple[int, int] | None:
    """The first pair (i, j) of non-adjacent edges of ``poly`` (V, 2) that cross or touch
    (edge i joins vertex i to vertex i + 1), or None for a simple polygon."""
    a = np.asarray(poly, dtype=np.float64)
    b = np.roll(a, -1, axis=0)
    n = len(a)
    i, j = np.triu_indices(n, 2)
    keep = ~((i == 0) & (j == n - 1))  # the last edge is adjacent to the first
    i, j = i[keep], j[keep]

    def orient(p, q, r):
        return np.sign((q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1])
                       - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0]))

    def on_segment(p, q, r):  # r on segment pq, given the three are collinear
        return ((np.minimum(p, q) <= r) & (r <= np.maximum(p, q))).all(-1)

    p1, q1, p2, q2 = a[i], b[i], a[j], b[j]
    o1, o2, o3, o4 = orient(p1, q1, p2), orient(p1, q1, q2), orient(p2, q2, p1), orient(p2, q2, q1)
    hit = (((o1 * o2) < 0) & ((o3 * o4) < 0)) | (
        (o1 == 0) & on_segment(p1, q1, p2)) | ((o2 == 0) & on_segment(p1, q1, q2)) | (
        (o3 == 0) & on_segment(p2, q2, p1)) | ((o4 == 0) & on_segment(p2, q2, q1))
    k = np.flatnonzero(hit)
    return (int(i[k[0]]), int(j[k[0]])) if len(k) else None


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Angles wrapped to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi
