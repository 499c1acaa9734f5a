"""Oriented-box geometry and collision detection (numba), no ROS.

Every body is an oriented box in the plane, packed as one row ``[cx, cy, yaw, hx, hy]``
(centre, orientation, half depth along the body x axis, half width along body y). A wall
segment is a box of zero half width (``segments_as_boxes``), so one separating-axis test
(SAT) covers pedestrian-pedestrian, agent-pedestrian and agent-wall/vehicle contacts.

- ``obb_gap``: signed shape-to-shape distance of two boxes (exact separation distance when
  apart, minus the smallest SAT penetration depth when overlapping) and the unit normal
  pointing from the second body to the first. The crowd's social force uses it.
- ``candidate_pairs``: uniform-grid broad phase (counting sort of cell keys), all pairs of
  active bodies whose centres are closer than a radius, in a deterministic order.
- ``swept_hit``: no tunnelling. The relative motion of two bodies over a step is sampled in
  sub-steps no longer than a fraction of the thinner body's smallest half extent, so that
  consecutive samples of a box overlap and a thin wall or a fast body cannot slip between
  two samples.
- ``crowd_contacts`` / ``first_contact``: the pedestrian-pedestrian pairs in contact during
  a step, and the agent's first contact against a set of bodies.
"""

from __future__ import annotations

import math

import numpy as np

from hydro_crowd_sim.core.jit import kernel

#: Sub-step length for the swept test, as a fraction of the smallest half extent in a pair.
SWEEP_FRACTION = 0.5
_EPS = 1e-12
# the half stencil of the grid broad phase: same cell, then E, NW, N, NE
_HALF_DX = (0, 1, -1, 0, 1)
_HALF_DY = (0, 0, 1, 1, 1)


def boxes_from_arrays(
    center: np.ndarray, yaw: np.ndarray, half_extent: np.ndarray
) -> np.ndarray:
    """Pack centres (M,2), yaws (M,) and half extents (M,2) into box rows (M,5)."""
    out = np.empty((center.shape[0], 5), dtype=np.float64)
    out[:, 0:2] = center
    out[:, 2] = yaw
    out[:, 3:5] = half_extent
    return out


def segments_as_boxes(walls: np.ndarray) -> np.ndarray:
    """Wall segments (W,2,2) as zero-width boxes (W,5) along each segment."""
    walls = np.asarray(walls, dtype=np.float64).reshape(-1, 2, 2)
    a, b = walls[:, 0], walls[:, 1]
    d = b - a
    out = np.empty((walls.shape[0], 5), dtype=np.float64)
    out[:, 0:2] = 0.5 * (a + b)
    out[:, 2] = np.arctan2(d[:, 1], d[:, 0])
    out[:, 3] = 0.5 * np.hypot(d[:, 0], d[:, 1])
    out[:, 4] = 0.0
    return out


@kernel
def support(hx: float, hy: float, c: float, s: float, ax: float, ay: float) -> float:
    """Half length of a box's projection on the unit axis (ax, ay)."""
    return hx * abs(c * ax + s * ay) + hy * abs(-s * ax + c * ay)


@kernel
def _corner(cx, cy, c, s, hx, hy, k):
    """Corner k (0..3, counter-clockwise from front-left) of a box."""
    sx = 1.0 if k == 0 or k == 3 else -1.0
    sy = 1.0 if k < 2 else -1.0
    return cx + c * hx * sx - s * hy * sy, cy + s * hx * sx + c * hy * sy


@kernel
def _corners(cx, cy, c, s, hx, hy):
    """The four corners of a box (``_corner`` order) as (xs, ys) tuples."""
    x0, y0 = _corner(cx, cy, c, s, hx, hy, 0)
    x1, y1 = _corner(cx, cy, c, s, hx, hy, 1)
    x2, y2 = _corner(cx, cy, c, s, hx, hy, 2)
    x3, y3 = _corner(cx, cy, c, s, hx, hy, 3)
    return (x0, x1, x2, x3), (y0, y1, y2, y3)


