"""A sampling-based local planner (DWA / MPC style, cf. Nav2's DWB and MPPI controllers).

Every decision samples body-frame commands (v_forward, v_lateral, yaw_rate) on a grid over the
command limits (always with the zero command and the previous command among them), rolls each
over a short horizon with the robot's acceleration-limited kinematics (the simulator's agent
model: velocity moves towards the command no faster than the acceleration limits, the position
integrates on the mid-step heading), and checks the rollouts against

- the perceived pedestrians and vehicles (oriented boxes of ``Frames.pedestrians`` /
  ``Frames.vehicles``) moving at constant velocity (``perception.track_velocities`` against
  the previous frame), the robot a disc of ``robot_radius``;
- the static obstacles of the BEV semantic map (``Frames.bev``, agent-centred and aligned,
  ``core/bev.py``'s pixel placement): every class but sidewalk, crosswalk and the painted
  pedestrian / agent / goal pixels is lethal, a closed crosswalk (red walk signal) too unless
  the robot already stands on it. The simulated agent collides with the walls
  around the walkable area S_ped (sidewalk + crosswalk: road outside crosswalks, buildings,
  obstacles, vegetation and the map's edge, 'unknown'), with obstacles and with vehicles.
  Points beyond the BEV read its nearest border pixel.

A rollout is *safe* when it keeps ``pedestrian_margin`` / ``vehicle_margin`` of clearance from
the robot's disc (``robot_radius``) at every step (to pedestrians: within
``pedestrian_horizon``; the people react to the robot, so a contact predicted later at
constant velocity only costs, through the clearance term: vetoing it froze the robot in a
dense counter-flow) and, to vehicles, until ``vehicle_horizon`` with the robot held where the
rollout ends (gap acceptance: the robot does not step onto a lane a car will reach before it
is across; vehicles on unsignalized roads yield to nobody). Against the static map the robot
is its box (``robot.yaml``'s rest depth and width; its outline, ``footprint_outline``, read
against the map's signed distance between pixel centres, ``costmap.bilinear``), so it fits
through a gap wider than its body but narrower than its disc (Environment 1's EOA leaves
0.75 m); it keeps ``static_margin`` within ``static_horizon`` (about a period and a stop), and
a later contact cuts the rollout short: it is scored from its last free step (a constant
command cannot sidestep into a gap and then walk on; cut, it is not thrown away). The best
safe command minimises ``w_progress`` * path length from the rollout's end to the sub-goal
(``lookahead`` m along ``Frames.plan`` by ``route.locate``, else along the straight segment to
the goal) through the BEV's free space (a wavefront over the pixels the body fits through, so
the planner steers around what blocks the straight line) + ``w_heading`` * heading error at
the end + ``w_clearance`` / ``w_static`` * clearance inside ``comfort_distance`` + ``w_smooth``
* change from the previous command + ``w_lateral`` * |v_lateral| (walk facing the way,
sidestep only to avoid). A robot that has not come ``patience_progress`` closer along the plan
in ``patience`` s is *stuck* (a crowd packed in a gap does not thin out by waiting): the
comfort costs are scaled by ``stuck_comfort_scale`` until it moves on; the margins stay. When
no command is safe it takes the least-bad one: the latest first contact, then the lowest cost
(stopping is always a candidate); the decision's ``reason`` says so.

Bad input (each reason is reported once through ``log`` while it lasts, and returned):
non-finite odometry or goal -> the zero command ('stop'); a missing plan or one whose end is
farther than ``plan_goal_tolerance`` from the goal (stale) -> the straight segment to the goal;
pedestrians / vehicles with non-finite pose or box -> dropped, non-finite velocities -> zero
(they are held where they are); a BEV with no free pixel or no BEV -> stop (the planner will
not move blind). No perceived objects is normal (static obstacles only). The command is always
finite and inside the limits.

It reads only what the policy node receives (contract frames + plan), never the simulator.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numba import njit

from hydro_msgs_py.data import PedestrianSet
from hydro_msgs_py.params import bounded, config_dir, load_params, robot_box
from hydro_msgs_py.route import locate
from hydro_nav_policy.costmap import (
    footprint_clearance,
    footprint_outline,
    pixel_index,
    signed_static_distance,
)
from hydro_nav_policy.deployed_policy import Frames
from hydro_nav_policy.perception import track_velocities, track_yaw_rates
from hydro_nav_policy.progress_window import ProgressWindow

INTEGER_KEYS = ('steps', 'n_forward', 'n_lateral', 'n_yaw')
MAX_YAW_RATE = 1.5  # rad/s, a tracked vehicle's yaw rate is clipped to it (a noisy heading)


@dataclass(frozen=True)
class PlannerConfig:
    """The planner's parameters (``config/local_planner.yaml``, every key required)."""

    horizon: float = bounded(2.0, 0.2, 10.0)  # s, rollout length
    steps: int = bounded(10, 1, 100)  # rollout steps over the horizon
    n_forward: int = bounded(7, 1, 41)  # grid sizes over the command limits
    n_lateral: int = bounded(5, 1, 41)
    n_yaw: int = bounded(9, 1, 41)
    forward_accel: float = bounded(1.5, 0.1, 20.0)  # m/s^2, the robot model's limits
    lateral_accel: float = bounded(1.0, 0.1, 20.0)  # m/s^2
    yaw_accel: float = bounded(4.0, 0.1, 50.0)  # rad/s^2
    robot_radius: float = bounded(0.3, 0.05, 2.0)  # m, the robot's disc
    pedestrian_margin: float = bounded(0.05, 0.0, 2.0)  # m, safe clearance to a person
    #: s, a predicted contact with a person vetoes a rollout only this soon (people react:
    #: later contacts are a cost, not a veto; a dense counter-flow does not freeze the robot)
    pedestrian_horizon: float = bounded(1.0, 0.0, 10.0)
    vehicle_margin: float = bounded(0.5, 0.0, 5.0)  # m, safe clearance to a vehicle
    #: s, vehicles are checked this long (>= horizon): the robot held where a rollout ends
    #: until then must stay clear too (gap acceptance: no crossing a lane a car reaches first)
    vehicle_horizon: float = bounded(4.0, 0.2, 20.0)
    static_margin: float = bounded(0.06, 0.0, 2.0)  # m, safe clearance to the BEV's lethal
    #: s, a contact with the static map vetoes a rollout only this soon (about a period and
    #: a stop); a later one cuts the rollout short, scored from its last free step
    static_horizon: float = bounded(1.0, 0.1, 10.0)
    comfort_distance: float = bounded(0.6, 0.0, 5.0)  # m, clearance below which cost grows
    perception_range: float = bounded(6.0, 0.5, 100.0)  # m, pedestrians farther are ignored
    vehicle_range: float = bounded(30.0, 0.5, 200.0)  # m, vehicles farther are ignored
    lookahead: float = bounded(2.0, 0.1, 20.0)  # m along the plan to the sub-goal
    plan_goal_tolerance: float = bounded(1.0, 0.0, 100.0)  # m, plan end to goal (else stale)
    max_frame_gap: float = bounded(0.5, 0.01, 10.0)  # s, older previous frame: no velocities
    w_progress: float = bounded(1.0, 0.0, 100.0)
    w_heading: float = bounded(0.3, 0.0, 100.0)
    w_clearance: float = bounded(1.0, 0.0, 100.0)
    w_static: float = bounded(0.5, 0.0, 100.0)
    w_smooth: float = bounded(0.1, 0.0, 100.0)
    w_lateral: float = bounded(0.3, 0.0, 100.0)
    #: s and m: a robot that has not advanced ``patience_progress`` along the plan in the last
    #: ``patience`` s is stuck (a crowd packed in a gap never thins out by waiting) ...
    patience: float = bounded(5.0, 0.5, 100.0)
    patience_progress: float = bounded(0.5, 0.0, 10.0)
    #: ... and, while stuck, scales the comfort costs (w_clearance, w_static) by this: it
    #: pushes through (the people react); the safety margins never shrink
    stuck_comfort_scale: float = bounded(0.25, 0.0, 1.0)

    def __post_init__(self) -> None:
        for key in INTEGER_KEYS:
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(f'{key}: expected an integer, got {value!r}')

    @classmethod
    def load(cls, path: str | Path | None = None) -> PlannerConfig:
        """Read ``config/local_planner.yaml`` (or ``path``); errors name the file and key."""
        return load_params(cls, Path(path) if path else config_dir() / 'local_planner.yaml')


