"""The humanoid agent's kinematics: state s = {p, v, omega, o, b} (paper Sec. III-A).

Commands are body frame (v_forward, v_lateral, yaw_rate), REP-103. Each step clips the
command to the speed limits, moves the body-frame velocity and the yaw rate towards it no
faster than the acceleration limits, integrates the yaw and then the position on the
mid-step heading. The orientation o is the agent's own (it can walk sideways while facing
forward); its box changes with gait and twist by the pedestrians' rule (``posture``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hydro_crowd_sim.core.posture import advance_gait, posture_box, twist_of
from hydro_crowd_sim.core.state import AgentData
from hydro_msgs_py.params import bounded, check_ranges, config_dir, load_params


@dataclass(frozen=True)
class RobotParams:
    """Command and acceleration limits, rest box and gait (``config/robot.yaml``)."""

    max_forward_speed: float = bounded(1.5, 0.1, 5.0)  # m/s
    max_backward_speed: float = bounded(0.5, 0.0, 5.0)  # m/s
    max_lateral_speed: float = bounded(0.5, 0.0, 5.0)  # m/s
    max_yaw_rate: float = bounded(1.5, 0.1, 10.0)  # rad/s
    max_forward_accel: float = bounded(1.5, 0.1, 20.0)  # m/s^2
    max_lateral_accel: float = bounded(1.0, 0.1, 20.0)  # m/s^2
    max_yaw_accel: float = bounded(4.0, 0.1, 50.0)  # rad/s^2
    rest_depth: float = bounded(0.3, 0.05, 2.0)  # b_x, m
    rest_width: float = bounded(0.5, 0.05, 2.0)  # b_y, m
    rest_height: float = bounded(1.6, 0.1, 3.0)  # b_z, m
    stride_length: float = bounded(1.2, 0.2, 3.0)  # m per gait cycle
    stride_depth_gain: float = bounded(0.3, 0.0, 2.0)
    shoulder_narrow: float = bounded(0.1, 0.0, 0.9)
    gait_bob: float = bounded(0.03, 0.0, 0.3)
    reference_speed: float = bounded(1.2, 0.1, 5.0)  # m/s

    def __post_init__(self) -> None:
        check_ranges(self, 'RobotParams.')

    @classmethod
    def load(cls, path: str | Path | None = None) -> RobotParams:
        """Load from YAML (default ``config/robot.yaml``)."""
        return load_params(cls, path or config_dir() / 'robot.yaml')

    @property
    def rest_box(self) -> np.ndarray:
        """(b_x, b_y, b_z) at rest."""
        return np.array([self.rest_depth, self.rest_width, self.rest_height])

    @property
    def top_speed(self) -> float:
        """The largest speed a command can reach (m/s)."""
        return float(np.hypot(max(self.max_forward_speed, self.max_backward_speed),
                              self.max_lateral_speed))  # fmt: skip


def _rot(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s], [s, c]])


class HumanoidAgent:
    """The agent: an ``AgentData`` state plus its gait phase, stepped by body-frame commands."""

    def __init__(self, params: RobotParams) -> None:
        self.params = params
        self.data = AgentData(box=params.rest_box, rest_box=params.rest_box)
        self.gait_phase = 0.0

    def reset(self, x: float, y: float, yaw: float) -> None:
        """Standing still at (x, y) facing ``yaw``, rest posture."""
        self.data = AgentData(
            position=np.array([x, y], dtype=np.float64),
            yaw=float(yaw),
            box=self.params.rest_box,
            rest_box=self.params.rest_box,
        )
        self.gait_phase = 0.0

    def clip_command(self, command: np.ndarray) -> np.ndarray:
        """The command (v_forward, v_lateral, yaw_rate) clipped to the speed limits."""
        p = self.params
        cmd = np.asarray(command, dtype=np.float64).reshape(3)
        if not np.isfinite(cmd).all():
            raise ValueError(f'command: non-finite value in {cmd!r}')
        # min / max of floats: np.clip's values at a fraction of its cost on scalars
        return np.array([
            min(max(cmd[0], -p.max_backward_speed), p.max_forward_speed),
            min(max(cmd[1], -p.max_lateral_speed), p.max_lateral_speed),
            min(max(cmd[2], -p.max_yaw_rate), p.max_yaw_rate),
        ])  # fmt: skip

    def body_velocity(self) -> np.ndarray:
        """Current (v_forward, v_lateral) in the body frame."""
        return _rot(self.data.yaw).T @ self.data.velocity

    def step(self, command: np.ndarray, dt: float) -> None:
        """Advance by ``dt`` under ``command`` (body frame), in place."""
        if not dt > 0.0:
            raise ValueError(f'dt: must be > 0, got {dt}')
        p, s = self.params, self.data
        cmd = self.clip_command(command)
        vb = self.body_velocity()
        dv_max = np.array([p.max_forward_accel, p.max_lateral_accel]) * dt
        vb = vb + np.minimum(np.maximum(cmd[:2] - vb, -dv_max), dv_max)
        w = s.yaw_rate + float(min(max(cmd[2] - s.yaw_rate, -p.max_yaw_accel * dt),
                                   p.max_yaw_accel * dt))  # fmt: skip
        mid = s.yaw + 0.5 * w * dt
        s.position = s.position + (_rot(mid) @ vb) * dt
        s.yaw = float((s.yaw + w * dt + np.pi) % (2 * np.pi) - np.pi)
        s.yaw_rate = w
        s.velocity = _rot(s.yaw) @ vb
        speed = float(np.hypot(*vb))
        self.gait_phase = advance_gait(self.gait_phase, speed, p.stride_length, dt)
        tw = twist_of(s.yaw, s.velocity[0], s.velocity[1], p.reference_speed)
        s.box = np.array(posture_box(
            p.rest_depth, p.rest_width, p.rest_height, speed, self.gait_phase, tw,
            p.reference_speed, p.stride_depth_gain, p.shoulder_narrow, p.gait_bob,
        ))  # fmt: skip

    def box_row(self) -> np.ndarray:
        """The agent's box as a collision row [cx, cy, yaw, b_x/2, b_y/2]."""
        s = self.data
        return np.array([s.position[0], s.position[1], s.yaw, 0.5 * s.box[0], 0.5 * s.box[1]])
