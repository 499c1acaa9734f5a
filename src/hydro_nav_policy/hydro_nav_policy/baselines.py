"""Baseline controllers that give the learned policy's numbers context (privileged state).

- ``StraightToGoal``: turn towards the goal and walk at v*, ignoring everyone.
- ``SocialForceRobot``: the robot driven by the pedestrians' own model (Helbing & Molnar on
  oriented boxes, ``hydro_crowd_sim.core.crowd``): one social-force step of a copy of the
  robot among the (frozen) crowd, walls and obstacles, turned into a body-frame command.
- ``OrcaRobot``: CrowdNav's ORCA baseline through ``pyrvo`` (RVO2's C++): the robot as an
  ORCA agent among the pedestrians within the perception range, walls and still obstacles
  as RVO obstacles, moving vehicles as agents; its new velocity as a body-frame command.

All three read the simulator directly (they are evaluation tools, not deployable nodes) and return
(v_forward, v_lateral, yaw_rate).
"""

from __future__ import annotations

import math

import numpy as np
import pyrvo

from hydro_crowd_sim.core.collision import boxes_from_arrays, segments_as_boxes
from hydro_crowd_sim.core.crowd import step_crowd
from hydro_crowd_sim.core.sim import Simulator
from hydro_crowd_sim.core.state import CrowdData
from hydro_msgs_py.route import locate
from hydro_nav_policy.actions import ActionMap

HEADING_GAIN = 2.0  # 1/s, yaw rate per radian of heading error
ROUTE_LOOKAHEAD = 1.5  # m, how far along the route the baselines aim


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def _next_waypoint(sim: Simulator) -> np.ndarray:
    return locate(sim.scenario.agent_route, sim.agent.data.position, ROUTE_LOOKAHEAD).subgoal


def _body_command(v_world: np.ndarray, yaw: float) -> np.ndarray:
    """(v_forward, v_lateral, yaw_rate) that moves at world velocity ``v_world`` while
    turning towards its direction (kept when slower than 0.05 m/s)."""
    c, s = math.cos(yaw), math.sin(yaw)
    speed = float(np.hypot(*v_world))
    heading = math.atan2(v_world[1], v_world[0]) if speed > 0.05 else yaw
    return np.array([c * v_world[0] + s * v_world[1], -s * v_world[0] + c * v_world[1],
                     HEADING_GAIN * _wrap(heading - yaw)])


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
        return _body_command(probe.velocity[0], a.yaw)


def _box_polygons(center: np.ndarray, yaw: np.ndarray, half: np.ndarray) -> np.ndarray:
    """(M, 4, 2) corners of oriented boxes, counter-clockwise (RVO2's obstacle order)."""
    local = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])[None] * half[:, None]
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    return np.stack([c * local[..., 0] - s * local[..., 1],
                     s * local[..., 0] + c * local[..., 1]], axis=-1) + center[:, None]


class OrcaRobot:
    """CrowdNav's ORCA policy (van den Berg et al. 2011) driving the robot through pyrvo.

    Each decision builds one RVO2 simulation the way CrowdNav's ``policy/orca.py`` does: the
    robot (radius of its box's circumscribed circle + 0.01 m, max speed ``speed``) first,
    then every perceived pedestrian (active, centre within ``perception_range`` m of the
    robot; circumscribed radius of its box + 0.01 m; its current velocity; preferred velocity
    zero, as CrowdNav sets for humans whose goals it does not know); moving vehicles and
    obstacles (speed > ``MOVING``) join as agents with their velocity as preferred velocity;
    walls are two-vertex RVO obstacles and still boxes polygons. The robot's preferred
    velocity points at the route sub-goal ``ROUTE_LOOKAHEAD`` m ahead, ``speed`` long (shorter
    within 1 m of it). One ``do_step`` of ``dt`` gives its new world velocity, turned into
    (v_forward, v_lateral) in the body frame and a yaw rate towards the direction of travel,
    clipped to ``limits``.
    """

    name = 'orca'
    MOVING = 0.05  # m/s, obstacles faster than this are agents, slower ones polygons
    RADIUS_MARGIN = 0.01  # m, added to every radius (CrowdNav)

    def __init__(self, speed: float = 1.0, perception_range: float | None = None,
                 neighbor_dist: float = 10.0, max_neighbors: int = 10,
                 time_horizon: float = 5.0, time_horizon_obst: float = 5.0,
                 limits: ActionMap | None = None) -> None:
        from hydro_nav_policy.env import EnvConfig  # env imports this module

        self.speed = speed
        self.perception_range = (EnvConfig.perception_range if perception_range is None
                                 else perception_range)
        self.params = (neighbor_dist, max_neighbors, time_horizon, time_horizon_obst)
        self.limits = limits or ActionMap()

    def _agent(self, rvo: pyrvo.RVOSimulator, position: np.ndarray, radius: float,
               max_speed: float, velocity: np.ndarray) -> int:
        return rvo.add_agent(tuple(position), *self.params, radius + self.RADIUS_MARGIN,
                             max_speed, tuple(velocity))

    def command(self, sim: Simulator) -> np.ndarray:
        a = sim.agent.data
        rvo = pyrvo.RVOSimulator()
        rvo.set_time_step(sim.config.dt)
        for wall in sim.scenario.geometry.walls:
            rvo.add_obstacle([tuple(wall[0]), tuple(wall[1])])
        o = sim.obstacles
        moving = np.hypot(o.velocity[:, 0], o.velocity[:, 1]) > self.MOVING
        for poly in _box_polygons(o.center, o.yaw, o.half_extent)[o.active & ~moving]:
            rvo.add_obstacle([tuple(p) for p in poly])
        rvo.process_obstacles()
        self._agent(rvo, a.position, 0.5 * math.hypot(a.box[0], a.box[1]), self.speed,
                    a.velocity)
        crowd = sim.crowd
        near = crowd.active & (np.hypot(*(crowd.position - a.position).T) <= self.perception_range)
        radius = 0.5 * np.hypot(crowd.box[:, 0], crowd.box[:, 1])
        for i in np.nonzero(near)[0]:
            self._agent(rvo, crowd.position[i], radius[i], self.speed, crowd.velocity[i])
        for k in np.nonzero(o.active & moving)[0]:
            n = self._agent(rvo, o.center[k], float(np.hypot(*o.half_extent[k])),
                            float(np.hypot(*o.velocity[k])), o.velocity[k])
            rvo.set_agent_pref_velocity(n, tuple(o.velocity[k]))
        to_goal = _next_waypoint(sim) - a.position
        dist = float(np.hypot(*to_goal))
        pref = to_goal * (self.speed / dist if dist > 1.0 else self.speed)
        rvo.set_agent_pref_velocity(0, tuple(pref))
        rvo.do_step()
        cmd = _body_command(np.array(rvo.get_agent_velocity(0).to_tuple()), a.yaw)
        return np.clip(cmd, self.limits.low, self.limits.high)


BASELINES = {cls.name: cls for cls in (StraightToGoal, SocialForceRobot, OrcaRobot)}
