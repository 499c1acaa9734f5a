"""Humanoid agent kinematics: limits, body-frame commands, own orientation, posture."""

import math

import numpy as np
import pytest

from hydro_crowd_sim.core.agent import HumanoidAgent, RobotParams
from hydro_msgs_py.params import config_dir, robot_box

P = RobotParams.load()


def agent(yaw=0.0):
    a = HumanoidAgent(P)
    a.reset(1.0, 2.0, yaw)
    return a


def test_reset_stands_at_start_with_rest_box():
    a = agent(0.3)
    assert a.data.position == pytest.approx([1.0, 2.0])
    assert a.data.yaw == 0.3 and a.data.yaw_rate == 0.0
    assert a.data.box == pytest.approx(P.rest_box)
    assert tuple(P.rest_box) == robot_box()  # the policy side reads the same box


def test_commands_are_clipped_to_speed_limits():
    a = agent()
    assert a.clip_command([10, -10, 10]) == pytest.approx(
        [P.max_forward_speed, -P.max_lateral_speed, P.max_yaw_rate])
    assert a.clip_command([-10, 0, -10])[0] == -P.max_backward_speed
    with pytest.raises(ValueError, match='non-finite'):
        a.clip_command([np.nan, 0, 0])


def test_acceleration_is_limited():
    a = agent(math.pi / 2)  # facing +y
    a.step([10.0, 0.0, 0.0], 0.1)
    assert a.data.velocity == pytest.approx([0.0, P.max_forward_accel * 0.1], abs=1e-12)
    for _ in range(50):
        a.step([10.0, 0.0, 0.0], 0.1)
    assert np.hypot(*a.data.velocity) == pytest.approx(P.max_forward_speed)
    b = agent()
    b.step([0, 0, 10.0], 0.1)
    assert b.data.yaw_rate == pytest.approx(P.max_yaw_accel * 0.1)


def test_walks_sideways_while_facing_forward():
    a = agent(0.0)
    for _ in range(30):
        a.step([0.0, 0.4, 0.0], 0.1)
    assert a.data.yaw == 0.0  # orientation is its own
    assert a.data.velocity == pytest.approx([0.0, 0.4])
    assert a.body_velocity() == pytest.approx([0.0, 0.4])
    assert a.data.box[1] < P.rest_width  # sideways: shoulders narrow like a pedestrian's


def test_turning_on_the_spot_and_a_circle():
    a = agent()
    for _ in range(20):
        a.step([0, 0, 1.0], 0.1)
    assert a.data.position == pytest.approx([1.0, 2.0])
    assert a.data.yaw_rate == pytest.approx(1.0)
    c = agent()
    c.data.velocity = np.array([1.0, 0.0])
    c.data.yaw_rate = 0.5
    for _ in range(round(2 * math.pi / 0.5 / 0.01)):
        c.step([1.0, 0.0, 0.5], 0.01)
    assert c.data.position == pytest.approx([1.0, 2.0], abs=1e-2)  # back after one circle


def test_box_changes_with_gait():
    a = agent()
    bx = []
    for _ in range(100):
        a.step([1.2, 0, 0], 0.05)
        bx.append(a.data.box[0])
    assert max(bx) > P.rest_depth * (1 + 0.8 * P.stride_depth_gain)
    assert min(bx[40:]) < P.rest_depth * 1.05
    assert a.data.box[2] <= P.rest_height


def test_robot_params_reject_bad_values(tmp_path):
    text = (config_dir() / 'robot.yaml').read_text()
    bad = tmp_path / 'robot.yaml'
    bad.write_text(text.replace('max_forward_speed: 1.5', 'max_forward_speed: 0'))
    with pytest.raises(ValueError, match=r'max_forward_speed.*\[0\.1, 5\.0\]'):
        RobotParams.load(bad)
    with pytest.raises(ValueError, match='dt'):
        agent().step([0, 0, 0], 0.0)
