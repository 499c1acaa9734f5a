"""The BEV semantic map as a costmap: distance to what the robot cannot stand on, from contract
values (no simulator import).

``static_distance`` is the local planner's static map and the deployed policy's static action
mask (``masks.bev_move_mask``): every class but ``hydro_msgs_py.classes.BEV_FREE_CLASSES`` is
lethal (kerbs and road, buildings, obstacles, vehicles, off the map, a closed crosswalk),
except that a closed crosswalk is free while the robot stands on one (a signal turning red
mid-crossing lets it finish the crossing).
"""

from __future__ import annotations

import cv2
import numpy as np

from hydro_msgs_py.classes import CLASS_ID, bev_free
from hydro_msgs_py.data import SemanticImage


def static_distance(bev: SemanticImage, resolution: float) -> np.ndarray | None:
    """(H, W) distance in m from each pixel centre to the nearest lethal pixel's edge (0 on
    lethal pixels); None when the map has no free pixel. A closed crosswalk (red walk signal)
    is lethal, unless the robot stands on one (``on_closed_crosswalk``): then it is free, so
    that a signal turning red mid-crossing lets the robot finish the crossing."""
    free = bev_free(bev.labels)
    if on_closed_crosswalk(bev.labels):
        free |= bev.labels == CLASS_ID['crosswalk_closed']
    if not free.any():
        return None
    if free.all():
        return np.full(free.shape, np.inf)
    dist = cv2.distanceTransform(free.astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return np.maximum(dist * resolution - 0.5 * resolution, 0.0) * free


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
