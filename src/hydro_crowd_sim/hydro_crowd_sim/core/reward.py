"""The reward of Eq. 2, with an optional potential-based progress term (off for the paper).

It lives in the simulator core because the simulator node reports it on ``/sim/step`` and the
simulator package may not import ``hydro_nav_policy`` (dependencies point nav_policy ->
crowd_sim -> msgs); ``hydro_nav_policy.reward`` re-exports it for the Gymnasium env.

r = -2 on a pedestrian collision, -0.5 on any other collision, +100 on success, and otherwise
alpha |v - v*| when the agent's speed is outside v* +- tolerance ("too fast or too slow"),
alpha < 0. ``progress_weight`` > 0 adds w (d_{t-1} - d_t), d the distance to the goal: a
potential-based shaping term (Ng et al., 1999) that leaves optimal policies unchanged.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

PEDESTRIAN_COLLISION = -2.0
OTHER_COLLISION = -0.5
SUCCESS = 100.0


@dataclass(frozen=True)
class RewardConfig:
    """Eq. 2's weights (paper: alpha = -0.1)."""

    alpha: float = -0.1
    v_star: float = 1.0  # desired speed, m/s
    speed_tolerance: float = 0.2  # m/s around v* with no speed penalty
    progress_weight: float = 0.0  # potential-based progress term, off for the paper's numbers

    def __post_init__(self) -> None:
        checks = {
            'alpha': (-100.0, 0.0, self.alpha),
            'v_star': (0.0, 10.0, self.v_star),
            'speed_tolerance': (0.0, 10.0, self.speed_tolerance),
            'progress_weight': (0.0, 100.0, self.progress_weight),
        }
        for name, (lo, hi, value) in checks.items():
            if isinstance(value, bool) or not isinstance(value, int | float) or not (
                    lo <= value <= hi) or (name == 'v_star' and value == 0.0):
                raise ValueError(f'reward.{name}: {value!r} is outside the allowed range '
                                 f'[{lo}, {hi}]' + (' (and > 0)' if name == 'v_star' else ''))

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RewardConfig:
        unknown = set(data) - set(cls.__dataclass_fields__)
        if unknown:
            raise ValueError(f'reward: unknown key(s) {sorted(unknown)}; allowed: '
                             f'{sorted(cls.__dataclass_fields__)}')
        return cls(**data)

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


def step_reward(config: RewardConfig, collision: str | None, success: bool, speed: float,
                goal_distance_before: float, goal_distance_after: float) -> float:
    """Eq. 2 for one step (plus the progress term when enabled)."""
    if collision == 'pedestrian':
        reward = PEDESTRIAN_COLLISION
    elif collision is not None:
        reward = OTHER_COLLISION
    elif success:
        reward = SUCCESS
    elif abs(speed - config.v_star) > config.speed_tolerance:
        reward = config.alpha * abs(speed - config.v_star)
    else:
        reward = 0.0
    if config.progress_weight:
        reward += config.progress_weight * (goal_distance_before - goal_distance_after)
    if not math.isfinite(reward):
        raise ValueError(f'non-finite reward from speed {speed} and goal distances '
                         f'{goal_distance_before}, {goal_distance_after}')
    return reward
