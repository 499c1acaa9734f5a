"""A trained policy used outside the Gymnasium env: contract frames in, a command out.

``DeployedPolicy.load(path)`` reads an SB3 model saved by ``model_io.save_model`` and the env
config in its sidecar (``meta['env']``: action space and map, dt, perception range,
regularization, encoder files), and ``act(frames)`` builds the SAME observation as
``HydroCrowdNavEnv._observe`` (``observation.build_observation``, and for the predicted
velocity ``perception.perception_from_frames`` + ``hydro_obs.build_hydro_obs``), runs the
model and maps its action through ``actions.ActionMap``. No simulator import: this is what
the policy node runs on a robot.

For latency the deployed form computes the same numbers in fewer operations: the encoders are
``feature_extractor.FrozenEncoder`` (batch norm folded, the first convolution read off the
label map; equal to the trained encoders to float rounding), a deterministic actor-critic
action is the mode of the policy's distribution computed as SB3 computes it, without
``model.predict``'s per-call overhead (the same action), and ``command`` needs no pedestrians
(the network never sees the "hydro" key), so a node can publish the command before it decodes
them for ``prediction``.

A MaskablePPO model also gets the env's vehicle mask (``masks.VehicleMask`` on the frames'
vehicles, velocities by track id against the previous frame): a robot's policy never picks a
move that meets a perceived vehicle within ``vehicle_horizon`` (where some move does not). The
env's static-obstacle mask reads the simulator's geometry and stays env-only (a robot has no
such map on the contract).

The one difference from the env: the agent's own box (b at t and t+dt, Eq. 4) is not on the
contract's topics, so the "agent" fluid element uses a fixed ``agent_box`` (a robot is
rigid); the predicted velocity v_hat is published for inspection, the network never sees it.
"""

from __future__ import annotations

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

from hydro_msgs_py.data import (
    AgentOdometry,
    GoalPose,
    PedestrianSet,
    Plan,
    SemanticImage,
    VehicleSet,
)
from hydro_nav_policy.actions import ActionMap
from hydro_nav_policy.hydro_obs import HYDRO_KEY, build_hydro_obs
from hydro_nav_policy.masks import (
    VEHICLE_HORIZON,
    VEHICLE_MARGIN,
    VEHICLE_RANGE,
    VehicleMask,
    combine_masks,
)
from hydro_nav_policy.model_io import beside_model, load_model
from hydro_nav_policy.observation import SensorEncoders, build_observation, load_sensor_encoders
from hydro_nav_policy.perception import perception_from_frames
from hydro_nav_policy.regularization import HydroRegConfig, HydroRegularizer

OBS_KEY = 'obs'  # the env's policy-input key (hydro_nav_policy.env.OBS_KEY)
ACTION_SPACES = ('discrete', 'continuous')
#: action distributions whose deterministic action ``DeployedPolicy.action`` computes itself
CATEGORICAL = (CategoricalDistribution, MaskableCategoricalDistribution)
DIRECT_DISTRIBUTIONS = (*CATEGORICAL, DiagGaussianDistribution)


@dataclass(frozen=True)
class AgentFrames:
    """What the policy input i^t (Eq. 1) is built from: one observation without its
    pedestrians, stamped ``odometry.stamp_ns``."""

    odometry: AgentOdometry
    goal: GoalPose
    fpv: SemanticImage
    bev: SemanticImage
    vehicles: VehicleSet | None = None  # None: no vehicle tracker (nothing masked)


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
    dt: float
    perception_range: float
    regularization: HydroRegConfig
    fpv_encoder: str | None = None
    bev_encoder: str | None = None
    vehicle_horizon: float = VEHICLE_HORIZON  # s, look-ahead of the vehicle mask
    vehicle_range: float = VEHICLE_RANGE  # m
    vehicle_margin: float = VEHICLE_MARGIN  # m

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

        try:
            space = env['action_space']
            if space not in ACTION_SPACES:
                raise ValueError(f'action_space {space!r} is not one of {list(ACTION_SPACES)}')
            reg = meta.get('regularization') or env.get('regularization') or {}
            return cls(action_space=space, actions=ActionMap.from_dict(env.get('actions') or {}),
                       dt=float(env['dt']), perception_range=float(env['perception_range']),
                       regularization=HydroRegConfig.from_dict(reg),
                       fpv_encoder=encoder('fpv_encoder'), bev_encoder=encoder('bev_encoder'),
                       vehicle_horizon=float(env.get('vehicle_horizon', VEHICLE_HORIZON)),
                       vehicle_range=float(env.get('vehicle_range', VEHICLE_RANGE)),
                       vehicle_margin=float(env.get('vehicle_margin', VEHICLE_MARGIN)))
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

    def reset_history(self) -> None:
        """Forget the previous pedestrian frame (a new episode or a gap in the stream)."""
        self._prev = None

    def observe(self, frames: Frames, boxes: tuple[np.ndarray, np.ndarray] | None = None
                ) -> dict[str, np.ndarray]:
        """The observation of ``frames`` (pedestrian velocities against the previous frame).

        ``boxes`` = (b, b') of Eq. 4, the agent's box at the previous and this frame, where
        known (the simulator); else the configured ``agent_box`` for both."""
        obs = self.policy_input(frames)
        return {OBS_KEY: obs, HYDRO_KEY: self.hydro(frames.pedestrians, frames.odometry, boxes)}

    def policy_input(self, frames: AgentFrames | Frames) -> np.ndarray:
        """i^t (Eq. 1) of one observation, (2 r + 8,) float32."""
        o = frames.odometry
        return build_observation(self.encoders, frames.fpv.labels[None], frames.bev.labels[None],
                                 o.position[None], np.array([o.yaw]), o.velocity[None],
                                 np.array([o.yaw_rate]), frames.goal.position[None])[0]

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


