"""Baseline controllers that give the learned policy's numbers context (privileged state).

- ``StraightToGoal``: turn towards the goal and walk at v*, ignoring everyone.
- ``SocialForceRobot``: the robot driven by the pedestrians' own model (Helbing & Molnar on
  oriented boxes, ``hydro_crowd_sim.core.crowd``): one social-force step of a copy of the
  robot among the (frozen) crowd, walls and obstacles, turned into a body-frame command.

Both read the simulator directly (they are evaluation tools, not deployable nodes) and return
(v_forward, v_lateral, yaw_rate).
"""

from __future__ import annotations

import math

import numpy as np

from hydro_crowd_sim.core.collision import boxes_from_arrays, segments_as_boxes
from hydro_crowd_sim.core.crowd import step_crowd
from hydro_crowd_sim.core.sim import Simulator
from hydro_crowd_sim.core.state import CrowdData
from hydro_msgs_py.route import locate

HEADING_GAIN = 2.0  # 1/s, yaw rate per radian of heading error
ROUTE_LOOKAHEAD = 1.5  # m, how far along the route the baselines aim


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def _next_waypoint(sim: Simulator) -> np.ndarray:
    return locate(sim.scenario.agent_route, sim.agent.data.position, ROUTE_LOOKAHEAD).subgoal


class StraightToGoal:
    """Follow the scenario route to the goal at ``speed``; slow down while turning."""

    name = 'straight_to_goal'

    def __init__(self, speed: float = 1.0) -> None:
        self.speed = speed

    def command(self, sim: Simulator) -> np.ndarray:
        a = sim.agent.data
        target = _next_waypoint(sim)
        err = _wrap(math.atan2(target[1] - a.position[1], target[0] - a.position[0]) - a.yaw)
        forward = self.speed * max(0.0, math.cos(err))
        return np.array([forward, 0.0, HEADING_GAIN * err])


class SocialForceRobot:
    """The pedestrians' social-force model driving the robot towards its route."""

    name = 'social_force'

    def __init__(self, speed: float = 1.0) -> None:
        self.speed = speed

    def command(self, sim: Simulator) -> np.ndarray:
        a = sim.agent.data
        crowd = sim.crowd
        act = np.nonzero(crowd.active)[0]
        n = 1 + len(act)
        probe = CrowdData.empty(n, max_waypoints=2)
        probe.position[0], probe.velocity[0], probe.yaw[0] = a.position, a.velocity, a.yaw
        probe.box[0] = probe.rest_box[0] = a.rest_box
        probe.desired_speed[0] = self.speed
        probe.waypoints[0] = _next_waypoint(sim)
        probe.route_len[0] = 1
        for field in ('position', 'velocity', 'yaw', 'box', 'rest_box', 'desired_speed'):
            getattr(probe, field)[1:] = getattr(crowd, field)[act]
        probe.active[:] = True
        probe.reactive[1:] = False
        probe.track_id[:] = np.arange(n)
        o = sim.obstacles
        statics = np.concatenate([segments_as_boxes(sim.scenario.geometry.walls),
                                  boxes_from_arrays(o.center, o.yaw, o.half_extent)[o.active]])
        dt = sim.config.dt
        step_crowd(probe, sim.crowd_params, dt, statics)
        v_world = probe.velocity[0]
        c, s = math.cos(a.yaw), math.sin(a.yaw)
        v_body = np.array([c * v_world[0] + s * v_world[1], -s * v_world[0] + c * v_world[1]])
        speed = float(np.hypot(*v_world))
        heading = math.atan2(v_world[1], v_world[0]) if speed > 0.05 else a.yaw
        return np.array([v_body[0], v_body[1], HEADING_GAIN * _wrap(heading - a.yaw)])


BASELINES = {cls.name: cls for cls in (StraightToGoal, SocialForceRobot)}
