"""Array containers shared by the world, the crowd dynamics, the sensors and the env.

The split follows MuJoCo: static, frozen description (``StaticGeometry``) and mutable
struct-of-arrays state (``CrowdData``, ``AgentData``, ``DynamicObstacles``) that pure step
functions read and write. Boxes are (b_x depth, b_y width, b_z height) in the body frame:
x forward, y left (REP-103). ``yaw`` is the body orientation, independent of the velocity.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def _f64(shape: tuple[int, ...]) -> np.ndarray:
    return np.zeros(shape, dtype=np.float64)


@dataclass
class CrowdData:
    """State of N pedestrian slots (struct of arrays). Inactive slots are ignored."""

    position: np.ndarray  # (N, 2) m, world frame
    velocity: np.ndarray  # (N, 2) m/s, world frame
    yaw: np.ndarray  # (N,) body orientation, rad
    yaw_rate: np.ndarray  # (N,) rad/s
    box: np.ndarray  # (N, 3) current body box (b_x, b_y, b_z), m
    rest_box: np.ndarray  # (N, 3) box at rest posture, m
    desired_speed: np.ndarray  # (N,) m/s
    gait_phase: np.ndarray  # (N,) rad
    waypoints: np.ndarray  # (N, K, 2) route, padded by repeating the last point
    route_len: np.ndarray  # (N,) int, number of valid waypoints
    route_index: np.ndarray  # (N,) int, index of the waypoint being walked to
    track_id: np.ndarray  # (N,) int64, unique over the episode (respawns get new ids)
    active: np.ndarray  # (N,) bool
    reactive: np.ndarray  # (N,) bool, False for replayed (ETH/UCY) pedestrians

    @classmethod
    def empty(cls, n: int, max_waypoints: int = 8) -> CrowdData:
        """N inactive slots with zeroed arrays."""
        return cls(
            position=_f64((n, 2)),
            velocity=_f64((n, 2)),
            yaw=_f64((n,)),
            yaw_rate=_f64((n,)),
            box=_f64((n, 3)),
            rest_box=_f64((n, 3)),
            desired_speed=_f64((n,)),
            gait_phase=_f64((n,)),
            waypoints=_f64((n, max_waypoints, 2)),
            route_len=np.zeros(n, dtype=np.int64),
            route_index=np.zeros(n, dtype=np.int64),
            track_id=np.zeros(n, dtype=np.int64),
            active=np.zeros(n, dtype=bool),
            reactive=np.ones(n, dtype=bool),
        )

    @property
    def n(self) -> int:
        """Number of slots (active or not)."""
        return int(self.position.shape[0])

    def copy(self) -> CrowdData:
        """A deep copy (every array copied)."""
        return CrowdData(**{k: v.copy() for k, v in self.__dict__.items()})


@dataclass
class AgentData:
    """The humanoid agent: s = {p, v, omega, o, b} (paper Sec. III-A)."""

    position: np.ndarray = field(default_factory=lambda: _f64((2,)))  # m, world
    velocity: np.ndarray = field(default_factory=lambda: _f64((2,)))  # m/s, world
    yaw: float = 0.0  # body orientation o, rad
    yaw_rate: float = 0.0  # omega_z, rad/s
    box: np.ndarray = field(default_factory=lambda: np.array([0.3, 0.5, 1.6]))  # b, m
    rest_box: np.ndarray = field(default_factory=lambda: np.array([0.3, 0.5, 1.6]))

    def copy(self) -> AgentData:
        """A deep copy."""
        return AgentData(
            position=self.position.copy(),
            velocity=self.velocity.copy(),
            yaw=float(self.yaw),
            yaw_rate=float(self.yaw_rate),
            box=self.box.copy(),
            rest_box=self.rest_box.copy(),
        )


@dataclass
class DynamicObstacles:
    """Oriented boxes that move or appear (vehicles, the EOA obstacle), at one instant."""

    center: np.ndarray  # (M, 2) m, world
    yaw: np.ndarray  # (M,) rad
    half_extent: np.ndarray  # (M, 2) half length, half width, m
    height: np.ndarray  # (M,) m
    velocity: np.ndarray  # (M, 2) m/s
    semantic: np.ndarray  # (M,) uint8 class id (vehicle, obstacle)
    active: np.ndarray  # (M,) bool

    @classmethod
    def empty(cls, m: int = 0) -> DynamicObstacles:
        """M inactive boxes."""
        return cls(
            center=_f64((m, 2)),
            yaw=_f64((m,)),
            half_extent=_f64((m, 2)),
            height=_f64((m,)),
            velocity=_f64((m, 2)),
            semantic=np.zeros(m, dtype=np.uint8),
            active=np.zeros(m, dtype=bool),
        )


@dataclass(frozen=True)
class StaticGeometry:
    """What never moves: wall segments that bound S_ped, and static obstacle boxes.

    ``walls`` are the segments pedestrians and the agent are repelled by and collide with
    (building faces, kerbs of closed road, static obstacles' edges), shape (W, 2, 2).
    """

    walls: np.ndarray  # (W, 2, 2) m
    wall_semantic: np.ndarray  # (W,) uint8 class id of what the wall bounds
