"""Robot-centred BEV semantic map m^t (paper Eq. 1): an agent-aligned class-id image, no ROS.

Pixel (i, j) of an H x W map at resolution ``res`` shows the body-frame point
x = (H / 2 - (i + 0.5)) res (forward: image up) and y = (W / 2 - (j + 0.5)) res (left:
image left). Layers, later ones on top: the label map's static classes under each pixel
centre ('unknown' off the map), the scene's oriented boxes (pedestrians, vehicles,
obstacles: every pixel whose centre lies in a box, and at least the pixel under the box
centre), the agent's own box (class 'agent', optional) and the goal (class 'goal', a disc of
``goal_radius_px``; a goal off the map is drawn on the border in its direction).
"""

from __future__ import annotations

import math

import numpy as np

from hydro_crowd_sim.core.jit import kernel
from hydro_crowd_sim.core.sensors_config import BevConfig
from hydro_crowd_sim.core.world import LabelMap
from hydro_msgs_py.classes import CLASS_ID

UNKNOWN_ID = CLASS_ID['unknown']
AGENT_ID = CLASS_ID['agent']
GOAL_ID = CLASS_ID['goal']


@kernel
def _static_layer(out, yaw, px, py, labels, ox, oy, map_res, res, unknown_id):
    n_rows, n_cols = out.shape
    mh, mw = labels.shape
    c, s = math.cos(yaw), math.sin(yaw)
    for i in range(n_rows):
        bx = (0.5 * n_rows - (i + 0.5)) * res
        for j in range(n_cols):
            by = (0.5 * n_cols - (j + 0.5)) * res
            gx = px + c * bx - s * by
            gy = py + s * bx + c * by
            col = math.floor((gx - ox) / map_res)
            row = math.floor((gy - oy) / map_res)
            if 0 <= row < mh and 0 <= col < mw:
                out[i, j] = labels[row, col]
            else:
                out[i, j] = unknown_id


@kernel
def _box_layer(out, yaw, px, py, boxes, res):
    """Paint oriented boxes (rows cx, cy, yaw, half_x, half_y, height, class id)."""
    n_rows, n_cols = out.shape
    half_x, half_y = 0.5 * n_rows * res, 0.5 * n_cols * res
    c, s = math.cos(yaw), math.sin(yaw)
    for k in range(boxes.shape[0]):
        dx, dy = boxes[k, 0] - px, boxes[k, 1] - py
        u = c * dx + s * dy
        v = -s * dx + c * dy
        hx, hy = boxes[k, 3], boxes[k, 4]
        rad = math.sqrt(hx * hx + hy * hy)
        if abs(u) - rad > half_x or abs(v) - rad > half_y:
            continue
        cls = int(boxes[k, 6])
        rel = boxes[k, 2] - yaw
        cr, sr = math.cos(rel), math.sin(rel)
        i0 = max(0, math.floor(0.5 * n_rows - (u + rad) / res - 0.5))
        i1 = min(n_rows - 1, math.ceil(0.5 * n_rows - (u - rad) / res - 0.5))
        j0 = max(0, math.floor(0.5 * n_cols - (v + rad) / res - 0.5))
        j1 = min(n_cols - 1, math.ceil(0.5 * n_cols - (v - rad) / res - 0.5))
        for i in range(i0, i1 + 1):
            bx = (0.5 * n_rows - (i + 0.5)) * res - u
            for j in range(j0, j1 + 1):
                by = (0.5 * n_cols - (j + 0.5)) * res - v
                lx = cr * bx + sr * by
                ly = -sr * bx + cr * by
                if abs(lx) <= hx and abs(ly) <= hy:
                    out[i, j] = cls
        ic = math.floor(0.5 * n_rows - u / res)
        jc = math.floor(0.5 * n_cols - v / res)
        if 0 <= ic < n_rows and 0 <= jc < n_cols:
            out[ic, jc] = cls


def goal_pixel(goal_body: np.ndarray, config: BevConfig) -> tuple[float, float]:
    """Continuous (row, col) of a body-frame goal, clamped onto the border in its direction."""
    h, w = config.height, config.width
    dr = -float(goal_body[0]) / config.resolution  # rows grow backwards
    dc = -float(goal_body[1]) / config.resolution  # columns grow to the right
    lim_r, lim_c = 0.5 * h - 0.5, 0.5 * w - 0.5  # keep the centre inside the border pixels
    scale = 1.0
    if abs(dr) > lim_r:
        scale = min(scale, lim_r / abs(dr))
    if abs(dc) > lim_c:
        scale = min(scale, lim_c / abs(dc))
    return 0.5 * h + scale * dr, 0.5 * w + scale * dc


@kernel
def _paint_disc(out: np.ndarray, row: float, col: float, radius: float, cls: int) -> None:
    """Paint the pixels whose centres lie within ``radius`` of (row, col), and the pixel
    under (row, col) clamped into the map."""
    h, w = out.shape
    r2 = radius * radius
    for i in range(h):
        di = (i + 0.5 - row) ** 2
        for j in range(w):
            if di + (j + 0.5 - col) ** 2 <= r2:
                out[i, j] = cls
    out[min(h - 1, max(0, math.floor(row))), min(w - 1, max(0, math.floor(col)))] = cls


class BevRenderer:
    """Renders (H, W) uint8 BEV class-id maps for one ``BevConfig``."""

    def __init__(self, config: BevConfig) -> None:
        self.config = config

    def render(
        self,
        pose: np.ndarray,
        label_map: LabelMap,
        boxes: np.ndarray,
        goal: np.ndarray | None,
        agent_half_extent: np.ndarray | None = None,
    ) -> np.ndarray:
        """Map at ``pose`` = (x, y, yaw): statics, ``boxes`` (N, 7 as in ``camera.scene_boxes``),
        the agent's box (half depth, half width; drawn when ``config.draw_agent``) and the
        world-frame ``goal`` (None: no goal marker)."""
        cfg = self.config
        x, y, yaw = (float(v) for v in pose)
        out = np.empty((cfg.height, cfg.width), dtype=np.uint8)
        _static_layer(out, yaw, x, y, label_map.labels, float(label_map.origin[0]),
                      float(label_map.origin[1]), float(label_map.resolution), cfg.resolution,
                      UNKNOWN_ID)  # fmt: skip
        _box_layer(out, yaw, x, y, np.ascontiguousarray(boxes, dtype=np.float64),
                   cfg.resolution)  # fmt: skip
        if cfg.draw_agent and agent_half_extent is not None:
            agent = np.array([[x, y, yaw, agent_half_extent[0], agent_half_extent[1], 0.0,
                               AGENT_ID]])  # fmt: skip
            _box_layer(out, yaw, x, y, agent, cfg.resolution)
        if goal is not None:
            c, s = math.cos(yaw), math.sin(yaw)
            dx, dy = float(goal[0]) - x, float(goal[1]) - y
            row, col = goal_pixel(np.array([c * dx + s * dy, -s * dx + c * dy]), cfg)
            _paint_disc(out, row, col, cfg.goal_radius_px, GOAL_ID)
        return out
