"""Conversions between the contract's values (``hydro_msgs_py.data``) and ROS 2 messages.

Every ``*_to_*`` function takes a ``backend`` (``RCLPY`` by default, or a ``RosbagsBackend``
for bags) and every ``*_from_*`` function reads either kind of message. Decoders validate and
raise ``ValueError`` naming the topic, field and what was expected.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hydro_msgs_py import cdr, frames
from hydro_msgs_py.backend import MessageBackend, RclpyBackend
from hydro_msgs_py.classes import CLASS_ID, PALETTE
from hydro_msgs_py.data import (
    STEP_LABEL,
    AgentOdometry,
    GoalPose,
    PedestrianSet,
    Plan,
    SemanticImage,
    StepSignal,
    VehicleSet,
    VelocityCommand,
    check_finite,
    quaternion_to_yaw,
    yaw_to_quaternion,
)

RCLPY = RclpyBackend()

MARKER_NAMESPACE = 'pedestrians'
VEHICLE_NAMESPACE = 'vehicles'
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


def pose_rows(position: np.ndarray, z: np.ndarray | float, yaw: np.ndarray) -> np.ndarray:
    """(N, 7) poses (position x, y, z, quaternion x, y, z, w) of (N, 2) positions, heights and
    (N,) yaws: the layout of ``geometry_msgs/Pose`` on the wire."""
    position = np.asarray(position, dtype=np.float64).reshape(-1, 2)
    rows = np.empty((len(position), cdr.POSE_FIELDS))
    rows[:, :2] = position
    rows[:, 2] = z
    rows[:, 3:] = yaw_to_quaternion(np.asarray(yaw, dtype=np.float64).reshape(-1))
    return rows


def pose_msg(row: list[float], backend: MessageBackend) -> Any:
    """geometry_msgs/Pose of a ``pose_rows`` row (floats)."""
    x, y, z, qx, qy, qz, qw = row
    return backend.make(
        'geometry_msgs/msg/Pose',
        position=backend.make('geometry_msgs/msg/Point', x=x, y=y, z=z),
        orientation=backend.make('geometry_msgs/msg/Quaternion', x=qx, y=qy, z=qz, w=qw),
    )


def make_pose(x: float, y: float, z: float, yaw: float, backend: MessageBackend) -> Any:
    """geometry_msgs/Pose at (x, y, z) with heading ``yaw`` about z."""
    return pose_msg(pose_rows(np.array([[x, y]]), z, np.array([yaw])).tolist()[0], backend)


def pose_row(pose: Any) -> tuple[float, ...]:
    """The ``pose_rows`` row of a geometry_msgs/Pose message."""
    p, o = pose.position, pose.orientation
    return p.x, p.y, p.z, o.x, o.y, o.z, o.w


def rows_xy_yaw(rows: np.ndarray, what: str, labels: np.ndarray | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
    """((N, 2) positions, (N,) yaws) of (N, 7) ``pose_rows``, validated; an error names
    ``what``, with ``[label]`` of the offending row when ``labels`` are given."""
    rows = np.asarray(rows, dtype=np.float64).reshape(-1, cdr.POSE_FIELDS)
    q = rows[:, 3:]
    bad = ~np.isfinite(rows[:, :2]).all(axis=1) | ~np.isfinite(q).all(axis=1) \
        | (np.abs(np.linalg.norm(q, axis=1) - 1.0) > 1e-6)
    if bad.any():  # the checks of one pose, for the message naming it
        i = int(np.argmax(bad))
        name = what if labels is None else f'{what}[{labels[i]}]'
        check_finite(f'{name}.position', rows[i, :2])
        quaternion_to_yaw(q[i], f'{name}.orientation')
    return rows[:, :2].copy(), quaternion_to_yaw(q, f'{what}.orientation')


def pose_xy_yaw(pose: Any, what: str) -> tuple[float, float, float]:
    """(x, y, yaw) of a geometry_msgs/Pose, validated."""
    xy, yaw = rows_xy_yaw(np.array([pose_row(pose)]), what)
    return float(xy[0, 0]), float(xy[0, 1]), float(yaw[0])


def make_vector3(v: np.ndarray, backend: MessageBackend) -> Any:
    """geometry_msgs/Vector3 of a (3,) array."""
    x, y, z = (float(c) for c in v)
    return backend.make('geometry_msgs/msg/Vector3', x=x, y=y, z=z)


def vector3_array(v: Any) -> np.ndarray:
    """(3,) array of a geometry_msgs/Vector3."""
    return np.array([v.x, v.y, v.z], dtype=np.float64)


# --- /crowd/pedestrians, /crowd/boxes and /crowd/vehicles --------------------------------
# Two forms each: message objects (any backend: bags, tests) and the CDR bytes the live nodes
# publish and take (``hydro_msgs_py.cdr``: no Python object a pedestrian). The decoders take
# either form and share one validation on arrays. /crowd/vehicles is /crowd/boxes' form with
# the vehicles' namespace and colour: one code path for both.


def _marker_style(namespace: str, semantic_class: str) -> tuple[dict, dict, dict]:
    """(colour, DELETEALL, CUBE) fields of a box MarkerArray: the DELETEALL that clears old
    boxes, then one CUBE a box in ``namespace``, coloured as ``semantic_class``."""
    color = dict(zip(('color.r', 'color.g', 'color.b'),
                     (float(c) / 255.0 for c in PALETTE[CLASS_ID[semantic_class]])),
                 **{'color.a': 0.8})
    return (color, {'ns': namespace, 'action': MARKER_DELETEALL},
            {'ns': namespace, 'type': MARKER_CUBE, 'action': MARKER_ADD, **color})


_PEDESTRIAN_STYLE = _marker_style(MARKER_NAMESPACE, 'pedestrian')
_VEHICLE_STYLE = _marker_style(VEHICLE_NAMESPACE, 'vehicle')


def _marker_rows(peds: PedestrianSet) -> np.ndarray:
    """(N, 7) poses of the boxes: at the box centre (z = b_z / 2)."""
    return pose_rows(peds.position, peds.box[:, 2] / 2, peds.yaw)


def pedestrians_to_pose_array(peds: PedestrianSet, backend: MessageBackend = RCLPY) -> Any:
    """geometry_msgs/PoseArray: one pose a pedestrian, body orientation in the pose."""
    rows = pose_rows(peds.position, 0.0, peds.yaw).tolist()
    return backend.make(
        'geometry_msgs/msg/PoseArray',
        header=make_header(peds.stamp_ns, peds.frame_id, backend),
        poses=[pose_msg(row, backend) for row in rows],
    )


def _box_markers(boxes: PedestrianSet, style: tuple[dict, dict, dict],
                 backend: MessageBackend) -> Any:
    """A MarkerArray of ``boxes`` in ``style`` (``_marker_style``)."""
    colour, delete_all, cube = style
    header = make_header(boxes.stamp_ns, boxes.frame_id, backend)
    color = backend.make('std_msgs/msg/ColorRGBA', **{k[6:]: v for k, v in colour.items()})
    markers = [backend.make('visualization_msgs/msg/Marker', header=header, **delete_all)]
    fields = {k: v for k, v in cube.items() if not k.startswith('color.')}
    markers += [backend.make('visualization_msgs/msg/Marker', header=header, id=tid,
                             pose=pose_msg(row, backend), scale=make_vector3(box, backend),
                             color=color, **fields)
                for tid, row, box in zip(boxes.track_id.tolist(), _marker_rows(boxes).tolist(),
                                         boxes.box.tolist())]
    return backend.make('visualization_msgs/msg/MarkerArray', markers=markers)


def _box_markers_cdr(boxes: PedestrianSet, style: tuple[dict, dict, dict]) -> bytes:
    """``_box_markers`` serialised (what a publisher takes as ``bytes``)."""
    _, delete_all, cube = style
    return cdr.marker_array(divmod(boxes.stamp_ns, 1_000_000_000), boxes.frame_id, delete_all,
                            cube, boxes.track_id, _marker_rows(boxes), boxes.box)


def pedestrians_to_markers(peds: PedestrianSet, backend: MessageBackend = RCLPY) -> Any:
    """visualization_msgs/MarkerArray: a DELETEALL, then one CUBE a pedestrian.

    Marker id = track id, scale = (b_x, b_y, b_z), pose at the box centre (z = b_z / 2).
    """
    return _box_markers(peds, _PEDESTRIAN_STYLE, backend)


def pedestrians_to_pose_array_cdr(peds: PedestrianSet) -> bytes:
    """``pedestrians_to_pose_array`` serialised (what a publisher takes as ``bytes``)."""
    return cdr.pose_array(divmod(peds.stamp_ns, 1_000_000_000), peds.frame_id,
                          pose_rows(peds.position, 0.0, peds.yaw))


def pedestrians_to_markers_cdr(peds: PedestrianSet) -> bytes:
    """``pedestrians_to_markers`` serialised (what a publisher takes as ``bytes``)."""
    return _box_markers_cdr(peds, _PEDESTRIAN_STYLE)


def vehicles_to_markers(vehicles: VehicleSet, backend: MessageBackend = RCLPY) -> Any:
    """``/crowd/vehicles``: a DELETEALL, then one CUBE a vehicle, as ``/crowd/boxes``.

    Marker id = track id, pose = centre + heading (z = height / 2), scale = (length, width,
    height).
    """
    return _box_markers(vehicles, _VEHICLE_STYLE, backend)


def vehicles_to_markers_cdr(vehicles: VehicleSet) -> bytes:
    """``vehicles_to_markers`` serialised (what a publisher takes as ``bytes``)."""
    return _box_markers_cdr(vehicles, _VEHICLE_STYLE)


def _marker_fields(markers: Any) -> cdr.MarkerFields:
    """The per-marker arrays of a MarkerArray message or its CDR bytes."""
    if isinstance(markers, bytes):
        return cdr.read_marker_array(markers)
    ms = markers.markers
    frame_ids = sorted({m.header.frame_id for m in ms})
    code = {f: i for i, f in enumerate(frame_ids)}
    ints = np.array([(m.id, m.type, m.action, time_to_stamp(m.header.stamp),
                      code[m.header.frame_id]) for m in ms], dtype=np.int64).reshape(-1, 5)
    return cdr.MarkerFields(
        id=ints[:, 0], type=ints[:, 1], action=ints[:, 2], stamp_ns=ints[:, 3],
        frame_code=ints[:, 4], frame_ids=frame_ids,
        pose=np.array([pose_row(m.pose) for m in ms], dtype=np.float64).reshape(-1, 7),
        scale=np.array([(m.scale.x, m.scale.y, m.scale.z) for m in ms],
                       dtype=np.float64).reshape(-1, 3))


def _boxes(markers: Any, topic: str = '/crowd/boxes'
           ) -> tuple[int, str, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(stamp, frame_id, track ids, positions, yaws, boxes) of the CUBEs of a MarkerArray,
    validated; errors name ``topic``."""
    f = _marker_fields(markers)
    cube = f.action == MARKER_ADD
    wrong = np.flatnonzero(cube & (f.type != MARKER_CUBE))
    if wrong.size:
        i = wrong[0]
        raise ValueError(f'{topic}: marker id {f.id[i]} has type {f.type[i]}, expected '
                         'CUBE (1)')
    stamps = np.unique(f.stamp_ns[cube]).tolist()
    if len(stamps) > 1:
        raise ValueError(f'{topic}: markers carry different stamps {stamps}')
    frame_ids = sorted(f.frame_ids[c] for c in np.unique(f.frame_code[cube]).tolist())
    if len(frame_ids) > 1:
        raise ValueError(f'{topic}: markers carry different frame ids {frame_ids}')
    ids = f.id[cube]
    position, yaw = rows_xy_yaw(f.pose[cube], topic, ids)
    anything = len(f.id) > 0
    stamp = stamps[0] if stamps else (int(f.stamp_ns[0]) if anything else 0)
    frame_id = frame_ids[0] if frame_ids else (
        f.frame_ids[f.frame_code[0]] if anything else frames.ODOM)
    return stamp, frame_id, ids, position, yaw, f.scale[cube]


