"""Discrete action masks against perceived vehicles (constant velocity), from contract values.

A move of the action grid (``actions.ActionMap``) is held for ``horizon`` s: the agent's box
goes from its pose along the commanded body-frame velocity (as the env's static-obstacle mask
sweeps it), each vehicle's box (grown by ``margin`` on every side) along its velocity
(``perception.track_velocities`` against the previous frame). The move is rejected if the two
boxes overlap at any sampled instant in (0, horizon]; samples are close enough that no box can
pass through another between two of them. Only vehicles within ``max_range`` of the agent count.
When every move meets a vehicle, the moves that meet it latest are kept (the best escape). The
vehicle mask has its own horizon and range (``EnvConfig.vehicle_horizon``, ``vehicle_range``): a
car at 8 m/s covers the static mask's 0.5 s in 4 m, too late to stay off its lane, and a robot's
vehicle tracker sees farther than the pedestrians' 8 m. Pure numpy, no simulator import: the env
and the deployed policy (``deployed_policy.DeployedPolicy``) run the same ``FrameMasks``: this
vehicle mask and the static mask read off the BEV (``bev_move_mask``).

Bad input: a vehicle with a non-finite pose or box is ignored, a non-finite velocity is taken as
standing still; the mask never holds NaN and is never all False (``combine_masks``).
"""

from __future__ import annotations

import math

import numpy as np

from hydro_msgs_py.data import AgentOdometry, SemanticImage, VehicleSet
from hydro_nav_policy.actions import ActionMap
from hydro_nav_policy.costmap import (
    footprint_clearance,
    footprint_outline,
    signed_static_distance,
)
from hydro_nav_policy.perception import track_velocities

VEHICLE_MARGIN = 0.3  # m, default growth of a vehicle's box on every side
VEHICLE_HORIZON = 2.0  # s, default look-ahead of the vehicle mask
VEHICLE_RANGE = 30.0  # m, default range of the vehicles the mask considers
#: m the robot's outline keeps from the BEV's lethal pixels along a move (the static mask;
#: env.yaml's ``mask_margin``): the BEV places an edge to half a pixel
MASK_MARGIN = 0.05
TIME_STEP = 0.01  # s, the contact times' resolution (the latest escape is told apart by it)
MAX_SAMPLES = 400  # instants sampled over the horizon, at most


