"""``HydroCrowdNav-v0``: the crowd-navigation task as a Gymnasium environment.

It wraps the simulator core, the semantic sensors and the shared observation builder, and
produces exactly what the ROS stack does: each state is first turned into the contract's
frames (``hydro_crowd_sim.core.frames``), and the observation is built from those.

- observation: ``Dict(obs=Box(2 r + 8 + 7 (k_p + k_v)), hydro=Box(...))``: ``obs`` is Eq. 1's
  i^t = FE_r(g^t) + FE_r(m^t) + p^t with p^t's goal part the sub-goal ``lookahead`` m along
  the plan, and the k nearest pedestrians' and vehicles' rows
  (``observation.build_observation``), ``hydro`` the
  regularizer's inputs (``hydro_obs``), which the policy network never sees;
- action: continuous Box([-1, 1]^3) or a discrete grid of body-frame (v_forward, v_lateral,
  yaw_rate) (``actions.ActionMap``); ``action_masks()`` marks the discrete moves whose body
  would come near a lethal pixel of the BEV within ``mask_horizon`` seconds, or meet a
  perceived vehicle (constant velocity) within ``vehicle_horizon`` (MaskablePPO): the frames'
  mask that the deployed policy applies (``masks.FrameMasks``), not the simulator's geometry;
- control period: one ``step`` is one decision; the command holds for ``control_period`` s
  while the simulator sub-steps at ``dt`` (``SimSession.step``: the sub-steps' rewards
  summed, the period cut short by the sub-step that ends the episode), and the frames,
  observation and the hydrodynamic prediction's Delta t are those of the period;
- reward: ``reward.step_reward`` per sub-step, profile ``paper`` (Eq. 2) or ``default`` (never
  prefers a crash; progress along the route); an episode ends on collision or success
  (terminated) or at the scenario's time limit L (truncated); ``info['outcome']`` says which.

A scenario comes from ``reset(options={'spec': ScenarioSpec})`` (evaluation), else from the
configured scenario set (training: passes over the whole set, each in a random order drawn
from the reset seed, so consecutive episodes mix paths and densities) or from the fixed
environment/path/density of the config.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import yaml

from hydro_crowd_sim.core.reward import RewardConfig
from hydro_crowd_sim.core.scenario import PATH_TYPES, PATH_TYPES_OPEN, Scenario
from hydro_crowd_sim.core.sensors import SemanticSensors
from hydro_crowd_sim.core.sensors_config import SensorsConfig
from hydro_crowd_sim.core.session import (
    SimSession,
    Snapshot,
    scenario_for,
    spawn_density,
    substeps_of,
)
from hydro_crowd_sim.core.sim import MODES, SimConfig, Simulator
from hydro_msgs_py.classes import CLASS_NAME
from hydro_msgs_py.data import Outcome
from hydro_msgs_py.params import config_dir, project_path
from hydro_nav_policy.actions import ActionMap
from hydro_nav_policy.baselines import BASELINES
from hydro_nav_policy.deployed_policy import (
    ACTION_SPACES,
    OBS_KEY,
    OBSERVATION_RANGES,
    ContractObserver,
    DeploymentConfig,
    Frames,
    check_observation_keys,
    observation_layout,
)
from hydro_nav_policy.hydro_obs import HYDRO_KEY
from hydro_nav_policy.local_planner import LocalPlanner
from hydro_nav_policy.masks import (
    MASK_MARGIN,
    VEHICLE_HORIZON,
    VEHICLE_MARGIN,
    VEHICLE_RANGE,
    FrameMasks,
)
from hydro_nav_policy.metrics import EpisodeTrace
from hydro_nav_policy.observation import SensorEncoders, load_sensor_encoders
from hydro_nav_policy.regularization import HydroRegConfig
from hydro_nav_policy.splits import ROAD_WORLDS, SPLIT_NAMES, ScenarioSpec, split

#: baselines that act on the contract frames only (deployable), by name
FRAME_BASELINES = (LocalPlanner.name,)


#: the keys a named scenario set decides (an explicit override of one needs scenario_set null)
SET_KEYS = ('env', 'path_type', 'density')


def check_env_key(env: int | str, path_type: str) -> None:
    """Raise ValueError naming env.env unless it is a world ``path_type`` can be built on:
    1, 2, 3, 4 or a world file (road paths), an ETH/UCY file ('ethucy'); open space ignores
    it."""
    if path_type in PATH_TYPES_OPEN:
        return
    if path_type == 'ethucy':
        if not project_path(str(env)).is_file():
            raise ValueError(f'env.env: {env!r} is not an ETH/UCY file (path_type ethucy)')
        return
    if env in ROAD_WORLDS and not isinstance(env, bool):
        return
    if not (isinstance(env, str) and Path(env).is_file()):
        raise ValueError(f'env.env: {env!r} is not 1, 2, 3, 4 or an existing world file '
                         f'(path_type {path_type})')


@dataclass(frozen=True)
class EnvConfig:
    """How ``HydroCrowdNav-v0`` is built (``config/env.yaml``); every key is validated."""

    env: int | str = 1  # 1, 2, 3, 4, 'open', or an ETH/UCY file
    path_type: str = 'SI'
    density: float = 1.0  # rho (road worlds), pedestrian count (open space), unused (replay)
    scenario_set: str | None = None  # a named set of splits.py; decides env/path/density
    per_cell: int | None = None  # keep the first k entries of each cell of the set
    action_space: str = 'discrete'
    mode: str = 'free'  # pedestrians deformable ('free') or rigid
    react_to_agent: bool = True
    dt: float = 0.1
    control_period: float | None = None  # s, one decision: a multiple of dt in [dt, 2]; None: dt
    perception_range: float = 8.0  # m, pedestrians farther away are not perceived
    mask_horizon: float = 0.5  # s, look-ahead of the discrete action mask
    mask_margin: float = MASK_MARGIN  # m the robot's outline keeps from the BEV's lethal pixels
    lookahead: float = 3.0  # m along the plan to the observation's sub-goal
    obs_pedestrians: int = 6  # k nearest perceived pedestrians in the observation (0: none)
    obs_vehicles: int = 4  # k nearest perceived vehicles in the observation (0: none)
    obs_scan_rays: int = 0  # rays of the BEV range scan in the observation (0: none)
    progress_window: float = 0.0  # s of the observation's progress part (0: none)
    vehicle_range: float = VEHICLE_RANGE  # m, vehicles farther away are neither observed nor
    #   masked against
    vehicle_horizon: float = VEHICLE_HORIZON  # s, look-ahead of the vehicle mask
    vehicle_margin: float = VEHICLE_MARGIN  # m, vehicles' boxes grown by it in the mask
    record_trace: bool = False  # put an EpisodeTrace in the final step's info
    fpv_encoder: str | None = None  # encoder files; None = the shipped models/encoder_*.pt
    bev_encoder: str | None = None
    reward: RewardConfig = field(default_factory=RewardConfig)
    regularization: HydroRegConfig = field(default_factory=HydroRegConfig)
    actions: ActionMap = field(default_factory=ActionMap)

    def __post_init__(self) -> None:
        if self.scenario_set is not None and self.scenario_set not in SPLIT_NAMES:
            raise ValueError(f'env.scenario_set: {self.scenario_set!r} is not one of '
                             f'{list(SPLIT_NAMES)}')
        if self.scenario_set is None and self.path_type not in PATH_TYPES:
            raise ValueError(f'env.path_type: {self.path_type!r} is not one of {list(PATH_TYPES)}')
        if self.scenario_set is None:
            check_env_key(self.env, self.path_type)
        if self.action_space not in ACTION_SPACES:
            raise ValueError(f'env.action_space: {self.action_space!r} is not one of '
                             f'{list(ACTION_SPACES)}')
        if self.mode not in MODES:
            raise ValueError(f'env.mode: {self.mode!r} is not one of {list(MODES)}')
        for name, lo, hi in (('density', 0.0, 1000.0), ('dt', 1e-3, 1.0),
                             ('perception_range', 0.5, 100.0), ('mask_horizon', 0.0, 10.0),
                             ('mask_margin', 0.0, 1.0),
                             ('vehicle_horizon', 0.0, 10.0),
                             ('vehicle_margin', 0.0, 5.0)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not (
                    lo <= value <= hi):
                raise ValueError(f'env.{name}: {value!r} is outside the allowed range '
                                 f'[{lo}, {hi}]')
        check_observation_keys({k: getattr(self, k) for k in OBSERVATION_RANGES})
        if self.control_period is None:  # a config (or a model) older than control periods
            object.__setattr__(self, 'control_period', self.dt)
        substeps_of(self.control_period, self.dt, 'env.control_period')
        if self.action_space == 'discrete' and self.mask_horizon < self.control_period:
            raise ValueError(f'env.mask_horizon: {self.mask_horizon!r} s is shorter than '
                             f'env.control_period ({self.control_period:g} s), the time a '
                             'masked move is held; allowed: [control_period, 10]')
        if self.per_cell is not None:
            split('test', self.per_cell)  # validates the range with a message naming it

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> EnvConfig:
        """Build from a YAML mapping; unknown keys fail, naming them."""
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ValueError(f'env: unknown key(s) {sorted(unknown)}; allowed: {sorted(known)}')
        data = dict(data)
        if 'reward' in data:
            data['reward'] = RewardConfig.from_dict(data['reward'] or {})
        if 'regularization' in data:
            data['regularization'] = HydroRegConfig.from_dict(data['regularization'] or {})
        if 'actions' in data:
            data['actions'] = ActionMap.from_dict(data['actions'] or {})
        return cls(**data)

    @classmethod
    def load(cls, path: str | Path | None = None) -> EnvConfig:
        """Read a YAML file (default ``config/env.yaml``); errors name the file and key."""
        path = Path(path) if path else config_dir() / 'env.yaml'
        try:
            return cls.from_dict(yaml.safe_load(path.read_text()) or {})
        except (ValueError, TypeError) as err:
            raise ValueError(f'{path}: {err}') from None

    def to_dict(self) -> dict[str, Any]:
        """Plain mapping (saved with a trained model)."""
        out = asdict(self)
        out['actions'] = {k: list(v) if isinstance(v, tuple) else v
                          for k, v in out['actions'].items()}
        return out


def agent_half_width(sim: Simulator) -> float:
    """Half the agent's rest width b_y / 2 (used by the clearance metrics)."""
    return float(sim.agent.params.rest_width) / 2.0


