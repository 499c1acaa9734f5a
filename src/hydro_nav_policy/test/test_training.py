"""All 22 configurations (11 algorithms x with/without HR) train a tiny budget and evaluate;
resume, saved config and bad input."""

from __future__ import annotations

import json
import math
import shutil
from dataclasses import replace
from operator import attrgetter
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch as th

from hydro_msgs_py.params import config_dir
from hydro_nav_policy.deployed_policy import DeploymentConfig
from hydro_nav_policy.env import EnvConfig, HydroCrowdNavEnv
from hydro_nav_policy.evaluation import (
    BaselineAgent,
    PolicyAgent,
    evaluate,
    model_agent,
    summarize,
)
from hydro_nav_policy.feature_extractor import EncoderSpec, SemanticEncoder, save_encoder
from hydro_nav_policy.imitation import WarmStart
from hydro_nav_policy.model_io import load_model, save_without_optimizer_state, sidecar_path
from hydro_nav_policy.splits import split
from hydro_nav_policy.training import TrainConfig, run_spec, train

CONFIG = TrainConfig.load(config_dir() / 'train.yaml')
ON_POLICY = {'ppo', 'maskable_ppo', 'recurrent_ppo', 'trpo'}
TINY = {name: ({'n_steps': 16, 'batch_size': 16} if name == 'trpo' else
               {'n_steps': 16, 'batch_size': 16, 'n_epochs': 1} if name in ON_POLICY else
               {'n_steps': 4} if name == 'a2c' else
               {'learning_starts': 8, 'batch_size': 8, 'buffer_size': 500})
        for name in CONFIG.algorithms}


@pytest.fixture(scope='module')
def encoders(tmp_path_factory):
    """Untrained encoder files (the pipeline's contract, not its skill)."""
    folder = tmp_path_factory.mktemp('encoders')
    th.manual_seed(0)
    for sensor in ('fpv', 'bev'):
        save_encoder(folder / f'{sensor}.pt', SemanticEncoder(EncoderSpec(sensor=sensor)), {})
    return {'fpv_encoder': str(folder / 'fpv.pt'), 'bev_encoder': str(folder / 'bev.pt')}


def tiny_spec(algorithm, encoders, hr=True, timesteps=32, env_overrides=None, config=CONFIG,
              **kw):
    env = {'scenario_set': None, 'env': 'open', 'path_type': 'circle', 'density': 2, **encoders,
           **(env_overrides or {})}
    return run_spec(config, algorithm, seed=1, timesteps=timesteps, hr=hr, env_overrides=env,
                    hyper_overrides=TINY[algorithm], n_envs=1, vec_env='dummy', **kw)


@pytest.mark.parametrize('hr', [True, False], ids=['hr', 'plain'])
@pytest.mark.parametrize('algorithm', sorted(CONFIG.algorithms))
def test_every_configuration_trains_and_evaluates(tmp_path, encoders, algorithm, hr):
    th.set_num_threads(1)
    path = train(tiny_spec(algorithm, encoders, hr), tmp_path / 'run', progress_bar=False)
    meta = json.loads(path.with_suffix('.json').read_text())
    assert meta['algorithm'] == algorithm and meta['regularization']['enabled'] is hr
    assert meta['num_timesteps'] >= 32 and meta['git_revision']
    assert meta['env']['fpv_encoder'] == 'encoders/fpv.pt'  # the run folder is complete
    assert (path.parent / 'encoders' / 'bev.pt').is_file()
    agent, env_cfg = model_agent(str(path))
    assert env_cfg.regularization.enabled is hr
    env_cfg = replace(env_cfg, dt=0.5, control_period=0.5)  # a short episode: 50 steps
    rows = evaluate(agent, env_cfg, split('circle', per_cell=1)[:1], progress=False)
    assert len(rows) == 1 and rows[0]['outcome'] in (
        'success', 'collision_pedestrian', 'collision_other', 'timeout')


def test_resume_continues_an_interrupted_run(tmp_path, encoders):
    spec = tiny_spec('sac', encoders, timesteps=60)
    first = replace(spec, timesteps=30)
    train(first, tmp_path, progress_bar=False)
    (tmp_path / 'model.zip').rename(tmp_path / 'checkpoint.zip')  # as if killed after a save
    (tmp_path / 'model.json').rename(tmp_path / 'checkpoint.json')
    with pytest.raises(ValueError, match='pass --resume'):
        train(spec, tmp_path, progress_bar=False)
    path = train(spec, tmp_path, resume=True, progress_bar=False)
    model, meta = load_model(path)
    assert meta['num_timesteps'] == model.num_timesteps >= 60


