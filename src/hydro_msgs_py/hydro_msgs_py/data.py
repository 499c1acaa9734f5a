"""Plain-Python values carried by the contract's topics (no ROS import).

Each dataclass is what one topic means, independent of its wire type; ``convert`` maps them
to and from standard ROS 2 messages (rclpy or rosbags). Constructors validate: a wrong shape
or a non-finite value raises ``ValueError`` naming the field.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from hydro_msgs_py import frames
from hydro_msgs_py.classes import validate_labels


def check_finite(name: str, value: float | np.ndarray) -> None:
    """Raise ValueError if ``value`` holds NaN or inf, naming it."""
    if not np.isfinite(value).all():
        raise ValueError(f'{name}: non-finite value (NaN or inf) in {value!r}')


def as_float_array(name: str, value: object, shape: tuple[int | None, ...]) -> np.ndarray:
    """Return ``value`` as a finite float64 array of ``shape`` (None = any length)."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
        want = '(' + ', '.join('N' if s is None else str(s) for s in shape) + ')'
        raise ValueError(f'{name}: expected shape {want}, got {arr.shape}')
    check_finite(name, arr)
    return arr


def check_stamp(stamp_ns: int) -> int:
    """Return a validated non-negative integer time stamp in nanoseconds."""
    if isinstance(stamp_ns, bool) or not isinstance(stamp_ns, int | np.integer):
        raise ValueError(f'stamp_ns: expected an integer number of nanoseconds, got {stamp_ns!r}')
    if stamp_ns < 0:
        raise ValueError(f'stamp_ns: must be >= 0, got {stamp_ns}')
    return int(stamp_ns)


@dataclass(frozen=True)
class PedestrianSet:
    """Perceived pedestrians at one instant (``/crowd/pedestrians`` + ``/crowd/boxes``).

    ``yaw`` is the body orientation (not the velocity heading); ``box`` is
    (b_x depth, b_y width, b_z height); ``position`` is the ground point under the body centre.
    """

    stamp_ns: int
    track_id: np.ndarray  # (N,) int64, unique per pedestrian
    position: np.ndarray  # (N, 2) m
    yaw: np.ndarray  # (N,) rad
    box: np.ndarray  # (N, 3) m
    frame_id: str = frames.ODOM

    def __post_init__(self) -> None:
        check_stamp(self.stamp_ns)
        pos = as_float_array('position', self.position, (None, 2))
        n = pos.shape[0]
        ids = np.asarray(self.track_id)
        if ids.shape != (n,) or (n and not np.issubdtype(ids.dtype, np.integer)):
            raise ValueError(f'track_id: expected ({n},) integers, got {ids.shape} {ids.dtype}')
        if n and (ids.min() < 0 or ids.max() > np.iinfo(np.int32).max):
            raise ValueError('track_id: must fit a Marker id (0 .. 2**31-1)')
        if n > 1 and not np.all(np.diff(np.sort(ids))):  # a sort: several times np.unique's speed
            raise ValueError('track_id: ids must be unique')
        box = as_float_array('box', self.box, (n, 3))
        if n and box.min() <= 0.0:
            raise ValueError('box: extents must be > 0')
        object.__setattr__(self, 'position', pos)
        object.__setattr__(self, 'track_id', ids.astype(np.int64))
        object.__setattr__(self, 'yaw', as_float_array('yaw', self.yaw, (n,)))
        object.__setattr__(self, 'box', box)

    def __len__(self) -> int:
        return int(self.position.shape[0])


@dataclass(frozen=True)
class VehicleSet(PedestrianSet):
    """Perceived vehicles at one instant (``/crowd/vehicles``: a MarkerArray of CUBEs as
    ``/crowd/boxes``, id = track id). ``box`` is (length, width, height), ``yaw`` the heading;
    velocities come from matching track ids across frames, as for pedestrians. On a robot
    they come from its tracker."""


