"""The simulator's state as the contract's values (what ``sim_node`` publishes).

The Gymnasium env builds its observations from these same frames, so a policy trained
in-process sees exactly what it sees over ROS.
"""

from __future__ import annotations

import numpy as np

from hydro_crowd_sim.core.sim import Simulator
from hydro_msgs_py.classes import CLASS_ID
from hydro_msgs_py.data import AgentOdometry, GoalPose, PedestrianSet, Plan, VehicleSet

_VEHICLE = CLASS_ID['vehicle']


def pedestrian_set(sim: Simulator, stamp_ns: int) -> PedestrianSet:
    """The active pedestrians (track id, position, body yaw, box)."""
    c = sim.crowd
    act = c.active  # np.compress: rows of a 2-D array several times faster than a[mask]
    return PedestrianSet(stamp_ns=stamp_ns, track_id=c.track_id[act],
                         position=np.compress(act, c.position, axis=0), yaw=c.yaw[act],
                         box=np.compress(act, c.box, axis=0))  # fmt: skip


def vehicle_set(sim: Simulator, stamp_ns: int) -> VehicleSet:
    """The active vehicles (track id = obstacle slot, centre, heading, length x width x
    height): what a robot's tracker reports on ``/crowd/vehicles``."""
    o = sim.obstacles
    act = o.active & (o.semantic == _VEHICLE)
    idx = np.nonzero(act)[0]
    box = np.concatenate([2.0 * o.half_extent[idx], o.height[idx, None]], axis=1)
    return VehicleSet(stamp_ns=stamp_ns, track_id=idx.astype(np.int64),
                      position=o.center[idx], yaw=o.yaw[idx], box=box)


def plan_of(sim: Simulator, stamp_ns: int) -> Plan:
    """The scenario's route from start to goal (``/plan``)."""
    return Plan(stamp_ns=stamp_ns, poses=np.asarray(sim.scenario.agent_route, float))


def agent_odometry(sim: Simulator, stamp_ns: int) -> AgentOdometry:
    """The agent's pose and body-frame twist."""
    a = sim.agent.data
    return AgentOdometry(stamp_ns=stamp_ns, position=a.position.copy(), yaw=float(a.yaw),
                         velocity=sim.agent.body_velocity(), yaw_rate=float(a.yaw_rate))


def goal_pose(sim: Simulator, stamp_ns: int) -> GoalPose:
    """The scenario's goal."""
    return GoalPose(stamp_ns=stamp_ns, position=np.asarray(sim.scenario.agent_goal, float))


def stamp_of(sim: Simulator, episode_start_ns: int) -> int:
    """Sim time of the current state in integer nanoseconds (monotonic across episodes)."""
    return episode_start_ns + sim.steps * round(sim.config.dt * 1e9)
