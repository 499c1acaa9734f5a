"""What the robot perceives over its last two frames, from contract values.

One function serves the Gymnasium env (fed with the frames the simulator would publish) and
the policy node (fed with a tracker's frames), so training and deployment build the "hydro"
key identically. Pedestrian velocities come from matching track ids across the two frames.
"""

from __future__ import annotations

import numpy as np

from hydro_msgs_py.data import AgentOdometry, PedestrianSet
from hydro_nav_policy.hydrodynamics import Perception


def rotation(yaw: float) -> np.ndarray:
    """2x2 rotation matrix of ``yaw``."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s], [s, c]])


def matched_rows(prev: PedestrianSet | None, cur: PedestrianSet) -> tuple[np.ndarray,
                                                                          np.ndarray]:
    """(found (N,) bool, row in ``prev`` (N,)) of each track of ``cur`` matched by track id
    (``prev`` None: nothing found)."""
    n = len(cur.track_id)
    if prev is None or not len(prev) or not n:
        return np.zeros(n, bool), np.zeros(n, np.intp)
    if np.array_equal(prev.track_id, cur.track_id):
        return np.ones(n, bool), np.arange(n)  # the same tracks in the same rows
    order = np.argsort(prev.track_id)
    idx = np.minimum(np.searchsorted(prev.track_id[order], cur.track_id), len(order) - 1)
    return prev.track_id[order][idx] == cur.track_id, order[idx]


def track_velocities(prev: PedestrianSet | None, cur: PedestrianSet, dt: float) -> np.ndarray:
    """(N, 2) world-frame velocities of the tracks of ``cur`` (pedestrians or vehicles:
    ``VehicleSet`` is a ``PedestrianSet``) from their positions ``dt`` s earlier in ``prev``,
    matched by track id; a track first seen in ``cur`` gets zero velocity."""
    if dt <= 0:
        raise ValueError(f'dt: must be > 0, got {dt}')
    found, row = matched_rows(prev, cur)
    vel = np.zeros_like(cur.position)
    if found.any():
        vel[found] = (cur.position[found] - prev.position[row[found]]) / dt
    return vel


def track_yaw_rates(prev: PedestrianSet | None, cur: PedestrianSet, dt: float) -> np.ndarray:
    """(N,) yaw rates (rad/s) of the tracks of ``cur`` from their headings ``dt`` s earlier in
    ``prev`` (the change wrapped to (-pi, pi]); zero for a track first seen in ``cur``. Of a
    vehicle's heading: a car turning through a roundabout or a junction."""
    if dt <= 0:
        raise ValueError(f'dt: must be > 0, got {dt}')
    found, row = matched_rows(prev, cur)
    rate = np.zeros(len(cur.track_id))
    if found.any():
        rate[found] = np.angle(np.exp(1j * (cur.yaw[found] - prev.yaw[row[found]]))) / dt
    return rate


def perception_from_frames(prev: PedestrianSet | None, cur: PedestrianSet, odom: AgentOdometry,
                           agent_box_prev: np.ndarray, agent_box: np.ndarray, dt: float,
                           max_range: float = 8.0) -> Perception:
    """The agent-frame ``Perception`` of the pedestrians within ``max_range`` of the agent.

    A pedestrian first seen in ``cur`` (no match in ``prev``) gets zero velocity.
    """
    world_to_body = rotation(-odom.yaw)
    rel = (cur.position - odom.position) @ world_to_body.T
    vel = track_velocities(prev, cur, dt)
    mask = np.linalg.norm(rel, axis=1) <= max_range
    v_body = np.array([odom.velocity[0], odom.velocity[1], 0.0])
    return Perception(
        agent_box_prev=np.asarray(agent_box_prev, dtype=np.float64),
        agent_box=np.asarray(agent_box, dtype=np.float64),
        agent_velocity=v_body, agent_yaw_rate=float(odom.yaw_rate), dt=float(dt),
        ped_position=rel, ped_velocity=vel @ world_to_body.T, ped_box=cur.box,
        ped_rel_yaw=np.angle(np.exp(1j * (cur.yaw - odom.yaw))), ped_mask=mask)
