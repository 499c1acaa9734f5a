"""A tiny trained policy for the node and deployed-policy tests (seconds to build; a test helper).

Small random-initialised encoders (seeded ``torch.Generator``), then a regularized PPO (or
SAC) trained for a few hundred steps of ``HydroCrowdNav-v0`` and saved with ``model_io`` and the
env config in its sidecar, exactly as ``scripts/train.py`` saves a real one. It is not a good
policy; it is a real one, so its decisions depend on every input.
"""

from __future__ import annotations

from pathlib import Path

import torch as th

from hydro_nav_policy.algorithms import ALGORITHMS
from hydro_nav_policy.env import EnvConfig, HydroCrowdNavEnv
from hydro_nav_policy.feature_extractor import EncoderSpec, SemanticEncoder, save_encoder
from hydro_nav_policy.model_io import save_model
from hydro_nav_policy.observation import load_sensor_encoders

FEATURES = 8


def tiny_encoder(sensor: str, shape: tuple[int, int], seed: int) -> SemanticEncoder:
    """An untrained encoder with weights drawn from a seeded generator."""
    encoder = SemanticEncoder(EncoderSpec(sensor=sensor, height=shape[0], width=shape[1],
                                          features=FEATURES, channels=(4, 4, 4, 4)))
    gen = th.Generator().manual_seed(seed)
    with th.no_grad():
        for p in encoder.parameters():
            p.copy_(0.3 * th.randn(p.shape, generator=gen))
    return encoder


#: constructor arguments of the tiny models: PPO (on-policy), SAC (off-policy, for the trainer)
TINY_ALGORITHMS = {
    'ppo': {'n_steps': 64, 'batch_size': 32, 'n_epochs': 1},
    'sac': {'buffer_size': 5000, 'learning_starts': 64, 'batch_size': 32},
}


def make_tiny_model(folder: str | Path, env_config: EnvConfig, steps: int = 256,
                    seed: int = 0, image_shape: tuple[int, int] = (64, 64),
                    algorithm: str = 'ppo') -> Path:
    """Train and save a tiny ``algorithm`` ('ppo' or 'sac') in ``folder``; returns the model
    path (``model.zip``)."""
    if algorithm not in TINY_ALGORITHMS:
        raise ValueError(f'algorithm: {algorithm!r} is not one of {list(TINY_ALGORITHMS)}')
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    files = {}
    for k, sensor in enumerate(('fpv', 'bev')):
        files[sensor] = str(folder / f'encoder_{sensor}.pt')
        save_encoder(files[sensor], tiny_encoder(sensor, image_shape, seed + k), {'tiny': True})
    encoders = load_sensor_encoders(files['fpv'], files['bev'])
    env = HydroCrowdNavEnv(env_config, encoders=encoders)
    model = ALGORITHMS[algorithm]('MultiInputPolicy', env, seed=seed,
                                  hydro_reg=env_config.regularization,
                                  action_map=env_config.actions, policy_kwargs={'net_arch': [32]},
                                  **TINY_ALGORITHMS[algorithm])
    model.learn(steps)
    meta_env = env_config.to_dict()
    meta_env['fpv_encoder'], meta_env['bev_encoder'] = files['fpv'], files['bev']
    return save_model(model, folder / 'model.zip', algorithm, {'env': meta_env, 'tiny': True})