def boxes_overlap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Separating-axis test of oriented rectangles, broadcast over the leading axes: rows
    (cx, cy, yaw, half_x, half_y); True where they overlap (touching is no overlap)."""
    dx, dy = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]
    ca, sa, cb, sb = np.cos(a[..., 2]), np.sin(a[..., 2]), np.cos(b[..., 2]), np.sin(b[..., 2])
    c, s = np.abs(ca * cb + sa * sb), np.abs(sa * cb - ca * sb)  # |cos|, |sin| of yaw_a - yaw_b
    ax, ay, bx, by = a[..., 3], a[..., 4], b[..., 3], b[..., 4]
    return ((np.abs(dx * ca + dy * sa) < ax + bx * c + by * s)
            & (np.abs(dy * ca - dx * sa) < ay + bx * s + by * c)
            & (np.abs(dx * cb + dy * sb) < bx + ax * c + ay * s)
            & (np.abs(dy * cb - dx * sb) < by + ax * s + ay * c))


def vehicle_move_mask(agent: np.ndarray, grid: np.ndarray, horizon: float,
                      vehicles: np.ndarray, velocities: np.ndarray, margin: float,
                      max_range: float) -> np.ndarray:
    """(A,) bool: the moves ``grid`` (A, 3) of body-frame (v_forward, v_lateral, yaw_rate)
    whose box, from ``agent`` (cx, cy, yaw, half_x, half_y), meets none of ``vehicles``
    (N, 5 rows as ``agent``) moving at world ``velocities`` (N, 2) within ``horizon`` s; if
    every move meets one, those that meet it latest (never all False)."""
    times = vehicle_contact_times(agent, grid, horizon, vehicles, velocities, margin,
                                  max_range)
    clear = np.isinf(times)
    return clear if clear.any() else times == times.max()


def vehicle_contact_times(agent: np.ndarray, grid: np.ndarray, horizon: float,
                          vehicles: np.ndarray, velocities: np.ndarray, margin: float,
                          max_range: float) -> np.ndarray:
    """(A,) the first sampled instant (s) at which each move meets a vehicle, inf where it
    meets none within ``horizon`` (arguments as ``vehicle_move_mask``)."""
    n_moves = grid.shape[0]
    vehicles = np.asarray(vehicles, dtype=np.float64).reshape(-1, 5)
    velocities = np.asarray(velocities, dtype=np.float64).reshape(-1, 2)
    known = np.isfinite(vehicles).all(axis=1) & (vehicles[:, 3:] > 0).all(axis=1)
    vehicles, velocities = vehicles[known], velocities[known]
    velocities = np.where(np.isfinite(velocities).all(axis=1, keepdims=True), velocities, 0.0)
    grown = vehicles + np.array([0.0, 0.0, 0.0, margin, margin])
    centre_gap = np.hypot(grown[:, 0] - agent[0], grown[:, 1] - agent[1])
    size = np.hypot(grown[:, 3], grown[:, 4]) + math.hypot(agent[3], agent[4])
    agent_speed = float(np.max(np.hypot(grid[:, 0], grid[:, 1])))
    speed = np.hypot(velocities[:, 0], velocities[:, 1])
    # only what is perceived and can reach the agent's body within the horizon counts
    near = ((centre_gap - np.hypot(vehicles[:, 3], vehicles[:, 4]) <= max_range)
            & (centre_gap - size <= horizon * (agent_speed + speed)))
    if horizon <= 0.0 or not near.any():
        return np.full(n_moves, np.inf)
    grown, velocities = grown[near], velocities[near]
    # a step no longer than the thinnest pair of boxes: none can pass through another
    step = max(min(agent[3], agent[4]) + float(np.min(grown[:, 3:])), 1e-3)
    rel_speed = agent_speed + float(np.max(speed[near]))
    samples = min(MAX_SAMPLES, max(1, math.ceil(horizon * rel_speed / step),
                                   math.ceil(horizon / TIME_STEP)))
    t = horizon * np.arange(1, samples + 1) / samples  # (S,)
    c, s = math.cos(agent[2]), math.sin(agent[2])
    vx = c * grid[:, 0] - s * grid[:, 1]  # (A,) world velocity of each move
    vy = s * grid[:, 0] + c * grid[:, 1]
    moved = np.empty((n_moves, samples, 1, 5))
    moved[..., 0, 0] = agent[0] + vx[:, None] * t
    moved[..., 0, 1] = agent[1] + vy[:, None] * t
    moved[..., 0, 2] = agent[2] + grid[:, 2, None] * t
    moved[..., 0, 3:] = agent[3:5]
    others = np.repeat(grown[None], samples, axis=0)  # (S, N, 5)
    others[..., :2] += t[:, None, None] * velocities[None]
    hit = boxes_overlap(moved, others[None]).any(axis=2)  # (A, S)
    return np.where(hit.any(axis=1), t[np.argmax(hit, axis=1)], np.inf)


def bev_move_mask(sdf: np.ndarray, resolution: float, grid: np.ndarray, horizon: float,
                  outline: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """(A,) bool: the moves ``grid`` (A, 3) held for ``horizon`` s (from the agent's pose:
    the body-frame velocity carried straight, the heading turning at the yaw rate) along
    which the robot's ``outline`` (``costmap.footprint_outline``) keeps ``margin`` m from the
    BEV's lethal pixels (``costmap.footprint_clearance`` on ``sdf``, the agent-centred BEV's
    ``costmap.signed_static_distance`` at ``resolution`` m per pixel), sampled at least every
    half pixel of travel (may be all False: ``combine_masks``)."""
    reach = horizon * float(np.max(np.hypot(grid[:, 0], grid[:, 1]), initial=0.0))
    samples = max(2, math.ceil(reach / (0.5 * resolution)))
    tau = horizon * np.arange(1, samples + 1) / samples  # (S,)
    position = grid[:, None, :2] * tau[None, :, None]  # (A, S, 2)
    yaw = grid[:, None, 2] * tau[None, :]  # (A, S)
    return (footprint_clearance(sdf, resolution, outline, position, yaw) >= margin).all(axis=1)


def combine_masks(static: np.ndarray, vehicle: np.ndarray) -> np.ndarray:
    """Moves allowed by both masks; if none is, the moves safe from vehicles; if none is,
    every move (a mask is never all False)."""
    both = static & vehicle
    if both.any():
        return both
    return vehicle.copy() if vehicle.any() else np.ones_like(vehicle)


class VehicleMask:
    """The vehicle mask of one stream of frames: velocities by track id against the previous
    vehicle frame (its stamp gives the interval), then ``vehicle_move_mask``."""

    def __init__(self, actions: ActionMap, horizon: float = VEHICLE_HORIZON,
                 max_range: float = VEHICLE_RANGE, margin: float = VEHICLE_MARGIN) -> None:
        if not (horizon >= 0.0 and max_range > 0.0 and margin >= 0.0):
            raise ValueError(f'vehicle mask: horizon >= 0, max_range > 0 and margin >= 0 '
                             f'needed, got {horizon}, {max_range}, {margin}')
        self.actions, self.horizon = actions, float(horizon)
        self.max_range, self.margin = float(max_range), float(margin)
        self.reset()

    def reset(self) -> None:
        """Forget the vehicles (a new episode or a gap in the stream)."""
        self.vehicles: VehicleSet | None = None
        self.velocities = np.zeros((0, 2))

    def update(self, vehicles: VehicleSet | None) -> None:
        """Take this frame's vehicles (None: no tracker, nothing masked)."""
        prev = self.vehicles
        dt = None if prev is None or vehicles is None else (
            (vehicles.stamp_ns - prev.stamp_ns) * 1e-9)
        if vehicles is None:
            self.velocities = np.zeros((0, 2))
        elif dt is None or dt <= 0.0:  # first frame, or time went backwards: standing
            self.velocities = np.zeros((len(vehicles), 2))
        else:
            self.velocities = track_velocities(prev, vehicles, dt)
        self.vehicles = vehicles

    def mask(self, odometry: AgentOdometry, agent_box: np.ndarray) -> np.ndarray:
        """(n_discrete,) bool over the action grid for the agent at ``odometry`` with box
        ``agent_box`` (b_x, b_y, ...); all True without vehicles."""
        v = self.vehicles
        if v is None or not len(v):
            return np.ones(self.actions.n_discrete, dtype=bool)
        agent = np.array([*odometry.position, odometry.yaw, 0.5 * agent_box[0],
                          0.5 * agent_box[1]], dtype=np.float64)
        rows = np.column_stack([v.position, v.yaw, 0.5 * v.box[:, :2]])
        return vehicle_move_mask(agent, self.actions.grid, self.horizon, rows, self.velocities,
                                 self.margin, self.max_range)


