"""HydroCrowdNav-v0: the Gymnasium and SB3 checkers, determinism, masks, traces, bad config."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import hydro_nav_policy  # noqa: F401  (registers HydroCrowdNav-v0)
from hydro_msgs_py.classes import CLASS_ID
from hydro_msgs_py.data import VehicleSet
from hydro_msgs_py.params import config_dir
from hydro_nav_policy.env import EnvConfig, HydroCrowdNavEnv
from hydro_nav_policy.feature_extractor import EncoderSpec, SemanticEncoder
from hydro_nav_policy.hydro_obs import HYDRO_KEY
from hydro_nav_policy.metrics import episode_metrics
from hydro_nav_policy.observation import SensorEncoders
from hydro_nav_policy.splits import split


@pytest.fixture(scope='module')
def encoders() -> SensorEncoders:
    """Untrained encoders of the configured image sizes (the env's contract, not its skill)."""
    th.manual_seed(0)
    return SensorEncoders(fpv=SemanticEncoder(EncoderSpec(sensor='fpv')).eval(),
                          bev=SemanticEncoder(EncoderSpec(sensor='bev')).eval())


def open_env(encoders, **kw) -> HydroCrowdNavEnv:
    cfg = EnvConfig(env='open', path_type='circle', density=5, scenario_set=None, **kw)
    return HydroCrowdNavEnv(cfg, encoders=encoders)


@pytest.mark.parametrize('action_space', ['discrete', 'continuous'])
def test_env_passes_both_checkers(encoders, action_space):
    env = open_env(encoders, action_space=action_space)
    gym_check_env(env, skip_render_check=True)
    sb3_check_env(open_env(encoders, action_space=action_space), warn=True)


def test_registered_id_makes_the_env(encoders):
    env = gym.make('HydroCrowdNav-v0', config=EnvConfig(env=2, path_type='LANE', density=0.3,
                                                         scenario_set=None), encoders=encoders)
    obs, info = env.reset(seed=0)
    assert set(obs) == {'obs', HYDRO_KEY} and info['scenario'] == 'env2/LANE/rho0.3'


def rollout(env, seed, steps=15, options=None):
    obs, _ = env.reset(seed=seed, options=options)
    out = [obs['obs'].copy(), obs[HYDRO_KEY].copy()]
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        obs, reward, term, trunc, _ = env.step(rng.integers(env.action_space.n))
        out += [obs['obs'].copy(), obs[HYDRO_KEY].copy(), np.array([reward])]
        if term or trunc:
            break
    return out


def test_same_seed_same_episode_bit_for_bit(encoders):
    a = rollout(open_env(encoders), seed=4)
    b = rollout(open_env(encoders), seed=4)
    c = rollout(open_env(encoders), seed=5)
    assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c))


def test_scenario_set_and_explicit_spec(encoders):
    spec = split('test', per_cell=1)[3]
    env = HydroCrowdNavEnv(EnvConfig(scenario_set='test', per_cell=1, record_trace=True),
                           encoders=encoders)
    _, info = env.reset(seed=0, options={'spec': spec})
    assert info == {'scenario': spec.cell, 'seed': spec.seed}
    masks = env.action_masks()
    assert masks.shape == (env.action_space.n,) and masks.dtype == bool and masks.any()
    for _ in range(2000):
        _, _, term, trunc, info = env.step(int(np.flatnonzero(masks)[0]))
        if term or trunc:
            break
        masks = env.action_masks()
    assert term or trunc
    trace = info['trace']
    assert info['outcome'] in ('success', 'collision_pedestrian', 'collision_other', 'timeout')
    assert len(trace.rewards) + 1 == len(trace.agent_xy)


def test_a_collision_says_what_the_agent_hit(encoders):
    """Sidestepping left at full speed off an Environment-1 sidewalk ends in a collision with
    the kerb or a building: the final step's info names the class hit; no earlier step has
    a ``hit``."""
    env = HydroCrowdNavEnv(EnvConfig(env=1, path_type='SI', density=0.2, scenario_set=None),
                           encoders=encoders)
    env.reset(seed=3)
    grid = env.config.actions.grid
    left = int(np.flatnonzero((grid[:, 0] == grid[:, 0].max()) & (grid[:, 1] == grid[:, 1].max())
                              & (grid[:, 2] == 0))[0])
    for _ in range(2000):
        _, _, term, trunc, info = env.step(left)
        if term or trunc:
            break
        assert 'hit' not in info
    assert info['outcome'] == 'collision_other'
    assert info['hit'] in ('road', 'building', 'obstacle', 'vegetation', 'unknown')