@kernel
def point_segment(px, py, ax, ay, bx, by):
    """Squared distance from a point to a segment, and the closest point on it."""
    dx, dy = bx - ax, by - ay
    ll = dx * dx + dy * dy
    t = 0.0
    if ll > _EPS:
        t = ((px - ax) * dx + (py - ay) * dy) / ll
        t = min(1.0, max(0.0, t))
    qx, qy = ax + t * dx, ay + t * dy
    return (px - qx) ** 2 + (py - qy) ** 2, qx, qy


@kernel
def _sat(ax, ay, ca, sa, ahx, ahy, bx, by, cb, sb, bhx, bhy):
    """Scalar core of ``sat_separation``; yaws given by their cosine and sine."""
    dx, dy = ax - bx, ay - by
    best, bnx, bny = -1e300, 1.0, 0.0
    for k in range(4):
        if k == 0:
            ux, uy = ca, sa
        elif k == 1:
            ux, uy = -sa, ca
        elif k == 2:
            ux, uy = cb, sb
        else:
            ux, uy = -sb, cb
        proj = dx * ux + dy * uy
        sep = abs(proj) - support(ahx, ahy, ca, sa, ux, uy) - support(bhx, bhy, cb, sb, ux, uy)
        if sep > best:
            best = sep
            sign = 1.0 if proj >= 0.0 else -1.0
            bnx, bny = sign * ux, sign * uy
    return best, bnx, bny


@kernel
def sat_separation(a: np.ndarray, b: np.ndarray):
    """Largest separation of boxes ``a`` and ``b`` over the four SAT axes.

    Returns (sep, nx, ny): sep < 0 means overlap with penetration depth -sep along the unit
    axis (nx, ny), oriented from ``b`` to ``a``.
    """
    return _sat(a[0], a[1], math.cos(a[2]), math.sin(a[2]), a[3], a[4],
                b[0], b[1], math.cos(b[2]), math.sin(b[2]), b[3], b[4])  # fmt: skip


@kernel
def obb_overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """SAT test: True if the two boxes overlap (touching counts as no overlap)."""
    return sat_separation(a, b)[0] < 0.0


@kernel
def _point_box(px, py, cx, cy, c, s, hx, hy):
    """Squared distance from a point to a solid box."""
    u = c * (px - cx) + s * (py - cy)  # the point in the box's frame
    w = -s * (px - cx) + c * (py - cy)
    return max(abs(u) - hx, 0.0) ** 2 + max(abs(w) - hy, 0.0) ** 2


@kernel
def box_gap(ax, ay, ca, sa, ahx, ahy, bx, by, cb, sb, bhx, bhy):
    """Scalar core of ``obb_gap``: boxes as (cx, cy, cos yaw, sin yaw, hx, hy) each.

    Apart, the closest points are a corner of one box and its nearest point on the other
    (solid) box: eight corner-to-box distances find that corner, its four edge distances
    on the other box give the gap and the normal.
    """
    sep, nx, ny = _sat(ax, ay, ca, sa, ahx, ahy, bx, by, cb, sb, bhx, bhy)
    if sep < 0.0:
        return sep, nx, ny
    a_x, a_y = _corners(ax, ay, ca, sa, ahx, ahy)
    b_x, b_y = _corners(bx, by, cb, sb, bhx, bhy)
    best, corner, of_a = 1e300, 0, True
    for i in range(4):
        d2 = _point_box(a_x[i], a_y[i], bx, by, cb, sb, bhx, bhy)
        if d2 < best:
            best, corner, of_a = d2, i, True
    for i in range(4):
        d2 = _point_box(b_x[i], b_y[i], ax, ay, ca, sa, ahx, ahy)
        if d2 < best:
            best, corner, of_a = d2, i, False
    # the closest points from that corner's nearest edge, in world coordinates (a face
    # normal stays exact for parallel faces, whatever the rounding of the boxes' frames)
    vx, vy = (a_x[corner], a_y[corner]) if of_a else (b_x[corner], b_y[corner])
    exs, eys = (b_x, b_y) if of_a else (a_x, a_y)
    best, qx, qy = 1e300, 0.0, 0.0
    ex, ey = exs[3], eys[3]
    for k in range(4):
        d2, cx, cy = point_segment(vx, vy, ex, ey, exs[k], eys[k])
        ex, ey = exs[k], eys[k]
        if d2 < best:
            best, qx, qy = d2, cx, cy
    dist = math.sqrt(best)
    if dist > _EPS:
        sign = 1.0 if of_a else -1.0
        return dist, sign * (vx - qx) / dist, sign * (vy - qy) / dist
    return 0.0, nx, ny


