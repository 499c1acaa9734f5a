"""Warm start by imitation: expert actions, returns, behaviour cloning and its use in train()."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch as th
from test_training import CONFIG, encoders, tiny_spec  # noqa: F401 (fixture)

from hydro_nav_policy.actions import ActionMap
from hydro_nav_policy.algorithms import ALGORITHMS
from hydro_nav_policy.imitation import (
    WarmStart,
    behaviour_clone,
    collect_demonstrations,
    discounted_returns,
    expert_action,
    imitation_score,
)
from hydro_nav_policy.model_io import load_model
from hydro_nav_policy.training import make_env, run_spec, train


def test_discounted_returns_stop_at_episode_ends_and_are_unknown_after_the_last():
    rewards = np.array([[1.0, 1.0], [2.0, 1.0], [3.0, 1.0]])
    dones = np.array([[False, False], [True, False], [False, True]])
    returns = discounted_returns(rewards, dones, gamma=0.5)
    assert returns[:, 1] == pytest.approx([1 + 0.5 + 0.25, 1 + 0.5, 1.0])
    assert returns[:2, 0] == pytest.approx([1 + 0.5 * 2, 2.0])
    assert np.isnan(returns[2, 0])  # stream 0's last episode never ended


def test_expert_action_is_the_nearest_allowed_grid_cell():
    amap = ActionMap()
    command = np.array([1.0, 0.0, 0.5])
    index = expert_action(command, amap, 'discrete')
    assert amap.discrete_to_velocity(index) == pytest.approx(command)
    mask = np.ones(amap.n_discrete, dtype=bool)
    mask[index] = False
    other = expert_action(command, amap, 'discrete', mask)
    assert other != index and mask[other]
    dist = np.linalg.norm((amap.grid - command) / (amap.high - amap.low), axis=1)
    assert dist[other] == pytest.approx(np.min(dist[mask]))
    box = expert_action(np.array([5.0, 0.0, -0.5]), amap, 'continuous')
    assert box.dtype == np.float32 and np.all(np.abs(box) <= 1.0)
    assert amap.box_to_velocity(box) == pytest.approx([1.5, 0.0, -0.5])  # clipped to limits


@pytest.mark.parametrize(('kwargs', 'key'), [({'expert': 'nobody'}, 'expert'),
                                             ({'steps': 0}, 'steps'),
                                             ({'epochs': 2.5}, 'epochs'),
                                             ({'learning_rate': 0.0}, 'learning_rate'),
                                             ({'value_weight': -1.0}, 'value_weight')])
def test_a_bad_warm_start_setting_names_its_key(kwargs, key):
    with pytest.raises(ValueError, match=f'warm_start.{key}'):
        WarmStart(**kwargs)


def test_warm_start_settings_reject_unknown_keys():
    warm = WarmStart.from_settings('social_force', {'steps': 10, 'epochs': 3})
    assert (warm.expert, warm.steps, warm.epochs) == ('social_force', 10, 3)
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['epoch'\]"):
        WarmStart.from_settings('straight_to_goal', {'epoch': 3})
    with pytest.raises(ValueError, match='unknown key'):
        WarmStart.from_settings('straight_to_goal', {'expert': 'social_force'})


@pytest.mark.parametrize('algorithm', ['sac', 'recurrent_ppo', 'dqn'])
def test_a_warm_start_is_refused_for_algorithms_it_cannot_apply_to(encoders, algorithm):  # noqa: F811
    with pytest.raises(ValueError, match='on-policy actor-critic'):
        tiny_spec(algorithm, encoders, warm_start=WarmStart())


def test_behaviour_cloning_makes_the_policy_act_as_the_expert(tmp_path, encoders):  # noqa: F811
    th.set_num_threads(1)
    spec = tiny_spec('maskable_ppo', encoders)
    venv = make_env(spec, 0, tmp_path)
    try:
        warm = WarmStart(steps=300, epochs=30, batch_size=64)
        demos = collect_demonstrations(venv, warm, gamma=0.99, progress=False)
        assert 0 < len(demos) <= 300 and demos.episodes >= 1
        assert np.all(demos.masks[np.arange(len(demos)), demos.actions])  # allowed moves only
        assert np.all(np.isfinite(demos.returns))
        model = ALGORITHMS['maskable_ppo'](spec.algo.policy, venv, seed=0,
                                           hydro_reg=spec.regularization,
                                           action_map=spec.env.actions)
        untrained = imitation_score(model.policy, demos)
        history = behaviour_clone(model.policy, demos, warm, seed=0, progress=False)
    finally:
        venv.close()
    assert history[-1]['nll'] < history[0]['nll'] / 3
    assert history[-1]['value_mse'] < history[0]['value_mse']
    assert untrained['agreement'] < 0.5 < 0.9 < history[-1]['agreement']


@pytest.mark.parametrize('algorithm', ['maskable_ppo', 'ppo'])
def test_training_with_a_warm_start_records_it(tmp_path, encoders, algorithm):  # noqa: F811
    th.set_num_threads(1)
    warm = WarmStart(steps=300, epochs=2)
    path = train(tiny_spec(algorithm, encoders, warm_start=warm), tmp_path / 'run',
                 progress_bar=False)
    meta = json.loads(path.with_suffix('.json').read_text())
    assert meta['warm_start'] == warm.to_dict() and meta['num_timesteps'] >= 32
    record = json.loads((tmp_path / 'run' / 'warm_start.json').read_text())
    assert 0 < record['demonstration_steps'] <= 300 and len(record['epochs']) == 2
    key = 'agreement' if algorithm == 'maskable_ppo' else 'mean_max_abs_error'
    assert key in record['epochs'][-1]
    before_rl = json.loads((tmp_path / 'run' / 'imitation.json').read_text())
    assert before_rl['num_timesteps'] == 0 and before_rl['warm_start'] == warm.to_dict()
    cloned, _ = load_model(tmp_path / 'run' / 'imitation.zip', algorithm=algorithm)
    trained, _ = load_model(path, algorithm=algorithm)
    assert any(not th.equal(a, b) for a, b in zip(cloned.policy.parameters(),
                                                   trained.policy.parameters(), strict=True))
    plain = run_spec(CONFIG, algorithm, seed=1, timesteps=32)
    assert plain.warm_start is None and plain.meta()['warm_start'] is None