def test_a_step_is_one_control_period(encoders):
    """One env step holds the action for the control period: the sim advances its sub-steps
    (fewer only in the step that ends the episode), the trace counts decisions and seconds."""
    env = open_env(encoders, control_period=0.3, record_trace=True)
    env.reset(seed=1)
    assert env.observer.config.dt == 0.3  # the hydrodynamic prediction's Delta t
    rng = np.random.default_rng(1)
    for k in range(1, 2000):
        _, _, term, trunc, info = env.step(int(rng.integers(env.action_space.n)))
        if term or trunc:
            break
        assert env.sim.steps == 3 * k and info['t'] == pytest.approx(0.3 * k)
    assert 3 * (k - 1) < env.sim.steps <= 3 * k
    m = episode_metrics(info['trace'])
    assert m.steps == k and m.seconds == pytest.approx(env.sim.t)


def test_the_progress_part_says_how_far_the_agent_came_in_the_window(encoders):
    """progress_window 0.9 s = three decisions: standing still fills the window with no
    progress; walking towards the goal then shows what the remaining distance fell by."""
    env = open_env(encoders, control_period=0.3, progress_window=0.9)
    layout = encoders.layout(6, 4, 0, 0.9)
    assert env.observation_space['obs'].shape == (layout.size,)
    obs, _ = env.reset(seed=2)
    sl = layout.slices()
    np.testing.assert_array_equal(obs['obs'][sl['progress']], [0.0, 0.0])
    stop = int(np.flatnonzero((env.config.actions.grid == 0).all(1))[0])
    for k in (1, 2, 3, 4):
        obs, *_ = env.step(stop)
        np.testing.assert_allclose(obs['obs'][sl['progress']], [0.0, min(k / 3, 1.0)],
                                   atol=1e-6)
    remaining = obs['obs'][sl['state']][2]
    grid = env.config.actions.grid
    forward = int(np.argmax(grid[:, 0] - np.abs(grid[:, 1:]).sum(1)))  # straight on, fastest
    for _ in range(3):
        obs, _, term, trunc, _ = env.step(forward)
        assert not (term or trunc)
    progress, covered = obs['obs'][sl['progress']]
    assert covered == 1.0 and progress == pytest.approx(remaining - obs['obs'][sl['state']][2],
                                                        abs=1e-5) and progress > 0.3
    # a new episode starts the window over
    obs, _ = env.reset(seed=3)
    np.testing.assert_array_equal(obs['obs'][sl['progress']], [0.0, 0.0])


def test_training_set_passes_are_shuffled_and_complete(encoders):
    """Training draws the set in passes, each a seeded permutation: every scenario once per
    pass, consecutive episodes from mixed cells (not 100 of one path and density in a row,
    which trains on one cell at a time)."""
    env = HydroCrowdNavEnv(EnvConfig(scenario_set='train', per_cell=2), encoders=encoders)
    env.reset(seed=3)  # draws the first scenario of the first pass
    n = len(env.specs)
    drawn = [env.spec_now] + [env._spec_for_reset(None) for _ in range(2 * n - 1)]
    first, second = drawn[:n], drawn[n:]
    assert sorted(map(str, first)) == sorted(map(str, env.specs)) == sorted(map(str, second))
    assert first != second  # a new order each pass
    cells = [s.cell for s in first[:10]]
    assert len(set(cells)) >= 5  # mixed, not one cell after another
    again = HydroCrowdNavEnv(EnvConfig(scenario_set='train', per_cell=2), encoders=encoders)
    again.reset(seed=3)
    assert [again.spec_now] + [again._spec_for_reset(None) for _ in range(n - 1)] == first


def test_densities_of_a_road_world_share_its_scenario_and_same_seed_same_episode(encoders):
    """The sessions of one road world's densities share one scenario and its sensors (built
    once); an episode is the same whether the world was built for it or reused."""
    env = HydroCrowdNavEnv(EnvConfig(env=1, path_type='LANE', density=0.5), encoders=encoders)
    spec = split('train', per_cell=1)[0]
    dense = next(s for s in split('train', per_cell=1) if s.path_type == spec.path_type
                 and s.density != spec.density)
    fresh = rollout(env, seed=0, options={'spec': spec}, steps=15)
    env.reset(seed=0, options={'spec': dense})
    assert env.session.sim.scenario is env._session(spec).sim.scenario
    assert env.session.sensors is env._session(spec).sensors
    assert env.session.sim.config.density == dense.density != spec.density
    other = HydroCrowdNavEnv(EnvConfig(env=1, path_type='LANE', density=0.5), encoders=encoders)
    other.reset(seed=0, options={'spec': dense})  # builds the world for the other density
    reused = rollout(other, seed=0, options={'spec': spec}, steps=15)
    assert len(fresh) == len(reused) and all(np.array_equal(x, y) for x, y in zip(fresh, reused))


