"""First-person semantic camera g^t (paper Eq. 1): class ids of the 2.5D world, no ROS.

Camera model: a pinhole at the agent's position, ``eye_height`` above the ground, looking
along the body yaw, with square pixels and focal length f = (W / 2) / tan(hfov / 2). The
image plane is kept vertical and the pitch is a vertical lens shift: the horizon lies on row
r_h = H / 2 - f tan(pitch) and the optical centre's ray points ``pitch`` below the horizon.
A world point at forward depth X (body x), lateral offset Y (body y, left) and height z
lands on column c = W / 2 - f Y / X and row r = r_h - f (z - eye_height) / X (continuous
coordinates, 0 at the top-left corner; pixel (i, j) has its centre at (j + 0.5, i + 0.5)).
Keeping vertical edges vertical is what makes the renderer exact column by column: it equals
a rotated camera on the centre column and on the horizon, and differs from one by the
perspective convergence of verticals elsewhere (small for the default 10 degrees).

The world is 2.5D: ground classes from the scenario's label map (road, sidewalk, crosswalk,
...), vertical prisms standing on the ground (the label map's buildings, static obstacles and
vegetation, extruded to ``PrismHeights``; pedestrians, vehicles and obstacles as their
oriented boxes with their heights b_z) and sky above the horizon. Per image column the ray
in the ground plane is intersected with every prism; each stretch [X_in, X_out] of the ray
inside a prism covers the rows from its bottom at X_in up to the higher of its top at X_in
and X_out (face and roof); stretches along one column are disjoint, so the nearest X_in wins
(a per-pixel depth test). Rows left free get the label map's class at the pixel ray's ground
hit (below the horizon) or 'sky' (above); anything beyond ``max_range`` is left out:
'unknown' ground, sky behind objects.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from hydro_crowd_sim.core.jit import kernel
from hydro_crowd_sim.core.sensors_config import CameraConfig, PrismHeights
from hydro_crowd_sim.core.state import CrowdData, DynamicObstacles
from hydro_crowd_sim.core.world import LabelMap
from hydro_msgs_py.classes import CLASS_ID

UNKNOWN_ID = CLASS_ID['unknown']
SKY_ID = CLASS_ID['sky']
PEDESTRIAN_ID = CLASS_ID['pedestrian']


@dataclass(frozen=True)
class StaticPrisms:
    """The label map's extruded static classes as polygon edges, grouped by class.

    Edges of group g are ``edges[group_start[g]:group_start[g + 1]]``; all rings of one class
    form one even-odd region (holes included), so a ray's crossings pair up into stretches.
    """

    edges: np.ndarray  # (E, 4) x1, y1, x2, y2, m
    group_start: np.ndarray  # (G + 1,) int64
    group_class: np.ndarray  # (G,) int64 class id
    group_height: np.ndarray  # (G,) float64, m


def static_prisms(label_map: LabelMap, heights: PrismHeights,
                  simplify_px: float = 1.0) -> StaticPrisms:  # fmt: skip
    """Trace the outlines of the label map's building / obstacle / vegetation cells."""
    edges, starts, classes, hs = [], [0], [], []
    for cid, height in heights.by_class().items():
        mask = np.pad((label_map.labels == cid).astype(np.uint8), 1)
        contours, _ = cv2.findContours(mask, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_NONE)
        segs = []
        for cnt in contours:
            poly = cv2.approxPolyDP(cnt, simplify_px, True)[:, 0, :].astype(np.float64)
            if len(poly) < 3:
                continue
            pts = label_map.origin + (poly - 1 + 0.5) * label_map.resolution
            segs.append(np.concatenate([pts, np.roll(pts, -1, axis=0)], axis=1))
        if not segs:
            continue
        edges.append(np.concatenate(segs))
        starts.append(starts[-1] + len(edges[-1]))
        classes.append(cid)
        hs.append(height)
    return StaticPrisms(
        edges=np.concatenate(edges) if edges else np.zeros((0, 4)),
        group_start=np.array(starts, dtype=np.int64),
        group_class=np.array(classes, dtype=np.int64),
        group_height=np.array(hs, dtype=np.float64),
    )


