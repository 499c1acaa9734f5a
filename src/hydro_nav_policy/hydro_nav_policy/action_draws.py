"""Seeded draws from a policy's action distribution, the same in evaluation and deployment.

PPO trains the sampled policy; the mode of a broad distribution over a grid of moves can be
a move it would seldom draw (a policy cloned with early stopping hesitated by its mode and
succeeded by its draws). A draw here is fixed by a generator seeded with (sample seed,
episode seed): ``evaluation.PolicyAgent`` seeds it with the scenario's seed, ``policy_node``
with the episode seed ``sim_node`` uses, so a deployed episode draws what the evaluated one
drew.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch as th


def episode_generator(sample_seed: int, episode_seed: int) -> np.random.Generator:
    """The generator of one episode's draws."""
    return np.random.default_rng([sample_seed, episode_seed])


def draw_categorical(probs: th.Tensor, rng: np.random.Generator) -> np.ndarray:
    """One index drawn with the (masked) probabilities ``probs`` (one row), as a 0-d array."""
    p = probs.reshape(-1).double().cpu().numpy()
    return np.asarray(rng.choice(len(p), p=p / p.sum()))


def draw_gaussian(mean: th.Tensor, std: th.Tensor, space: gym.spaces.Box,
                  rng: np.random.Generator) -> np.ndarray:
    """mean + std * N(0, 1), clipped to ``space`` (a diagonal Gaussian policy's draw)."""
    mean = mean.reshape(space.shape).cpu().numpy()
    std = np.broadcast_to(std.reshape(-1).cpu().numpy(), mean.shape)
    return np.clip(mean + std * rng.standard_normal(mean.shape),
                   space.low, space.high).astype(space.dtype)