class FrameMasks:
    """The action mask of one stream of contract frames, as a robot computes it: the static
    mask read off the BEV (``bev_move_mask``: the robot box's outline against
    ``costmap.signed_static_distance``, as the local planner checks its rollouts; off with
    ``bev_resolution`` None) combined with the vehicle mask (``VehicleMask``). The env and
    the deployed policy both use it, so ``evaluate.py`` measures the mask the policy node
    applies (the env's old mask swept the simulator's exact walls, which no robot has: a
    deployed episode then drifted from the evaluated one at the first move the two masks
    judged differently)."""

    def __init__(self, actions: ActionMap, mask_horizon: float, bev_resolution: float | None,
                 vehicle_horizon: float = VEHICLE_HORIZON, vehicle_range: float = VEHICLE_RANGE,
                 vehicle_margin: float = VEHICLE_MARGIN, margin: float = MASK_MARGIN) -> None:
        if not (mask_horizon >= 0.0 and margin >= 0.0
                and (bev_resolution is None or bev_resolution > 0.0)):
            raise ValueError(f'frame masks: mask_horizon >= 0, margin >= 0 and bev_resolution '
                             f'> 0 needed, got {mask_horizon}, {margin}, {bev_resolution}')
        self.actions, self.mask_horizon, self.margin = actions, float(mask_horizon), float(margin)
        self.bev_resolution = bev_resolution
        self.vehicles = VehicleMask(actions, vehicle_horizon, vehicle_range, vehicle_margin)

    def reset(self) -> None:
        """Forget the vehicles (a new episode or a gap in the stream)."""
        self.vehicles.reset()

    def update(self, vehicles: VehicleSet | None) -> None:
        """Take this frame's vehicles (once per frame: velocities against the previous)."""
        self.vehicles.update(vehicles)

    def mask(self, odometry: AgentOdometry, bev: SemanticImage | None,
             agent_box: np.ndarray) -> np.ndarray:
        """(n_discrete,) bool, never all False (``combine_masks``), for the agent at
        ``odometry`` with box ``agent_box`` and the frame's ``bev`` (None: no static mask)."""
        vehicle = self.vehicles.mask(odometry, agent_box)
        static = np.ones_like(vehicle)
        sdf = (None if self.bev_resolution is None or bev is None
               else signed_static_distance(bev, self.bev_resolution))
        if sdf is not None:
            outline = footprint_outline(float(agent_box[0]), float(agent_box[1]),
                                        0.5 * self.bev_resolution)
            static = bev_move_mask(sdf, self.bev_resolution, self.actions.grid,
                                   self.mask_horizon, outline, self.margin)
        return combine_masks(static, vehicle)


def nearest_allowed(actions: ActionMap, command: np.ndarray, mask: np.ndarray) -> int:
    """The allowed discrete move nearest ``command`` (each component scaled by its range):
    a continuous controller (a baseline) driven through the action mask."""
    span = actions.high - actions.low
    cost = np.sum(((actions.grid - np.asarray(command, dtype=np.float64)) / span) ** 2, axis=1)
    return int(np.argmin(np.where(mask, cost, np.inf)))