@dataclass(frozen=True)
class Plan:
    """The global plan (``/plan``, nav_msgs/Path, latched): the route from the start to the
    goal as a polyline in ``frame_id`` (``odom``); on a robot Nav2's planner server publishes
    it. Geometry on it: ``hydro_msgs_py.route``."""

    stamp_ns: int
    poses: np.ndarray  # (K >= 1, 2) m
    frame_id: str = frames.ODOM

    def __post_init__(self) -> None:
        check_stamp(self.stamp_ns)
        poses = as_float_array('poses', self.poses, (None, 2))
        if not len(poses):
            raise ValueError('poses: a plan needs at least one pose')
        object.__setattr__(self, 'poses', poses)

    def __len__(self) -> int:
        return int(self.poses.shape[0])


@dataclass(frozen=True)
class SemanticImage:
    """A mono8 class-id image (``/camera/semantic`` or ``/bev/semantic``)."""

    stamp_ns: int
    labels: np.ndarray  # (H, W) uint8 class ids (hydro_msgs_py.classes)
    frame_id: str = frames.CAMERA

    def __post_init__(self) -> None:
        check_stamp(self.stamp_ns)
        labels = validate_labels(self.labels, 'labels')
        if labels.ndim != 2 or 0 in labels.shape:
            raise ValueError(f'labels: expected a non-empty (H, W) image, got shape {labels.shape}')
        object.__setattr__(self, 'labels', np.ascontiguousarray(labels))


@dataclass(frozen=True)
class AgentOdometry:
    """The agent's pose and body-frame twist (``/odom``, frame odom -> base_link, REP-105)."""

    stamp_ns: int
    position: np.ndarray  # (2,) m in odom
    yaw: float  # body orientation, rad
    velocity: np.ndarray  # (2,) m/s in base_link: forward, left
    yaw_rate: float  # rad/s

    def __post_init__(self) -> None:
        check_stamp(self.stamp_ns)
        object.__setattr__(self, 'position', as_float_array('position', self.position, (2,)))
        object.__setattr__(self, 'velocity', as_float_array('velocity', self.velocity, (2,)))
        check_finite('yaw', self.yaw)
        check_finite('yaw_rate', self.yaw_rate)


@dataclass(frozen=True)
class GoalPose:
    """The navigation goal (``/goal_pose``, latched)."""

    stamp_ns: int
    position: np.ndarray  # (2,) m
    yaw: float = 0.0
    frame_id: str = frames.ODOM

    def __post_init__(self) -> None:
        check_stamp(self.stamp_ns)
        object.__setattr__(self, 'position', as_float_array('position', self.position, (2,)))
        check_finite('yaw', self.yaw)


@dataclass(frozen=True)
class VelocityCommand:
    """A body-frame velocity command (``/cmd_vel``): linear.x, linear.y, angular.z."""

    v_forward: float
    v_lateral: float
    yaw_rate: float

    def __post_init__(self) -> None:
        for name in ('v_forward', 'v_lateral', 'yaw_rate'):
            check_finite(name, getattr(self, name))

    def as_array(self) -> np.ndarray:
        """(3,) array (v_forward, v_lateral, yaw_rate)."""
        return np.array([self.v_forward, self.v_lateral, self.yaw_rate])


class Outcome(enum.IntEnum):
    """How an episode stands after a step (the ``outcome`` field of ``/sim/step``)."""

    RUNNING = 0
    SUCCESS = 1
    COLLISION_PEDESTRIAN = 2
    COLLISION_OTHER = 3
    TIMEOUT = 4


#: Field order of the ``/sim/step`` encoding: a std_msgs/Float64MultiArray whose single layout
#: dimension is labelled with these names joined by ',' (size = stride = len(STEP_FIELDS)),
#: and whose data are the values in this order. Integers are exact in float64 up to 2**53.
STEP_FIELDS = ('episode', 'step', 'stamp_ns', 'reward', 'terminated', 'truncated', 'outcome')
STEP_LABEL = ','.join(STEP_FIELDS)


