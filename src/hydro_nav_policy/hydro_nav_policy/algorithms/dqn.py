# ruff: noqa: E501, N812
"""HydroDQN: upstream ``stable_baselines3`` DQN with Hydrodynamics Regularization.

``train()`` is DQN.train copied verbatim (the installed, pinned version) by
scripts/generate_hydro_algorithms.py; the only additions are the blocks marked
``# >>> hydro-reg`` (Eq. 11). The term enters the TD loss, as a term on softmax(Q / tau) over the Q-values of ``q_net(obs)``.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.dqn import DQN
from torch.nn import functional as F

from hydro_nav_policy.algorithms.mixin import HydroRegMixin


class HydroDQN(HydroRegMixin, DQN):
    """DQN + L_speed + L_posture; ``hydro_reg`` / ``action_map`` kwargs (saved)."""

    hydro_output_module: ClassVar[str | None] = None
    hydro_action_spaces: ClassVar[tuple[type[spaces.Space], ...]] = (spaces.Discrete,)

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        # Switch to train mode (this affects batch norm / dropout)
        self.policy.set_training_mode(True)
        # Update learning rate according to schedule
        self._update_learning_rate(self.policy.optimizer)

        losses = []
        for _ in range(gradient_steps):
            # Sample replay buffer
            replay_data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)  # type: ignore[union-attr]
            # For n-step replay, discount factor is gamma**n_steps (when no early termination)
            discounts = replay_data.discounts if replay_data.discounts is not None else self.gamma

            with th.no_grad():
                # Compute the next Q-values using the target network
                next_q_values = self.q_net_target(replay_data.next_observations)
                # Follow greedy policy: use the one with the highest value
                next_q_values, _ = next_q_values.max(dim=1)
                # Avoid potential broadcast issue
                next_q_values = next_q_values.reshape(-1, 1)
                # 1-step TD target
                target_q_values = replay_data.rewards + (1 - replay_data.dones) * discounts * next_q_values

            # Get current Q-values estimates
            current_q_values = self.q_net(replay_data.observations)
            # >>> hydro-reg
            # the softmax(Q / tau) policy over the Q-values just computed
            hydro_loss = self._hydro.from_q_values(current_q_values, replay_data.observations) if self.hydro_reg.enabled else None
            # <<< hydro-reg

            # Retrieve the q-values for the actions from the replay buffer
            current_q_values = th.gather(current_q_values, dim=1, index=replay_data.actions.long())

            # Compute Huber loss (less sensitive to outliers)
            loss = F.smooth_l1_loss(current_q_values, target_q_values)
            losses.append(loss.item())
            # >>> hydro-reg
            if hydro_loss is not None:  # Eq. 11
                loss = loss + hydro_loss
            # <<< hydro-reg

            # Optimize the policy
            self.policy.optimizer.zero_grad()
            loss.backward()
            # Clip gradient norm
            th.nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm)
            self.policy.optimizer.step()

        # Increase update counter
        self._n_updates += gradient_steps

        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/loss", np.mean(losses))
        # >>> hydro-reg
        self._hydro.flush(self.logger)
        # <<< hydro-reg
