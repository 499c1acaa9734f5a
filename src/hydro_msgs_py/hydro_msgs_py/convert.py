"""Conversions between the contract's values (``hydro_msgs_py.data``) and ROS 2 messages.

Every ``*_to_*`` function takes a ``backend`` (``RCLPY`` by default, or a ``RosbagsBackend``
for bags) and every ``*_from_*`` function reads either kind of message. Decoders validate and
raise ``ValueError`` naming the topic, field and what was expected.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hydro_msgs_py import frames
from hydro_msgs_py.backend import MessageBackend, RclpyBackend
from hydro_msgs_py.classes import CLASS_ID, PALETTE
from hydro_msgs_py.data import (
    STEP_LABEL,
    AgentOdometry,
    GoalPose,
    PedestrianSet,
    SemanticImage,
    StepSignal,
    VelocityCommand,
    check_finite,
    quaternion_to_yaw,
    yaw_to_quaternion,
)

RCLPY = RclpyBackend()

MARKER_NAMESPACE = 'pedestrians'
MARKER_CUBE = 1
MARKER_ADD = 0
MARKER_DELETEALL = 3
MONO8 = 'mono8'


# --- shared pieces -----------------------------------------------------------------------

def stamp_to_time(stamp_ns: int, backend: MessageBackend) -> Any:
    """builtin_interfaces/Time of an integer nanosecond stamp."""
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return backend.make('builtin_interfaces/msg/Time', sec=sec, nanosec=nanosec)


def time_to_stamp(time_msg: Any) -> int:
    """Integer nanoseconds of a builtin_interfaces/Time."""
    return int(time_msg.sec) * 1_000_000_000 + int(time_msg.nanosec)


def make_header(stamp_ns: int, frame_id: str, backend: MessageBackend) -> Any:
    """std_msgs/Header."""
    return backend.make(
        'std_msgs/msg/Header', stamp=stamp_to_time(stamp_ns, backend), frame_id=frame_id
    )


def make_pose(x: float, y: float, z: float, yaw: float, backend: MessageBackend) -> Any:
    """geometry_msgs/Pose at (x, y, z) rotated by ``yaw`` about z."""
    qx, qy, qz, qw = (float(v) for v in yaw_to_quaternion(yaw))
    return backend.make(
        'geometry_msgs/msg/Pose',
        position=backend.make('geometry_msgs/msg/Point', x=float(x), y=float(y), z=float(z)),
        orientation=backend.make('geometry_msgs/msg/Quaternion', x=qx, y=qy, z=qz, w=qw),
    )


def pose_xy_yaw(pose: Any, what: str) -> tuple[float, float, float]:
    """(x, y, yaw) of a geometry_msgs/Pose, validated."""
    xy = np.array([pose.position.x, pose.position.y], dtype=np.float64)
    check_finite(f'{what}.position', xy)
    o = pose.orientation
    yaw = quaternion_to_yaw(np.array([o.x, o.y, o.z, o.w]), f'{what}.orientation')
    return float(xy[0]), float(xy[1]), float(yaw)


def make_vector3(v: np.ndarray, backend: MessageBackend) -> Any:
    """geometry_msgs/Vector3 of a (3,) array."""
    x, y, z = (float(c) for c in v)
    return backend.make('geometry_msgs/msg/Vector3', x=x, y=y, z=z)


def vector3_array(v: Any) -> np.ndarray:
    """(3,) array of a geometry_msgs/Vector3."""
    return np.array([v.x, v.y, v.z], dtype=np.float64)


# --- /crowd/pedestrians and /crowd/boxes -------------------------------------------------

def pedestrians_to_pose_array(peds: PedestrianSet, backend: MessageBackend = RCLPY) -> Any:
    """geometry_msgs/PoseArray: one pose a pedestrian, body orientation in the pose."""
    return backend.make(
        'geometry_msgs/msg/PoseArray',
        header=make_header(peds.stamp_ns, peds.frame_id, backend),
        poses=[make_pose(x, y, 0.0, yaw, backend)
               for (x, y), yaw in zip(peds.position.tolist(), peds.yaw.tolist())],
    )


def pedestrians_to_markers(peds: PedestrianSet, backend: MessageBackend = RCLPY) -> Any:
    """visualization_msgs/MarkerArray: a DELETEALL, then one CUBE a pedestrian.

    Marker id = track id, scale = (b_x, b_y, b_z), pose at the box centre (z = b_z / 2).
    """
    header = make_header(peds.stamp_ns, peds.frame_id, backend)
    r, g, b = (float(c) / 255.0 for c in PALETTE[CLASS_ID['pedestrian']])
    color = backend.make('std_msgs/msg/ColorRGBA', r=r, g=g, b=b, a=0.8)
    markers = [backend.make('visualization_msgs/msg/Marker', header=header,
                            ns=MARKER_NAMESPACE, id=0, action=MARKER_DELETEALL)]
    for tid, (x, y), yaw, box in zip(peds.track_id.tolist(), peds.position.tolist(),
                                     peds.yaw.tolist(), peds.box):
        markers.append(backend.make(
            'visualization_msgs/msg/Marker', header=header, ns=MARKER_NAMESPACE, id=int(tid),
            type=MARKER_CUBE, action=MARKER_ADD, pose=make_pose(x, y, box[2] / 2, yaw, backend),
            scale=make_vector3(box, backend), color=color,
        ))
    return backend.make('visualization_msgs/msg/MarkerArray', markers=markers)


def pedestrians_from_markers(markers: Any) -> PedestrianSet:
    """Decode a MarkerArray of pedestrian CUBEs (DELETE/DELETEALL entries are skipped)."""
    cubes = [m for m in markers.markers if m.action == MARKER_ADD]
    for m in cubes:
        if m.type != MARKER_CUBE:
            raise ValueError(f'/crowd/boxes: marker id {m.id} has type {m.type}, expected CUBE (1)')
    stamps = {time_to_stamp(m.header.stamp) for m in cubes}
    if len(stamps) > 1:
        raise ValueError(f'/crowd/boxes: markers carry different stamps {sorted(stamps)}')
    frame_ids = {m.header.frame_id for m in cubes}
    if len(frame_ids) > 1:
        raise ValueError(f'/crowd/boxes: markers carry different frame ids {sorted(frame_ids)}')
    poses = [pose_xy_yaw(m.pose, f'/crowd/boxes[{m.id}].pose') for m in cubes]
    stamp = stamps.pop() if stamps else (
        time_to_stamp(markers.markers[0].header.stamp) if markers.markers else 0)
    frame_id = frame_ids.pop() if frame_ids else (
        markers.markers[0].header.frame_id if markers.markers else frames.ODOM)
    return PedestrianSet(
        stamp_ns=stamp,
        track_id=np.array([m.id for m in cubes], dtype=np.int64),
        position=np.array([p[:2] for p in poses], dtype=np.float64).reshape(-1, 2),
        yaw=np.array([p[2] for p in poses], dtype=np.float64),
        box=np.array([vector3_array(m.scale) for m in cubes], dtype=np.float64).reshape(-1, 3),
        frame_id=frame_id,
    )


def pedestrians_from_msgs(pose_array: Any, markers: Any) -> PedestrianSet:
    """Decode the PoseArray + MarkerArray pair; they must describe the same pedestrians."""
    from_boxes = pedestrians_from_markers(markers)
    poses = [pose_xy_yaw(p, f'/crowd/pedestrians.poses[{i}]')
             for i, p in enumerate(pose_array.poses)]
    if len(poses) != len(from_boxes):
        raise ValueError(f'/crowd/pedestrians has {len(poses)} poses but /crowd/boxes has '
                         f'{len(from_boxes)} boxes')
    stamp = time_to_stamp(pose_array.header.stamp)
    if len(from_boxes) and stamp != from_boxes.stamp_ns:
        raise ValueError(f'/crowd/pedestrians stamp {stamp} != /crowd/boxes stamp '
                         f'{from_boxes.stamp_ns}')
    return PedestrianSet(
        stamp_ns=stamp, track_id=from_boxes.track_id,
        position=np.array([p[:2] for p in poses], dtype=np.float64).reshape(-1, 2),
        yaw=np.array([p[2] for p in poses], dtype=np.float64),
        box=from_boxes.box, frame_id=pose_array.header.frame_id,
    )


# --- /camera/semantic and /bev/semantic --------------------------------------------------

def image_to_msg(image: SemanticImage, backend: MessageBackend = RCLPY) -> Any:
    """sensor_msgs/Image, encoding mono8, one byte a pixel holding the class id."""
    h, w = image.labels.shape
    return backend.make(
        'sensor_msgs/msg/Image', header=make_header(image.stamp_ns, image.frame_id, backend),
        height=h, width=w, encoding=MONO8, is_bigendian=0, step=w,
        data=backend.uint8_array(image.labels),
    )


def image_from_msg(msg: Any, shape: tuple[int, int] | None = None,
                   topic: str = 'image') -> SemanticImage:
    """Decode a mono8 class-id Image; ``shape`` (H, W), if given, is enforced."""
    if msg.encoding != MONO8:
        raise ValueError(f'{topic}: encoding {msg.encoding!r}, expected {MONO8!r} class ids')
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    if shape is not None and (h, w) != tuple(shape):
        raise ValueError(f'{topic}: image is {h}x{w} (HxW), expected {shape[0]}x{shape[1]}')
    data = np.frombuffer(memoryview(msg.data).cast('B'), dtype=np.uint8)
    if step < w or data.size != h * step:
        raise ValueError(f'{topic}: {data.size} data bytes do not match height {h} x step {step}'
                         f' (width {w})')
    labels = data.reshape(h, step)[:, :w].copy()
    return SemanticImage(stamp_ns=time_to_stamp(msg.header.stamp), labels=labels,
                         frame_id=msg.header.frame_id)


# --- /odom ----------------------------------------------------------------------------------

def odometry_to_msg(odom: AgentOdometry, backend: MessageBackend = RCLPY) -> Any:
    """nav_msgs/Odometry: pose in ``odom``, twist in ``base_link`` (REP-105)."""
    zeros36 = backend.float64_array(np.zeros(36))
    twist = backend.make(
        'geometry_msgs/msg/Twist',
        linear=make_vector3([odom.velocity[0], odom.velocity[1], 0.0], backend),
        angular=make_vector3([0.0, 0.0, odom.yaw_rate], backend),
    )
    return backend.make(
        'nav_msgs/msg/Odometry', header=make_header(odom.stamp_ns, frames.ODOM, backend),
        child_frame_id=frames.BASE_LINK,
        pose=backend.make('geometry_msgs/msg/PoseWithCovariance',
                          pose=make_pose(odom.position[0], odom.position[1], 0.0, odom.yaw,
                                         backend),
                          covariance=zeros36),
        twist=backend.make('geometry_msgs/msg/TwistWithCovariance', twist=twist,
                           covariance=backend.float64_array(np.zeros(36))),
    )


def odometry_from_msg(msg: Any) -> AgentOdometry:
    """Decode nav_msgs/Odometry (planar: z, roll, pitch ignored)."""
    x, y, yaw = pose_xy_yaw(msg.pose.pose, '/odom.pose')
    lin = vector3_array(msg.twist.twist.linear)
    ang = vector3_array(msg.twist.twist.angular)
    check_finite('/odom.twist', np.concatenate([lin, ang]))
    return AgentOdometry(stamp_ns=time_to_stamp(msg.header.stamp), position=np.array([x, y]),
                         yaw=yaw, velocity=lin[:2], yaw_rate=float(ang[2]))


# --- /goal_pose -----------------------------------------------------------------------------

def goal_to_msg(goal: GoalPose, backend: MessageBackend = RCLPY) -> Any:
    """geometry_msgs/PoseStamped."""
    return backend.make(
        'geometry_msgs/msg/PoseStamped', header=make_header(goal.stamp_ns, goal.frame_id, backend),
        pose=make_pose(goal.position[0], goal.position[1], 0.0, goal.yaw, backend),
    )


def goal_from_msg(msg: Any) -> GoalPose:
    """Decode geometry_msgs/PoseStamped."""
    x, y, yaw = pose_xy_yaw(msg.pose, '/goal_pose.pose')
    return GoalPose(stamp_ns=time_to_stamp(msg.header.stamp), position=np.array([x, y]),
                    yaw=yaw, frame_id=msg.header.frame_id)


# --- /cmd_vel and /hydro/prediction -------------------------------------------------------

def command_to_twist(cmd: VelocityCommand, backend: MessageBackend = RCLPY) -> Any:
    """geometry_msgs/Twist in the body frame: linear.x forward, linear.y left, angular.z."""
    return backend.make(
        'geometry_msgs/msg/Twist',
        linear=make_vector3([cmd.v_forward, cmd.v_lateral, 0.0], backend),
        angular=make_vector3([0.0, 0.0, cmd.yaw_rate], backend),
    )


def command_to_twist_stamped(cmd: VelocityCommand, stamp_ns: int,
                             backend: MessageBackend = RCLPY) -> Any:
    """geometry_msgs/TwistStamped in ``base_link``."""
    return backend.make('geometry_msgs/msg/TwistStamped',
                        header=make_header(stamp_ns, frames.BASE_LINK, backend),
                        twist=command_to_twist(cmd, backend))


def command_from_msg(msg: Any) -> VelocityCommand:
    """Decode a Twist or TwistStamped command; NaN/inf raise ValueError."""
    twist = msg.twist if hasattr(msg, 'twist') else msg
    lin, ang = vector3_array(twist.linear), vector3_array(twist.angular)
    check_finite('/cmd_vel', np.concatenate([lin, ang]))
    return VelocityCommand(v_forward=float(lin[0]), v_lateral=float(lin[1]),
                           yaw_rate=float(ang[2]))


def prediction_to_msg(v_hat: np.ndarray, stamp_ns: int, backend: MessageBackend = RCLPY) -> Any:
    """geometry_msgs/TwistStamped carrying the hydrodynamic velocity v^(t+dt) (Eq. 10)."""
    v = np.asarray(v_hat, dtype=np.float64)
    if v.shape != (3,):
        raise ValueError(f'v_hat: expected shape (3,), got {v.shape}')
    check_finite('v_hat', v)
    twist = backend.make('geometry_msgs/msg/Twist', linear=make_vector3(v, backend),
                         angular=make_vector3(np.zeros(3), backend))
    return backend.make('geometry_msgs/msg/TwistStamped',
                        header=make_header(stamp_ns, frames.BASE_LINK, backend), twist=twist)


def prediction_from_msg(msg: Any) -> tuple[int, np.ndarray]:
    """(stamp_ns, v_hat (3,)) of a /hydro/prediction message."""
    v = vector3_array(msg.twist.linear)
    check_finite('/hydro/prediction', v)
    return time_to_stamp(msg.header.stamp), v


# --- /sim/step ----------------------------------------------------------------------------

def step_to_msg(signal: StepSignal, backend: MessageBackend = RCLPY) -> Any:
    """std_msgs/Float64MultiArray with the documented layout (see ``data.STEP_FIELDS``)."""
    n = len(signal.as_vector())
    dim = backend.make('std_msgs/msg/MultiArrayDimension', label=STEP_LABEL, size=n, stride=n)
    layout = backend.make('std_msgs/msg/MultiArrayLayout', dim=[dim], data_offset=0)
    return backend.make('std_msgs/msg/Float64MultiArray', layout=layout,
                        data=backend.float64_array(signal.as_vector()))


def step_from_msg(msg: Any) -> StepSignal:
    """Decode /sim/step; a wrong layout label or bad value raises ValueError."""
    dims = list(msg.layout.dim)
    if len(dims) != 1 or dims[0].label != STEP_LABEL:
        got = [d.label for d in dims]
        raise ValueError(f'/sim/step: layout must be one dimension labelled {STEP_LABEL!r}, '
                         f'got {got}')
    return StepSignal.from_vector(np.asarray(msg.data, dtype=np.float64))


# --- /clock -------------------------------------------------------------------------------

def clock_to_msg(stamp_ns: int, backend: MessageBackend = RCLPY) -> Any:
    """rosgraph_msgs/Clock."""
    return backend.make('rosgraph_msgs/msg/Clock', clock=stamp_to_time(stamp_ns, backend))


def clock_from_msg(msg: Any) -> int:
    """Integer nanoseconds of a rosgraph_msgs/Clock."""
    return time_to_stamp(msg.clock)