def scene_boxes(crowd: CrowdData | None, obstacles: DynamicObstacles | None) -> np.ndarray:
    """(N, 7) rows (centre x, y, yaw, half depth, half width, height, class id) of the
    active pedestrians and dynamic obstacles."""
    rows = []
    if crowd is not None and crowd.n:
        rows.append(_box_rows(crowd.active, crowd.position, crowd.yaw,
                              0.5 * crowd.box[:, 0:2], crowd.box[:, 2],
                              np.full(crowd.n, PEDESTRIAN_ID, dtype=np.uint8)))  # fmt: skip
    if obstacles is not None and len(obstacles.active):
        rows.append(_box_rows(obstacles.active, obstacles.center, obstacles.yaw,
                              obstacles.half_extent, obstacles.height, obstacles.semantic))
    return np.concatenate(rows) if rows else np.zeros((0, 7))


@kernel
def _box_rows(active, center, yaw, half, height, cls):
    """``scene_boxes``' rows of the active slots, in one pass."""
    out = np.empty((int(active.sum()), 7))
    k = 0
    for i in range(active.shape[0]):
        if active[i]:
            out[k, 0], out[k, 1], out[k, 2] = center[i, 0], center[i, 1], yaw[i]
            out[k, 3], out[k, 4], out[k, 5], out[k, 6] = half[i, 0], half[i, 1], height[i], cls[i]
            k += 1
    return out


@kernel
def _paint_stretch(out, depth, col, x_in, x_out, height, cls, f, r_h, eye):
    """Rows of column ``col`` covered by a prism stretch [x_in, x_out]; nearest x_in wins."""
    n_rows = out.shape[0]
    r_bot = r_h + f * eye / x_in
    top_in = r_h - f * (height - eye) / x_in
    top_out = r_h - f * (height - eye) / x_out
    r_top = min(top_in, top_out)
    r0 = max(0, math.ceil(r_top - 0.5))
    r1 = min(n_rows - 1, math.ceil(r_bot - 0.5) - 1)
    for r in range(r0, r1 + 1):
        if x_in < depth[r, col]:
            depth[r, col] = x_in
            out[r, col] = cls


@kernel
def _render_boxes(out, depth, yaw, px, py, boxes, col_a, f, r_h, eye, near, max_range):
    n_cols = out.shape[1]
    cx = 0.5 * n_cols
    c, s = math.cos(yaw), math.sin(yaw)
    for k in range(boxes.shape[0]):
        dx, dy = boxes[k, 0] - px, boxes[k, 1] - py
        u = c * dx + s * dy  # body frame centre
        v = -s * dx + c * dy
        hx, hy = boxes[k, 3], boxes[k, 4]
        rad = math.sqrt(hx * hx + hy * hy)
        if u + rad <= near or math.sqrt(u * u + v * v) - rad > max_range:
            continue
        rel = boxes[k, 2] - yaw
        cr, sr = math.cos(rel), math.sin(rel)
        c0, c1 = 0, n_cols - 1
        cmin, cmax = 1e30, -1e30
        front = True
        for sx in (-1.0, 1.0):
            for sy in (-1.0, 1.0):
                x = u + cr * sx * hx - sr * sy * hy
                y = v + sr * sx * hx + cr * sy * hy
                if x <= near:
                    front = False
                else:
                    col = cx - f * y / x
                    cmin = min(cmin, col)
                    cmax = max(cmax, col)
        if front:
            c0 = max(0, math.floor(cmin - 0.5))
            c1 = min(n_cols - 1, math.ceil(cmax - 0.5))
        # ray origin and direction (forward depth as parameter) in the box frame
        ox = -(cr * u + sr * v)
        oy = -(-sr * u + cr * v)
        for j in range(c0, c1 + 1):
            a = col_a[j]
            ddx = cr + sr * a
            ddy = -sr + cr * a
            t_in, t_out = -1e30, 1e30
            hit = True
            for o, d, h in ((ox, ddx, hx), (oy, ddy, hy)):
                if abs(d) < 1e-12:
                    if abs(o) > h:
                        hit = False
                else:
                    t1 = (-h - o) / d
                    t2 = (h - o) / d
                    if t1 > t2:
                        t1, t2 = t2, t1
                    t_in = max(t_in, t1)
                    t_out = min(t_out, t2)
            if not hit or t_in >= t_out or t_out <= near:
                continue
            x_in = max(t_in, near)
            if x_in * math.sqrt(1.0 + a * a) > max_range:
                continue
            _paint_stretch(out, depth, j, x_in, t_out, boxes[k, 5], int(boxes[k, 6]), f, r_h,
                           eye)  # fmt: skip