def pedestrians_from_markers(markers: Any) -> PedestrianSet:
    """Decode a MarkerArray (message or CDR bytes) of pedestrian CUBEs (DELETE/DELETEALL
    entries are skipped)."""
    stamp, frame_id, ids, position, yaw, box = _boxes(markers)
    return PedestrianSet(stamp_ns=stamp, track_id=ids, position=position, yaw=yaw, box=box,
                         frame_id=frame_id)


def vehicles_from_markers(markers: Any) -> VehicleSet:
    """Decode ``/crowd/vehicles`` (a MarkerArray message or its CDR bytes) as
    ``pedestrians_from_markers`` decodes ``/crowd/boxes``."""
    stamp, frame_id, ids, position, yaw, box = _boxes(markers, '/crowd/vehicles')
    return VehicleSet(stamp_ns=stamp, track_id=ids, position=position, yaw=yaw, box=box,
                      frame_id=frame_id)


def _pose_array_fields(pose_array: Any) -> tuple[int, str, np.ndarray]:
    """(stamp ns, frame_id, (N, 7) poses) of a PoseArray message or its CDR bytes."""
    if isinstance(pose_array, bytes):
        return cdr.read_pose_array(pose_array)
    rows = np.array([pose_row(p) for p in pose_array.poses], dtype=np.float64)
    return (time_to_stamp(pose_array.header.stamp), pose_array.header.frame_id,
            rows.reshape(-1, cdr.POSE_FIELDS))


