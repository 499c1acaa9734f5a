"""FrameSync with and without /crowd/vehicles: optional by default, required when asked."""

from __future__ import annotations

import numpy as np
import pytest

from hydro_msgs_py import convert, topics
from hydro_msgs_py.data import AgentOdometry, GoalPose, PedestrianSet, SemanticImage, VehicleSet
from hydro_nav_policy.frame_sync import (
    OPTIONAL_INPUTS,
    SENSOR_INPUTS,
    SUBSCRIPTION_ORDER,
    FrameSync,
)

STAMP = 2_000_000_000
GOAL = GoalPose(0, np.array([10.0, 0.0]))


def sensor_messages(stamp: int) -> dict[str, object]:
    """The five sensor inputs of one stamp (the pedestrian pair as CDR bytes, as the nodes
    take them raw)."""
    peds = PedestrianSet(stamp_ns=stamp, track_id=np.array([1, 4]),
                         position=np.array([[1.0, 2.0], [3.0, -1.0]]), yaw=np.array([0.0, 1.0]),
                         box=np.full((2, 3), [0.4, 0.6, 1.7]))
    image = convert.image_to_msg(SemanticImage(stamp, np.zeros((8, 8), np.uint8)))
    return {topics.PEDESTRIANS: convert.pedestrians_to_pose_array_cdr(peds),
            topics.BOXES: convert.pedestrians_to_markers_cdr(peds),
            topics.CAMERA_SEMANTIC: image, topics.BEV_SEMANTIC: image,
            topics.ODOM: convert.odometry_to_msg(AgentOdometry(stamp, np.zeros(2), 0.0,
                                                               np.zeros(2), 0.0))}


def vehicles(stamp: int) -> VehicleSet:
    return VehicleSet(stamp_ns=stamp, track_id=np.array([9]), position=np.array([[5.0, 1.0]]),
                      yaw=np.array([0.5]), box=np.array([[4.5, 1.8, 1.5]]))


def filled(sync: FrameSync, stamp: int = STAMP) -> FrameSync:
    for topic, msg in sensor_messages(stamp).items():
        assert sync.add(topic, msg) == stamp
    return sync


@pytest.mark.parametrize('raw', [False, True])
def test_vehicles_are_optional_by_default(raw):
    sync = filled(FrameSync())
    assert sync.required == SENSOR_INPUTS
    assert sync.complete() == [STAMP]
    frames = sync.frames(STAMP, GOAL)
    assert frames.vehicles is None
    v = vehicles(STAMP)
    sync.add(topics.VEHICLES, convert.vehicles_to_markers_cdr(v) if raw
             else convert.vehicles_to_markers(v))
    for got in (sync.frames(STAMP, GOAL).vehicles,):
        assert isinstance(got, VehicleSet)
        np.testing.assert_array_equal(got.position, v.position)
        np.testing.assert_array_equal(got.box, v.box)


def test_required_vehicles_complete_a_set():
    sync = filled(FrameSync(vehicles_required=True))
    assert topics.VEHICLES in sync.required
    assert sync.complete() == []  # no vehicles at the stamp yet
    sync.add(topics.VEHICLES, convert.vehicles_to_markers_cdr(vehicles(STAMP)))
    assert sync.complete() == [STAMP]
    assert len(sync.frames(STAMP, GOAL).vehicles) == 1
    sync.discard_through(STAMP)
    assert sync.complete() == [] and not sync.buffers[topics.VEHICLES]


def test_a_malformed_vehicle_message_is_rejected_naming_its_topic():
    sync = filled(FrameSync())
    msg = convert.vehicles_to_markers(vehicles(STAMP))
    msg.markers[1].type = 2  # a SPHERE
    sync.add(topics.VEHICLES, msg)
    with pytest.raises(ValueError, match='/crowd/vehicles'):
        sync.frames(STAMP, GOAL)


def test_the_subscription_order_is_every_input_vehicles_before_odometry_last():
    """A node subscribes every input once, the vehicles before odometry, which completes a
    set (an executor takes one wait's messages in subscription order)."""
    assert sorted(SUBSCRIPTION_ORDER) == sorted(SENSOR_INPUTS + OPTIONAL_INPUTS)
    assert SUBSCRIPTION_ORDER[-1] == topics.ODOM
    assert SUBSCRIPTION_ORDER.index(topics.VEHICLES) < SUBSCRIPTION_ORDER.index(topics.ODOM)