@dataclass(frozen=True)
class StepSignal:
    """One simulator step as reported on ``/sim/step``.

    ``step`` counts steps within ``episode``: step 0 is the reset (reward 0, RUNNING), step k
    the k-th command applied. ``stamp_ns`` is the sim time stamped on the observation
    messages (``/odom``, ``/crowd/*``, images) published after the step, so a bag's episode
    is rebuilt by matching stamps; sim time keeps increasing across episodes. ``reward`` is
    Eq. 2's reward of the step.
    """

    episode: int
    step: int
    stamp_ns: int
    reward: float
    terminated: bool
    truncated: bool
    outcome: Outcome

    def __post_init__(self) -> None:
        for name in ('episode', 'step'):
            value = getattr(self, name)
            if not isinstance(value, int | np.integer) or isinstance(value, bool) or value < 0:
                raise ValueError(f'{name}: expected an integer >= 0, got {value!r}')
            if value > 2**53:
                raise ValueError(f'{name}: {value} is too large to encode exactly (max 2**53)')
        check_stamp(self.stamp_ns)
        check_finite('reward', self.reward)
        object.__setattr__(self, 'outcome', Outcome(self.outcome))
        if self.terminated and self.truncated:
            raise ValueError('terminated and truncated cannot both be true')

    def as_vector(self) -> np.ndarray:
        """The float64 data vector of the encoding (``STEP_FIELDS`` order)."""
        return np.array([
            self.episode, self.step, self.stamp_ns, self.reward,
            float(self.terminated), float(self.truncated), int(self.outcome),
        ], dtype=np.float64)

    @classmethod
    def from_vector(cls, data: np.ndarray) -> StepSignal:
        """Decode the data vector; raise ValueError naming the bad field."""
        data = np.asarray(data, dtype=np.float64)
        if data.shape != (len(STEP_FIELDS),):
            raise ValueError(f'/sim/step: expected {len(STEP_FIELDS)} values, got {data.shape}')
        check_finite('/sim/step data', data)
        values = dict(zip(STEP_FIELDS, data.tolist()))
        ints = {}
        for name in ('episode', 'step', 'stamp_ns', 'outcome'):
            if not float(values[name]).is_integer():
                raise ValueError(f'/sim/step: {name} must be an integer, got {values[name]}')
            ints[name] = int(values[name])
        flags = {}
        for name in ('terminated', 'truncated'):
            if values[name] not in (0.0, 1.0):
                raise ValueError(f'/sim/step: {name} must be 0 or 1, got {values[name]}')
            flags[name] = values[name] == 1.0
        if ints['outcome'] not in Outcome._value2member_map_:
            raise ValueError(
                f'/sim/step: unknown outcome code {ints["outcome"]}; '
                f'known: {[f"{o.value}={o.name}" for o in Outcome]}'
            )
        return cls(episode=ints['episode'], step=ints['step'], stamp_ns=ints['stamp_ns'],
                   reward=values['reward'], outcome=Outcome(ints['outcome']), **flags)


def yaw_to_quaternion(yaw: np.ndarray | float) -> np.ndarray:
    """(..., 4) quaternions (x, y, z, w) of rotations about z by ``yaw``."""
    half = 0.5 * np.asarray(yaw, dtype=np.float64)
    zeros = np.zeros_like(half)
    return np.stack([zeros, zeros, np.sin(half), np.cos(half)], axis=-1)


def quaternion_to_yaw(q: np.ndarray, what: str = 'orientation') -> np.ndarray:
    """Yaw of (..., 4) quaternions (x, y, z, w); raise ValueError if not unit or not finite."""
    q = np.asarray(q, dtype=np.float64)
    check_finite(what, q)
    norm = np.linalg.norm(q, axis=-1)
    if np.any(np.abs(norm - 1.0) > 1e-6):
        raise ValueError(f'{what}: quaternion is not unit length (norm {np.ravel(norm)[0]:.6g})')
    x, y, z, w = np.moveaxis(q, -1, 0)
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))