def pedestrians_from_msgs(pose_array: Any, markers: Any) -> PedestrianSet:
    """Decode the PoseArray + MarkerArray pair (messages or CDR bytes); they must describe
    the same pedestrians."""
    box_stamp, _, ids, _, _, box = _boxes(markers)
    stamp, frame_id, rows = _pose_array_fields(pose_array)
    if len(rows) != len(ids):
        raise ValueError(f'/crowd/pedestrians has {len(rows)} poses but /crowd/boxes has '
                         f'{len(ids)} boxes')
    if len(ids) and stamp != box_stamp:
        raise ValueError(f'/crowd/pedestrians stamp {stamp} != /crowd/boxes stamp {box_stamp}')
    position, yaw = rows_xy_yaw(rows, '/crowd/pedestrians.poses', np.arange(len(rows)))
    return PedestrianSet(stamp_ns=stamp, track_id=ids, position=position, yaw=yaw, box=box,
                         frame_id=frame_id)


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


# --- /plan -----------------------------------------------------------------------------------

def plan_to_msg(plan: Plan, backend: MessageBackend = RCLPY) -> Any:
    """nav_msgs/Path: one PoseStamped a vertex of the route, each heading along the next
    segment (the last one keeps the previous heading)."""
    header = make_header(plan.stamp_ns, plan.frame_id, backend)
    step = np.diff(plan.poses, axis=0)
    yaw = np.arctan2(step[:, 1], step[:, 0]) if len(step) else np.zeros(0)
    yaw = np.concatenate([yaw, yaw[-1:] if len(yaw) else [0.0]])
    rows = pose_rows(plan.poses, 0.0, yaw).tolist()
    return backend.make('nav_msgs/msg/Path', header=header, poses=[
        backend.make('geometry_msgs/msg/PoseStamped', header=header, pose=pose_msg(row, backend))
        for row in rows])


def plan_from_msg(msg: Any) -> Plan:
    """Decode nav_msgs/Path (planar: z and orientation ignored); an empty path or a
    non-finite pose raises ``ValueError`` naming /plan."""
    rows = np.array([pose_row(p.pose) for p in msg.poses], dtype=np.float64)
    if not len(rows):
        raise ValueError('/plan.poses: empty path (a plan needs at least one pose)')
    bad = ~np.isfinite(rows[:, :2]).all(axis=1)
    if bad.any():
        raise ValueError(f'/plan.poses[{int(np.argmax(bad))}].position: non-finite value (NaN '
                         'or inf)')
    return Plan(stamp_ns=time_to_stamp(msg.header.stamp), poses=rows[:, :2],
                frame_id=msg.header.frame_id)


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
