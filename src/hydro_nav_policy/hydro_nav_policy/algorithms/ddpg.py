"""HydroDDPG: upstream ``stable_baselines3`` DDPG with Hydrodynamics Regularization (Eq. 11).

Upstream DDPG has no train() of its own (it is TD3.train with policy_delay=1), so HydroDDPG
takes HydroTD3's: the term enters the actor loss on ``self.actor(obs)`` (forward hook).
"""

from __future__ import annotations

from typing import ClassVar

from gymnasium import spaces
from stable_baselines3 import DDPG

from hydro_nav_policy.algorithms.mixin import HydroRegMixin
from hydro_nav_policy.algorithms.td3 import HydroTD3


class HydroDDPG(HydroRegMixin, DDPG):
    """DDPG + L_speed + L_posture; ``hydro_reg`` / ``action_map`` kwargs, saved with the model."""

    hydro_output_module: ClassVar[str | None] = "actor"
    hydro_action_spaces: ClassVar[tuple[type[spaces.Space], ...]] = (spaces.Box,)

    train = HydroTD3.train
