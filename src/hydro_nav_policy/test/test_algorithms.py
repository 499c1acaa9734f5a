"""The eleven regularized algorithms against upstream SB3 / sb3-contrib (tiny nets, few steps)."""

import hashlib
import inspect
import re
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest
import sb3_contrib
import stable_baselines3
import torch as th
from stable_baselines3.common.torch_layers import CombinedExtractor

from hydro_nav_policy.actions import ActionMap
from hydro_nav_policy.algorithms import ALGORITHMS, BY_UPSTREAM, UPSTREAM
from hydro_nav_policy.hydro_obs import HYDRO_KEY, HydroCombinedExtractor, HydroObsLayout
from hydro_nav_policy.regularization import HydroRegConfig
from hydro_nav_policy.toy_env import ToyHydroEnv

th.set_num_threads(1)

NAMES = list(ALGORITHMS)
DISCRETE_ONLY = {"dqn", "qrdqn", "maskable_ppo"}
CONTINUOUS_ONLY = {"sac", "tqc", "td3", "ddpg"}
HOOKED = {"td3", "ddpg", "ppo", "a2c", "trpo", "recurrent_ppo", "maskable_ppo"}
TARGET = (1.0, 0.2, 0.0)
K = 2
OFF_POLICY = dict(learning_starts=32, batch_size=16, train_freq=4, gradient_steps=2)
KWARGS = {
    "dqn": OFF_POLICY, "qrdqn": OFF_POLICY, "sac": OFF_POLICY, "tqc": OFF_POLICY,
    "td3": OFF_POLICY, "ddpg": OFF_POLICY,
    "ppo": dict(n_steps=32, batch_size=16, n_epochs=2),
    "a2c": dict(n_steps=8),
    "trpo": dict(n_steps=32, batch_size=16),
    "recurrent_ppo": dict(n_steps=32, batch_size=16, n_epochs=2),
    "maskable_ppo": dict(n_steps=32, batch_size=16, n_epochs=2),
}
#: sha256 of inspect.getsource(Upstream.train) for stable-baselines3 / sb3-contrib 2.9.2.
#: If one fails, upstream train() changed: re-copy it into hydro_nav_policy/algorithms/ and
#: re-insert the "# >>> hydro-reg" blocks, then update the pin.
UPSTREAM_TRAIN_SHA256 = {
    "dqn": "696507cb4053336a892a34781e07fc6884c8d43673ea5cc7cb463f64e086c17e",
    "ppo": "7c8d09940123242f0ac401c5ec2cc858b8bf3339f571c222382f048ffd8306ae",
    "sac": "0ac7abe1c18ba7fe1b8a5bbf2b301b6fff4f4573aa02c4342187a953600ce50c",
    "a2c": "298ebd063ccbd98935e536541b6b75d2a2f2305e75140b975228a2ecb4b5e656",
    "ddpg": "4f3638f813b0efba78224a5bf37c407f045c868efa60fcbefc717c02b5ddbc78",
    "td3": "4f3638f813b0efba78224a5bf37c407f045c868efa60fcbefc717c02b5ddbc78",
    "qrdqn": "a6f745272c74831864f8eeeb5b0d5de31c97d168e04d2a29c846ca2b568cfa41",
    "trpo": "5540432be9b6d80e4e4222729c75363c94f19e85fc625efeb54c83babab2af43",
    "tqc": "eccee1e17ece85ba60d7e57cacc034d07e33c0819b7c354c30546ee5229bc690",
    "recurrent_ppo": "0f56ee8be5913454b640ce3041376e167e894c7e92f799727b07a9742fda1432",
    "maskable_ppo": "79500464b6a71d5adcfdf10028df56fbaf72b7754952e760f9e377610b9cf809",
}
MARKED = re.compile(r"\n[ ]*# >>> hydro-reg.*?# <<< hydro-reg", re.S)


def _env(name: str, discrete: bool | None = None) -> ToyHydroEnv:
    if discrete is None:
        discrete = name in DISCRETE_ONLY
    return ToyHydroEnv(n_features=4, discrete=discrete, layout=HydroObsLayout(K),
                       target_velocity=TARGET, episode_length=16)


def _make(cls, name: str, env=None, **extra):
    policy = "MultiInputLstmPolicy" if name == "recurrent_ppo" else "MultiInputPolicy"
    policy_kwargs = dict(net_arch=[16], features_extractor_class=HydroCombinedExtractor)
    if name == "recurrent_ppo":
        policy_kwargs["lstm_hidden_size"] = 8
    kwargs = {**KWARGS[name], **extra}
    return cls(policy, env if env is not None else _env(name), seed=0,
               policy_kwargs=policy_kwargs, **kwargs)


def _params(model) -> dict[str, th.Tensor]:
    return {k: v.detach().clone() for k, v in model.policy.state_dict().items()}


