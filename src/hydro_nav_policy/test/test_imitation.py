"""Warm start by imitation: expert actions, returns, behaviour cloning, DAgger and their use in
train()."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.vec_env import VecEnvWrapper
from test_training import CONFIG, encoders, tiny_spec  # noqa: F401 (fixture)

from hydro_nav_policy.actions import ActionMap
from hydro_nav_policy.algorithms import ALGORITHMS
from hydro_nav_policy.feature_extractor import EncoderSpec, SemanticEncoder, save_encoder
from hydro_nav_policy.imitation import (
    Demonstrations,
    WarmStart,
    aggregate,
    behaviour_clone,
    collect_demonstrations,
    dagger,
    discounted_returns,
    expert_action,
    imitation_score,
    split_latest,
)
from hydro_nav_policy.model_io import load_model
from hydro_nav_policy.training import make_env, run_spec, train

#: decisions every 0.5 s: episodes of at most about 50 steps, so short collections keep steps
SHORT = {'dt': 0.5, 'control_period': 0.5}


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
                                             ({'value_weight': -1.0}, 'value_weight'),
                                             ({'dagger_rounds': -1}, 'dagger_rounds'),
                                             ({'dagger_rounds': 101}, 'dagger_rounds'),
                                             ({'dagger_rounds': 1.0}, 'dagger_rounds'),
                                             ({'dagger_steps': 0}, 'dagger_steps'),
                                             ({'dagger_steps': True}, 'dagger_steps'),
                                             ({'dagger_beta': -0.1}, 'dagger_beta'),
                                             ({'dagger_beta': 1.5}, 'dagger_beta'),
                                             ({'dagger_beta': '0.5'}, 'dagger_beta'),
                                             ({'holdout': 0.6}, 'holdout'),
                                             ({'holdout': -0.1}, 'holdout'),
                                             ({'holdout': True}, 'holdout'),
                                             ({'patience': -1}, 'patience'),
                                             ({'patience': 2.0}, 'patience'),
                                             ({'patience': 3}, 'patience')])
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
    assert WarmStart(expert='local_planner').expert == 'local_planner'  # on contract frames
    with pytest.raises(ValueError, match=r"warm_start.expert: unknown baseline 'planner'; "
                                         r"known: \['local_planner', 'orca'"):
        WarmStart(expert='planner')


def test_a_dagger_round_is_as_long_as_the_demonstrations_unless_set():
    assert WarmStart(steps=70).round_steps == 70
    warm = WarmStart.from_settings('orca', {'steps': 70, 'dagger_rounds': 3, 'dagger_steps': 20,
                                            'dagger_beta': 1})
    assert (warm.round_steps, warm.dagger_rounds, warm.dagger_beta) == (20, 3, 1)


def demos_of(actions, episodes):
    return Demonstrations(obs={'x': np.asarray(actions, dtype=np.float32)[:, None]},
                          actions=np.asarray(actions), masks=None,
                          returns=np.zeros(len(actions), dtype=np.float32),
                          episodes=episodes, successes=1)


def test_aggregation_appends_the_steps_in_order_and_adds_the_counts():
    data = aggregate([demos_of([1, 2], 3), demos_of([3], 1), demos_of([4, 5, 6], 2)])
    assert data.actions.tolist() == [1, 2, 3, 4, 5, 6] == data.obs['x'][:, 0].tolist()
    assert (len(data), data.episodes, data.successes, data.masks) == (6, 6, 3, None)


def test_the_latest_steps_are_held_out_and_the_counts_stay_with_the_fit():
    fit, held = split_latest(demos_of([1, 2, 3, 4, 5, 6, 7, 8, 9, 10], 4), 0.2)
    assert fit.actions.tolist() == list(range(1, 9)) == fit.obs['x'][:, 0].tolist()
    assert held.actions.tolist() == [9, 10] == held.obs['x'][:, 0].tolist()
    assert (fit.episodes, fit.successes, held.episodes, held.successes) == (4, 1, 0, 0)
    whole, none = split_latest(demos_of([1, 2, 3], 1), 0.0)
    assert whole.actions.tolist() == [1, 2, 3] and len(none) == 0


def test_cloning_keeps_the_epoch_best_on_the_held_out_steps(tmp_path, encoders):  # noqa: F811
    th.set_num_threads(1)
    spec = tiny_spec('maskable_ppo', encoders, env_overrides=SHORT)
    policy, venv = student_and_env(spec, tmp_path)
    try:
        demos = collect_demonstrations(venv, WarmStart(steps=120), 0.99, progress=False)
    finally:
        venv.close()
    fit, held = split_latest(demos, 0.5)
    # held-out labels unlike the expert's: fitting the expert soon makes them worse, so the
    # chosen epoch is early and the patience ends the cloning before its 30 epochs
    n = demos.masks.shape[1]
    contrary = Demonstrations(held.obs, (held.actions + n // 2) % n,
                              np.ones_like(held.masks), held.returns, 0, 0)
    warm = WarmStart(steps=120, epochs=30, batch_size=32, holdout=0.5, patience=3)
    history = behaviour_clone(policy, fit, warm, seed=1, progress=False, held_out=contrary)
    chosen = history[-1]['chosen_epoch']
    scores = [h['held_out_agreement'] for h in history]
    assert chosen == int(np.argmax(scores)) and len(history) == chosen + 4 < 30
    # the kept weights are those the same cloning had after the chosen epoch
    again, venv = student_and_env(spec, tmp_path)
    venv.close()
    behaviour_clone(again, fit, WarmStart(steps=120, epochs=chosen + 1, batch_size=32),
                    seed=1, progress=False)
    assert all(th.equal(a, b) for a, b in zip(policy.parameters(), again.parameters(),
                                               strict=True))
    assert history[-1]['agreement'] == imitation_score(policy, fit)['agreement']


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


class Recorder(VecEnvWrapper):
    """Records the actions the envs execute and the expert's commands."""

    def __init__(self, venv):
        super().__init__(venv)
        self.executed, self.commands = [], []

    def reset(self):
        return self.venv.reset()

    def step_async(self, actions):
        self.executed.append(np.array(actions))
        self.venv.step_async(actions)

    def step_wait(self):
        return self.venv.step_wait()

    def env_method(self, method_name, *args, **kwargs):
        out = self.venv.env_method(method_name, *args, **kwargs)
        if method_name == 'baseline_command':
            self.commands.append(out)
        return out


