"""DeployedPolicy on contract frames decides exactly as the model does inside the Gym env."""

from __future__ import annotations

import dataclasses
import hashlib

import numpy as np
import pytest
import torch as th

from hydro_crowd_sim.core.sensors import SemanticSensors
from hydro_crowd_sim.core.sensors_config import SensorsConfig
from hydro_crowd_sim.core.session import SimSession, scenario_for
from hydro_crowd_sim.core.sim import SimConfig
from hydro_msgs_py import convert
from hydro_msgs_py.data import Plan
from hydro_msgs_py.params import project_path, robot_box
from hydro_msgs_py.route import locate
from hydro_nav_policy.deployed_policy import (
    HYDRO_KEY,
    OBS_KEY,
    ContractObserver,
    DeployedPolicy,
    DeploymentConfig,
    Frames,
    acting_path,
    load_encoders_for,
    observation_layout,
    sample_seed_of,
)
from hydro_nav_policy.env import EnvConfig, HydroCrowdNavEnv
from hydro_nav_policy.evaluation import PolicyAgent, model_agent, model_method
from hydro_nav_policy.frame_sync import PlanInput
from hydro_nav_policy.model_io import read_meta
from hydro_nav_policy.splits import ScenarioSpec

from tiny_model import make_tiny_model

CONFIG = EnvConfig(scenario_set=None, env=1, path_type='SI', density=1.0,
                   action_space='continuous', control_period=0.3, progress_window=1.5)
BOX = np.array(robot_box())
SHIPPED = project_path('models/default_policy/model.zip')


@pytest.fixture(scope='module')
def model_path(tmp_path_factory):
    threads = th.get_num_threads()
    th.set_num_threads(1)  # small convolutions: threads only contend on a shared machine
    yield make_tiny_model(tmp_path_factory.mktemp('tiny'), CONFIG, steps=128)
    th.set_num_threads(threads)


@pytest.fixture(scope='module')
def discrete_path(tmp_path_factory):
    threads = th.get_num_threads()
    th.set_num_threads(1)
    yield make_tiny_model(tmp_path_factory.mktemp('tiny_discrete'),
                          dataclasses.replace(CONFIG, action_space='discrete'), steps=64,
                          seed=1)
    th.set_num_threads(threads)


def frames_of(snap, **changes) -> Frames:
    frames = Frames(snap.pedestrians, snap.odometry, snap.goal, snap.fpv, snap.bev,
                    snap.vehicles, snap.plan)
    return dataclasses.replace(frames, **changes)


def test_same_observations_and_commands_as_the_env_step_for_step(model_path):
    policy = DeployedPolicy.load(model_path, BOX)
    env = HydroCrowdNavEnv(CONFIG, encoders=policy.encoders)
    spec = ScenarioSpec('custom', 1, 'SI', 1.0, 5)
    obs, _ = env.reset(options={'spec': spec})
    scenario, density = scenario_for(1, 'SI', 1.0, 0.1, spec.seed)
    sim = SimSession(scenario, SimConfig(dt=0.1, density=density), CONFIG.reward,
                     SemanticSensors(scenario, SensorsConfig.load()),
                     control_period=CONFIG.control_period)
    assert policy.config.dt == 0.3  # the sidecar's control period
    snap = sim.reset(spec.seed)
    for step in range(40):
        out = policy.act(frames_of(snap))
        action, _ = policy.model.predict(obs, deterministic=True)
        np.testing.assert_array_equal(out.observation, obs['obs'], err_msg=f'step {step}')
        np.testing.assert_array_equal(out.command, env.command_of(action))
        assert out.v_hat.shape == (3,) and np.all(np.isfinite(out.v_hat))
        obs, reward, terminated, truncated, _ = env.step(action)
        snap = sim.step(out.command)
        assert (reward, terminated, truncated) == (snap.signal.reward, snap.signal.terminated,
                                                   snap.signal.truncated)
        if terminated or truncated:
            break


