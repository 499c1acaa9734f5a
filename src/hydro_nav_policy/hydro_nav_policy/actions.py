"""The one mapping from SB3 actions to the commanded body-frame velocity.

A command is (v_forward, v_lateral, yaw_rate) in m/s, m/s, rad/s (REP-103 body frame, the
``/cmd_vel`` contract). Continuous actions live in Box([-1, 1]^3) and are mapped affinely onto
[low, high] per component; discrete actions index a grid n_fwd x n_lat x n_yaw of the same
ranges (index = (i_fwd * n_lat + i_lat) * n_yaw + i_yaw). The torch functions are
differentiable and are what the regularizer uses.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, lru_cache
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th

COMPONENTS: tuple[str, ...] = ("v_forward", "v_lateral", "yaw_rate")


@dataclass(frozen=True)
class ActionMap:
    """Velocity ranges and the discrete grid size. Validated on construction."""

    v_forward: tuple[float, float] = (-0.5, 1.5)
    v_lateral: tuple[float, float] = (-0.5, 0.5)
    yaw_rate: tuple[float, float] = (-1.0, 1.0)
    n_forward: int = 5
    n_lateral: int = 3
    n_yaw: int = 5

    def __post_init__(self) -> None:
        for name in COMPONENTS:
            low, high = getattr(self, name)
            if not (np.isfinite(low) and np.isfinite(high) and low < high):
                raise ValueError(f"{name} must be a finite range (low, high) with low < high, "
                                 f"got {(low, high)}")
            object.__setattr__(self, name, (float(low), float(high)))
        for name in ("n_forward", "n_lateral", "n_yaw"):
            n = getattr(self, name)
            if not isinstance(n, int | np.integer) or not 1 <= n <= 101:
                raise ValueError(f"{name} must be an integer in [1, 101], got {n!r}")

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ActionMap:
        """Build from a YAML mapping; unknown keys are an error."""
        unknown = set(data) - set(cls.__dataclass_fields__)
        if unknown:
            raise ValueError(f"unknown action keys {sorted(unknown)}")
        kwargs = {k: tuple(v) if k in COMPONENTS else v for k, v in data.items()}
        return cls(**kwargs)

    # --- spaces -----------------------------------------------------------------------------
    def box_space(self) -> gym.spaces.Box:
        """The continuous action space, Box([-1, 1]^3)."""
        return gym.spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)

    def discrete_space(self) -> gym.spaces.Discrete:
        """The discrete action space over the velocity grid."""
        return gym.spaces.Discrete(self.n_discrete)

    @property
    def n_discrete(self) -> int:
        """Number of grid cells n_fwd * n_lat * n_yaw."""
        return self.n_forward * self.n_lateral * self.n_yaw

    @cached_property
    def low(self) -> np.ndarray:
        """(3,) lower limits."""
        return np.array([getattr(self, c)[0] for c in COMPONENTS])

    @cached_property
    def high(self) -> np.ndarray:
        """(3,) upper limits."""
        return np.array([getattr(self, c)[1] for c in COMPONENTS])

    @cached_property
    def grid(self) -> np.ndarray:
        """(n_discrete, 3) command of every discrete action."""
        axes = [np.linspace(lo, hi, n) if n > 1 else np.array([0.5 * (lo + hi)])
                for lo, hi, n in zip(self.low, self.high,
                                     (self.n_forward, self.n_lateral, self.n_yaw), strict=True)]
        f, lat, y = np.meshgrid(*axes, indexing="ij")
        return np.stack([f.ravel(), lat.ravel(), y.ravel()], -1)

    # --- numpy ------------------------------------------------------------------------------
    def box_to_velocity(self, action: np.ndarray) -> np.ndarray:
        """(..., 3) action in [-1, 1] (clipped) -> (..., 3) command."""
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        return self.low + 0.5 * (a + 1.0) * (self.high - self.low)

    def velocity_to_box(self, velocity: np.ndarray) -> np.ndarray:
        """Inverse of ``box_to_velocity`` (clipped to the limits)."""
        v = np.clip(np.asarray(velocity, dtype=np.float64), self.low, self.high)
        return 2.0 * (v - self.low) / (self.high - self.low) - 1.0

    def command_of(self, action: Any, action_space: str) -> np.ndarray:
        """The (3,) body-frame command of one SB3 action of the 'discrete' or 'continuous'
        action space (what the env and the policy node both execute)."""
        if action_space == "discrete":
            return self.discrete_to_velocity(int(np.asarray(action).reshape(())))
        return self.box_to_velocity(np.asarray(action, dtype=np.float64).reshape(3))

    def discrete_to_velocity(self, index: np.ndarray | int) -> np.ndarray:
        """Grid index (...) -> (..., 3) command."""
        idx = np.asarray(index, dtype=np.int64)
        if np.any((idx < 0) | (idx >= self.n_discrete)):
            raise ValueError(f"discrete action must be in [0, {self.n_discrete - 1}]")
        return self.grid[idx]

    def velocity_to_discrete(self, velocity: np.ndarray) -> np.ndarray:
        """(..., 3) command -> index of the nearest grid cell (per component)."""
        v = np.clip(np.asarray(velocity, dtype=np.float64), self.low, self.high)
        counts = np.array([self.n_forward, self.n_lateral, self.n_yaw])
        frac = (v - self.low) / (self.high - self.low)
        i = np.clip(np.rint(frac * (counts - 1)), 0, counts - 1).astype(np.int64)
        return (i[..., 0] * self.n_lateral + i[..., 1]) * self.n_yaw + i[..., 2]

    # --- torch (differentiable) ------------------------------------------------------------
    def box_to_velocity_torch(self, action: th.Tensor) -> th.Tensor:
        """Differentiable affine map of the actor's (..., 3) output to the command (no clip)."""
        centre, half, _ = _torch_constants(self, action.dtype, action.device)
        return th.addcmul(centre, action, half)

    def expected_velocity_torch(self, probs: th.Tensor) -> th.Tensor:
        """E[command] under (..., n_discrete) action probabilities: probs @ grid."""
        return probs @ _torch_constants(self, probs.dtype, probs.device)[2]


@lru_cache(maxsize=32)
def _torch_constants(action_map: ActionMap, dtype: th.dtype, device: th.device
                     ) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
    """(centre, half range, grid) as tensors, cached: the map is called every update."""
    kw = {"dtype": dtype, "device": device}
    return (th.as_tensor(0.5 * (action_map.high + action_map.low), **kw),
            th.as_tensor(0.5 * (action_map.high - action_map.low), **kw),
            th.as_tensor(action_map.grid, **kw))