def test_resume_refuses_other_settings_and_falls_back_past_a_truncated_checkpoint(
        tmp_path, encoders):
    spec = replace(tiny_spec('maskable_ppo', encoders, timesteps=48), checkpoint_every=16,
                   keep_checkpoints=2)
    train(spec, tmp_path, progress_bar=False)
    for name in ('model.zip', 'model.json'):  # as if killed after the last checkpoint
        (tmp_path / name).unlink()
    other = replace(spec, timesteps=64, regularization=replace(spec.regularization,
                                                               enabled=False),
                    algo=replace(spec.algo, hyperparams={**spec.algo.hyperparams,
                                                         'learning_rate': 0.1}))
    with pytest.raises(ValueError, match=r"--resume with settings other than .*checkpoint\.zip's: "
                                         r'regularization\.enabled, hyperparams\.learning_rate'):
        train(other, tmp_path, resume=True, progress_bar=False)
    ckpt = tmp_path / 'checkpoint.zip'
    ckpt.write_bytes(ckpt.read_bytes()[:ckpt.stat().st_size // 2])  # a save cut short
    path = train(replace(spec, timesteps=64), tmp_path, resume=True, progress_bar=False)
    model, meta = load_model(path)
    assert meta['num_timesteps'] == model.num_timesteps >= 64


def test_a_run_continues_a_trained_models_rl_only_with_its_settings(tmp_path, encoders):
    th.set_num_threads(1)
    warm = WarmStart(steps=40, epochs=1, batch_size=16)
    source = tmp_path / 'source'
    train(tiny_spec('maskable_ppo', encoders, warm_start=warm), source, progress_bar=False)
    kept = tmp_path / 'kept'  # as committed: no optimizer state, the run folder's layout
    save_without_optimizer_state(source / 'model.zip', kept / 'model.zip')
    shutil.copytree(source / 'encoders', kept / 'encoders')
    # the configuration as a fresh process reads it (this one's models have built from it)
    spec = tiny_spec('maskable_ppo', encoders, timesteps=64, continue_from=kept,
                     config=TrainConfig.load(config_dir() / 'train.yaml'))
    assert 'features_extractor_class' not in spec.algo.hyperparams['policy_kwargs']
    assert spec.warm_start == warm and spec.warm_from is None  # its history is the model's
    paths = [train(spec, tmp_path / name, progress_bar=False) for name in ('a', 'b')]
    (a, meta), (b, _), (before, before_meta) = (load_model(p) for p in (*paths,
                                                                         kept / 'model.zip'))
    assert meta['continue_from'] == str((kept / 'model.zip').resolve())
    assert meta['warm_start'] == warm.to_dict()
    assert meta['num_timesteps'] == a.num_timesteps >= 64 > before_meta['num_timesteps']
    weights = [[p.detach() for p in m.policy.parameters()] for m in (a, b, before)]
    assert any(not th.equal(x, y) for x, y in zip(weights[0], weights[2], strict=True))
    assert all(th.equal(x, y) for x, y in zip(weights[0], weights[1], strict=True))  # seeded
    # a continuation is the same run, longer: the regularizer may not change either
    with pytest.raises(ValueError, match=r'other settings: regularization\.enabled'):
        train(tiny_spec('maskable_ppo', encoders, hr=False, timesteps=64, continue_from=kept),
              tmp_path / 'plain', progress_bar=False)
    with pytest.raises(ValueError, match='drop --warm-start and --warm-from'):
        tiny_spec('maskable_ppo', encoders, warm_start=warm, continue_from=kept)
    with pytest.raises(ValueError, match='does not exist'):
        tiny_spec('maskable_ppo', encoders, continue_from=tmp_path / 'nowhere')


def test_a_checkpoint_series_keeps_the_newest_and_each_loads(tmp_path, encoders):
    spec = replace(tiny_spec('maskable_ppo', encoders, timesteps=80), checkpoint_every=16,
                   keep_checkpoints=2)
    train(spec, tmp_path, progress_bar=False)
    kept = sorted((tmp_path / 'checkpoints').iterdir())
    assert [p.name for p in kept] == ['step_0000000064.json', 'step_0000000064.zip',
                                      'step_0000000080.json', 'step_0000000080.zip']
    model, meta = load_model(kept[1], algorithm='maskable_ppo')
    assert meta['num_timesteps'] == model.num_timesteps == 64
    # the entry finds the run's bundled encoders from its own folder
    config = DeploymentConfig.from_meta(meta, kept[1])
    assert Path(config.fpv_encoder).is_file() and Path(config.bev_encoder).is_file()
    # without a series only the latest checkpoint stays
    train(replace(spec, keep_checkpoints=0), tmp_path / 'no_series', progress_bar=False)
    assert not (tmp_path / 'no_series' / 'checkpoints').exists()
    assert (tmp_path / 'no_series' / 'checkpoint.zip').is_file()


@pytest.mark.parametrize('algorithm', ['maskable_ppo', 'sac'])  # one optimizer; three
def test_a_copy_without_optimizer_state_acts_as_the_model_and_is_smaller(tmp_path, encoders,
                                                                          algorithm):
    path = train(tiny_spec(algorithm, encoders, timesteps=32), tmp_path / 'run',
                 progress_bar=False)
    copy = save_without_optimizer_state(path, tmp_path / 'kept' / 'model.zip')
    assert copy.stat().st_size < 0.6 * path.stat().st_size
    assert json.loads(sidecar_path(copy).read_text()) == json.loads(sidecar_path(path).read_text())
    (model, _), (slim, _) = load_model(path), load_model(copy)
    for a, b in zip(model.policy.state_dict().values(), slim.policy.state_dict().values(),
                    strict=True):
        assert th.equal(a, b)
    optimizers = [n for n in model._get_torch_save_params()[0] if 'optimizer' in n]
    assert len(optimizers) == (1 if algorithm == 'maskable_ppo' else 3)  # SAC: actor, critic, α
    for name in optimizers:
        assert attrgetter(name)(slim).state_dict()['state'] == {}
        assert attrgetter(name)(model).state_dict()['state']  # the original had Adam's moments
    obs = slim.observation_space.sample()
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0],
                                  slim.predict(obs, deterministic=True)[0])
    with pytest.raises(FileNotFoundError, match=r'missing\.zip not found'):
        save_without_optimizer_state(tmp_path / 'missing.zip', tmp_path / 'x.zip')