def test_limits_clip_the_command(model_path):
    low, high = np.array([-0.01, -0.01, -0.01]), np.array([0.01, 0.01, 0.01])
    policy = DeployedPolicy.load(model_path, BOX, limits=(low, high))
    scenario, density = scenario_for(1, 'SI', 1.0, 0.1, 1)
    sim = SimSession(scenario, SimConfig(dt=0.1, density=density), CONFIG.reward,
                     SemanticSensors(scenario, SensorsConfig.load()))
    out = policy.act(frames_of(sim.reset(1)))
    assert np.all(out.command >= low) and np.all(out.command <= high)


def test_a_sidecar_without_env_config_is_refused(model_path):
    meta = read_meta(model_path)
    with pytest.raises(ValueError, match='no env config'):
        DeploymentConfig.from_meta({k: v for k, v in meta.items() if k != 'env'}, 'm.json')
    bad = dict(meta, env=dict(meta['env'], action_space='sideways'))
    with pytest.raises(ValueError, match=r"m\.json: bad env config.*'sideways'"):
        DeploymentConfig.from_meta(bad, 'm.json')
    old = dict(meta, env={k: v for k, v in meta['env'].items() if k != 'lookahead'})
    with pytest.raises(ValueError, match=r'm\.json: the sidecar has no env.lookahead: the model '
                                         r'was trained on the old observation'):
        DeploymentConfig.from_meta(old, 'm.json')
    # a model from before the scan (no obs_scan_rays in its sidecar) had none
    before_scan = dict(meta, env={k: v for k, v in meta['env'].items() if k != 'obs_scan_rays'})
    assert DeploymentConfig.from_meta(before_scan, 'm.json').obs_scan_rays == 0
    # ... and one from before the progress part had none
    before = dict(meta, env={k: v for k, v in meta['env'].items() if k != 'progress_window'})
    assert meta['env']['progress_window'] == 1.5
    assert DeploymentConfig.from_meta(before, 'm.json').progress_window == 0.0
    for key, value in (('lookahead', 0.1), ('lookahead', float('nan')), ('obs_vehicles', 2.5),
                       ('vehicle_range', 500.0), ('obs_scan_rays', -1), ('obs_scan_rays', 1.5),
                       ('progress_window', -1.0), ('progress_window', 100.0)):
        bad = dict(meta, env=dict(meta['env'], **{key: value}))
        with pytest.raises(ValueError, match=rf'm\.json: bad env config in the sidecar: '
                                             rf'env.{key}: .* allowed range'):
            DeploymentConfig.from_meta(bad, 'm.json')
    with pytest.raises(ValueError, match=r'env.lookahead: 25.0 is not a number in the allowed '
                                         r'range \[0.5, 20.0\]'):
        EnvConfig(lookahead=25.0)


def test_a_bad_or_missing_plan_falls_back_to_the_straight_segment(model_path):
    """No plan, a plan in another frame (and, through PlanInput, an empty or NaN one) give
    the observation of the straight segment [position, goal], never a NaN command; a plan in
    odom gives the sub-goal along it."""
    policy = DeployedPolicy.load(model_path, BOX)
    scenario, density = scenario_for(1, 'SI', 1.0, 0.1, 2)
    sim = SimSession(scenario, SimConfig(dt=0.1, density=density), CONFIG.reward,
                     SemanticSensors(scenario, SensorsConfig.load()))
    snap = sim.reset(2)
    state = policy.encoders.layout(0, 0).slices()['state']
    straight = np.stack([snap.odometry.position, snap.goal.position])
    segment = policy.observer.policy_input(frames_of(snap, plan=Plan(0, straight)))
    along = policy.observer.policy_input(frames_of(snap))
    point = locate(snap.plan.poses, snap.odometry.position, policy.config.lookahead)
    assert along[state][2] == pytest.approx(point.remaining, rel=1e-6)
    assert not np.allclose(along[state][:3], segment[state][:3])  # the route turns
    inputs = PlanInput()
    assert inputs.note_missing().startswith('no /plan received: following the straight')
    assert inputs.note_missing() is None  # said once
    empty = convert.plan_to_msg(snap.plan)
    empty.poses = []
    nan = convert.plan_to_msg(snap.plan)
    nan.poses[0].pose.position.x = float('nan')
    other = convert.plan_to_msg(dataclasses.replace(snap.plan, frame_id='map'))
    for msg, why in ((empty, 'empty path'), (nan, 'non-finite'), (other, "frame 'map'")):
        assert why in inputs.receive(msg) and inputs.plan is None
        for plan in (inputs.plan, Plan(0, snap.plan.poses, frame_id='map')):
            obs = policy.observer.policy_input(frames_of(snap, plan=plan))
            np.testing.assert_array_equal(obs, segment)
            command, _ = policy.command(frames_of(snap, plan=plan))
            assert np.isfinite(command).all()
    assert inputs.receive(convert.plan_to_msg(snap.plan)) is None
    np.testing.assert_array_equal(inputs.plan.poses, snap.plan.poses)