def with_bev_wall(env, forward: tuple[float, float] | None) -> None:
    """Replace the current frame's BEV by open sidewalk with a building band across the
    heading ``forward`` = (from, to) m ahead of the agent (negative: behind), if given."""
    snap = env._snapshot
    h, w = snap.bev.labels.shape
    labels = np.full((h, w), CLASS_ID['sidewalk'], np.uint8)
    if forward is not None:
        rows = np.arange(h)
        ahead = (0.5 * h - 0.5 - rows) * env.sensors_config.bev.resolution  # pixel centres, m
        labels[(ahead >= forward[0]) & (ahead <= forward[1])] = CLASS_ID['building']
    env._snapshot = dataclasses.replace(snap, bev=dataclasses.replace(snap.bev, labels=labels))


def test_mask_blocks_moves_into_a_wall(encoders):
    """The static mask is read off the frame's BEV (what the policy node has): a building
    0.45 m ahead blocks full speed ahead, not backing away."""
    env = open_env(encoders)
    env.reset(seed=0)
    grid = env.config.actions.grid
    with_bev_wall(env, None)
    assert env.action_masks().all()
    with_bev_wall(env, (0.45, 0.8))
    masks = env.action_masks()
    assert not masks[grid[:, 0] >= 1.0].any()  # full speed ahead hits the wall
    assert masks[grid[:, 0] < 0].all()  # backing away is free


def test_mask_rejects_moves_into_an_approaching_vehicle(encoders):
    """The vehicle mask on the frames' vehicles combined with the static one: a car crossing
    just ahead at 8 m/s blocks full speed ahead, not waiting; a wall behind as well leaves
    the moves safe from the car."""
    env = open_env(encoders)
    env.reset(seed=0)
    a = env.sim.agent.data
    heading = np.array([np.cos(a.yaw), np.sin(a.yaw)])
    side = np.array([-np.sin(a.yaw), np.cos(a.yaw)])
    grid = env.config.actions.grid
    for k in range(2):  # two frames 0.1 s apart: 8 m/s towards the agent's path
        env.masks.update(VehicleSet(
            stamp_ns=k * 100_000_000, track_id=np.array([0]),
            position=(a.position + 1.8 * heading + (2.8 - 0.8 * k) * side)[None],
            yaw=np.array([a.yaw - np.pi / 2]), box=np.array([[4.5, 1.8, 1.5]])))
    with_bev_wall(env, None)
    masks = env.action_masks()
    assert not masks[grid[:, 0] >= 1.0].any()
    assert masks[(grid == 0).all(axis=1)].all()  # waiting is kept
    with_bev_wall(env, (-0.8, -0.3))  # a wall right behind: backing up is out as well
    masks = env.action_masks()
    assert masks.any() and not masks[grid[:, 0] < 0].any() and not masks[grid[:, 0] >= 1].any()


def test_bad_config_fails_naming_the_key(tmp_path):
    with pytest.raises(ValueError, match=r"env.action_space: 'hybrid' is not one of"):
        EnvConfig(action_space='hybrid')
    with pytest.raises(ValueError, match=r'env.density: -1 is outside the allowed range'):
        EnvConfig(density=-1)
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['densty'\]"):
        EnvConfig.from_dict({'densty': 1.0})
    bad = tmp_path / 'env.yaml'
    bad.write_text('reward: {alpha: 3}\n')
    with pytest.raises(ValueError, match=r'env.yaml: reward.alpha: 3 is outside'):
        EnvConfig.load(bad)
    with pytest.raises(ValueError, match="scenario_set: 'valid' is not one of"):
        EnvConfig(scenario_set='valid')
    assert EnvConfig.load().scenario_set == 'train'
    for env, path_type, what in [('/nonexistent', 'SI', "'/nonexistent' is not 1, 2, 3, 4 or"),
                                 (5, 'LANE', '5 is not 1, 2, 3, 4 or an existing world file'),
                                 ('data/none.txt', 'ethucy', "'data/none.txt' is not an ETH")]:
        with pytest.raises(ValueError, match=f'env.env: {what}'):
            EnvConfig(scenario_set=None, env=env, path_type=path_type)
    assert EnvConfig(scenario_set=None, env=str(config_dir() / 'worlds' / 'env2.yaml')).env
    with pytest.raises(ValueError, match=r'env.control_period: 0.15 must be an integer '
                                         r'multiple of dt \(0.1 s\) within \[0.1, 2\] s'):
        EnvConfig(control_period=0.15)
    with pytest.raises(ValueError, match=r'env.control_period: 0.05 must be'):
        EnvConfig(control_period=0.05)
    with pytest.raises(ValueError, match=r'env.mask_horizon: 0.2 s is shorter than '
                                         r'env.control_period \(0.4 s\)'):
        EnvConfig(control_period=0.4, mask_horizon=0.2)
    assert EnvConfig(control_period=0.4, mask_horizon=0.2, action_space='continuous')
    assert EnvConfig(dt=0.05).control_period == 0.05  # absent (an older config): one dt
    assert EnvConfig.from_dict({'dt': 0.2}).to_dict()['control_period'] == 0.2
