"""A trained policy used outside the Gymnasium env: contract frames in, a command out.

``DeployedPolicy.load(path)`` reads an SB3 model saved by ``model_io.save_model`` and the env
config in its sidecar (``meta['env']``: action space and map, control period, perception range,
regularization, encoder files), and ``act(frames)`` builds the SAME observation as
``HydroCrowdNavEnv._observe`` (``observation.build_observation``, and for the predicted
velocity ``perception.perception_from_frames`` + ``hydro_obs.build_hydro_obs``), runs the
model and maps its action through ``actions.ActionMap``. No simulator import: this is what
the policy node runs on a robot.

The goal part of p^t is the sub-goal ``lookahead`` m along the global plan (``/plan``, frame
``odom``; ``route_of``): without a plan, or with one in another frame, the route is the
straight segment from the odometry position to ``/goal_pose``. A sidecar without the
route observation's keys (``lookahead``, ``obs_pedestrians``, ``obs_vehicles``,
``vehicle_range``: a model trained before them, on the final goal) is refused by name.

For latency the deployed form computes the same numbers in fewer operations: the encoders are
``feature_extractor.FrozenEncoder`` (batch norm folded, the first convolution read off the
label map; equal to the trained encoders to float rounding), a deterministic actor-critic
action is the mode of the policy's distribution computed as SB3 computes it, without
``model.predict``'s per-call overhead (the same action), or with a ``sample_seed`` a draw
from that distribution by the episode's seeded generator (``action_draws``); ``command``
publishes before ``prediction`` computes the "hydro" key (which the network never sees).

A MaskablePPO model also gets the env's action mask (``masks.FrameMasks``: the static mask
read off the BEV, and the vehicle mask on the frames' vehicles, velocities by track id against
the previous frame): a robot's policy never picks a move that meets a perceived vehicle within
``vehicle_horizon``, or a lethal BEV pixel within ``mask_horizon`` (where some move does not).

The one difference from the env: the agent's own box (b at t and t+dt, Eq. 4) is not on the
contract's topics, so the "agent" fluid element uses a fixed ``agent_box`` (a robot is
rigid); the predicted velocity v_hat is published for inspection, the network never sees it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from sb3_contrib.common.maskable.distributions import MaskableCategoricalDistribution
from sb3_contrib.common.maskable.policies import MaskableActorCriticPolicy
from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy
from stable_baselines3.common.distributions import (
    CategoricalDistribution,
    DiagGaussianDistribution,
)
from stable_baselines3.common.policies import ActorCriticPolicy
from torch.nn import functional as F  # noqa: N812

from hydro_msgs_py import frames as tf_frames
from hydro_msgs_py.data import (
    AgentOdometry,
    GoalPose,
    PedestrianSet,
    Plan,
    SemanticImage,
    VehicleSet,
)
from hydro_msgs_py.route import locate
from hydro_nav_policy.action_draws import draw_categorical, draw_gaussian, episode_generator
from hydro_nav_policy.actions import ActionMap
from hydro_nav_policy.hydro_obs import HYDRO_KEY, build_hydro_obs
from hydro_nav_policy.masks import (
    MASK_MARGIN,
    VEHICLE_HORIZON,
    VEHICLE_MARGIN,
    VEHICLE_RANGE,
    FrameMasks,
)
from hydro_nav_policy.model_io import beside_model, load_model, read_meta
from hydro_nav_policy.observation import (
    OBJECT_SIZE,
    ObservationLayout,
    SensorEncoders,
    build_observation,
    load_sensor_encoders,
    object_vectors,
)
from hydro_nav_policy.perception import perception_from_frames, track_velocities
from hydro_nav_policy.progress_window import ProgressWindow
from hydro_nav_policy.regularization import HydroRegConfig, HydroRegularizer

OBS_KEY = 'obs'  # the env's policy-input key (hydro_nav_policy.env.OBS_KEY)
ACTION_SPACES = ('discrete', 'continuous')
#: action distributions whose deterministic action ``DeployedPolicy.action`` computes itself
CATEGORICAL = (CategoricalDistribution, MaskableCategoricalDistribution)
DIRECT_DISTRIBUTIONS = (*CATEGORICAL, DiagGaussianDistribution)
#: allowed ranges of the route observation's keys (``EnvConfig`` validates them as well)
OBSERVATION_RANGES: dict[str, tuple[float, float]] = {
    'lookahead': (0.5, 20.0), 'vehicle_range': (0.5, 100.0),
    'obs_pedestrians': (0, 32), 'obs_vehicles': (0, 32), 'obs_scan_rays': (0, 360),
    'progress_window': (0.0, 60.0)}
#: keys of ``OBSERVATION_RANGES`` a sidecar may lack, with the value a model without them had
OPTIONAL_OBSERVATION_KEYS: dict[str, float] = {'obs_scan_rays': 0, 'progress_window': 0.0}


def check_observation_keys(values: dict[str, Any]) -> None:
    """Raise ``ValueError`` naming the key and its range for a route observation key out of
    ``OBSERVATION_RANGES`` (the counts must be integers)."""
    for name, (lo, hi) in OBSERVATION_RANGES.items():
        value = values[name]
        count = name.startswith('obs_')
        if isinstance(value, bool) or not isinstance(value, int if count else int | float) \
                or not lo <= value <= hi:
            kind = 'an integer' if count else 'a number'
            raise ValueError(f'env.{name}: {value!r} is not {kind} in the allowed range '
                             f'[{lo}, {hi}]')


def observation_layout(encoders: SensorEncoders, config: Any) -> ObservationLayout:
    """The layout of i^t that ``encoders`` give with the route observation keys of ``config``
    (a ``DeploymentConfig`` or an ``EnvConfig``: object rows, scan rays, progress window)."""
    return encoders.layout(config.obs_pedestrians, config.obs_vehicles, config.obs_scan_rays,
                           config.progress_window)


@dataclass(frozen=True)
class Frames:
    """One synchronised observation: everything stamped ``odometry.stamp_ns`` (the plan is
    latched: the newest one received)."""

    pedestrians: PedestrianSet
    odometry: AgentOdometry
    goal: GoalPose
    fpv: SemanticImage
    bev: SemanticImage
    vehicles: VehicleSet | None = None  # None: no vehicle tracker
    plan: Plan | None = None  # None: no global plan (the straight segment to the goal)


def plan_problem(plan: Plan | None) -> str | None:
    """Why ``plan`` cannot be followed (None: it can): missing, or not in ``odom`` (the
    odometry's frame; a Plan value is never empty nor NaN, its decoder refuses those)."""
    if plan is None:
        return 'no /plan'
    if plan.frame_id != tf_frames.ODOM:
        return f'/plan in frame {plan.frame_id!r}, not {tf_frames.ODOM!r}'
    return None


def route_of(frames: Frames) -> np.ndarray:
    """The route (K, 2) the sub-goal is taken on: the plan of ``frames`` unless
    ``plan_problem``, else the straight segment [odometry position, goal]."""
    if plan_problem(frames.plan) is None:
        return frames.plan.poses
    return np.stack([frames.odometry.position, frames.goal.position])


@dataclass(frozen=True)
class PolicyOutput:
    """What one decision produces."""

    command: np.ndarray  # (3,) v_forward, v_lateral, yaw_rate (clipped to the limits)
    v_hat: np.ndarray  # (3,) hydrodynamic velocity v^(t+dt) (Eq. 10), body frame
    observation: np.ndarray  # i^t (Eq. 1) the network saw


@dataclass(frozen=True)
class DeploymentConfig:
    """The parts of a model's env config the policy needs (from its sidecar)."""

    action_space: str
    actions: ActionMap
    dt: float  # s, the control period: one decision, Delta t of Eqs. 3-9 between frames
    perception_range: float
    regularization: HydroRegConfig
    lookahead: float = 3.0  # m along the plan to the sub-goal
    obs_pedestrians: int = 6  # k nearest pedestrians in the observation
    obs_vehicles: int = 4  # k nearest vehicles in the observation
    obs_scan_rays: int = 0  # rays of the BEV range scan in the observation
    progress_window: float = 0.0  # s of the observation's progress part (0: none)
    vehicle_range: float = VEHICLE_RANGE  # m, vehicles farther away: not observed nor masked
    fpv_encoder: str | None = None
    bev_encoder: str | None = None
    vehicle_horizon: float = VEHICLE_HORIZON  # s, look-ahead of the vehicle mask
    vehicle_margin: float = VEHICLE_MARGIN  # m
    mask_horizon: float = 0.5  # s, look-ahead of the static mask (the env's, on the BEV here)
    mask_margin: float = MASK_MARGIN  # m, the static mask's clearance to the BEV's lethal pixels

    def __post_init__(self) -> None:
        check_observation_keys({k: getattr(self, k) for k in OBSERVATION_RANGES})

    @classmethod
    def from_meta(cls, meta: dict[str, Any], source: str | Path) -> DeploymentConfig:
        """Read ``meta['env']`` (``EnvConfig.to_dict()``) and ``meta['regularization']`` (the
        model's, else the env's); encoder paths relative to the model's folder (how
        ``training.bundle_encoders`` stores them) are made absolute. Errors name ``source``."""
        env = meta.get('env')
        if not isinstance(env, dict):
            raise ValueError(f'{source}: the sidecar has no env config (meta["env"]); save the '
                             'model with the EnvConfig it was trained on')
        folder = Path(source).parent

        def encoder(key: str) -> str | None:
            return beside_model(env.get(key), folder)

        env = {**OPTIONAL_OBSERVATION_KEYS, **env}
        missing = [k for k in OBSERVATION_RANGES if k not in env]
        if missing:
            raise ValueError(f'{source}: the sidecar has no env.{", env.".join(missing)}: the '
                             'model was trained on the old observation (goal_x, goal_y, '
                             'goal_distance, no object rows); retrain it for the route '
                             'observation (subgoal_x, subgoal_y, remaining, k nearest '
                             'pedestrians and vehicles)')
        try:
            space = env['action_space']
            if space not in ACTION_SPACES:
                raise ValueError(f'action_space {space!r} is not one of {list(ACTION_SPACES)}')
            reg = meta.get('regularization') or env.get('regularization') or {}
            return cls(action_space=space, actions=ActionMap.from_dict(env.get('actions') or {}),
                       dt=float(env.get('control_period', env['dt'])),
                       perception_range=float(env['perception_range']),
                       regularization=HydroRegConfig.from_dict(reg),
                       **{k: env[k] for k in OBSERVATION_RANGES},
                       fpv_encoder=encoder('fpv_encoder'), bev_encoder=encoder('bev_encoder'),
                       vehicle_horizon=float(env.get('vehicle_horizon', VEHICLE_HORIZON)),
                       vehicle_margin=float(env.get('vehicle_margin', VEHICLE_MARGIN)),
                       mask_horizon=float(env.get('mask_horizon', 0.5)),
                       mask_margin=float(env.get('mask_margin', MASK_MARGIN)))
        except (KeyError, TypeError, ValueError) as err:
            raise ValueError(f'{source}: bad env config in the sidecar: {err}') from None


class ContractObserver:
    """Builds the env's observation dict from contract frames (the policy's and the trainer's
    one code path): {obs: i^t (Eq. 1), hydro: the regularizer's inputs}."""

    def __init__(self, encoders: SensorEncoders, config: DeploymentConfig,
                 agent_box: np.ndarray) -> None:
        self.encoders, self.config = encoders, config
        self.agent_box = np.asarray(agent_box, dtype=np.float64)
        self._prev: PedestrianSet | None = None
        self._prev_vehicles: VehicleSet | None = None
        self._progress = (ProgressWindow(config.progress_window)
                          if config.progress_window > 0 else None)

    def reset_history(self) -> None:
        """Forget the previous pedestrian and vehicle frames and the progress (a new episode
        or a gap)."""
        self._prev = self._prev_vehicles = None
        if self._progress is not None:
            self._progress.reset()

    def observe(self, frames: Frames, boxes: tuple[np.ndarray, np.ndarray] | None = None
                ) -> dict[str, np.ndarray]:
        """The observation of ``frames`` (pedestrian velocities against the previous frame).

        ``boxes`` = (b, b') of Eq. 4, the agent's box at the previous and this frame, where
        known (the simulator); else the configured ``agent_box`` for both."""
        obs = self.policy_input(frames)
        return {OBS_KEY: obs, HYDRO_KEY: self.hydro(frames.pedestrians, frames.odometry, boxes)}

    def policy_input(self, frames: Frames) -> np.ndarray:
        """i^t (Eq. 1) of one observation (``observation`` module docstring), float32: the
        sub-goal on ``route_of(frames)``, the object rows with velocities against the previous
        frames (the vehicles become the previous ones; the pedestrians do in ``hydro``)."""
        c, o = self.config, frames.odometry
        point = locate(route_of(frames), o.position, c.lookahead)
        rows = np.concatenate([
            self._objects(self._prev, frames.pedestrians, o, c.obs_pedestrians,
                          c.perception_range),
            self._objects(self._prev_vehicles, frames.vehicles, o, c.obs_vehicles,
                          c.vehicle_range)])
        self._prev_vehicles = frames.vehicles
        progress = (None if self._progress is None
                    else np.array([self._progress.update(o.stamp_ns, point.remaining)]))
        return build_observation(self.encoders, frames.fpv.labels[None], frames.bev.labels[None],
                                 o.position[None], np.array([o.yaw]), o.velocity[None],
                                 np.array([o.yaw_rate]), point.subgoal[None],
                                 np.array([point.remaining]), rows[None],
                                 c.obs_scan_rays, progress)[0]

    def _objects(self, prev: PedestrianSet | None, cur: PedestrianSet | None,
                 odometry: AgentOdometry, k: int, max_range: float) -> np.ndarray:
        """The k object rows of ``cur`` (zeros when None: no tracker)."""
        if cur is None or k == 0:
            return np.zeros(OBJECT_SIZE * k, dtype=np.float32)
        return object_vectors(odometry.position, odometry.yaw, odometry.velocity, cur.position,
                              track_velocities(prev, cur, self.config.dt), cur.box, k,
                              max_range)

    def hydro(self, pedestrians: PedestrianSet, odometry: AgentOdometry,
              boxes: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
        """The "hydro" key (the regularizer's inputs) of this pedestrian frame, which becomes
        the previous one; ``boxes`` as in ``observe``."""
        reg = self.config.regularization
        box_prev, box = boxes if boxes is not None else (self.agent_box, self.agent_box)
        perception = perception_from_frames(self._prev, pedestrians, odometry, box_prev, box,
                                            self.config.dt, self.config.perception_range)
        hydro = build_hydro_obs(perception, reg.layout, reg.strategy, reg.rotate_sign,
                                reg.smoothing_length)
        self._prev = pedestrians
        return hydro


def acting_path(path: str | Path) -> Path:
    """``model.acting.json`` beside ``model.zip``: how the model acts, chosen on the
    validation set (``sample_seed_of``)."""
    return Path(path).with_suffix('.acting.json')


def sample_seed_of(path: str | Path) -> int | None:
    """The sample seed a saved model acts with (seeded draws, ``action_draws``) as its
    ``acting_path`` file says (``{"sample_seed": N, "chosen_by": ...}``), None (its mode)
    without that file or with a null seed; a bad seed is a ``ValueError`` naming the file."""
    file = acting_path(path)
    if not file.is_file():
        return None
    try:
        seed = json.loads(file.read_text()).get('sample_seed')
    except (json.JSONDecodeError, AttributeError) as err:
        raise ValueError(f'{file}: not a JSON object with a sample_seed: {err}') from None
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
        raise ValueError(f'{file}: sample_seed must be null or an integer >= 0, got {seed!r}')
    return seed


def control_period_of(path: str | Path) -> float:
    """The control period (s) a saved model decides at (its sidecar's; ``from_meta``), for
    the simulator that runs it."""
    return DeploymentConfig.from_meta(read_meta(path), Path(path)).dt


def load_encoders_for(config: DeploymentConfig, observation_size: int, source: str | Path,
                      fpv_encoder: str | None = None,
                      bev_encoder: str | None = None) -> SensorEncoders:
    """The encoders of a model: given files, else the sidecar's, else the shipped ones; with
    the sidecar's object rows they must give the model's observation size."""
    encoders = load_sensor_encoders(fpv_encoder or config.fpv_encoder,
                                    bev_encoder or config.bev_encoder)
    size = observation_layout(encoders, config).size
    if size != observation_size:
        raise ValueError(f'{source}: the model expects an observation of size '
                         f'{observation_size}, the encoders and the sidecar\'s object rows and '
                         f'scan rays give {size}')
    return encoders


class DeployedPolicy:
    """A loaded model and what it needs to act on contract frames (module docstring)."""

    def __init__(self, model: Any, config: DeploymentConfig, encoders: SensorEncoders,
                 agent_box: np.ndarray, limits: tuple[np.ndarray, np.ndarray] | None = None,
                 deterministic: bool = True, bev_resolution: float | None = None,
                 sample_seed: int | None = None) -> None:
        self.model, self.config, self.encoders = model, config, encoders
        self.observer = ContractObserver(encoders, config, agent_box)
        self.limits = limits
        self.deterministic = deterministic
        self.sample_seed = sample_seed
        self.regularizer = HydroRegularizer(config.regularization, config.actions)
        policy = model.policy
        policy.set_training_mode(False)  # once, not on every predict
        # actor-critic policies (PPO, A2C, TRPO, MaskablePPO) without a state
        feedforward = (isinstance(policy, (ActorCriticPolicy, MaskableActorCriticPolicy))
                       and not isinstance(policy, RecurrentActorCriticPolicy)
                       and isinstance(policy.action_dist, DIRECT_DISTRIBUTIONS))
        if sample_seed is not None and not feedforward:
            raise ValueError('seeded draws (sample_seed) need a feed-forward actor-critic '
                             'policy with a categorical or diagonal Gaussian distribution')
        self.direct = feedforward and (deterministic or sample_seed is not None)
        self.start_episode(0)
        # a model trained with action masks (MaskablePPO) gets the env's masks
        self.masks = (FrameMasks(config.actions, config.mask_horizon, bev_resolution,
                                 config.vehicle_horizon, config.vehicle_range,
                                 config.vehicle_margin, config.mask_margin)
                      if isinstance(policy, MaskableActorCriticPolicy)
                      and config.action_space == 'discrete' else None)

    @classmethod
    def load(cls, path: str | Path, agent_box: np.ndarray, device: str = 'cpu',
             limits: tuple[np.ndarray, np.ndarray] | None = None,
             fpv_encoder: str | None = None, bev_encoder: str | None = None,
             deterministic: bool = True, data: bytes | None = None,
             bev_resolution: float | None = None,
             sample_seed: int | None = None) -> DeployedPolicy:
        """Load ``path`` (.zip + .json sidecar; ``data``: the zip's bytes, already read and
        checked); encoder files: given, else the sidecar's, else the shipped ones;
        ``bev_resolution`` (m per pixel) turns on the static mask read off the BEV;
        ``sample_seed``: act by seeded draws (``start_episode``)."""
        model, meta = load_model(path, device=device, data=data)
        config = DeploymentConfig.from_meta(meta, Path(path))
        encoders = load_encoders_for(config, model.observation_space[OBS_KEY].shape[0], path,
                                     fpv_encoder, bev_encoder)
        return cls(model, config, encoders.frozen(), agent_box, limits, deterministic,
                   bev_resolution, sample_seed)

    def start_episode(self, episode_seed: int) -> None:
        """With a ``sample_seed``: this episode's draws come from
        ``action_draws.episode_generator(sample_seed, episode_seed)``, as ``evaluate.py
        --sample-seed`` draws on the scenario of that seed (else nothing to do)."""
        self.rng = (None if self.sample_seed is None
                    else episode_generator(self.sample_seed, episode_seed))

    def reset_history(self) -> None:
        """Forget the previous pedestrian and vehicle frames (a new episode or a gap)."""
        self.observer.reset_history()
        if self.masks is not None:
            self.masks.reset()

    def observe(self, frames: Frames) -> dict[str, np.ndarray]:
        """The env's observation dict {obs: i^t, hydro: the regularizer's inputs}."""
        return self.observer.observe(frames)

    def command_of(self, action: np.ndarray) -> np.ndarray:
        """The body-frame command of an SB3 action (the env's ``command_of``)."""
        return self.config.actions.command_of(action, self.config.action_space)

    def action_mask(self, frames: Frames) -> np.ndarray | None:
        """The env's action mask of ``frames`` (``masks.FrameMasks``; the static part with
        ``bev_resolution``) (None: the model takes no masks; never all False); its vehicles
        become the previous frame."""
        if self.masks is None:
            return None
        self.masks.update(frames.vehicles)
        return self.masks.mask(frames.odometry, frames.bev, self.observer.agent_box)

    @th.inference_mode()
    def action(self, observation: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
        """The model's action on i^t under the action ``mask`` (None: unmasked), what
        ``model.predict`` returns (the "hydro" key is not needed: the network never sees it).
        For a deterministic actor-critic policy it is the mode of its action distribution
        computed here as SB3 and torch compute it (a
        categorical's argmax of softmax(logits - logsumexp(logits)), a Gaussian's mean clipped
        to the action space), without ``predict``'s per-call mode switch, copies and
        distribution objects; with a ``sample_seed`` a draw from that distribution by the
        episode's generator (``action_draws``); else ``model.predict`` itself."""
        if not self.direct:
            masks = {} if mask is None else {'action_masks': mask}
            return self.model.predict({OBS_KEY: observation}, deterministic=self.deterministic,
                                      **masks)[0]
        policy = self.model.policy
        obs = {OBS_KEY: th.as_tensor(observation[None], device=policy.device)}
        out = policy.action_net(policy.mlp_extractor.forward_actor(
            policy.pi_features_extractor(obs)))
        if isinstance(policy.action_dist, CATEGORICAL):
            if mask is not None:  # MaskableCategoricalDistribution's masking
                out = th.where(th.as_tensor(mask, device=out.device), out, -1e8)
            probs = F.softmax(out - out.logsumexp(-1, keepdim=True), dim=-1)
            if self.rng is not None:
                return draw_categorical(probs, self.rng)
            return probs.argmax(dim=1).cpu().numpy().reshape(())
        space = policy.action_space
        if self.rng is not None:
            return draw_gaussian(out, policy.log_std.exp(), space, self.rng)
        return np.clip(out.cpu().numpy().reshape(space.shape), space.low, space.high)

    @th.inference_mode()
    def command(self, frames: Frames) -> tuple[np.ndarray, np.ndarray]:
        """The command (clipped to ``limits``; a MaskablePPO model's under the vehicle mask)
        and the policy input i^t it was decided on; no autograd bookkeeping (``inference_mode``)."""
        observation = self.observer.policy_input(frames)
        command = self.command_of(self.action(observation, self.action_mask(frames)))
        if self.limits is not None:
            command = np.clip(command, *self.limits)
        return command, observation

    @th.inference_mode()
    def prediction(self, pedestrians: PedestrianSet, odometry: AgentOdometry) -> np.ndarray:
        """v_hat (Eq. 10) of this pedestrian frame against the previous one (which it
        becomes), float64 (3,)."""
        hydro = self.observer.hydro(pedestrians, odometry)
        return self.regularizer.v_hat(th.as_tensor(hydro[None]))[0].numpy().astype(np.float64)

    def act(self, frames: Frames) -> PolicyOutput:
        """One decision: command, then v_hat."""
        command, observation = self.command(frames)
        return PolicyOutput(command=command,
                            v_hat=self.prediction(frames.pedestrians, frames.odometry),
                            observation=observation)