def test_installed_versions_are_pinned():
    assert stable_baselines3.__version__ == "2.9.2"
    assert sb3_contrib.__version__ == "2.9.2"


@pytest.mark.parametrize("name", NAMES)
def test_upstream_train_is_unchanged(name):
    src = inspect.getsource(UPSTREAM[name].train)
    assert hashlib.sha256(src.encode()).hexdigest() == UPSTREAM_TRAIN_SHA256[name]


@pytest.mark.parametrize("name", NAMES)
def test_train_is_upstream_plus_marked_blocks_only(name):
    ours = inspect.getsource(ALGORITHMS[name].train)
    assert "# >>> hydro-reg" in ours
    assert MARKED.sub("", ours) == inspect.getsource(UPSTREAM[name].train)


def test_registries():
    assert len(ALGORITHMS) == 11 and set(ALGORITHMS) == set(UPSTREAM)
    for name, cls in ALGORITHMS.items():
        assert issubclass(cls, UPSTREAM[name]) and BY_UPSTREAM[UPSTREAM[name]] is cls


@pytest.mark.parametrize("name", NAMES)
def test_off_gives_parameters_identical_to_upstream(name):
    # Build and train one after the other: SB3 seeds and draws from global RNGs too.
    upstream = _make(UPSTREAM[name], name)
    before = _params(upstream)
    upstream.learn(96)
    up = _params(upstream)
    ours = _make(ALGORITHMS[name], name, hydro_reg=HydroRegConfig(enabled=False, k_pedestrians=K))
    assert all(th.equal(before[k], v) for k, v in _params(ours).items())
    ours.learn(96)
    me = _params(ours)
    assert up.keys() == me.keys()
    assert any(not th.equal(before[k], up[k]) for k in up)  # training did update
    for k in up:
        assert th.equal(up[k], me[k]), k


def _obs_batch(env: ToyHydroEnv, n: int = 32) -> dict[str, np.ndarray]:
    obs, _ = env.reset(seed=123)
    rows = [obs]
    for _ in range(n - 1):
        rows.append(env.step(env.action_space.sample())[0])
    return {k: np.stack([r[k] for r in rows]) for k in rows[0]}


def _commanded_velocity(model, name: str, obs: dict[str, np.ndarray]) -> np.ndarray:
    """(N, 3) command as the regularizer sees it (mean action / expected grid velocity)."""
    am = model.action_map
    with th.no_grad():
        if name in HOOKED:  # the output of the module the regularizer reads (own hook)
            module = model
            for attr in model.hydro_output_module.split("."):
                module = getattr(module, attr)
            seen = []
            handle = module.register_forward_hook(lambda _m, _i, o: seen.append(o))
            model.predict(obs, deterministic=True)
            handle.remove()
            out = seen[-1]
        else:
            t_obs, _ = model.policy.obs_to_tensor(obs)
            if name in ("sac", "tqc"):
                out = model.actor(t_obs, deterministic=True)
            elif name == "dqn":
                out = model.q_net(t_obs) / model.hydro_reg.softmax_temperature
            else:
                out = model.quantile_net(t_obs).mean(1) / model.hydro_reg.softmax_temperature
        if isinstance(model.action_space, gym.spaces.Box):
            return am.box_to_velocity_torch(out).numpy()
        return am.expected_velocity_torch(th.softmax(out, -1)).numpy()


def _actor_params(model, name: str) -> list[th.Tensor]:
    if name in ("sac", "tqc", "td3", "ddpg"):
        return list(model.actor.parameters())
    if name == "dqn":
        return list(model.q_net.parameters())
    if name == "qrdqn":
        return list(model.quantile_net.parameters())
    return list(model.policy.action_net.parameters())


ON_POLICY = {"ppo", "a2c", "trpo", "recurrent_ppo", "maskable_ppo"}
STEPS = {"ppo": 320, "a2c": 256, "trpo": 640, "recurrent_ppo": 320, "maskable_ppo": 320}
CASES = [(n, n in DISCRETE_ONLY) for n in NAMES] + [
    (n, True) for n in ("ppo", "a2c", "trpo", "recurrent_ppo")]


