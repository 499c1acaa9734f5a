"""Round trips numpy -> message -> CDR -> the other library -> numpy, the numpy CDR codec of
the pedestrian messages against rclpy's serialiser, and bad input."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message

from hydro_msgs_py import cdr, convert, frames
from hydro_msgs_py.backend import RclpyBackend
from hydro_msgs_py.classes import NUM_CLASSES
from hydro_msgs_py.data import (
    AgentOdometry,
    GoalPose,
    Outcome,
    PedestrianSet,
    Plan,
    SemanticImage,
    StepSignal,
    VehicleSet,
    VelocityCommand,
)

STAMP = 12 * 1_000_000_000 + 345_678_901


def make_pedestrians(n: int = 7, seed: int = 0) -> PedestrianSet:
    rng = np.random.default_rng(seed)
    return PedestrianSet(
        stamp_ns=STAMP,
        track_id=rng.permutation(1000)[:n],
        position=rng.uniform(-20, 20, (n, 2)),
        yaw=rng.uniform(-math.pi, math.pi, n),
        box=rng.uniform(0.2, 1.9, (n, 3)),
    )


def assert_pedestrians_equal(a: PedestrianSet, b: PedestrianSet) -> None:
    assert a.stamp_ns == b.stamp_ns and a.frame_id == b.frame_id
    np.testing.assert_array_equal(a.track_id, b.track_id)
    np.testing.assert_array_equal(a.position, b.position)
    np.testing.assert_allclose(a.yaw, b.yaw, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(a.box, b.box)


@pytest.mark.parametrize('n', [0, 1, 7])
def test_pedestrians_round_trip(via_cdr, n):
    peds = make_pedestrians(n)
    poses = via_cdr(lambda b: convert.pedestrians_to_pose_array(peds, b),
                    'geometry_msgs/msg/PoseArray')
    boxes = via_cdr(lambda b: convert.pedestrians_to_markers(peds, b),
                    'visualization_msgs/msg/MarkerArray')
    for pose_array, markers in zip(poses, boxes):
        assert_pedestrians_equal(convert.pedestrians_from_msgs(pose_array, markers), peds)
        if n:
            assert_pedestrians_equal(convert.pedestrians_from_markers(markers), peds)


def test_marker_layout_is_rviz_ready():
    peds = make_pedestrians(3)
    markers = convert.pedestrians_to_markers(peds).markers
    assert markers[0].action == convert.MARKER_DELETEALL
    for m, tid, box in zip(markers[1:], peds.track_id, peds.box):
        assert (m.type, m.id, m.ns) == (convert.MARKER_CUBE, tid, 'pedestrians')
        assert (m.scale.x, m.scale.y, m.scale.z) == tuple(box)
        assert m.pose.position.z == box[2] / 2


def make_vehicles(n: int = 3, seed: int = 1) -> VehicleSet:
    p = make_pedestrians(n, seed)
    return VehicleSet(stamp_ns=p.stamp_ns, track_id=p.track_id, position=p.position, yaw=p.yaw,
                      box=p.box * np.array([3.0, 1.5, 1.0]))


@pytest.mark.parametrize('n', [0, 1, 4])
def test_vehicles_round_trip(via_cdr, n):
    """/crowd/vehicles through rclpy and rosbags messages (and their CDR) back to the set."""
    vehicles = make_vehicles(n)
    for markers in via_cdr(lambda b: convert.vehicles_to_markers(vehicles, b),
                           'visualization_msgs/msg/MarkerArray'):
        back = convert.vehicles_from_markers(markers)
        assert isinstance(back, VehicleSet)
        assert_pedestrians_equal(back, vehicles)


@pytest.mark.parametrize('n', [0, 1, 5])
def test_vehicle_cdr_is_rclpys_message(n):
    """The numpy-written /crowd/vehicles bytes are the rclpy message: CUBEs in the vehicles'
    namespace, id = track id, scale = (length, width, height)."""
    vehicles = make_vehicles(n, seed=n)
    data, msg = convert.vehicles_to_markers_cdr(vehicles), convert.vehicles_to_markers(vehicles)
    assert deserialize_message(data, MARKER_ARRAY) == deserialize_message(
        serialize_message(msg), MARKER_ARRAY)
    assert msg.markers[0].action == convert.MARKER_DELETEALL
    for m, tid, box in zip(msg.markers[1:], vehicles.track_id, vehicles.box):
        assert (m.type, m.id, m.ns) == (convert.MARKER_CUBE, tid, convert.VEHICLE_NAMESPACE)
        assert (m.scale.x, m.scale.y, m.scale.z) == tuple(box)
    assert_pedestrians_equal(convert.vehicles_from_markers(data), vehicles)


def test_bad_vehicle_marker_names_its_topic():
    msg = convert.vehicles_to_markers(make_vehicles(2))
    msg.markers[1].type = 2  # a SPHERE
    with pytest.raises(ValueError, match='/crowd/vehicles: marker id'):
        convert.vehicles_from_markers(msg)


def test_pedestrian_mismatch_between_topics_is_rejected():
    a, b = make_pedestrians(3), make_pedestrians(4)
    with pytest.raises(ValueError, match='3 poses but /crowd/boxes has 4'):
        convert.pedestrians_from_msgs(convert.pedestrians_to_pose_array(a),
                                      convert.pedestrians_to_markers(b))


POSE_ARRAY = RclpyBackend.message_class('geometry_msgs/msg/PoseArray')
MARKER_ARRAY = RclpyBackend.message_class('visualization_msgs/msg/MarkerArray')
MARKER = RclpyBackend.message_class('visualization_msgs/msg/Marker')


@pytest.mark.parametrize('n', [0, 1, 2, 3, 4, 50])
@pytest.mark.parametrize('frame_id', ['odom', 'a', 'map1', 'world_xy'])
def test_pedestrian_cdr_is_rclpys_message(n, frame_id):
    """The numpy-written bytes are the rclpy message (every phase of CDR alignment: frame
    ids of each length mod 4, odd and even counts) and decode back to the set."""
    peds = dataclasses.replace(make_pedestrians(n, seed=n), frame_id=frame_id)
    for to_msg, to_cdr, cls in [
            (convert.pedestrians_to_pose_array, convert.pedestrians_to_pose_array_cdr,
             POSE_ARRAY),
            (convert.pedestrians_to_markers, convert.pedestrians_to_markers_cdr, MARKER_ARRAY)]:
        data, wire = to_cdr(peds), serialize_message(to_msg(peds))
        assert len(data) == len(wire)  # the padding bytes may differ
        assert deserialize_message(data, cls) == deserialize_message(wire, cls)
    back = convert.pedestrians_from_msgs(convert.pedestrians_to_pose_array_cdr(peds),
                                         convert.pedestrians_to_markers_cdr(peds))
    assert_pedestrians_equal(back, peds)
    assert cdr.header_stamp(convert.pedestrians_to_pose_array_cdr(peds), 'PoseArray') == STAMP


def test_empty_pedestrian_cdr_round_trip():
    peds = make_pedestrians(0)
    markers = convert.pedestrians_to_markers_cdr(peds)
    assert cdr.header_stamp(markers, 'MarkerArray') == STAMP  # the DELETEALL's
    nothing = serialize_message(MARKER_ARRAY())
    assert cdr.header_stamp(nothing, 'MarkerArray') is None  # no marker: no stamp
    assert len(convert.pedestrians_from_markers(nothing)) == 0
    assert_pedestrians_equal(convert.pedestrians_from_markers(markers), peds)
    assert_pedestrians_equal(
        convert.pedestrians_from_msgs(convert.pedestrians_to_pose_array_cdr(peds), markers), peds)


def odd_markers(peds: PedestrianSet) -> object:
    """The set's markers as a tracker might send them: a DELETE first, names and texts of
    varying length, points on some, so no two markers share a layout."""
    msg = convert.pedestrians_to_markers(peds)
    msg.markers[0] = MARKER(header=msg.markers[0].header, ns='x', id=5, action=2)
    for i, m in enumerate(msg.markers[1:]):
        m.ns, m.text = 'p' * (i % 5), f'ped {i}' * (i % 3)
        m.points = [m.pose.position] * (i % 2)
    return msg


@pytest.mark.parametrize('n', [1, 2, 5, 9])
def test_any_marker_array_cdr_decodes_as_the_message(n):
    """Markers with different layouts (walked one by one) decode as the message does."""
    peds = make_pedestrians(n)
    msg = odd_markers(peds)
    assert_pedestrians_equal(convert.pedestrians_from_markers(serialize_message(msg)), peds)
    assert_pedestrians_equal(convert.pedestrians_from_markers(msg), peds)


def test_uniform_layout_needs_every_marker_to_match():
    """One marker with a longer text among uniform ones: still decoded right."""
    peds = make_pedestrians(9)
    msg = convert.pedestrians_to_markers(peds)
    msg.markers[7].text = 'late'
    fields = cdr.read_marker_array(serialize_message(msg))
    np.testing.assert_array_equal(fields.id[1:], peds.track_id)
    assert_pedestrians_equal(convert.pedestrians_from_markers(serialize_message(msg)), peds)


def test_bad_pedestrian_cdr_is_rejected():
    peds = make_pedestrians(4)
    markers = convert.pedestrians_to_markers(peds)
    markers.markers[2].header = convert.make_header(STAMP + 1, frames.ODOM, convert.RCLPY)
    with pytest.raises(ValueError, match='different stamps'):
        convert.pedestrians_from_markers(serialize_message(markers))
    markers = convert.pedestrians_to_markers(peds)
    markers.markers[3].header = convert.make_header(STAMP, 'map', convert.RCLPY)
    with pytest.raises(ValueError, match='different frame ids'):
        convert.pedestrians_from_markers(serialize_message(markers))
    markers = convert.pedestrians_to_markers(peds)
    markers.markers[2].pose.orientation.w = 3.0
    with pytest.raises(ValueError, match=rf'/crowd/boxes\[{peds.track_id[1]}\].orientation: '
                                         'quaternion is not unit length'):
        convert.pedestrians_from_markers(serialize_message(markers))
    markers = convert.pedestrians_to_markers_cdr(peds)
    with pytest.raises(ValueError, match='truncated'):
        convert.pedestrians_from_markers(markers[:-40])
    with pytest.raises(ValueError, match='cannot hold 4 poses'):
        convert.pedestrians_from_msgs(convert.pedestrians_to_pose_array_cdr(peds)[:-8], markers)
    for count in (6, 2**31):  # one marker more than sent (5), a corrupt count
        bad = markers[:4] + count.to_bytes(4, 'little') + markers[8:]
        with pytest.raises(ValueError, match=r'truncated|cannot hold'):
            convert.pedestrians_from_markers(bad)
    with pytest.raises(ValueError, match='not a little-endian CDR message'):
        convert.pedestrians_from_markers(b'\x00\x00\x00\x00' + markers[4:])
    with pytest.raises(ValueError, match='4 poses but /crowd/boxes has 3'):
        convert.pedestrians_from_msgs(
            convert.pedestrians_to_pose_array_cdr(peds),
            convert.pedestrians_to_markers_cdr(make_pedestrians(3)))


@pytest.mark.parametrize('shape', [(1, 1), (48, 64), (64, 64)])
def test_image_round_trip(via_cdr, shape):
    labels = np.random.default_rng(1).integers(0, NUM_CLASSES, shape, dtype=np.uint8)
    image = SemanticImage(stamp_ns=STAMP, labels=labels, frame_id=frames.CAMERA)
    for msg in via_cdr(lambda b: convert.image_to_msg(image, b), 'sensor_msgs/msg/Image'):
        back = convert.image_from_msg(msg, shape=shape)
        np.testing.assert_array_equal(back.labels, labels)
        assert back.labels.dtype == np.uint8
        assert (back.stamp_ns, back.frame_id) == (STAMP, frames.CAMERA)


def test_image_with_row_padding_is_decoded():
    image = SemanticImage(stamp_ns=0, labels=np.arange(6, dtype=np.uint8).reshape(2, 3))
    msg = convert.image_to_msg(image)
    msg.step = 4
    msg.data = bytes([0, 1, 2, 99, 3, 4, 5, 99])
    np.testing.assert_array_equal(convert.image_from_msg(msg).labels, image.labels)


def test_odometry_round_trip(via_cdr):
    odom = AgentOdometry(stamp_ns=STAMP, position=np.array([3.5, -2.25]), yaw=2.9,
                         velocity=np.array([1.2, -0.3]), yaw_rate=-0.7)
    for msg in via_cdr(lambda b: convert.odometry_to_msg(odom, b), 'nav_msgs/msg/Odometry'):
        back = convert.odometry_from_msg(msg)
        assert (msg.header.frame_id, msg.child_frame_id) == (frames.ODOM, frames.BASE_LINK)
        assert back.stamp_ns == STAMP and back.yaw_rate == odom.yaw_rate
        np.testing.assert_array_equal(back.position, odom.position)
        np.testing.assert_array_equal(back.velocity, odom.velocity)
        assert back.yaw == pytest.approx(odom.yaw, abs=1e-12)


def test_goal_round_trip(via_cdr):
    goal = GoalPose(stamp_ns=STAMP, position=np.array([40.0, 12.5]), yaw=-1.0)
    for msg in via_cdr(lambda b: convert.goal_to_msg(goal, b), 'geometry_msgs/msg/PoseStamped'):
        back = convert.goal_from_msg(msg)
        np.testing.assert_array_equal(back.position, goal.position)
        assert back.yaw == pytest.approx(goal.yaw, abs=1e-12)
        assert (back.stamp_ns, back.frame_id) == (STAMP, frames.ODOM)


@pytest.mark.parametrize('k', [1, 2, 6])
def test_plan_round_trip(via_cdr, k):
    plan = Plan(stamp_ns=STAMP, poses=np.random.default_rng(k).uniform(-30, 30, (k, 2)))
    for msg in via_cdr(lambda b: convert.plan_to_msg(plan, b), 'nav_msgs/msg/Path'):
        back = convert.plan_from_msg(msg)
        assert back.stamp_ns == STAMP and back.frame_id == frames.ODOM
        np.testing.assert_array_equal(back.poses, plan.poses)
        assert len(msg.poses) == k and msg.poses[0].header.frame_id == frames.ODOM


def test_bad_plans_are_rejected():
    """An empty path and a NaN pose name /plan; a plan in another frame decodes (its users
    decide: the policy falls back to the straight segment)."""
    empty = convert.plan_to_msg(Plan(stamp_ns=0, poses=np.zeros((1, 2))))
    empty.poses = []
    with pytest.raises(ValueError, match=r'/plan.poses: empty path'):
        convert.plan_from_msg(empty)
    nan = convert.plan_to_msg(Plan(stamp_ns=0, poses=np.zeros((2, 2))))
    nan.poses[1].pose.position.y = math.nan
    with pytest.raises(ValueError, match=r'/plan.poses\[1\].position: non-finite'):
        convert.plan_from_msg(nan)
    other = convert.plan_to_msg(Plan(stamp_ns=0, poses=np.zeros((2, 2)), frame_id='map'))
    assert convert.plan_from_msg(other).frame_id == 'map'


def test_command_round_trip_twist_and_stamped(via_cdr):
    cmd = VelocityCommand(v_forward=1.1, v_lateral=-0.25, yaw_rate=0.5)
    for msg in via_cdr(lambda b: convert.command_to_twist(cmd, b), 'geometry_msgs/msg/Twist'):
        assert convert.command_from_msg(msg) == cmd
    for msg in via_cdr(lambda b: convert.command_to_twist_stamped(cmd, STAMP, b),
                       'geometry_msgs/msg/TwistStamped'):
        assert convert.command_from_msg(msg) == cmd
        assert msg.header.frame_id == frames.BASE_LINK


def test_prediction_round_trip(via_cdr):
    v_hat = np.array([0.8, -0.1, 0.0])
    for msg in via_cdr(lambda b: convert.prediction_to_msg(v_hat, STAMP, b),
                       'geometry_msgs/msg/TwistStamped'):
        stamp, back = convert.prediction_from_msg(msg)
        assert stamp == STAMP
        np.testing.assert_array_equal(back, v_hat)


@pytest.mark.parametrize('outcome', list(Outcome))
def test_step_round_trip(via_cdr, outcome):
    signal = StepSignal(episode=3, step=2**40 + 1, stamp_ns=STAMP, reward=-0.125,
                        terminated=outcome not in (Outcome.RUNNING, Outcome.TIMEOUT),
                        truncated=outcome == Outcome.TIMEOUT, outcome=outcome)
    for msg in via_cdr(lambda b: convert.step_to_msg(signal, b),
                       'std_msgs/msg/Float64MultiArray'):
        assert convert.step_from_msg(msg) == signal


def test_clock_round_trip(via_cdr):
    for msg in via_cdr(lambda b: convert.clock_to_msg(STAMP, b), 'rosgraph_msgs/msg/Clock'):
        assert convert.clock_from_msg(msg) == STAMP


# --- bad input ----------------------------------------------------------------------------

def test_bad_pedestrian_values_name_the_field():
    good = make_pedestrians(2)
    with pytest.raises(ValueError, match=r'position: expected shape \(N, 2\)'):
        PedestrianSet(stamp_ns=0, track_id=good.track_id, position=np.zeros((2, 3)),
                      yaw=good.yaw, box=good.box)
    with pytest.raises(ValueError, match='yaw: non-finite'):
        PedestrianSet(stamp_ns=0, track_id=good.track_id, position=good.position,
                      yaw=np.array([0.0, np.nan]), box=good.box)
    with pytest.raises(ValueError, match='box: extents must be > 0'):
        PedestrianSet(stamp_ns=0, track_id=good.track_id, position=good.position,
                      yaw=good.yaw, box=np.zeros((2, 3)))
    with pytest.raises(ValueError, match='track_id: ids must be unique'):
        PedestrianSet(stamp_ns=0, track_id=np.array([4, 4]), position=good.position,
                      yaw=good.yaw, box=good.box)
    with pytest.raises(ValueError, match='stamp_ns: must be >= 0'):
        PedestrianSet(stamp_ns=-1, track_id=good.track_id, position=good.position,
                      yaw=good.yaw, box=good.box)


def test_bad_quaternion_is_rejected():
    markers = convert.pedestrians_to_markers(make_pedestrians(2))
    markers.markers[1].pose.orientation.w = 3.0
    with pytest.raises(ValueError, match='not unit length'):
        convert.pedestrians_from_markers(markers)
    markers.markers[1].pose.orientation.w = math.nan
    with pytest.raises(ValueError, match='non-finite'):
        convert.pedestrians_from_markers(markers)


def test_non_cube_marker_is_rejected():
    markers = convert.pedestrians_to_markers(make_pedestrians(2))
    markers.markers[2].type = 2
    with pytest.raises(ValueError, match='expected CUBE'):
        convert.pedestrians_from_markers(markers)


def test_bad_images_are_rejected():
    with pytest.raises(ValueError, match='unknown class id'):
        SemanticImage(stamp_ns=0, labels=np.full((2, 2), NUM_CLASSES, dtype=np.uint8))
    with pytest.raises(ValueError, match='expected dtype uint8'):
        SemanticImage(stamp_ns=0, labels=np.zeros((2, 2), dtype=np.int32))
    with pytest.raises(ValueError, match=r'expected a non-empty \(H, W\)'):
        SemanticImage(stamp_ns=0, labels=np.zeros((2, 2, 3), dtype=np.uint8))
    msg = convert.image_to_msg(SemanticImage(stamp_ns=0, labels=np.zeros((4, 4), np.uint8)))
    with pytest.raises(ValueError, match='expected 8x8'):
        convert.image_from_msg(msg, shape=(8, 8), topic='/bev/semantic')
    msg.encoding = 'rgb8'
    with pytest.raises(ValueError, match="/bev/semantic: encoding 'rgb8', expected 'mono8'"):
        convert.image_from_msg(msg, topic='/bev/semantic')
    msg.encoding = 'mono8'
    msg.data = bytes(15)
    with pytest.raises(ValueError, match='15 data bytes'):
        convert.image_from_msg(msg)
    msg.data = bytes([0] * 15 + [200])
    with pytest.raises(ValueError, match=r'unknown class id\(s\) \[200\]'):
        convert.image_from_msg(msg)


def test_nan_commands_are_rejected():
    with pytest.raises(ValueError, match='yaw_rate: non-finite'):
        VelocityCommand(0.0, 0.0, math.inf)
    twist = convert.command_to_twist(VelocityCommand(1.0, 0.0, 0.0))
    twist.linear.x = math.nan
    with pytest.raises(ValueError, match='/cmd_vel: non-finite'):
        convert.command_from_msg(twist)


def test_bad_step_encodings_are_rejected():
    signal = StepSignal(episode=0, step=5, stamp_ns=0, reward=1.0, terminated=False,
                        truncated=False, outcome=Outcome.RUNNING)
    msg = convert.step_to_msg(signal)
    msg.layout.dim[0].label = 'step,reward'
    with pytest.raises(ValueError, match='layout must be one dimension labelled'):
        convert.step_from_msg(msg)
    vec = signal.as_vector()
    for index, value, match in [(6, 9.0, 'unknown outcome code 9'),
                                (1, 2.5, 'step must be an integer'),
                                (4, 0.5, 'terminated must be 0 or 1'),
                                (3, math.nan, 'non-finite')]:
        bad = vec.copy()
        bad[index] = value
        with pytest.raises(ValueError, match=match):
            StepSignal.from_vector(bad)
    with pytest.raises(ValueError, match='expected 7 values'):
        StepSignal.from_vector(vec[:5])
    with pytest.raises(ValueError, match='cannot both be true'):
        StepSignal(episode=0, step=0, stamp_ns=0, reward=0.0, terminated=True, truncated=True,
                   outcome=Outcome.TIMEOUT)


def test_rclpy_message_classes_resolve():
    assert RclpyBackend.message_class('geometry_msgs/msg/Twist').__name__ == 'Twist'
