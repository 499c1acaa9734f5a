"""The reward: Eq. 2 exactly (profile ``paper``) or the ``default`` profile that never prefers
a crash.

It lives in the simulator core because the simulator node reports it on ``/sim/step`` and the
simulator package may not import ``hydro_nav_policy`` (dependencies point nav_policy ->
crowd_sim -> msgs); the Gymnasium env imports it from here.
Progress s is the arc length of the agent's projection onto the route
(``hydro_msgs_py.route.project``), never the straight distance to the goal (which rewards
walking into the building between).

``paper`` (Eq. 2, per step): r = -2 on a pedestrian collision, -0.5 on any other collision,
+100 on success, and otherwise alpha |v - v*| when the agent's speed is outside
v* +- tolerance ("too fast or too slow"), alpha < 0. ``progress_weight`` w > 0 adds
w (s_t - s_{t-1}), a potential-based shaping term (Ng et al., 1999); 0 (Eq. 2) by default
(the default profile's default w is 1 per m).

``default``: per step alpha min(|v - v*|, v*) dt outside the tolerance (a rate: the episode's
total does not depend on the step duration dt; saturated at standing still's v*) plus
w (s_t - s_{t-1}) (potential-based: it telescopes to w (s_T - s_0), within [-w R, w R] for a
route of length R), and on the terminal step, with P = |alpha| v* (L + dt) (the most any
episode of time limit L can lose to the speed term) and margin m:

- collision with something other than a pedestrian: -(P + w R + m); with a pedestrian: one m
  less;
- success: P + 2 w R + m; timeout: nothing.

So (``terminal_rewards``) any episode that ends in a collision returns at most -P - m, less
than standing still until the time limit (>= -P), and any success at least w R + m, more than
any failure (a timeout returns at most w R).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

PEDESTRIAN_COLLISION = -2.0
OTHER_COLLISION = -0.5
SUCCESS = 100.0
PROFILES = ('paper', 'default')


@dataclass(frozen=True)
class RewardConfig:
    """The reward's profile and weights (paper: alpha = -0.1, no progress term)."""

    profile: str = 'default'  # 'paper' (Eq. 2 exactly) or 'default' (module docstring)
    alpha: float = -0.1
    v_star: float = 1.0  # desired speed, m/s
    speed_tolerance: float = 0.2  # m/s around v* with no speed penalty
    #: w of the potential-based progress term along the route; None: the profile's (paper 0,
    #: default 1 per m)
    progress_weight: float | None = None
    margin: float = 1.0  # m of the default profile's terminal rewards

    def __post_init__(self) -> None:
        if self.profile not in PROFILES:
            raise ValueError(f'reward.profile: {self.profile!r} is not one of {list(PROFILES)}')
        if self.progress_weight is None:
            object.__setattr__(self, 'progress_weight', 0.0 if self.profile == 'paper' else 1.0)
        checks = {
            'alpha': (-100.0, 0.0, self.alpha),
            'v_star': (0.0, 10.0, self.v_star),
            'speed_tolerance': (0.0, 10.0, self.speed_tolerance),
            'progress_weight': (0.0, 100.0, self.progress_weight),
            'margin': (0.0, 1000.0, self.margin),
        }
        for name, (lo, hi, value) in checks.items():
            positive = name in ('v_star', 'margin')
            if isinstance(value, bool) or not isinstance(value, int | float) or not (
                    lo <= value <= hi) or (positive and value == 0.0):
                raise ValueError(f'reward.{name}: {value!r} is outside the allowed range '
                                 f'[{lo}, {hi}]' + (' (and > 0)' if positive else ''))

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RewardConfig:
        unknown = set(data) - set(cls.__dataclass_fields__)
        if unknown:
            raise ValueError(f'reward: unknown key(s) {sorted(unknown)}; allowed: '
                             f'{sorted(cls.__dataclass_fields__)}')
        return cls(**data)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class EpisodeBounds:
    """What the default profile's terminal rewards are derived from: the scenario's time
    limit L (s), its route length R (m) and the duration dt of one step (s)."""

    time_limit: float
    route_length: float
    dt: float

    def __post_init__(self) -> None:
        for name in ('time_limit', 'route_length', 'dt'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0) or (name == 'dt' and value == 0):
                raise ValueError(f'{name}: must be a finite number >= 0 (dt > 0), got {value!r}')


def terminal_rewards(config: RewardConfig, bounds: EpisodeBounds) -> tuple[float, float, float]:
    """(success, pedestrian collision, other collision) rewards of ``config``'s profile."""
    if config.profile == 'paper':
        return SUCCESS, PEDESTRIAN_COLLISION, OTHER_COLLISION
    speed = abs(config.alpha) * config.v_star * (bounds.time_limit + bounds.dt)
    progress = config.progress_weight * bounds.route_length
    other = -(speed + progress + config.margin)
    return speed + 2.0 * progress + config.margin, other - config.margin, other


def step_reward(config: RewardConfig, collision: str | None, success: bool, speed: float,
                progress_before: float, progress_after: float, bounds: EpisodeBounds) -> float:
    """The reward of one step of ``bounds.dt`` s (module docstring): collision kind (None:
    none), success, the agent's speed (m/s) and its progress along the route before and after
    the step (m)."""
    win, ped, other = terminal_rewards(config, bounds)
    deviation = abs(speed - config.v_star)
    slow_or_fast = deviation > config.speed_tolerance
    if config.profile == 'paper':
        if collision == 'pedestrian':
            reward = ped
        elif collision is not None:
            reward = other
        elif success:
            reward = win
        else:
            reward = config.alpha * deviation if slow_or_fast else 0.0
    else:
        reward = (ped if collision == 'pedestrian' else other if collision is not None
                  else win if success else 0.0)
        if slow_or_fast:
            reward += config.alpha * min(deviation, config.v_star) * bounds.dt
    if config.progress_weight:
        reward += config.progress_weight * (progress_after - progress_before)
    if not math.isfinite(reward):
        raise ValueError(f'non-finite reward from speed {speed} and progress '
                         f'{progress_before}, {progress_after}')
    return reward