class HydroCrowdNavEnv(gym.Env):
    """The crowd-navigation task (module docstring)."""

    metadata: ClassVar[dict] = {'render_modes': ['rgb_array']}

    def __init__(self, config: EnvConfig | None = None, encoders: SensorEncoders | None = None,
                 sensors_config: SensorsConfig | None = None,
                 render_mode: str | None = None, **overrides: Any) -> None:
        super().__init__()
        self.config = replace(config or EnvConfig(), **overrides)
        self.sensors_config = sensors_config or SensorsConfig.load()
        cam, bev = self.sensors_config.camera, self.sensors_config.bev
        self.encoders = (encoders or load_sensor_encoders(  # run as the policy node runs them
            self.config.fpv_encoder, self.config.bev_encoder,
            fpv_shape=(cam.height, cam.width), bev_shape=(bev.height, bev.width))).frozen()
        self.render_mode = render_mode
        reg = self.config.regularization
        self.layout = reg.layout
        self.observation_space = gym.spaces.Dict({
            OBS_KEY: gym.spaces.Box(-np.inf, np.inf, shape=(
                observation_layout(self.encoders, self.config).size,), dtype=np.float32),
            HYDRO_KEY: self.layout.space(),
        })
        amap = self.config.actions
        self.action_space = (amap.discrete_space() if self.config.action_space == 'discrete'
                             else amap.box_space())
        self.specs = (split(self.config.scenario_set, self.config.per_cell)
                      if self.config.scenario_set else None)
        self._spec_order: list[int] = []  # what is left of this pass over ``specs``
        self.observer = ContractObserver(self.encoders, DeploymentConfig(
            action_space=self.config.action_space, actions=amap,
            dt=self.config.control_period,
            perception_range=self.config.perception_range, regularization=reg,
            **{k: getattr(self.config, k) for k in OBSERVATION_RANGES},
            vehicle_horizon=self.config.vehicle_horizon,
            vehicle_margin=self.config.vehicle_margin),
            agent_box=np.zeros(3))  # the simulator's true boxes are passed to observe()
        self.masks = FrameMasks(amap, self.config.mask_horizon,
                                self.sensors_config.bev.resolution, self.config.vehicle_horizon,
                                self.config.vehicle_range, self.config.vehicle_margin,
                                self.config.mask_margin)
        self._sessions: dict[tuple, SimSession] = {}
        self._worlds: dict[tuple, tuple[Scenario, SemanticSensors]] = {}  # shared by densities
        self.session: SimSession | None = None
        self.spec_now: ScenarioSpec | None = None
        self._snapshot: Snapshot | None = None

    # -- scenarios -----------------------------------------------------------------------

    def _spec_for_reset(self, options: dict | None) -> ScenarioSpec:
        if options and 'spec' in options:
            return options['spec']
        if self.specs is not None:
            if not self._spec_order:  # a new pass over the set, in a seeded random order
                self._spec_order = self.np_random.permutation(len(self.specs)).tolist()
            return self.specs[self._spec_order.pop()]
        c = self.config
        return ScenarioSpec('custom', c.env, c.path_type, float(c.density),
                            int(self.np_random.integers(2**31 - 1)))

    def _session(self, spec: ScenarioSpec) -> SimSession:
        """The (cached) simulator session of ``spec``'s scenario, built like sim_node's."""
        replay = spec.path_type == 'ethucy'
        key = ('ethucy', spec.env, spec.seed) if replay else (spec.env, spec.path_type,
                                                              float(spec.density))
        if key not in self._sessions:
            if len(self._sessions) > 32:
                self._sessions.clear()
                self._worlds.clear()
            c = self.config
            density = spawn_density(spec.env, spec.path_type, spec.density)
            # a road world's scenario and sensors serve all its densities (built once)
            world = key if density is None else key[:2]
            if world not in self._worlds:
                scenario, _ = scenario_for(spec.env, spec.path_type, spec.density, c.dt,
                                           spec.seed)
                self._worlds[world] = scenario, SemanticSensors(scenario, self.sensors_config)
            scenario, sensors = self._worlds[world]
            sim_config = SimConfig(dt=c.dt, mode=c.mode, react_to_agent=c.react_to_agent,
                                   density=density)
            self._sessions[key] = SimSession(scenario, sim_config, c.reward, sensors,
                                             control_period=c.control_period)
        return self._sessions[key]

    @property
    def sim(self) -> Simulator | None:
        """The simulator of the current episode (baselines read it)."""
        return None if self.session is None else self.session.sim

    # -- gymnasium API ----------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        spec = self._spec_for_reset(options)
        session = self._session(spec)
        self.session, self.spec_now = session, spec
        self.observer.reset_history()
        self._frame_controllers: dict[str, LocalPlanner] = {}  # one per episode
        self.masks.reset()
        self._prev_box = session.sim.agent.params.rest_box
        self._trace = {'xy': [], 'ped_xy': [], 'ped_half': [], 'rewards': []}
        obs = self._observe(session.reset(spec.seed))
        return obs, {'scenario': spec.cell, 'seed': spec.seed}

    def step(self, action):
        if self.session is None:
            raise RuntimeError('call reset() before step()')
        command = self.command_of(action)
        self._prev_box = self.sim.agent.data.box.copy()
        snap = self.session.step(command)
        signal = snap.signal
        self._trace['rewards'].append(signal.reward)
        obs = self._observe(snap)
        info: dict[str, Any] = {'outcome': signal.outcome.name.lower(),
                                'is_success': signal.outcome == Outcome.SUCCESS,
                                'command': command, 't': self.sim.t,
                                'scenario': self.spec_now.cell}
        if self.session.collision_class is not None:
            info['hit'] = CLASS_NAME[self.session.collision_class]
        if snap.done and self.config.record_trace:
            info['trace'] = self._episode_trace(signal.outcome)
        return obs, signal.reward, signal.terminated, signal.truncated, info

    def action_masks(self) -> np.ndarray:
        """The discrete moves the deployed policy may take on the current frames
        (``masks.FrameMasks``: clear of the BEV's lethal pixels for ``mask_horizon`` s and of
        the perceived vehicles for ``vehicle_horizon`` s, the robot's rest box; never all
        False), all True for a continuous action space."""
        if self.config.action_space != 'discrete':
            return np.ones(1, dtype=bool)
        snap = self._snapshot
        return self.masks.mask(snap.odometry, snap.bev, self.sim.agent.params.rest_box)

    def render(self):
        """An RGB strip of the current FPV and BEV images (``render_mode='rgb_array'``)."""
        from hydro_msgs_py.classes import colorize

        if self._snapshot is None:
            return None
        fpv, bev = (colorize(im.labels) for im in (self._snapshot.fpv, self._snapshot.bev))
        height = max(fpv.shape[0], bev.shape[0])
        pad = [np.zeros((height - im.shape[0], im.shape[1], 3), np.uint8) for im in (fpv, bev)]
        return np.concatenate([np.concatenate([fpv, pad[0]]), np.concatenate([bev, pad[1]])],
                              axis=1)

    # -- pieces ------------------------------------------------------------------------

    def command_of(self, action) -> np.ndarray:
        """The body-frame command of an SB3 action."""
        return self.config.actions.command_of(action, self.config.action_space)

    def baseline_command(self, name: str) -> np.ndarray:
        """The body-frame command baseline ``name`` gives now (the imitation expert; a
        method so that VecEnvs can call it in their worker processes). A controller of
        ``FRAME_BASELINES`` acts on the current contract ``frames`` (one instance per
        episode, so it keeps its previous frame); the others read the simulator."""
        if name in FRAME_BASELINES:
            if name not in self._frame_controllers:
                self._frame_controllers[name] = LocalPlanner(
                    (self.config.actions.low, self.config.actions.high),
                    self.sensors_config.bev.resolution)
            return self._frame_controllers[name].command(self.frames)
        return BASELINES[name]().command(self.sim)

    @property
    def frames(self) -> Frames:
        """The contract frames of the current state (what the policy node would receive)."""
        snap = self._snapshot
        return Frames(pedestrians=snap.pedestrians, odometry=snap.odometry, goal=snap.goal,
                      fpv=snap.fpv, bev=snap.bev, vehicles=snap.vehicles, plan=snap.plan)

    def _observe(self, snap: Snapshot) -> dict[str, np.ndarray]:
        """Eq. 1's observation and the hydro key, from the contract frames of ``snap``, by
        the policy node's code (``deployed_policy.ContractObserver``)."""
        self._snapshot = snap
        peds = snap.pedestrians
        obs = self.observer.observe(self.frames, (self._prev_box, self.sim.agent.data.box))
        self.masks.update(snap.vehicles)
        if self.config.record_trace:
            self._trace['xy'].append(snap.odometry.position)
            self._trace['ped_xy'].append(peds.position)
            self._trace['ped_half'].append(peds.box[:, 1] / 2.0)
        return obs

    def _episode_trace(self, outcome: Outcome) -> EpisodeTrace:
        t = self._trace
        return EpisodeTrace(dt=self.session.control_period, agent_xy=np.array(t['xy']),
                            duration=self.sim.t,
                            agent_half_width=agent_half_width(self.sim),
                            rewards=np.array(t['rewards']), outcome=outcome,
                            ped_xy=t['ped_xy'], ped_half_width=t['ped_half'])