def test_the_sidecars_control_period_is_the_prediction_dt_old_sidecars_use_dt(model_path):
    meta = read_meta(model_path)
    assert meta['env']['control_period'] == CONFIG.control_period  # saved with the model
    env = dict(meta['env'], dt=0.1, control_period=0.3)
    assert DeploymentConfig.from_meta(dict(meta, env=env), 'm.json').dt == 0.3
    old = {k: v for k, v in env.items() if k != 'control_period'}  # before control periods
    assert DeploymentConfig.from_meta(dict(meta, env=old), 'm.json').dt == 0.1


def test_encoder_paths_relative_to_the_model_folder_are_resolved(model_path):
    meta = read_meta(model_path)
    env = dict(meta['env'], fpv_encoder='encoder_fpv.pt', bev_encoder='encoders/bev.pt')
    config = DeploymentConfig.from_meta(dict(meta, env=env), model_path)
    assert config.fpv_encoder == str(model_path.parent / 'encoder_fpv.pt')
    assert config.bev_encoder == str(model_path.parent / 'encoders' / 'bev.pt')
    absolute = DeploymentConfig.from_meta(meta, model_path)
    assert absolute.fpv_encoder == meta['env']['fpv_encoder']


def test_discrete_actions_map_like_the_env(model_path):
    meta = read_meta(model_path)
    config = DeploymentConfig.from_meta(dict(meta, env=dict(meta['env'],
                                                            action_space='discrete')), 'm')
    loaded = DeployedPolicy.load(model_path, BOX)
    policy = DeployedPolicy(loaded.model, config, loaded.encoders, BOX)
    env = HydroCrowdNavEnv(dataclasses.replace(CONFIG, action_space='discrete'),
                           encoders=loaded.encoders)
    for index in (0, 11, config.actions.n_discrete - 1):
        np.testing.assert_array_equal(policy.command_of(np.int64(index)), env.command_of(index))


def test_trained_and_frozen_encoders_decide_alike(discrete_path):
    """The deployed form (frozen encoders, direct action) gives a discrete policy's commands
    exactly: those of the trained encoders and ``model.predict(deterministic=True)`` on the
    full observation dict, step for step along an episode; the same v_hat; i^t to float
    rounding."""
    policy = DeployedPolicy.load(discrete_path, BOX)
    assert policy.direct
    size = policy.model.observation_space[OBS_KEY].shape[0]
    trained = load_encoders_for(policy.config, size, discrete_path)
    reference = ContractObserver(trained, policy.config, BOX)
    scenario, density = scenario_for(1, 'SI', 1.5, 0.1, 3)
    sim = SimSession(scenario, SimConfig(dt=0.1, density=density), CONFIG.reward,
                     SemanticSensors(scenario, SensorsConfig.load()))
    snap = sim.reset(3)
    actions = set()
    for step in range(60):
        obs = reference.observe(frames_of(snap))
        action, _ = policy.model.predict(obs, deterministic=True)
        out = policy.act(frames_of(snap))
        np.testing.assert_array_equal(out.command, policy.command_of(action), err_msg=f'{step}')
        np.testing.assert_allclose(out.observation, obs[OBS_KEY], rtol=0, atol=1e-5)
        v_hat = policy.regularizer.v_hat(th.as_tensor(obs[HYDRO_KEY][None]))[0].numpy()
        np.testing.assert_array_equal(out.v_hat, v_hat)
        actions.add(int(action))
        snap = sim.step(out.command)
        if snap.signal.terminated or snap.signal.truncated:
            break
    assert len(actions) > 1  # the episode exercised more than one action


