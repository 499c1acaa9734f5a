"""A synthetic recorded run, written with rosbags (no ROS), for bag-evaluation tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hydro_msgs_py import convert, topics
from hydro_msgs_py.backend import RosbagsBackend
from hydro_msgs_py.bag import BagWriter
from hydro_msgs_py.data import (
    AgentOdometry,
    GoalPose,
    Outcome,
    PedestrianSet,
    Plan,
    StepSignal,
)

DT_NS = 100_000_000


def write_run(path: Path, episodes: list[tuple[int, Outcome]],
              drop_odom: frozenset[tuple[int, int]] = frozenset()
              ) -> dict[int, dict[str, np.ndarray]]:
    """Episodes of (steps, final outcome) walking along x; returns the arrays written.

    ``drop_odom`` holds (episode, step) pairs whose /odom message is left out.
    """
    backend = RosbagsBackend()
    truth: dict[int, dict[str, np.ndarray]] = {}
    stamp = 0
    with BagWriter(path) as bag:
        for name in (topics.SIM_STEP, topics.ODOM, topics.BOXES, topics.GOAL_POSE, topics.PLAN):
            bag.add_topic(name, topics.BY_NAME[name].type)
        for e, (steps, outcome) in enumerate(episodes):
            xy = np.stack([np.linspace(0, 1, steps + 1), np.full(steps + 1, float(e))], 1)
            ped = np.array([[0.5, e + 1.0], [3.0, e - 2.0]])
            rewards = np.full(steps, -0.1)
            truth[e] = {'xy': xy, 'ped': ped, 'rewards': rewards}
            bag.write_message(topics.GOAL_POSE, stamp, convert.goal_to_msg(
                GoalPose(stamp_ns=stamp, position=np.array([1.0, float(e)])), backend))
            bag.write_message(topics.PLAN, stamp, convert.plan_to_msg(
                Plan(stamp_ns=stamp, poses=np.array([[0.0, float(e)], [1.0, float(e)]])),
                backend))
            for k in range(steps + 1):
                last = k == steps
                signal = StepSignal(
                    episode=e, step=k, stamp_ns=stamp, reward=0.0 if k == 0 else -0.1,
                    terminated=last and outcome != Outcome.TIMEOUT and outcome != Outcome.RUNNING,
                    truncated=last and outcome == Outcome.TIMEOUT,
                    outcome=outcome if last else Outcome.RUNNING)
                bag.write_message(topics.SIM_STEP, stamp, convert.step_to_msg(signal, backend))
                if (e, k) not in drop_odom:
                    bag.write_message(topics.ODOM, stamp, convert.odometry_to_msg(AgentOdometry(
                        stamp_ns=stamp, position=xy[k], yaw=0.0, velocity=np.zeros(2),
                        yaw_rate=0.0), backend))
                bag.write_message(topics.BOXES, stamp, convert.pedestrians_to_markers(
                    PedestrianSet(stamp_ns=stamp, track_id=np.array([1, 2]), position=ped,
                                  yaw=np.zeros(2), box=np.tile([0.3, 0.5, 1.7], (2, 1))),
                    backend))
                stamp += DT_NS
    return truth