@kernel
def obb_gap(a: np.ndarray, b: np.ndarray):
    """Signed shape-to-shape distance of two boxes and the unit normal from ``b`` to ``a``.

    Apart: the exact Euclidean distance between the two rectangles (closest corner-edge
    pair) and the direction between the closest points. Overlapping: minus the SAT
    penetration depth, along the axis of least penetration.
    """
    return box_gap(a[0], a[1], math.cos(a[2]), math.sin(a[2]), a[3], a[4],
                   b[0], b[1], math.cos(b[2]), math.sin(b[2]), b[3], b[4])  # fmt: skip


@kernel
def point_grid(pos: np.ndarray, idx: np.ndarray, cell: float):
    """Uniform grid of the points ``pos[idx]`` (``idx`` non-empty, ascending).

    Cell size >= ``cell``, doubled while the occupied extent would need more than 4 cells a
    point; counting sort of the cell keys. Returns (xmin, ymin, cell, nx, ny, start,
    members): the points of cell (gx, gy) are ``members[start[k]:start[k + 1]]``,
    k = gx * ny + gy, in ascending index order; a point's cell is ``floor((x - xmin) /
    cell)`` (and likewise in y), clipped to the grid.
    """
    m = idx.shape[0]
    xmin, ymin = pos[idx[0], 0], pos[idx[0], 1]
    xmax, ymax = xmin, ymin
    for a in idx:
        xmin = min(xmin, pos[a, 0])
        xmax = max(xmax, pos[a, 0])
        ymin = min(ymin, pos[a, 1])
        ymax = max(ymax, pos[a, 1])
    nx = int((xmax - xmin) / cell) + 1
    ny = int((ymax - ymin) / cell) + 1
    while nx * ny > 4 * m + 64:
        cell *= 2.0
        nx = int((xmax - xmin) / cell) + 1
        ny = int((ymax - ymin) / cell) + 1
    ncell = nx * ny
    cx = np.empty(m, dtype=np.int64)
    cy = np.empty(m, dtype=np.int64)
    start = np.zeros(ncell + 1, dtype=np.int64)
    for k in range(m):
        a = idx[k]
        cx[k] = min(nx - 1, int((pos[a, 0] - xmin) / cell))
        cy[k] = min(ny - 1, int((pos[a, 1] - ymin) / cell))
        start[cx[k] * ny + cy[k] + 1] += 1
    for c in range(ncell):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    members = np.empty(m, dtype=np.int64)
    for k in range(m):
        key = cx[k] * ny + cy[k]
        members[fill[key]] = idx[k]
        fill[key] += 1
    return xmin, ymin, cell, nx, ny, start, members