def student_and_env(spec, tmp_path, seed=0):
    venv = make_env(spec, seed, tmp_path)
    model = ALGORITHMS[spec.algorithm](spec.algo.policy, venv, seed=seed,
                                       hydro_reg=spec.regularization, action_map=spec.env.actions)
    return model.policy, venv


def test_with_beta_0_the_student_drives_and_the_expert_labels(tmp_path, encoders):  # noqa: F811
    th.set_num_threads(1)
    spec = tiny_spec('maskable_ppo', encoders, env_overrides=SHORT)
    policy, venv = student_and_env(spec, tmp_path)
    recorder = Recorder(venv)
    try:
        demos = collect_demonstrations(recorder, WarmStart(steps=10**6), 0.99, progress=False,
                                       policy=policy, beta=0.0, steps=80,
                                       rng=np.random.default_rng(0))
    finally:
        venv.close()
    assert len(recorder.executed) == 80 and 0 < len(demos) <= 80 and demos.episodes >= 1
    executed = np.concatenate(recorder.executed)[:len(demos)]  # one env: kept steps come first
    own, _ = policy.predict(demos.obs, deterministic=True, action_masks=demos.masks)
    assert np.array_equal(executed, own)
    labels = [expert_action(commands[0], spec.env.actions, 'discrete', mask)
              for commands, mask in zip(recorder.commands, demos.masks, strict=False)]
    assert np.array_equal(demos.actions, labels)
    assert np.any(demos.actions != executed)  # the labels are not what was executed


def test_with_beta_1_a_student_changes_nothing(tmp_path, encoders):  # noqa: F811
    th.set_num_threads(1)
    spec = tiny_spec('maskable_ppo', encoders)
    warm = WarmStart(steps=60)
    policy, venv = student_and_env(spec, tmp_path)
    try:
        mixed = collect_demonstrations(venv, warm, 0.99, progress=False, policy=policy,
                                       beta=1.0, rng=np.random.default_rng(0))
    finally:
        venv.close()
    venv = make_env(spec, 0, tmp_path)
    try:
        expert = collect_demonstrations(venv, warm, 0.99, progress=False)
    finally:
        venv.close()
    assert len(expert) > 0 and (mixed.episodes, mixed.successes) == (expert.episodes,
                                                                       expert.successes)
    for a, b in [(mixed.actions, expert.actions), (mixed.masks, expert.masks),
                 (mixed.returns, expert.returns), *((mixed.obs[k], expert.obs[k])
                                                    for k in expert.obs)]:
        assert np.array_equal(a, b)


def run_dagger(spec, tmp_path, warm):
    policy, venv = student_and_env(spec, tmp_path)
    try:
        rounds = dagger(policy, venv, warm, 0.99, seed=3, progress=False)
    finally:
        venv.close()
    return rounds, [p.detach().clone() for p in policy.parameters()]


