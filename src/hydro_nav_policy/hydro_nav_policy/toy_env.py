"""A task-free Dict-observation env that exercises the regularizer: the algorithm tests and
``scripts/bench_regularization.py`` (which times updates on it), so it ships with the package.

Observation: ``"features"`` (what the network sees: i.i.d. normal features, sized like the real
FE(g) + FE(m) + p) and ``"hydro"`` (built with ``build_hydro_obs`` from a random perception
whose fluid-element prediction is a known constant ``target_velocity``: constant boxes and zero
yaw rate give v_Deform = v_Rotate = 0, so v_hat = v_Trans = the agent velocity). The reward is
0, so in training the regularizer is the only signal: the commanded velocity should move to
the target.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from hydro_nav_policy.actions import ActionMap
from hydro_nav_policy.hydro_obs import HYDRO_KEY, HydroObsLayout, build_hydro_obs
from hydro_nav_policy.hydrodynamics import Perception

AGENT_BOX = np.array([0.4, 0.6, 1.2])


class ToyHydroEnv(gym.Env):
    """Random features + a "hydro" key with v_hat = ``target_velocity``; zero reward."""

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012 (gymnasium's attribute)

    def __init__(self, n_features: int = 8, discrete: bool = False,
                 action_map: ActionMap | None = None, layout: HydroObsLayout | None = None,
                 target_velocity: tuple[float, float, float] = (1.0, 0.2, 0.0),
                 n_pedestrians: int = 4, episode_length: int = 32, dt: float = 0.1) -> None:
        self.action_map = action_map or ActionMap()
        self.layout = layout or HydroObsLayout()
        self.target_velocity = np.asarray(target_velocity, dtype=np.float64)
        self.n_pedestrians = n_pedestrians
        self.episode_length = episode_length
        self.dt = dt
        self.observation_space = gym.spaces.Dict({
            "features": gym.spaces.Box(-np.inf, np.inf, shape=(n_features,), dtype=np.float32),
            HYDRO_KEY: self.layout.space(),
        })
        self.action_space = (self.action_map.discrete_space() if discrete
                             else self.action_map.box_space())
        self._t = 0

    def _obs(self) -> dict[str, np.ndarray]:
        rng = self.np_random
        n = self.n_pedestrians
        perception = Perception(
            agent_box_prev=AGENT_BOX, agent_box=AGENT_BOX, agent_velocity=self.target_velocity,
            agent_yaw_rate=0.0, dt=self.dt,
            ped_position=rng.uniform(-3.0, 3.0, size=(n, 2)) + 0.5,
            ped_velocity=rng.normal(size=(n, 2)),
            ped_box=np.tile(AGENT_BOX, (n, 1)),
            ped_rel_yaw=rng.uniform(-np.pi, np.pi, size=n),
            ped_mask=np.ones(n, dtype=bool),
        )
        features = rng.normal(size=self.observation_space["features"].shape)
        return {"features": features.astype(np.float32),
                HYDRO_KEY: build_hydro_obs(perception, self.layout)}

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[dict[str, np.ndarray], dict]:
        super().reset(seed=seed)
        self._t = 0
        return self._obs(), {}

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict]:
        self._t += 1
        return self._obs(), 0.0, False, self._t >= self.episode_length, {}

    def action_masks(self) -> np.ndarray:
        """All actions allowed except the last (for MaskablePPO)."""
        mask = np.ones(self.action_map.n_discrete, dtype=bool)
        mask[-1] = False
        return mask