def test_an_explicit_world_with_a_scenario_set_is_refused_naming_both():
    # config/env.yaml names the set 'train': it decides the world, so env=... would be ignored
    with pytest.raises(ValueError, match=r"env env: the scenario set 'train' decides env, "
                                         r"path_type, density; add scenario_set=null to use "
                                         r"env='/nonexistent'"):
        run_spec(CONFIG, 'ppo', 0, 10, env_overrides={'env': '/nonexistent'})
    with pytest.raises(ValueError, match=r"env density, path_type: the scenario set 'train'"):
        run_spec(CONFIG, 'ppo', 0, 10, env_overrides={'path_type': 'LANE', 'density': 0.5})
    with pytest.raises(ValueError, match=r"env.env: '/nonexistent' is not 1, 2, 3, 4 or an "
                                         r"existing world file \(path_type SI\)"):
        run_spec(CONFIG, 'ppo', 0, 10, env_overrides={'scenario_set': None,
                                                       'env': '/nonexistent'})
    spec = run_spec(CONFIG, 'ppo', 0, 10, env_overrides={'scenario_set': None, 'env': 2,
                                                          'path_type': 'LANE'})
    assert (spec.env.scenario_set, spec.env.env, spec.env.path_type) == (None, 2, 'LANE')


def test_bad_training_input_fails_before_training(tmp_path, encoders):
    with pytest.raises(ValueError, match="unknown algorithm 'ppo2'"):
        run_spec(CONFIG, 'ppo2', 0, 10)
    with pytest.raises(ValueError, match=r"unknown ablation\(s\) \['speed'\]"):
        run_spec(CONFIG, 'ppo', 0, 10, ablate=('speed',))
    with pytest.raises(ValueError, match=r"env: unknown key\(s\) \['densty'\]"):
        run_spec(CONFIG, 'ppo', 0, 10, env_overrides={'densty': 1})
    # an action space other than the algorithm's entry's: only one it acts in
    assert run_spec(CONFIG, 'ppo', 0, 10, action_space='discrete').env.action_space == 'discrete'
    assert CONFIG.algorithms['ppo'].action_space == 'continuous'
    for algo, space in (('dqn', 'continuous'), ('maskable_ppo', 'continuous'),
                        ('sac', 'discrete')):
        with pytest.raises(ValueError, match=f"action_space: {algo} acts in .* not '{space}'"):
            run_spec(CONFIG, algo, 0, 10, action_space=space)
    bad = tmp_path / 'train.yaml'
    bad.write_text('algorithms:\n  ppo: {action_space: discrete, policy: MultiInputPolicy}\n'
                   'n_env: 2\n')
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['n_env'\]"):
        TrainConfig.load(bad)
    bad.write_text('keep_checkpoints: -1\n')
    with pytest.raises(ValueError, match=r'keep_checkpoints: -1 is outside the allowed range'):
        TrainConfig.load(bad)
    with pytest.raises(ValueError, match=r'keep_checkpoints: 20000 is outside'):
        run_spec(CONFIG, 'ppo', 0, 10, keep_checkpoints=20000)
    path = train(tiny_spec('dqn', encoders), tmp_path / 'dqn', progress_bar=False)
    with pytest.raises(ValueError, match='is a dqn model, not sac'):
        load_model(path, algorithm='sac')
    other = HydroEnvOfLayout(tiny_spec('sac', encoders).env)
    with pytest.raises(ValueError, match='action_space of the model is'):
        load_model(path, env=other)


