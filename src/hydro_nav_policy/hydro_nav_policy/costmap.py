"""The BEV semantic map as a costmap: distance to what the robot cannot stand on, from contract
values (no simulator import).

``static_distance`` is the local planner's static map and the deployed policy's static action
mask (``masks.bev_move_mask``): every class but ``hydro_msgs_py.classes.BEV_FREE_CLASSES`` is
lethal (kerbs and road, buildings, obstacles, vehicles, off the map, a closed crosswalk),
except that a closed crosswalk is free while the robot stands on one (a signal turning red
mid-crossing lets it finish the crossing).
"""

from __future__ import annotations

import itertools
import math

import cv2
import numpy as np

from hydro_msgs_py.classes import CLASS_ID, bev_free
from hydro_msgs_py.data import SemanticImage


def _free(bev: SemanticImage) -> np.ndarray:
    """(H, W) where the robot may stand (``static_distance``'s rule)."""
    free = bev_free(bev.labels)
    if on_closed_crosswalk(bev.labels):
        free |= bev.labels == CLASS_ID['crosswalk_closed']
    return free


def _edge_distance(mask: np.ndarray, resolution: float) -> np.ndarray:
    """(H, W) distance in m from each pixel centre of ``mask`` to the nearest edge of a pixel
    outside it (0 outside)."""
    dist = cv2.distanceTransform(mask.astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return np.maximum(dist * resolution - 0.5 * resolution, 0.0) * mask


def static_distance(bev: SemanticImage, resolution: float) -> np.ndarray | None:
    """(H, W) distance in m from each pixel centre to the nearest lethal pixel's edge (0 on
    lethal pixels); None when the map has no free pixel. A closed crosswalk (red walk signal)
    is lethal, unless the robot stands on one (``on_closed_crosswalk``): then it is free, so
    that a signal turning red mid-crossing lets the robot finish the crossing."""
    free = _free(bev)
    if not free.any():
        return None
    if free.all():
        return np.full(free.shape, np.inf)
    return _edge_distance(free, resolution)


def signed_static_distance(bev: SemanticImage, resolution: float) -> np.ndarray | None:
    """``static_distance`` on free pixels and minus the distance to the nearest free pixel's
    edge on lethal ones: a field that is continuous across the pixels' edges (the map is
    sampled at pixel centres, so an edge is the best estimate of where a wall is), to be read
    between pixel centres by ``bilinear``. None when the map has no free pixel."""
    free = _free(bev)
    if not free.any():
        return None
    if free.all():  # finite: bilinear weights of 0 must not meet an inf
        return np.full(free.shape, float(sum(free.shape)) * resolution)
    return _edge_distance(free, resolution) - _edge_distance(~free, resolution)


def pixel_index(xy: np.ndarray, shape: tuple[int, int], resolution: float
                ) -> tuple[np.ndarray, np.ndarray]:
    """Row and column of the BEV pixel under agent-frame points (..., 2) = (forward, left)
    (``core/bev.py``'s placement: forward up, left to the left), clipped to the border."""
    h, w = shape
    rows = np.clip(np.floor(0.5 * h - xy[..., 0] / resolution), 0, h - 1).astype(np.intp)
    cols = np.clip(np.floor(0.5 * w - xy[..., 1] / resolution), 0, w - 1).astype(np.intp)
    return rows, cols


def pixel_coordinates(xy: np.ndarray, shape: tuple[int, int], resolution: float
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Fractional row and column of agent-frame points (..., 2), pixel centres at integers
    (``pixel_index``'s placement; for ``bilinear``)."""
    h, w = shape
    return 0.5 * h - 0.5 - xy[..., 0] / resolution, 0.5 * w - 0.5 - xy[..., 1] / resolution


def bilinear(field: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """``field`` (H, W) read at fractional pixel coordinates (rows, cols: pixel centres at
    integers), bilinearly, the border clamped."""
    h, w = field.shape
    r = np.clip(rows, 0.0, h - 1.0)
    c = np.clip(cols, 0.0, w - 1.0)
    r0 = np.minimum(np.floor(r).astype(np.intp), h - 2) if h > 1 else np.zeros(r.shape, np.intp)
    c0 = np.minimum(np.floor(c).astype(np.intp), w - 2) if w > 1 else np.zeros(c.shape, np.intp)
    fr, fc = r - r0, c - c0
    r1, c1 = np.minimum(r0 + 1, h - 1), np.minimum(c0 + 1, w - 1)
    top = field[r0, c0] * (1 - fc) + field[r0, c1] * fc
    bottom = field[r1, c0] * (1 - fc) + field[r1, c1] * fc
    return top * (1 - fr) + bottom * fr


def footprint_outline(depth: float, width: float, spacing: float) -> np.ndarray:
    """(K, 2) body-frame points on the outline of the robot's rectangular footprint (body x
    ``depth``, body y ``width``), corners included, no two neighbours farther apart than
    ``spacing`` (Nav2 checks a footprint's outline against the costmap the same way)."""
    hx, hy = 0.5 * depth, 0.5 * width
    corners = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy], [hx, hy]])
    points = []
    for a, b in itertools.pairwise(corners):
        n = max(1, math.ceil(float(np.hypot(*(b - a))) / spacing - 1e-9))
        points.append(a + (b - a) * (np.arange(n)[:, None] / n))
    return np.concatenate(points)


def footprint_clearance(sdf: np.ndarray, resolution: float, outline: np.ndarray,
                        position: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """(...) the smallest signed distance (m; negative: inside) of the ``outline`` (K, 2)
    (``footprint_outline``) placed at agent-frame poses ``position`` (..., 2), ``yaw`` (...)
    to the BEV's lethal pixels: ``sdf`` (``signed_static_distance``) read between pixel
    centres by ``bilinear`` (the robot's box, not a disc: a gap narrower than its diagonal
    but wider than its body is passable)."""
    c, s = np.cos(yaw)[..., None], np.sin(yaw)[..., None]
    ox, oy = outline[:, 0], outline[:, 1]
    px = position[..., :1] + c * ox - s * oy  # (..., K)
    py = position[..., 1:] + s * ox + c * oy
    rows, cols = pixel_coordinates(np.stack([px, py], -1), sdf.shape, resolution)
    return bilinear(sdf, rows, cols).min(-1)


def on_closed_crosswalk(labels: np.ndarray) -> bool:
    """Whether at least half the pixels around the robot's painted box (its 1-pixel ring;
    the centre 2 x 2 pixels without a painted box) are a closed crosswalk."""
    agent = labels == CLASS_ID['agent']
    if agent.any():
        ring = cv2.dilate(agent.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool) & ~agent
    else:
        ring = np.zeros(labels.shape, bool)
        h, w = labels.shape
        ring[h // 2 - 1:h // 2 + 1, w // 2 - 1:w // 2 + 1] = True
    return bool(ring.any() and (labels[ring] == CLASS_ID['crosswalk_closed']).mean() >= 0.5)
