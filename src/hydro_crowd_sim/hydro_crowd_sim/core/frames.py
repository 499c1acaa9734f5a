"""The simulator's state as the contract's values (what ``sim_node`` publishes).

The Gymnasium env builds its observations from these same frames, so a policy trained
in-process sees exactly what it sees over ROS.
"""

from __future__ import annotations

import numpy as np

from hydro_crowd_sim.core.sim import Simulator
from hydro_msgs_py.data import AgentOdometry, GoalPose, PedestrianSet


def pedestrian_set(sim: Simulator, stamp_ns: int) -> PedestrianSet:
    """The active pedestrians (track id, position, body yaw, box)."""
    c = sim.crowd
    act = c.active  # np.compress: rows of a 2-D array several times faster than a[mask]
    return PedestrianSet(stamp_ns=stamp_ns, track_id=c.track_id[act],
                         position=np.compress(act, c.position, axis=0), yaw=c.yaw[act],
                         box=np.compress(act, c.box, axis=0))  # fmt: skip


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
