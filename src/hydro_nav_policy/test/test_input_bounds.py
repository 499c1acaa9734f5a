"""Physical bounds on the policy's odometry and goal."""

from __future__ import annotations

import numpy as np
import pytest

from hydro_msgs_py.data import AgentOdometry, GoalPose
from hydro_nav_policy.input_bounds import InputBounds, check_goal, check_odometry

BOUNDS = InputBounds(max_position=100.0, max_speed=2.0, max_yaw_rate=3.0)


def odometry(position=(0.0, 0.0), velocity=(0.0, 0.0), yaw_rate=0.0) -> AgentOdometry:
    return AgentOdometry(1, np.array(position), 0.0, np.array(velocity), yaw_rate)


def test_values_within_the_bounds_pass():
    check_odometry(odometry((100.0, -100.0), (2.0, -2.0), -3.0), BOUNDS)
    check_goal(GoalPose(1, np.array([-100.0, 50.0])), BOUNDS)


@pytest.mark.parametrize('odom, message', [
    (odometry(velocity=(1e300, 0.0)), 'velocity'), (odometry(position=(0.0, -101.0)), 'position'),
    (odometry(yaw_rate=3.5), 'yaw rate')])
def test_finite_but_impossible_odometry_is_rejected_naming_the_field(odom, message):
    with pytest.raises(ValueError, match=f'/odom {message}'):
        check_odometry(odom, BOUNDS)


def test_a_goal_beyond_the_bounds_is_rejected_and_bad_bounds_fail():
    with pytest.raises(ValueError, match='/goal_pose position'):
        check_goal(GoalPose(1, np.array([1e300, 0.0])), BOUNDS)
    with pytest.raises(ValueError, match='max_speed must be finite and > 0'):
        InputBounds(max_speed=float('inf'))