def test_dagger_aggregates_each_round_and_reproduces_with_its_seed(tmp_path, encoders):  # noqa: F811
    th.set_num_threads(1)
    spec = tiny_spec('maskable_ppo', encoders, env_overrides=SHORT)
    # a tiny learning rate keeps the student unlike the expert, so the mixing matters
    warm = WarmStart(steps=60, epochs=1, batch_size=64, learning_rate=1e-6, dagger_rounds=2,
                     dagger_steps=80)
    rounds, weights = run_dagger(spec, tmp_path, warm)
    assert [r['round'] for r in rounds] == [0, 1, 2]
    assert [r['beta'] for r in rounds] == [1.0, 0.5, 0.25]
    assert [r['env_steps'] for r in rounds] == [60, 80, 80]
    assert all(0 < r['steps'] <= r['env_steps'] for r in rounds)
    assert [r['dataset_steps'] for r in rounds] == np.cumsum([r['steps'] for r in rounds]).tolist()
    assert all(r['student_agreement'] < 0.5 and len(r['epochs']) == 1 for r in rounds)
    again, weights_again = run_dagger(spec, tmp_path, warm)
    assert again == rounds
    assert all(th.equal(a, b) for a, b in zip(weights, weights_again, strict=True))


def test_dagger_with_a_holdout_chooses_each_cloning_on_every_round_held_out_so_far(
        tmp_path, encoders):  # noqa: F811
    th.set_num_threads(1)
    spec = tiny_spec('maskable_ppo', encoders, env_overrides=SHORT)
    warm = WarmStart(steps=60, epochs=3, batch_size=32, dagger_rounds=2, dagger_steps=60,
                     holdout=0.25)
    rounds, _ = run_dagger(spec, tmp_path, warm)
    seen = np.cumsum([r['steps'] for r in rounds])
    held = np.cumsum([round(0.25 * r['steps']) for r in rounds])
    assert [r['held_out_steps'] for r in rounds] == held.tolist()
    assert [r['dataset_steps'] for r in rounds] == (seen - held).tolist()
    for r in rounds:
        best = r['epochs'][r['chosen_epoch']]['held_out_agreement']
        assert r['held_out_agreement'] == best == max(e['held_out_agreement']
                                                      for e in r['epochs'])
        assert len(r['epochs']) == 3  # no patience: every epoch runs


def test_dagger_without_rounds_is_behaviour_cloning(tmp_path, encoders):  # noqa: F811
    th.set_num_threads(1)
    spec = tiny_spec('maskable_ppo', encoders)
    warm = WarmStart(steps=60, epochs=2, batch_size=32)
    (only,), weights = run_dagger(spec, tmp_path, warm)
    policy, venv = student_and_env(spec, tmp_path)
    try:
        demos = collect_demonstrations(venv, warm, 0.99, progress=False)
        history = behaviour_clone(policy, demos, warm, seed=3, progress=False)
    finally:
        venv.close()
    assert only['epochs'] == history and only['steps'] == len(demos)
    assert all(th.equal(a, b) for a, b in zip(weights, policy.parameters(), strict=True))


@pytest.mark.parametrize(('algorithm', 'rounds'), [('maskable_ppo', 0), ('ppo', 1)])
def test_training_with_a_warm_start_records_it(tmp_path, encoders, algorithm, rounds):  # noqa: F811
    th.set_num_threads(1)
    warm = WarmStart(steps=300, epochs=2, dagger_rounds=rounds, dagger_steps=100)
    path = train(tiny_spec(algorithm, encoders, warm_start=warm), tmp_path / 'run',
                 progress_bar=False)
    meta = json.loads(path.with_suffix('.json').read_text())
    assert meta['warm_start'] == warm.to_dict() and meta['num_timesteps'] >= 32
    record = json.loads((tmp_path / 'run' / 'warm_start.json').read_text())
    assert 0 < record['demonstration_steps'] <= 300 and len(record['epochs']) == 2
    key = 'agreement' if algorithm == 'maskable_ppo' else 'mean_max_abs_error'
    assert key in record['epochs'][-1] and f'student_{key}' in record
    assert len(record['rounds']) == rounds
    for entry in record['rounds']:
        assert entry['env_steps'] == 100 and key in entry and f'student_{key}' in entry
        assert entry['dataset_steps'] == record['demonstration_steps'] + entry['steps']
    before_rl = json.loads((tmp_path / 'run' / 'imitation.json').read_text())
    assert before_rl['num_timesteps'] == 0 and before_rl['warm_start'] == warm.to_dict()
    # the run's provenance, taken when it started, not when the cloning ended
    assert (before_rl['git_revision'], before_rl['created_utc']) == (
        meta['git_revision'], meta['created_utc'])
    cloned, _ = load_model(tmp_path / 'run' / 'imitation.zip', algorithm=algorithm)
    trained, _ = load_model(path, algorithm=algorithm)
    assert any(not th.equal(a, b) for a, b in zip(cloned.policy.parameters(),
                                                   trained.policy.parameters(), strict=True))
    plain = run_spec(CONFIG, algorithm, seed=1, timesteps=32)
    assert plain.warm_start is None and plain.meta()['warm_start'] is None