def test_malformed_yaml_and_bad_hyperparameters_are_one_line_errors(tmp_path):
    bad = tmp_path / 'train.yaml'
    bad.write_text('algorithms: [\n')
    with pytest.raises(ValueError, match=r'train\.yaml: not valid YAML: while parsing'):
        TrainConfig.load(bad)
    for hyper, message in [({'n_steps': 'abc'}, 'n_steps: expected an integer, got .abc.'),
                           ({'n_steps': -5}, 'n_steps: must be >= 0, got -5'),
                           ({'learning_rate': 'fast'}, 'learning_rate: expected a number'),
                           ({'nosuch': 1}, "'nosuch': ppo takes none such; known: .*'n_steps'")]:
        with pytest.raises(ValueError, match=f'hyperparameter {message}'):
            run_spec(CONFIG, 'ppo', 0, 10, hyper_overrides=hyper)
    assert run_spec(CONFIG, 'sac', 0, 10, hyper_overrides={'gradient_steps': -1})


class HydroEnvOfLayout:
    """Just the spaces of an env built from ``config`` (for layout checks)."""

    def __init__(self, config: EnvConfig) -> None:
        env = HydroCrowdNavEnv(config)
        self.observation_space, self.action_space = env.observation_space, env.action_space


def test_baselines_evaluate_on_the_same_scenarios(encoders):
    env_cfg = replace(EnvConfig.from_dict({**EnvConfig.load().to_dict(), **encoders}),
                      action_space='continuous')
    specs = split('circle', per_cell=1)[:2]
    rows = evaluate(BaselineAgent('straight_to_goal'), env_cfg, specs, progress=False)
    again = evaluate(BaselineAgent('straight_to_goal'), env_cfg, specs, progress=False)
    assert rows == again  # deterministic
    summary = summarize(rows, by=('density',))
    assert summary['all']['episodes'] == 2 and set(summary) == {'all', 'density=5',
                                                                'density=10'}
    assert summary['all']['TS_s'] == pytest.approx(np.mean([r['seconds'] for r in rows]))
    old = [{k: v for k, v in r.items() if k != 'seconds'} for r in rows]  # an older file
    assert summarize(old)['all']['TS'] == summary['all']['TS']
    assert math.isnan(summarize(old)['all']['TS_s'])


def test_sampled_evaluation_draws_allowed_moves_reproducibly_per_scenario(tmp_path, encoders):
    th.set_num_threads(1)
    path = train(tiny_spec('maskable_ppo', encoders), tmp_path / 'run', progress_bar=False)
    agent, env_cfg = model_agent(str(path), sample_seed=7)
    env = HydroCrowdNavEnv(replace(env_cfg, scenario_set=None))
    first, second = split('circle', per_cell=2)[:2]

    def draws(spec, seed=7):
        obs, _ = env.reset(options={'spec': first})
        agent.sample_seed = seed
        agent.reset(spec)
        return [int(agent.act(obs, env)) for _ in range(40)]

    moves = draws(first)
    assert env.action_masks()[moves].all() and len(set(moves)) > 1  # draws, not the mode
    assert draws(first) == moves  # fixed by (sample seed, scenario seed)
    assert draws(second) != moves and draws(first, seed=8) != moves
    obs, _ = env.reset(options={'spec': first})
    agent.sample_seed = None
    agent.reset(first)
    assert len({int(agent.act(obs, env)) for _ in range(5)}) == 1  # the mode


def test_sampled_evaluation_refuses_a_policy_without_a_distribution():
    from stable_baselines3.sac.policies import SACPolicy

    assert not hasattr(SACPolicy, 'get_distribution')  # SAC, TD3, DQN: an actor, no such call
    with pytest.raises(ValueError, match='sampled evaluation needs'):
        PolicyAgent(SimpleNamespace(policy=object()), 'sac', sample_seed=0)
