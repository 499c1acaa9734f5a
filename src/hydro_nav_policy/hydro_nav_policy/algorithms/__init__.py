"""Regularized versions of the eleven SB3 / sb3-contrib algorithms, and their registry.

``ALGORITHMS`` maps a lower-case name ("ppo", "sac", ...) to the regularized class;
``BY_UPSTREAM`` maps the upstream class to it; ``UPSTREAM`` maps the name to upstream.

Where L_speed + L_posture enters (Eq. 11), on tensors train() already computes:

============  ============================================================================
DQN, QR-DQN  added to the TD / quantile loss, on softmax(Q / tau) of the all-action Q-values
             of ``q_net(obs)`` (QR-DQN: the quantile mean) before the gather
SAC, TQC     added to the actor loss, on ``actions_pi`` (the reparameterized sample)
TD3, DDPG    added to the (delayed) actor loss, on ``actor(obs)`` of the actor-loss line
PPO, A2C     added to the loss, on the ``action_net`` output of evaluate_actions (Gaussian
             mean or logits)
RecurrentPPO the same, averaged over unpadded samples (``mask``)
MaskablePPO  the same, on the logits masked with the rollout's action masks
TRPO         subtracted from the surrogate objective (its gradient and the line search)
============  ============================================================================
"""

from __future__ import annotations

from sb3_contrib import QRDQN, TQC, TRPO, MaskablePPO, RecurrentPPO
from stable_baselines3 import A2C, DDPG, DQN, PPO, SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm

from hydro_nav_policy.algorithms.a2c import HydroA2C
from hydro_nav_policy.algorithms.ddpg import HydroDDPG
from hydro_nav_policy.algorithms.dqn import HydroDQN
from hydro_nav_policy.algorithms.maskable_ppo import HydroMaskablePPO
from hydro_nav_policy.algorithms.mixin import HydroRegMixin
from hydro_nav_policy.algorithms.ppo import HydroPPO
from hydro_nav_policy.algorithms.qrdqn import HydroQRDQN
from hydro_nav_policy.algorithms.recurrent_ppo import HydroRecurrentPPO
from hydro_nav_policy.algorithms.sac import HydroSAC
from hydro_nav_policy.algorithms.td3 import HydroTD3
from hydro_nav_policy.algorithms.tqc import HydroTQC
from hydro_nav_policy.algorithms.trpo import HydroTRPO

ALGORITHMS: dict[str, type[BaseAlgorithm]] = {
    "dqn": HydroDQN,
    "ppo": HydroPPO,
    "sac": HydroSAC,
    "a2c": HydroA2C,
    "ddpg": HydroDDPG,
    "td3": HydroTD3,
    "qrdqn": HydroQRDQN,
    "trpo": HydroTRPO,
    "tqc": HydroTQC,
    "recurrent_ppo": HydroRecurrentPPO,
    "maskable_ppo": HydroMaskablePPO,
}

UPSTREAM: dict[str, type[BaseAlgorithm]] = {
    "dqn": DQN,
    "ppo": PPO,
    "sac": SAC,
    "a2c": A2C,
    "ddpg": DDPG,
    "td3": TD3,
    "qrdqn": QRDQN,
    "trpo": TRPO,
    "tqc": TQC,
    "recurrent_ppo": RecurrentPPO,
    "maskable_ppo": MaskablePPO,
}

BY_UPSTREAM: dict[type[BaseAlgorithm], type[BaseAlgorithm]] = {
    UPSTREAM[name]: cls for name, cls in ALGORITHMS.items()
}

__all__ = [
    "ALGORITHMS",
    "BY_UPSTREAM",
    "UPSTREAM",
    "HydroA2C",
    "HydroDDPG",
    "HydroDQN",
    "HydroMaskablePPO",
    "HydroPPO",
    "HydroQRDQN",
    "HydroRecurrentPPO",
    "HydroRegMixin",
    "HydroSAC",
    "HydroTD3",
    "HydroTQC",
    "HydroTRPO",
]