def test_a_run_adopts_another_runs_policy_before_rl_only_with_the_same_settings(
        tmp_path, encoders, capsys):  # noqa: F811
    th.set_num_threads(1)
    warm = WarmStart(expert='local_planner', steps=200, epochs=2)
    source = tmp_path / 'hr'
    train(tiny_spec('maskable_ppo', encoders, warm_start=warm), source, progress_bar=False)
    # the same recipe without HR (and a longer budget) starts RL from the same weights
    spec = tiny_spec('maskable_ppo', encoders, hr=False, timesteps=48, warm_from=source)
    assert spec.warm_start == warm and spec.meta()['warm_from'] == str(source.resolve())
    capsys.readouterr()
    path = train(spec, tmp_path / 'plain', progress_bar=False)
    # the log names the source as the sidecar does (repo-relative inside the repository)
    assert f"adopted from {spec.meta()['warm_from']}/imitation.zip" in capsys.readouterr().out
    theirs, _ = load_model(source / 'imitation.zip', algorithm='maskable_ppo')
    mine, _ = load_model(tmp_path / 'plain' / 'imitation.zip', algorithm='maskable_ppo')
    assert all(th.equal(a, b) for a, b in zip(theirs.policy.parameters(),
                                               mine.policy.parameters(), strict=True))
    record = json.loads((tmp_path / 'plain' / 'warm_start.json').read_text())
    assert record['adopted_from']['run'] == str(source.resolve())
    assert 'seconds' not in record and record['adopted_from']['source_seconds'] >= 0
    assert len(record['adopted_from']['imitation_sha256']) == 64
    meta = json.loads(path.with_suffix('.json').read_text())
    assert meta['warm_start'] == warm.to_dict() and meta['num_timesteps'] >= 48
    assert not meta['regularization']['enabled']
    # anything the policy before RL depends on, other than HR and the budget, must agree
    same = tiny_spec('maskable_ppo', encoders, warm_from=source)
    th.manual_seed(1)
    save_encoder(tmp_path / 'other_fpv.pt', SemanticEncoder(EncoderSpec(sensor='fpv')), {})
    others = {'seed': replace(same, seed=2),
              'hyperparams.n_epochs': replace(same, algo=replace(
                  same.algo, hyperparams={**same.algo.hyperparams, 'n_epochs': 2})),
              'env.progress_window': tiny_spec('maskable_ppo', encoders, warm_from=source,
                                               env_overrides={'progress_window': 1.0}),
              r'env.fpv_encoder \(its bytes\)': tiny_spec(
                  'maskable_ppo', encoders, warm_from=source,
                  env_overrides={'fpv_encoder': str(tmp_path / 'other_fpv.pt')})}
    for k, (named, other) in enumerate(others.items()):
        with pytest.raises(ValueError, match=named):
            train(other, tmp_path / f'bad_{k}', progress_bar=False)
    # a source whose sidecar predates warm-start keys (their defaults: the old behaviour)
    for name in ('imitation.json', 'model.json'):
        meta = json.loads((source / name).read_text())
        for key in ('holdout', 'patience'):
            del meta['warm_start'][key]
        (source / name).write_text(json.dumps(meta))
    train(tiny_spec('maskable_ppo', encoders, hr=False, warm_from=source), tmp_path / 'old',
          progress_bar=False)
    # PPO in MaskablePPO's discrete action space starts RL from the same network's weights
    ppo = run_spec(CONFIG, 'ppo', seed=1, timesteps=32, env_overrides=same.env.to_dict(),
                   hyper_overrides=same.algo.hyperparams, n_envs=1, vec_env='dummy',
                   warm_from=source, action_space='discrete')
    train(ppo, tmp_path / 'ppo', progress_bar=False)
    mine, _ = load_model(tmp_path / 'ppo' / 'imitation.zip', algorithm='ppo')
    assert all(th.equal(a, b) for a, b in zip(theirs.policy.parameters(),
                                               mine.policy.parameters(), strict=True))
    record = json.loads((tmp_path / 'ppo' / 'warm_start.json').read_text())
    assert record['adopted_from']['algorithm'] == 'maskable_ppo'
    with pytest.raises(ValueError, match=r'env\.action_space'):  # PPO's own: continuous
        train(replace(ppo, env=replace(ppo.env, action_space='continuous')),
              tmp_path / 'ppo_box', progress_bar=False)
    with pytest.raises(ValueError, match='drop --warm-start'):
        tiny_spec('maskable_ppo', encoders, warm_start=warm, warm_from=source)
    with pytest.raises(ValueError, match='does not exist'):
        tiny_spec('maskable_ppo', encoders, warm_from=tmp_path / 'nowhere')