@kernel
def _render_statics(out, depth, yaw, px, py, edges, group_start, group_class, group_height,
                    col_a, f, r_h, eye, near, max_range):  # fmt: skip
    n_cols = out.shape[1]
    c, s = math.cos(yaw), math.sin(yaw)
    buf = np.empty(edges.shape[0] + 1)
    for j in range(n_cols):
        a = col_a[j]
        wx, wy = c - s * a, s + c * a  # world direction with unit forward depth
        scale = math.sqrt(1.0 + a * a)
        for g in range(group_class.shape[0]):
            n = 0
            for e in range(group_start[g], group_start[g + 1]):
                qx, qy = edges[e, 0] - px, edges[e, 1] - py
                ex, ey = edges[e, 2] - edges[e, 0], edges[e, 3] - edges[e, 1]
                den = wx * ey - wy * ex
                if abs(den) < 1e-15:
                    continue
                t = (qx * ey - qy * ex) / den
                w = (qx * wy - qy * wx) / den
                if t > 0.0 and 0.0 <= w < 1.0:
                    buf[n] = t
                    n += 1
            if n == 0:
                continue
            ts = np.sort(buf[:n])
            k = 0
            if n % 2 == 1:  # the camera stands inside the region
                x_out = ts[0]
                k = 1
                if x_out > near:
                    _paint_stretch(out, depth, j, near, x_out, group_height[g], group_class[g],
                                   f, r_h, eye)  # fmt: skip
            while k + 1 < n:
                x_in, x_out = max(ts[k], near), ts[k + 1]
                k += 2
                if x_out <= near:
                    continue
                if x_in * scale > max_range:
                    break
                _paint_stretch(out, depth, j, x_in, x_out, group_height[g], group_class[g],
                               f, r_h, eye)  # fmt: skip


@kernel
def _fill_ground_and_sky(out, depth, yaw, px, py, labels, ox, oy, res, col_a, f, r_h, eye,
                         max_range, unknown_id, sky_id):  # fmt: skip
    n_rows, n_cols = out.shape
    c, s = math.cos(yaw), math.sin(yaw)
    mh, mw = labels.shape
    for i in range(n_rows):
        below = (i + 0.5) - r_h
        for j in range(n_cols):
            if depth[i, j] < 1e30:
                continue
            if below <= 0.0:
                out[i, j] = sky_id
                continue
            x = f * eye / below  # forward depth of the ground hit
            a = col_a[j]
            if x * math.sqrt(1.0 + a * a) > max_range:
                out[i, j] = unknown_id
                continue
            gx = px + c * x - s * x * a
            gy = py + s * x + c * x * a
            col = math.floor((gx - ox) / res)
            row = math.floor((gy - oy) / res)
            if 0 <= row < mh and 0 <= col < mw:
                out[i, j] = labels[row, col]
            else:
                out[i, j] = unknown_id


class SemanticCamera:
    """Renders (H, W) uint8 class-id images for one ``CameraConfig`` (reusable buffers)."""

    def __init__(self, config: CameraConfig) -> None:
        self.config = config
        self.focal = config.focal
        self.horizon_row = config.horizon_row
        #: lateral tangent Y / X of each column's centre (positive: to the left)
        self.col_a = (0.5 * config.width - (np.arange(config.width) + 0.5)) / self.focal
        self._depth = np.empty((config.height, config.width))

    def render(
        self,
        pose: np.ndarray,
        label_map: LabelMap,
        prisms: StaticPrisms,
        boxes: np.ndarray,
    ) -> np.ndarray:
        """Image at ``pose`` = (x, y, yaw) of the scene: static prisms + ``boxes`` (N, 7 as
        in ``scene_boxes``)."""
        cfg = self.config
        x, y, yaw = (float(v) for v in pose)
        out = np.empty((cfg.height, cfg.width), dtype=np.uint8)
        depth = self._depth
        depth.fill(np.inf)
        args = (self.focal, self.horizon_row, cfg.eye_height, cfg.near, cfg.max_range)
        _render_statics(out, depth, yaw, x, y, prisms.edges, prisms.group_start,
                        prisms.group_class, prisms.group_height, self.col_a, *args)  # fmt: skip
        _render_boxes(out, depth, yaw, x, y, np.ascontiguousarray(boxes, dtype=np.float64),
                      self.col_a, *args)  # fmt: skip
        _fill_ground_and_sky(out, depth, yaw, x, y, label_map.labels,
                             float(label_map.origin[0]), float(label_map.origin[1]),
                             float(label_map.resolution), self.col_a, self.focal,
                             self.horizon_row, cfg.eye_height, cfg.max_range, UNKNOWN_ID,
                             SKY_ID)  # fmt: skip
        return out