@dataclass(frozen=True)
class Decision:
    """One decision: the command, why it is not the plain best safe one (None when it is)."""

    command: np.ndarray  # (3,) v_forward, v_lateral, yaw_rate, finite, within the limits
    reason: str | None
    safe: bool  # the rollout keeps every margin over the horizon


def _axis(lo: float, hi: float, n: int) -> np.ndarray:
    axis = np.linspace(lo, hi, n) if n > 1 else np.array([0.5 * (lo + hi)])
    return np.unique(np.append(axis, 0.0)) if lo <= 0.0 <= hi else axis


def box_distance(points: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Signed distance from points (..., 2) to oriented boxes rows (..., 5) = cx, cy, yaw,
    half_x, half_y, broadcast against each other (negative inside)."""
    d = points - boxes[..., :2]
    c, s = np.cos(boxes[..., 2]), np.sin(boxes[..., 2])
    qx = np.abs(c * d[..., 0] + s * d[..., 1]) - boxes[..., 3]
    qy = np.abs(-s * d[..., 0] + c * d[..., 1]) - boxes[..., 4]
    outside = np.hypot(np.maximum(qx, 0.0), np.maximum(qy, 0.0))
    return outside + np.minimum(np.maximum(qx, qy), 0.0)


@njit(cache=True)
def geodesic(passable: np.ndarray, si: int, sj: int) -> np.ndarray:
    """(H, W) 8-connected path length in pixels from (si, sj) over ``passable`` pixels
    (inf where unreachable), by forward / backward chamfer sweeps until nothing changes."""
    h, w = passable.shape
    dist = np.full((h, w), np.inf)
    dist[si, sj] = 0.0
    diag = math.sqrt(2.0)
    for _ in range(4 * (h + w)):
        changed = False
        for sweep in range(2):
            for a in range(h):
                i = a if sweep == 0 else h - 1 - a
                for b in range(w):
                    j = b if sweep == 0 else w - 1 - b
                    if not passable[i, j]:
                        continue
                    best = dist[i, j]
                    for di in (-1, 0, 1):
                        for dj in (-1, 0, 1):
                            ni, nj = i + di, j + dj
                            if (di == 0 and dj == 0) or ni < 0 or nj < 0 or ni >= h or nj >= w:
                                continue
                            step = diag if di != 0 and dj != 0 else 1.0
                            if dist[ni, nj] + step < best:
                                best = dist[ni, nj] + step
                    if best < dist[i, j]:
                        dist[i, j] = best
                        changed = True
        if not changed:
            break
    return dist


@njit(cache=True)
def predicted_clearance(pos: np.ndarray, rows: np.ndarray, times: np.ndarray) -> np.ndarray:
    """(C, T) distance from rollout points ``pos`` (C, T, 2) to the nearest of the oriented
    boxes ``rows`` (N, 8: x, y, yaw, half_x, half_y, vx, vy, yaw rate w) moved to ``times``
    (T,) at constant speed and yaw rate (the velocity turning at w, the box with it; w = 0:
    constant velocity) (``box_distance`` of each, the minimum over N; inf when N = 0)."""
    n_c, n_t = pos.shape[0], pos.shape[1]
    out = np.full((n_c, n_t), np.inf)
    for k in range(rows.shape[0]):
        vx, vy, w = rows[k, 5], rows[k, 6], rows[k, 7]
        for t in range(n_t):
            tau = times[t]
            if abs(w) < 1e-6:
                cx, cy = rows[k, 0] + vx * tau, rows[k, 1] + vy * tau
            else:  # p0 + int_0^tau R(w s) v ds
                a, b = math.sin(w * tau) / w, (1.0 - math.cos(w * tau)) / w
                cx, cy = rows[k, 0] + a * vx - b * vy, rows[k, 1] + b * vx + a * vy
            c, s = math.cos(rows[k, 2] + w * tau), math.sin(rows[k, 2] + w * tau)
            for i in range(n_c):
                dx, dy = pos[i, t, 0] - cx, pos[i, t, 1] - cy
                qx = abs(c * dx + s * dy) - rows[k, 3]
                qy = abs(-s * dx + c * dy) - rows[k, 4]
                d = math.hypot(max(qx, 0.0), max(qy, 0.0)) + min(max(qx, qy), 0.0)
                if d < out[i, t]:
                    out[i, t] = d
    return out


class LocalPlanner:
    """The planner of the module docstring; one instance per episode / stream (it keeps the
    previous frame for the velocities and the previous command for smoothness)."""

    name = 'local_planner'

    def __init__(self, limits: tuple[np.ndarray, np.ndarray], bev_resolution: float,
                 config: PlannerConfig | None = None,
                 log: Callable[[str], None] | None = None,
                 footprint: tuple[float, float] | None = None) -> None:
        self.config = config or PlannerConfig.load()
        depth, width = robot_box()[:2] if footprint is None else footprint
        if not (math.isfinite(depth) and math.isfinite(width) and depth > 0 and width > 0):
            raise ValueError(f'footprint: expected finite depth, width > 0 m, got {footprint}')
        self.low, self.high = (np.asarray(x, dtype=np.float64).reshape(3) for x in limits)
        if not (np.all(np.isfinite(self.low)) and np.all(self.low <= self.high)):
            raise ValueError(f'limits: expected finite low <= high, got {limits}')
        if not bev_resolution > 0:
            raise ValueError(f'bev_resolution: must be > 0 m/px, got {bev_resolution}')
        self.bev_resolution = float(bev_resolution)
        self.outline = footprint_outline(depth, width, 0.5 * self.bev_resolution)
        self.half_width = 0.5 * max(depth, width)
        self.log = log
        c = self.config
        axes = [_axis(lo, hi, n) for lo, hi, n in zip(self.low, self.high,
                                                      (c.n_forward, c.n_lateral, c.n_yaw),
                                                      strict=True)]
        f, lat, w = np.meshgrid(*axes, indexing='ij')
        self.grid = np.stack([f.ravel(), lat.ravel(), w.ravel()], -1)
        self.accel = np.array([c.forward_accel, c.lateral_accel, c.yaw_accel])
        self.times = np.arange(1, c.steps + 1) * (c.horizon / c.steps)  # (T,)
        step = c.horizon / c.steps  # the vehicle check's times after the horizon
        self.hold_times = c.horizon + step * np.arange(
            1, max(0, math.ceil((c.vehicle_horizon - c.horizon) / step - 1e-9)) + 1)
        self.vehicle_times = np.concatenate([self.times, self.hold_times])
        self.reset_history()

    def reset_history(self) -> None:
        """Forget the previous frame and command (a new episode or a gap in the stream)."""
        self._prev_peds: PedestrianSet | None = None
        self._prev_vehicles: PedestrianSet | None = None
        self._prev_command = np.zeros(3)
        self._reasons: set[str] = set()
        self._progress = ProgressWindow(self.config.patience)

    def command(self, frames: Frames) -> np.ndarray:
        """The (3,) command for ``frames`` (``decide(frames).command``)."""
        return self.decide(frames).command

    # -- pieces --------------------------------------------------------------------------

    def _say(self, reasons: list[str]) -> str | None:
        """Report each reason once while it lasts; the joined reasons (None if none)."""
        now = set(reasons)
        if self.log is not None:
            for r in reasons:
                if r not in self._reasons:
                    self.log(f'local_planner: {r}')
        self._reasons = now
        return '; '.join(reasons) if reasons else None

    def _stop(self, reasons: list[str]) -> Decision:
        self._prev_command = np.zeros(3)
        return Decision(np.zeros(3), self._say(reasons), safe=False)

    def _objects(self, cur: PedestrianSet | None, prev: PedestrianSet | None,
                 odom_xy: np.ndarray, rng: float, what: str, reasons: list[str],
                 turning: bool = False) -> np.ndarray:
        """(N, 8) rows x, y, yaw, half_x, half_y, vx, vy, yaw rate of ``cur``'s objects
        within ``rng`` (world frame here; turned into the body frame by the caller); the yaw
        rate from the headings across the frames when ``turning`` (vehicles: a pedestrian's
        yaw is its body's, not its path's), else 0."""
        if cur is None or not len(cur):
            return np.zeros((0, 8))
        pose_ok = (np.isfinite(cur.position).all(1) & np.isfinite(cur.yaw)
                   & np.isfinite(cur.box[:, :2]).all(1))
        if not pose_ok.all():
            reasons.append(f'{int((~pose_ok).sum())} {what} with non-finite pose dropped')
        dt = None if prev is None else (cur.stamp_ns - prev.stamp_ns) * 1e-9
        rate = np.zeros(len(cur.position))
        if dt is not None and 0.0 < dt <= self.config.max_frame_gap:
            with np.errstate(invalid='ignore'):
                vel = track_velocities(prev, cur, dt)
                if turning:
                    rate = np.nan_to_num(track_yaw_rates(prev, cur, dt), nan=0.0)
        else:
            vel = np.zeros_like(cur.position)
        vel_ok = np.isfinite(vel).all(1)
        if not vel_ok[pose_ok].all():
            reasons.append(f'{int((~vel_ok & pose_ok).sum())} {what} with non-finite '
                           'velocity held still')
        vel = np.where(vel_ok[:, None], vel, 0.0)
        keep = pose_ok.copy()
        keep[pose_ok] = np.hypot(*(cur.position[pose_ok] - odom_xy).T) <= rng
        return np.column_stack([cur.position, cur.yaw, 0.5 * cur.box[:, :2], vel,
                                np.clip(rate, -MAX_YAW_RATE, MAX_YAW_RATE)])[keep]

    def _subgoal(self, frames: Frames, reasons: list[str]) -> tuple[np.ndarray, float]:
        """World-frame sub-goal (``lookahead`` along the plan, or towards the goal) and the
        remaining distance (along the plan, or straight)."""
        goal, pos = frames.goal.position, frames.odometry.position
        plan = frames.plan
        if plan is not None and np.isfinite(plan.poses).all() and (
                np.hypot(*(plan.poses[-1] - goal)) <= self.config.plan_goal_tolerance):
            at = locate(plan.poses, pos, self.config.lookahead)
            return at.subgoal, at.remaining
        reasons.append('no plan: straight to the goal' if plan is None
                       else 'stale plan (it does not end at the goal): straight to the goal')
        d = goal - pos
        dist = float(np.hypot(*d))
        look = self.config.lookahead
        return (goal if dist <= look else pos + d * (look / dist)), dist

    def _stuck(self, stamp_ns: int, remaining: float) -> bool:
        """Whether the remaining distance fell less than ``patience_progress`` over the last
        ``patience`` s (a stream shorter than ``patience`` is not stuck)."""
        progress, covered = self._progress.update(stamp_ns, remaining)
        return covered == 1.0 and progress < self.config.patience_progress

    def rollouts(self, candidates: np.ndarray, v0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Body-frame positions (C, T, 2) and yaws (C, T) of constant commands from the
        current body velocity ``v0`` = (v_forward, v_lateral, yaw_rate), acceleration-limited
        (``core.agent``'s model, integrated at the rollout steps)."""
        t = self.times[None, :, None]
        vel = v0 + np.clip(candidates[:, None, :] - v0, -self.accel * t, self.accel * t)
        h = self.times[0]
        yaw = np.cumsum(vel[..., 2], axis=1) * h
        mid = yaw - 0.5 * vel[..., 2] * h
        c, s = np.cos(mid), np.sin(mid)
        step = np.stack([c * vel[..., 0] - s * vel[..., 1], s * vel[..., 0] + c * vel[..., 1]],
                        -1) * h
        return np.cumsum(step, axis=1), yaw

    def decide(self, frames: Frames) -> Decision:
        """The command for one synchronised observation (module docstring)."""
        cfg, reasons = self.config, []
        odom = frames.odometry
        if not (np.isfinite(odom.position).all() and math.isfinite(odom.yaw)
                and np.isfinite(odom.velocity).all() and math.isfinite(odom.yaw_rate)):
            self.reset_history()
            return self._stop(['non-finite odometry: stop'])
        if not np.isfinite(frames.goal.position).all():
            return self._stop(['non-finite goal: stop'])
        sdf = None if frames.bev is None else signed_static_distance(frames.bev,
                                                                     self.bev_resolution)
        if sdf is None:
            return self._stop(['empty BEV (no free pixel): stop'])
        subgoal, remaining = self._subgoal(frames, reasons)
        comfort_scale = 1.0
        if self._stuck(odom.stamp_ns, remaining):
            comfort_scale = cfg.stuck_comfort_scale
            reasons.append(f'stuck (under {cfg.patience_progress:g} m in {cfg.patience:g} s): '
                           f'comfort costs x{comfort_scale:g}')
        peds = self._objects(frames.pedestrians, self._prev_peds, odom.position,
                             cfg.perception_range, 'pedestrians', reasons)
        cars = self._objects(frames.vehicles, self._prev_vehicles, odom.position,
                             cfg.vehicle_range, 'vehicles', reasons, turning=True)
        self._prev_peds, self._prev_vehicles = frames.pedestrians, frames.vehicles

        # everything in the body frame at the decision time
        c, s = math.cos(odom.yaw), math.sin(odom.yaw)
        to_body = np.array([[c, s], [-s, c]])

        def body(rows: np.ndarray) -> np.ndarray:
            out = rows.copy()
            out[:, :2] = (rows[:, :2] - odom.position) @ to_body.T
            out[:, 2] = rows[:, 2] - odom.yaw
            out[:, 5:7] = rows[:, 5:7] @ to_body.T
            return out

        peds, cars = body(peds), body(cars)
        aim = to_body @ (subgoal - odom.position)  # body-frame direction of the sub-goal
        aim_dist = float(np.hypot(*aim))
        v0 = np.array([odom.velocity[0], odom.velocity[1], odom.yaw_rate])
        cands = np.unique(np.vstack([self.grid, np.clip(self._prev_command, self.low,
                                                        self.high)]), axis=0)
        pos, yaw = self.rollouts(cands, v0)  # (C, T, 2), (C, T)

        # clearances (C, T) to the moving objects and to the static map
        d_ped = predicted_clearance(pos, np.ascontiguousarray(peds), self.times) \
            - cfg.robot_radius
        # vehicles over the longer vehicle_horizon, the robot held at each rollout's end
        held = np.concatenate([pos, np.repeat(pos[:, -1:], len(self.hold_times), 1)], 1)
        # two hypotheses of each turning car: it keeps turning (CTRV) or straightens out
        # (constant velocity: a car leaving a roundabout); a rollout must clear both
        turning = np.abs(cars[:, 7]) > 1e-6
        straight = cars[turning].copy()
        straight[:, 7] = 0.0
        hypotheses = np.ascontiguousarray(np.vstack([cars, straight]))
        d_car_all = predicted_clearance(held, hypotheses, self.vehicle_times) - cfg.robot_radius
        d_car = d_car_all[:, :len(self.times)].copy()
        late = (d_car_all[:, len(self.times):] < cfg.vehicle_margin).any(1)
        d_car[late, -1] = np.minimum(d_car[late, -1], -1.0)  # unsafe at the horizon's end
        res = self.bev_resolution
        # the footprint's outline at every rollout pose against the signed distance read
        # between pixel centres (the robot's box, not its disc: a gap narrower than
        # 2 robot_radius but wider than the body is passable)
        d_static = footprint_clearance(sdf, res, self.outline, pos, yaw)  # (C, T)
        soon = self.times <= cfg.pedestrian_horizon + 1e-9
        wall = d_static < cfg.static_margin  # (C, T)
        hit = ((soon & (d_ped < cfg.pedestrian_margin)) | (d_car < cfg.vehicle_margin)
               | (wall & (self.times <= cfg.static_horizon + 1e-9)))  # (C, T)
        first_hit = np.where(hit.any(1), hit.argmax(1), len(self.times))
        # a later contact with the static map cuts the rollout short: the robot, deciding
        # again every period, would stop there; it is scored from its last free step
        n_t = len(self.times)
        cut = np.where(wall.any(1), wall.argmax(1), n_t)  # steps before the first contact
        pos = np.concatenate([np.zeros((len(cands), 1, 2)), pos], 1)[np.arange(len(cands)), cut]
        yaw = np.concatenate([np.zeros((len(cands), 1)), yaw], 1)[np.arange(len(cands)), cut]
        rows, cols = pixel_index(pos, sdf.shape, res)
        before = np.arange(n_t) < cut[:, None]  # (C, T) the steps a rollout keeps

        # costs
        # progress: path length over the BEV's free space (a wavefront from the target,
        # Nav2 DWB's goal-distance critic) from the rollout's end to the target, over the
        # reach of the fastest rollout; Euclidean where the wavefront does not reach
        reach = max(float(self.high[0]), 1e-3) * cfg.horizon
        unit = aim / aim_dist if aim_dist > 1e-9 else np.array([1.0, 0.0])
        target = unit * max(aim_dist, cfg.lookahead)  # no braking for the goal (it ends)
        ti, tj = (int(i) for i in pixel_index(target, sdf.shape, res))
        passable = sdf >= self.half_width  # the body fits, walking straight
        passable[ti, tj] = True
        path = geodesic(passable, ti, tj)[rows, cols] * res
        end = pos
        # the ends' offsets within their pixels and beyond the map's border, straight
        h, w = sdf.shape
        inside = np.column_stack([(0.5 * h - rows - 0.5) * res, (0.5 * w - cols - 0.5) * res])
        euclid = np.hypot(*(target - end).T)
        path = np.where(np.isfinite(path), path + np.hypot(*(end - inside).T), euclid + reach)
        progress = path / reach
        heading = np.abs(np.angle(np.exp(1j * (math.atan2(unit[1], unit[0]) - yaw))))
        heading = heading / math.pi  # the end's yaw against the sub-goal's direction
        comfort = max(cfg.comfort_distance, 1e-6)

        def crowding(d: np.ndarray, keep: np.ndarray | None = None) -> np.ndarray:
            c = np.clip(1.0 - d / comfort, 0.0, None) ** 2
            if keep is None:
                return c.mean(1)
            return np.where(keep, c, 0.0).sum(1) / np.maximum(keep.sum(1), 1)

        span = np.where(self.high > self.low, self.high - self.low, 1.0)
        smooth = (((cands - self._prev_command) / span) ** 2).sum(1)
        cost = (cfg.w_progress * progress + cfg.w_heading * heading
                + comfort_scale * (cfg.w_clearance * (crowding(d_ped) + crowding(d_car))
                                   + cfg.w_static * crowding(d_static, before))
                + cfg.w_smooth * smooth
                + cfg.w_lateral * np.abs(cands[:, 1]) / span[1])
        cost = np.where(np.isfinite(cost), cost, np.inf)
        safe = first_hit == len(self.times)
        if safe.any():
            best = int(np.argmin(np.where(safe, cost, np.inf)))
        else:
            latest = first_hit == first_hit.max()
            best = int(np.argmin(np.where(latest, cost, np.inf)))
            reasons.append('no safe command: the latest first contact')
        command = np.clip(cands[best], self.low, self.high)
        self._prev_command = command
        return Decision(command, self._say(reasons), safe=bool(safe[best]))

