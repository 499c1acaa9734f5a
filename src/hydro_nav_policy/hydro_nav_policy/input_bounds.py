"""Physical bounds on the policy's inputs: a finite but impossible value (a speed of 1e300,
a position 1e300 m away) is rejected like a NaN, before it reaches the network or v_hat."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hydro_msgs_py.data import AgentOdometry, GoalPose


@dataclass(frozen=True)
class InputBounds:
    """The largest values a robot's odometry and goal may carry."""

    max_position: float = 1.0e4  # m, |x| and |y| of a pose in odom
    max_speed: float = 10.0  # m/s, each body-frame velocity component
    max_yaw_rate: float = 10.0  # rad/s

    def __post_init__(self) -> None:
        for name in ('max_position', 'max_speed', 'max_yaw_rate'):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f'{name} must be finite and > 0, got {value!r}')


def check_position(what: str, position: np.ndarray, bounds: InputBounds) -> None:
    """Raise ValueError naming ``what`` when a position lies beyond ``bounds.max_position``."""
    if np.max(np.abs(position)) > bounds.max_position:
        raise ValueError(f'{what} {np.asarray(position).tolist()} is beyond '
                         f'{bounds.max_position:g} m')


def check_odometry(odometry: AgentOdometry, bounds: InputBounds) -> None:
    """Raise ValueError naming the field of ``odometry`` outside ``bounds``."""
    check_position('/odom position', odometry.position, bounds)
    if np.max(np.abs(odometry.velocity)) > bounds.max_speed:
        raise ValueError(f'/odom velocity {odometry.velocity.tolist()} is beyond '
                         f'{bounds.max_speed:g} m/s')
    if abs(odometry.yaw_rate) > bounds.max_yaw_rate:
        raise ValueError(f'/odom yaw rate {odometry.yaw_rate:g} is beyond '
                         f'{bounds.max_yaw_rate:g} rad/s')


def check_goal(goal: GoalPose, bounds: InputBounds) -> None:
    """Raise ValueError when the goal lies beyond ``bounds.max_position``."""
    check_position('/goal_pose position', goal.position, bounds)