@kernel
def candidate_pairs(pos: np.ndarray, active: np.ndarray, radius: float) -> np.ndarray:
    """All pairs (i, j), i < j, of active bodies with centre distance < ``radius``.

    ``point_grid`` of cell size >= radius, then each cell against itself and half of its
    neighbours: O(N) for a bounded density. Deterministic order.
    """
    idx = np.nonzero(active)[0]
    if idx.shape[0] < 2 or radius <= 0.0:
        return np.empty((0, 2), dtype=np.int64)
    _, _, _, nx, ny, start, members = point_grid(pos, idx, radius)
    m = idx.shape[0]
    r2 = radius * radius
    xs = np.empty(m)  # the points in cell order: the inner loop reads them contiguously
    ys = np.empty(m)
    for u in range(m):
        xs[u] = pos[members[u], 0]
        ys[u] = pos[members[u], 1]
    cap = 8 * m
    out = np.empty((cap, 2), dtype=np.int64)
    n = 0
    # half stencil: each cell with itself and 4 of its 8 neighbours, so every pair once
    for gx in range(nx):
        for gy in range(ny):
            key = gx * ny + gy
            if start[key] == start[key + 1]:
                continue
            for s in range(5):
                hx, hy = gx + _HALF_DX[s], gy + _HALF_DY[s]
                if hx < 0 or hx >= nx or hy >= ny:
                    continue
                other = hx * ny + hy
                end = start[other + 1]
                for u in range(start[key], start[key + 1]):
                    first = u + 1 if s == 0 else start[other]
                    if n + end - first > cap:  # room for every candidate of this row
                        cap = 2 * cap + end - first
                        grown = np.empty((cap, 2), dtype=np.int64)
                        grown[:n] = out[:n]
                        out = grown
                    a, ax, ay = members[u], xs[u], ys[u]
                    for t in range(first, end):
                        # branch-free: write the pair, keep it (advance n) only if close
                        b = members[t]
                        dx = ax - xs[t]
                        dy = ay - ys[t]
                        out[n, 0] = min(a, b)
                        out[n, 1] = max(a, b)
                        n += dx * dx + dy * dy < r2
    return out[:n]


@kernel
def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@kernel
def swept_hit(a0: np.ndarray, a1: np.ndarray, b0: np.ndarray, b1: np.ndarray) -> float:
    """Earliest sampled fraction t in (0, 1] of a step at which boxes a and b overlap, or -1.

    Both boxes move linearly from pose 0 to pose 1 (yaw on the short arc). The relative
    motion, including the sweep of the corners by rotation, is cut into sub-steps no longer
    than ``SWEEP_FRACTION`` times the smallest non-zero half extent of the pair, so thin or
    fast bodies cannot pass through each other between samples. Pairs whose bounding circles
    never meet on the straight relative path are rejected first, and samples that cannot
    overlap are skipped: the SAT gap at a sample is a lower bound on the distance, which
    shrinks no faster than ``rate`` (relative translation, plus each box's corner speed from
    rotation and change of extent), so the result equals testing every sample.
    """
    ra = max(math.hypot(a0[3], a0[4]), math.hypot(a1[3], a1[4]))
    rb = max(math.hypot(b0[3], b0[4]), math.hypot(b1[3], b1[4]))
    r = ra + rb
    d0x, d0y = a0[0] - b0[0], a0[1] - b0[1]
    mx, my = (a1[0] - a0[0]) - (b1[0] - b0[0]), (a1[1] - a0[1]) - (b1[1] - b0[1])
    mm = mx * mx + my * my
    t_close = 0.0 if mm < _EPS else min(1.0, max(0.0, -(d0x * mx + d0y * my) / mm))
    if (d0x + t_close * mx) ** 2 + (d0y + t_close * my) ** 2 >= r * r:
        return -1.0
    da = _wrap(a1[2] - a0[2])
    db = _wrap(b1[2] - b0[2])
    rel = math.sqrt(mm) + abs(da) * math.hypot(a1[3], a1[4]) + abs(db) * math.hypot(b1[3], b1[4])
    small = 1e300
    for v in (a0[3], a0[4], a1[3], a1[4], b0[3], b0[4], b1[3], b1[4]):
        if v > 1e-6:
            small = min(small, v)
    if small == 1e300:
        small = 1e-3
    n_sub = max(1, math.ceil(rel / (SWEEP_FRACTION * small)))
    rate = math.sqrt(mm) + abs(da) * ra + abs(db) * rb
    rate += math.hypot(a1[3] - a0[3], a1[4] - a0[4]) + math.hypot(b1[3] - b0[3], b1[4] - b0[4])
    k = 1
    while k <= n_sub:
        t = k / n_sub
        ya, yb = a0[2] + t * da, b0[2] + t * db
        sep = _sat(
            a0[0] + t * (a1[0] - a0[0]), a0[1] + t * (a1[1] - a0[1]), math.cos(ya),
            math.sin(ya), a0[3] + t * (a1[3] - a0[3]), a0[4] + t * (a1[4] - a0[4]),
            b0[0] + t * (b1[0] - b0[0]), b0[1] + t * (b1[1] - b0[1]), math.cos(yb),
            math.sin(yb), b0[3] + t * (b1[3] - b0[3]), b0[4] + t * (b1[4] - b0[4]),
        )[0]  # fmt: skip
        if sep < 0.0:
            return t
        if rate <= 0.0:
            return -1.0  # no relative motion: every sample equals this one
        # the first sample the gap may not cover (rounded down, so never one too far)
        k = max(k + 1, math.ceil((t + sep * (1.0 - 1e-9) / rate) * n_sub - 1e-9))
    return -1.0