def load_encoders_for(config: DeploymentConfig, observation_size: int, source: str | Path,
                      fpv_encoder: str | None = None,
                      bev_encoder: str | None = None) -> SensorEncoders:
    """The encoders of a model: given files, else the sidecar's, else the shipped ones; their
    output must be the model's observation size."""
    encoders = load_sensor_encoders(fpv_encoder or config.fpv_encoder,
                                    bev_encoder or config.bev_encoder)
    if encoders.size != observation_size:
        raise ValueError(f'{source}: the model expects an observation of size '
                         f'{observation_size}, the encoders give {encoders.size}')
    return encoders


class DeployedPolicy:
    """A loaded model and what it needs to act on contract frames (module docstring)."""

    def __init__(self, model: Any, config: DeploymentConfig, encoders: SensorEncoders,
                 agent_box: np.ndarray, limits: tuple[np.ndarray, np.ndarray] | None = None,
                 deterministic: bool = True) -> None:
        self.model, self.config, self.encoders = model, config, encoders
        self.observer = ContractObserver(encoders, config, agent_box)
        self.limits = limits
        self.deterministic = deterministic
        self.regularizer = HydroRegularizer(config.regularization, config.actions)
        policy = model.policy
        policy.set_training_mode(False)  # once, not on every predict
        # deterministic actor-critic policies (PPO, A2C, TRPO, MaskablePPO) without a state
        self.direct = (deterministic
                       and isinstance(policy, (ActorCriticPolicy, MaskableActorCriticPolicy))
                       and not isinstance(policy, RecurrentActorCriticPolicy)
                       and isinstance(policy.action_dist, DIRECT_DISTRIBUTIONS))
        # a model trained with action masks (MaskablePPO) gets the vehicle mask
        self.vehicle_mask = (VehicleMask(config.actions, config.vehicle_horizon,
                                         config.vehicle_range, config.vehicle_margin)
                             if isinstance(policy, MaskableActorCriticPolicy)
                             and config.action_space == 'discrete' else None)

    @classmethod
    def load(cls, path: str | Path, agent_box: np.ndarray, device: str = 'cpu',
             limits: tuple[np.ndarray, np.ndarray] | None = None,
             fpv_encoder: str | None = None, bev_encoder: str | None = None,
             deterministic: bool = True) -> DeployedPolicy:
        """Load ``path`` (.zip + .json sidecar); encoder files: given, else the sidecar's,
        else the shipped ones."""
        model, meta = load_model(path, device=device)
        config = DeploymentConfig.from_meta(meta, Path(path))
        encoders = load_encoders_for(config, model.observation_space[OBS_KEY].shape[0], path,
                                     fpv_encoder, bev_encoder)
        return cls(model, config, encoders.frozen(), agent_box, limits, deterministic)

    def reset_history(self) -> None:
        """Forget the previous pedestrian and vehicle frames (a new episode or a gap in the
        stream)."""
        self.observer.reset_history()
        if self.vehicle_mask is not None:
            self.vehicle_mask.reset()

    def observe(self, frames: Frames) -> dict[str, np.ndarray]:
        """The env's observation dict {obs: i^t, hydro: the regularizer's inputs}."""
        return self.observer.observe(frames)

    def command_of(self, action: np.ndarray) -> np.ndarray:
        """The body-frame command of an SB3 action (the env's ``command_of``)."""
        return self.config.actions.command_of(action, self.config.action_space)

    def action_mask(self, frames: AgentFrames | Frames) -> np.ndarray | None:
        """The vehicle mask of ``frames`` (None: the model takes no masks; never all False);
        its vehicles become the previous frame."""
        if self.vehicle_mask is None:
            return None
        self.vehicle_mask.update(frames.vehicles)
        mask = self.vehicle_mask.mask(frames.odometry, self.observer.agent_box)
        return combine_masks(np.ones_like(mask), mask)

    @th.inference_mode()
    def action(self, observation: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
        """The model's action on i^t under the action ``mask`` (None: unmasked), what
        ``model.predict`` returns (the "hydro" key is not needed: the network never sees it).
        For a deterministic actor-critic policy it is the mode of its action distribution
        computed here as SB3 and torch compute it (a
        categorical's argmax of softmax(logits - logsumexp(logits)), a Gaussian's mean clipped
        to the action space), without ``predict``'s per-call mode switch, copies and
        distribution objects; else ``model.predict`` itself."""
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
            return probs.argmax(dim=1).cpu().numpy().reshape(())
        space = policy.action_space
        return np.clip(out.cpu().numpy().reshape(space.shape), space.low, space.high)

    @th.inference_mode()
    def command(self, frames: AgentFrames | Frames) -> tuple[np.ndarray, np.ndarray]:
        """The command (clipped to ``limits``; a MaskablePPO model's under the vehicle mask)
        and the policy input i^t it was decided on; no pedestrians needed, no autograd
        bookkeeping (``inference_mode``)."""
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