def test_the_shipped_policy_loads_with_its_observation_size():
    """The shipped sidecar's route observation (object rows, scan, progress part) gives the
    network's input size; the same sidecar without the route keys is refused naming them."""
    meta = read_meta(SHIPPED)
    policy = DeployedPolicy.load(SHIPPED, BOX)
    assert policy.model.observation_space[OBS_KEY].shape[0] == observation_layout(
        policy.encoders, policy.config).size
    old = dict(meta, env={k: v for k, v in meta['env'].items() if k != 'lookahead'})
    with pytest.raises(ValueError, match=r'no env.lookahead.*old observation \(goal_x, goal_y'):
        DeploymentConfig.from_meta(old, SHIPPED)


@pytest.mark.parametrize('which', ['discrete', 'tiny', 'tiny saturated'])
def test_the_direct_action_is_what_predict_returns(which, model_path, discrete_path):
    """Discrete (a tiny categorical PPO) and continuous (the tiny PPO; saturated: its means
    pushed past the action space, which predict clips) on random policy inputs, including
    ones far outside the training range."""
    policy = DeployedPolicy.load(discrete_path if which == 'discrete' else model_path, BOX)
    assert policy.direct
    if which == 'tiny saturated':
        with th.no_grad():
            policy.model.policy.action_net.bias += th.tensor([3.0, -3.0, 0.0])
    spaces = policy.model.observation_space
    rng = np.random.default_rng(0)
    hydro = np.zeros(spaces[HYDRO_KEY].shape, np.float32)
    for scale in (0.5, 1.0, 5.0):
        for obs in (scale * rng.standard_normal((100, *spaces[OBS_KEY].shape))).astype(np.float32):
            expected, _ = policy.model.predict({OBS_KEY: obs, HYDRO_KEY: hydro},
                                               deterministic=True)
            got = policy.action(obs)
            assert got.dtype == expected.dtype and got.shape == expected.shape
            np.testing.assert_array_equal(got, expected)


def test_stochastic_actions_are_the_models_own(model_path):
    loaded = DeployedPolicy.load(model_path, BOX)
    policy = DeployedPolicy(loaded.model, loaded.config, loaded.encoders, BOX,
                            deterministic=False)
    assert not policy.direct
    obs = np.zeros(loaded.model.observation_space[OBS_KEY].shape, np.float32)
    th.manual_seed(4)
    first = policy.action(obs)
    th.manual_seed(4)
    np.testing.assert_array_equal(first, policy.model.predict({OBS_KEY: obs})[0])


@pytest.mark.parametrize('which', ['discrete', 'continuous'])
def test_seeded_draws_are_the_evaluated_ones(which, model_path, discrete_path):
    """With a sample seed the deployed action is a draw from the policy's distribution, the
    one ``evaluate.py --sample-seed`` draws (``PolicyAgent``) on the same inputs and episode
    seed; another episode seed draws otherwise; the mode is not what it returns."""
    path = discrete_path if which == 'discrete' else model_path
    loaded = DeployedPolicy.load(path, BOX)
    policy = DeployedPolicy(loaded.model, loaded.config, loaded.encoders, BOX, sample_seed=2)
    assert policy.direct
    agent = PolicyAgent(loaded.model, which, sample_seed=2)
    spaces = loaded.model.observation_space
    inputs = np.random.default_rng(0).standard_normal((60, *spaces[OBS_KEY].shape))
    hydro = np.zeros(spaces[HYDRO_KEY].shape, np.float32)

    def draws(episode_seed: int) -> list[np.ndarray]:
        policy.start_episode(episode_seed)
        return [policy.action(obs) for obs in inputs.astype(np.float32)]

    got = draws(9)
    agent.reset(ScenarioSpec('custom', 1, 'SI', 1.0, 0, fixed_seed=9))
    for obs, action in zip(inputs.astype(np.float32), got, strict=True):
        np.testing.assert_array_equal(action, agent.sample({OBS_KEY: obs, HYDRO_KEY: hydro},
                                                           None))
    assert any(not np.array_equal(a, b) for a, b in zip(got, draws(10), strict=True))
    mode = DeployedPolicy(loaded.model, loaded.config, loaded.encoders, BOX)
    assert any(not np.array_equal(a, mode.action(obs))
               for a, obs in zip(got, inputs.astype(np.float32), strict=True))