@kernel
def crowd_contacts(
    prev: np.ndarray, now: np.ndarray, active: np.ndarray, max_step: float
) -> np.ndarray:
    """Pairs (i, j), i < j, of active pedestrians whose boxes overlap during the step.

    ``prev`` and ``now`` are box rows (N,5) at the start and end of the step; ``max_step``
    bounds any body's displacement in the step (m), which widens the broad phase.
    """
    rmax = 0.0
    for i in range(now.shape[0]):
        if active[i]:
            rmax = max(rmax, math.hypot(now[i, 3], now[i, 4]), math.hypot(prev[i, 3], prev[i, 4]))
    pairs = candidate_pairs(now[:, 0:2], active, 2.0 * rmax + 2.0 * max_step + 1e-9)
    keep = np.zeros(pairs.shape[0], dtype=np.bool_)
    for k in range(pairs.shape[0]):
        i, j = pairs[k, 0], pairs[k, 1]
        keep[k] = swept_hit(prev[i], now[i], prev[j], now[j]) >= 0.0
    return pairs[keep]


@kernel
def first_contact(
    a0: np.ndarray, a1: np.ndarray, prev: np.ndarray, now: np.ndarray, active: np.ndarray
):
    """The body one box hits first during a step: (index, t) or (-1, -1.0).

    ``a0``/``a1``: the moving box at the start and end of the step; ``prev``/``now``: the
    other bodies' boxes (M,5) at the start and end (equal for static walls).
    """
    best_t, best_k = 2.0, -1
    ra = max(math.hypot(a0[3], a0[4]), math.hypot(a1[3], a1[4]))
    da = math.hypot(a1[0] - a0[0], a1[1] - a0[1])
    for k in range(now.shape[0]):
        if not active[k]:
            continue
        # cull: the centres can come no closer than their end distance minus both moves
        db = math.hypot(now[k, 0] - prev[k, 0], now[k, 1] - prev[k, 1])
        rb = max(math.hypot(prev[k, 3], prev[k, 4]), math.hypot(now[k, 3], now[k, 4]))
        if math.hypot(a1[0] - now[k, 0], a1[1] - now[k, 1]) - da - db > ra + rb:
            continue
        t = swept_hit(a0, a1, prev[k], now[k])
        if 0.0 <= t < best_t:
            best_t, best_k = t, k
    if best_k < 0:
        return -1, -1.0
    return best_k, best_t


def contact_keys(pairs: np.ndarray, n: int) -> np.ndarray:
    """Sorted int64 keys i*n + j of contact pairs, to tell new contacts from lasting ones."""
    return np.sort(pairs[:, 0].astype(np.int64) * n + pairs[:, 1])


def count_new_contacts(prev_keys: np.ndarray, keys: np.ndarray) -> int:
    """Number of contacts in ``keys`` that were not in contact in ``prev_keys``."""
    return int(keys.size - np.count_nonzero(np.isin(keys, prev_keys, assume_unique=True)))