@pytest.mark.parametrize(("name", "discrete"), CASES)
def test_on_gradient_reaches_actor_and_command_moves_to_v_hat(name, discrete):
    cfg = HydroRegConfig(k_pedestrians=K, speed_weight=10.0, gamma=0.0, softmax_temperature=0.1)
    env = _env(name, discrete)
    on_policy = name in ON_POLICY
    model = _make(ALGORITHMS[name], name, env=env, hydro_reg=cfg,
                  learning_rate=1e-2 if on_policy else 3e-3)
    obs = _obs_batch(_env(name, discrete))
    target = np.asarray(TARGET)[:2]
    before = np.abs(_commanded_velocity(model, name, obs)[:, :2] - target).mean()

    seen = {"grad_to_actor": [], "backward": 0}
    params = _actor_params(model, name)
    losses = model._hydro.losses

    def spy(*args, **kwargs):
        out = losses(*args, **kwargs)
        if out.requires_grad:
            grads = th.autograd.grad(out, params, retain_graph=True, allow_unused=True)
            seen["grad_to_actor"].append(any(g is not None and g.abs().sum() > 0 for g in grads))
            out.register_hook(lambda g: seen.__setitem__("backward", seen["backward"] + 1))
        return out

    model._hydro.losses = spy
    model.learn(STEPS.get(name, 160))
    assert seen["grad_to_actor"] and all(seen["grad_to_actor"])
    # every term was backpropagated (TRPO differentiates once per actor parameter)
    assert seen["backward"] >= len(seen["grad_to_actor"])
    assert np.isfinite(model.logger.name_to_value["train/hydro_speed_loss"])
    assert "train/hydro_posture_loss" in model.logger.name_to_value
    after = np.abs(_commanded_velocity(model, name, obs)[:, :2] - target).mean()
    assert after < 0.7 * before, (before, after)
    # Control: the same training without the regularizer (zero reward) does not get there.
    control = _make(ALGORITHMS[name], name, env=_env(name, discrete),
                    hydro_reg=replace(cfg, enabled=False),
                    learning_rate=1e-2 if on_policy else 3e-3)
    control.learn(STEPS.get(name, 160))
    after_off = np.abs(_commanded_velocity(control, name, obs)[:, :2] - target).mean()
    assert after < 0.6 * after_off, (after, after_off)


@pytest.mark.parametrize("name", NAMES)
def test_save_load_keeps_config(name, tmp_path):
    cfg = HydroRegConfig(k_pedestrians=K, gamma=0.3, posture_mode="squared",
                         posture_weights="centrality", rotate_sign="paper")
    am = ActionMap(v_forward=(0.0, 1.2))
    model = _make(ALGORITHMS[name], name, hydro_reg=cfg, action_map=am)
    model.save(tmp_path / "model.zip")
    loaded = ALGORITHMS[name].load(tmp_path / "model.zip", env=_env(name))
    assert loaded.hydro_reg == cfg and loaded.action_map == am
    assert loaded._hydro.config == cfg
    assert any(isinstance(m, HydroCombinedExtractor) for m in loaded.policy.modules())
    if name in HOOKED:
        assert loaded._hydro_hook is not None


class _MultiDiscrete(gym.ActionWrapper):
    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.action_space = gym.spaces.MultiDiscrete([75])

    def action(self, action):
        return int(action[0])


def test_enabled_needs_the_hydro_key_and_matching_spaces():
    cfg = HydroRegConfig(k_pedestrians=K)
    env = _env("ppo")
    no_hydro = gym.wrappers.FilterObservation(env, ["features"])
    with pytest.raises(ValueError, match='"hydro" key'):
        ALGORITHMS["ppo"]("MultiInputPolicy", no_hydro, hydro_reg=cfg, n_steps=8, batch_size=8)
    with pytest.raises(ValueError, match=r"shape \(32,\)"):
        ALGORITHMS["ppo"]("MultiInputPolicy", env, hydro_reg=replace(cfg, k_pedestrians=3),
                          n_steps=8, batch_size=8)
    with pytest.raises(ValueError, match="n_discrete=45"):
        ALGORITHMS["dqn"]("MultiInputPolicy", _env("dqn"), hydro_reg=cfg,
                          action_map=ActionMap(n_forward=3))
    with pytest.raises(ValueError, match="only"):
        ALGORITHMS["ppo"]("MultiInputPolicy", _MultiDiscrete(_env("dqn")), hydro_reg=cfg)
    wide = gym.wrappers.RescaleAction(env, np.float32(-2.0), np.float32(2.0))
    with pytest.raises(ValueError, match=r"Box\(\[-1, 1\]\^3\)"):
        ALGORITHMS["ppo"]("MultiInputPolicy", wide, hydro_reg=cfg)
    with pytest.raises(TypeError, match="HydroRegConfig"):
        ALGORITHMS["ppo"]("MultiInputPolicy", env, hydro_reg={"gamma": 1.0})
    with pytest.warns(UserWarning, match="ignores the \"hydro\" key"):
        ALGORITHMS["ppo"]("MultiInputPolicy", env, hydro_reg=cfg, n_steps=8, batch_size=8,
                          policy_kwargs=dict(features_extractor_class=CombinedExtractor))
    # The observation space keeps the key, so the network must not see it:
    model = ALGORITHMS["ppo"]("MultiInputPolicy", env, hydro_reg=cfg, n_steps=8, batch_size=8)
    assert HYDRO_KEY not in model.policy.features_extractor.extractors
