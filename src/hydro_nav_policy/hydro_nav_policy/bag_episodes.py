"""Rebuild evaluated episodes from a rosbag2 bag (no rclpy), for the same metrics as live runs.

``/sim/step`` delimits episodes (step 0 = reset); the agent's position comes from the ``/odom``
message and the pedestrians from the ``/crowd/boxes`` message stamped with each step's
``stamp_ns``. An episode with a missing message, or one that did not end in the bag, is
reported and left out, never guessed.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hydro_msgs_py import convert, topics
from hydro_msgs_py.bag import read_bag
from hydro_msgs_py.data import Outcome, StepSignal
from hydro_nav_policy.metrics import EpisodeTrace


@dataclass
class BagEpisodes:
    """Episodes found in a bag, and why any were left out."""

    traces: list[EpisodeTrace] = field(default_factory=list)
    episode_ids: list[int] = field(default_factory=list)
    skipped: dict[int, str] = field(default_factory=dict)


def episodes_from_bag(path: Path | str, agent_half_width: float) -> BagEpisodes:
    """Every complete episode of the bag at ``path`` as an ``EpisodeTrace``."""
    steps: dict[int, list[StepSignal]] = {}
    odom: dict[int, np.ndarray] = {}
    peds: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    for m in read_bag(path, [topics.SIM_STEP, topics.ODOM, topics.BOXES]):
        if m.topic == topics.SIM_STEP:
            signal = convert.step_from_msg(m.msg)
            steps.setdefault(signal.episode, []).append(signal)
        elif m.topic == topics.ODOM:
            o = convert.odometry_from_msg(m.msg)
            odom[o.stamp_ns] = o.position
        else:
            p = convert.pedestrians_from_markers(m.msg)
            peds[p.stamp_ns] = (p.position, p.box[:, 1] / 2.0)
    out = BagEpisodes()
    for episode, signals in sorted(steps.items()):
        signals.sort(key=lambda s: s.step)
        reason = _incomplete(signals, odom, peds)
        if reason:
            out.skipped[episode] = reason
            continue
        stamps = [s.stamp_ns for s in signals]
        # one decision: the typical stamp gap (the last period may end early)
        dt = float(np.median(np.diff(stamps))) / 1e9
        out.traces.append(EpisodeTrace(
            dt=dt, duration=(stamps[-1] - stamps[0]) / 1e9,
            agent_xy=np.array([odom[t] for t in stamps]),
            agent_half_width=agent_half_width,
            rewards=np.array([s.reward for s in signals[1:]]), outcome=signals[-1].outcome,
            ped_xy=[peds[t][0] for t in stamps], ped_half_width=[peds[t][1] for t in stamps]))
        out.episode_ids.append(episode)
    return out


def _incomplete(signals: list[StepSignal], odom: dict, peds: dict) -> str | None:
    """Why an episode's record cannot be evaluated, or None."""
    if [s.step for s in signals] != list(range(len(signals))):
        return 'its /sim/step sequence has gaps (steps lost or the recording started late)'
    if len(signals) < 2 or signals[-1].outcome == Outcome.RUNNING:
        return 'it did not end within the bag'
    for s in signals:
        if s.stamp_ns not in odom:
            return f'no /odom message stamped {s.stamp_ns} (step {s.step})'
        if s.stamp_ns not in peds:
            return f'no /crowd/boxes message stamped {s.stamp_ns} (step {s.step})'
    return None