def test_seeded_draws_need_a_feed_forward_actor_critic(model_path):
    loaded = DeployedPolicy.load(model_path, BOX)
    loaded.model.policy.action_dist = object()  # a distribution the direct path cannot draw
    with pytest.raises(ValueError, match='seeded draws'):
        DeployedPolicy(loaded.model, loaded.config, loaded.encoders, BOX, sample_seed=0)


def test_the_shipped_policy_decides_as_in_the_env_on_a_road_with_vehicles():
    """The policy node's decision (``DeployedPolicy`` with the node's BEV resolution: its
    action mask read off the frames) is the evaluated one (the env's observation and
    ``action_masks()``, then ``predict``), step for step on a road scenario with vehicles
    and buildings. The env's mask used to sweep the simulator's exact walls: there the two
    parted within a few dozen decisions and the main job's episodes were not the evaluated
    ones."""
    agent, config = model_agent(str(SHIPPED))
    model = agent.model
    resolution = SensorsConfig.load().bev.resolution
    policy = DeployedPolicy.load(SHIPPED, BOX, bev_resolution=resolution)
    env = HydroCrowdNavEnv(dataclasses.replace(config, scenario_set=None),
                           encoders=policy.encoders)
    obs, _ = env.reset(options={'spec': ScenarioSpec('custom', 2, 'SI', 1.5, 1)})
    masked = vehicles = 0
    for step in range(80):
        frames = env.frames
        out = policy.act(frames)  # the node's decision: the command, then v_hat
        masks = env.action_masks()
        action, _ = model.predict(obs, deterministic=True, action_masks=masks)
        np.testing.assert_array_equal(  # the mask the node decided under (a pure read)
            policy.masks.mask(frames.odometry, frames.bev, BOX), masks, err_msg=f'step {step}')
        np.testing.assert_array_equal(out.observation, obs[OBS_KEY], err_msg=f'step {step}')
        np.testing.assert_array_equal(out.command, env.command_of(action),
                                      err_msg=f'step {step}')
        masked += int((~masks).sum())
        vehicles += len(frames.vehicles)
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
    assert masked > 0 and vehicles > 0 and step > 40


def test_a_models_acting_file_names_its_sample_seed(tmp_path):
    model = tmp_path / 'model.zip'
    assert acting_path(model) == tmp_path / 'model.acting.json'
    assert sample_seed_of(model) is None  # no file: the mode
    for text, seed in (('{"sample_seed": 3, "chosen_by": "x"}', 3),
                       ('{"sample_seed": null}', None)):
        acting_path(model).write_text(text)
        assert sample_seed_of(model) == seed
    for bad in ('{"sample_seed": -1}', '{"sample_seed": true}', '{"sample_seed": 1.5}', '[1]',
                'not json'):
        acting_path(model).write_text(bad)
        with pytest.raises(ValueError, match=r'model\.acting\.json'):
            sample_seed_of(model)


def test_results_name_the_model_by_its_bytes(model_path, discrete_path):
    """A results file's ``method`` ties it to the model it measured: the sha256 of the file,
    so two models at one path (``models/default_policy/model.zip`` over time) differ, with the
    steps of its sidecar, how it acts and in which action space."""
    methods = {}
    for path, sample_seed in ((model_path, None), (discrete_path, 3)):
        agent, cfg = model_agent(str(path), sample_seed=sample_seed)
        methods[path] = model_method(path, agent, cfg)
        assert methods[path]['model_sha256'] == hashlib.sha256(path.read_bytes()).hexdigest()
        assert methods[path]['rl_timesteps'] == read_meta(path)['num_timesteps']
        assert methods[path]['sample_seed'] == sample_seed
    assert methods[model_path]['model_sha256'] != methods[discrete_path]['model_sha256']
    # PPO acts in either action space: the file says which (a row of its own in the tables)
    assert methods[model_path]['action_space'] == 'continuous'
    assert methods[discrete_path]['action_space'] == 'discrete'
