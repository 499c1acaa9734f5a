"""Episodes of one scenario as the simulator node runs them (no ROS import).

A ``SimSession`` owns a ``Simulator`` and (optionally) its semantic sensors; ``reset(seed)``
and ``step(command)`` return a ``Snapshot``: the contract's frames of the new state (stamped
with the sim time, monotonic across episodes) and the ``/sim/step`` signal of the step, whose
reward is ``core.reward.step_reward`` (Eq. 2 or the default profile; progress along the
scenario's route). One ``step`` is one decision: the command
holds for a control period of ``substeps`` simulator steps of dt (the rewards summed, the
period cut short by the sub-step that ends the episode), and the frames (sensor images
included) are built once, at its end; ``signal.step`` counts decisions, the stamps are sim
time. ``pedestrian_range`` limits the reported
pedestrians to those near the agent (a tracker's range; the images show everyone). Stepping,
reward and outcome follow the Gymnasium env's ``step`` exactly, so a lockstep run over ROS
reproduces an in-process episode.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hydro_crowd_sim.core.agent import RobotParams
from hydro_crowd_sim.core.frames import (
    agent_odometry,
    goal_pose,
    pedestrian_set,
    plan_of,
    stamp_of,
    vehicle_set,
)
from hydro_crowd_sim.core.replay import build_replay_scenario
from hydro_crowd_sim.core.reward import EpisodeBounds, RewardConfig, step_reward
from hydro_crowd_sim.core.scenario import Scenario, build_scenario
from hydro_crowd_sim.core.sensors import SemanticSensors
from hydro_crowd_sim.core.sim import SimConfig, Simulator, StepResult
from hydro_msgs_py import frames
from hydro_msgs_py.data import (
    AgentOdometry,
    GoalPose,
    Outcome,
    PedestrianSet,
    Plan,
    SemanticImage,
    StepSignal,
    VehicleSet,
)
from hydro_msgs_py.params import project_path
from hydro_msgs_py.route import project, route_length

#: relative slack on the command limits before a command counts as out of limits
LIMIT_SLACK = 1e-6
#: the longest control period, s
MAX_CONTROL_PERIOD = 2.0


def substeps_of(control_period: float, dt: float, key: str = 'control_period') -> int:
    """How many simulator steps of ``dt`` make one control period; the period must be a
    positive integer multiple of dt within [dt, MAX_CONTROL_PERIOD] (the error names ``key``)."""
    ok = (not isinstance(control_period, bool) and isinstance(control_period, int | float)
          and math.isfinite(control_period) and dt > 0)
    n = round(control_period / dt) if ok else 0
    if not (ok and n >= 1 and abs(n * dt - control_period) <= 1e-9 * max(1.0, control_period)
            and control_period <= MAX_CONTROL_PERIOD + 1e-12):
        raise ValueError(f'{key}: {control_period!r} must be an integer multiple of dt '
                         f'({dt:g} s) within [{dt:g}, {MAX_CONTROL_PERIOD:g}] s')
    return n


def outcome_of(result: StepResult) -> Outcome:
    """The contract's outcome code of a ``StepResult``."""
    if result.collision == 'pedestrian':
        return Outcome.COLLISION_PEDESTRIAN
    if result.collision is not None:
        return Outcome.COLLISION_OTHER
    if result.success:
        return Outcome.SUCCESS
    return Outcome.TIMEOUT if result.timeout else Outcome.RUNNING


def parse_env(value: str) -> int | str:
    """'1' -> 1 (a road world), anything else stays a string ('open', an ETH/UCY file): an
    ``env`` as a command line or a ROS parameter gives it, for ``scenario_for``."""
    return int(value) if value.isdigit() else value


def scenario_for(env: int | str, path_type: str, density: float, dt: float,
                 seed: int) -> tuple[Scenario, float | None]:
    """(scenario, density to spawn) the way the Gymnasium env builds them: a road world
    ``env`` 1-4 at rho ``density``; ``'open'`` with ``density`` pedestrians; path type
    ``'ethucy'`` replays the ETH/UCY file ``env`` (its own people, seeded)."""
    if path_type == 'ethucy':
        scenario = build_replay_scenario(project_path(str(env)), dt=dt, seed=seed)
    elif env == 'open':
        scenario = build_scenario('open', path_type, n_pedestrians=int(density))
    else:
        scenario = build_scenario(env, path_type)
    return scenario, spawn_density(env, path_type, density)


def spawn_density(env: int | str, path_type: str, density: float) -> float | None:
    """The density to spawn of ``scenario_for``: rho in a road world (whose scenario is the
    same at every density and seed), None in open space and replays (their own people)."""
    return None if path_type == 'ethucy' or env == 'open' else float(density)


def command_violation(command: np.ndarray, params: RobotParams) -> str | None:
    """Why ``command`` (v_forward, v_lateral, yaw_rate) must be rejected, or None."""
    cmd = np.asarray(command, dtype=np.float64)
    if cmd.shape != (3,) or not np.isfinite(cmd).all():
        return f'non-finite or malformed command {cmd.tolist()}'
    low = np.array([-params.max_backward_speed, -params.max_lateral_speed, -params.max_yaw_rate])
    high = np.array([params.max_forward_speed, params.max_lateral_speed, params.max_yaw_rate])
    slack = LIMIT_SLACK * np.maximum(1.0, np.abs(high))
    bad = (cmd < low - slack) | (cmd > high + slack)
    if bad.any():
        names = ('v_forward', 'v_lateral', 'yaw_rate')
        parts = [f'{n}={v:g} outside [{lo:g}, {hi:g}]'
                 for n, v, lo, hi, b in zip(names, cmd, low, high, bad) if b]
        return 'out of limits: ' + ', '.join(parts)
    return None


@dataclass(frozen=True)
class Snapshot:
    """The state after a reset or a step, as the contract's values."""

    signal: StepSignal
    pedestrians: PedestrianSet
    odometry: AgentOdometry
    goal: GoalPose
    fpv: SemanticImage | None  # None when the session renders no images
    bev: SemanticImage | None
    vehicles: VehicleSet  # the active vehicles (``/crowd/vehicles``)
    plan: Plan  # the scenario's route (``/plan``)

    @property
    def done(self) -> bool:
        """The episode ended with this step."""
        return self.signal.terminated or self.signal.truncated


class SimSession:
    """Episodes of one scenario (module docstring)."""

    def __init__(self, scenario: Scenario, sim_config: SimConfig, reward: RewardConfig,
                 sensors: SemanticSensors | None = None,
                 robot_params: RobotParams | None = None,
                 pedestrian_range: float | None = None,
                 control_period: float | None = None) -> None:
        if pedestrian_range is not None and not pedestrian_range > 0:
            raise ValueError(f'pedestrian_range: must be > 0 m (or None: everyone), got '
                             f'{pedestrian_range}')
        self.sim = Simulator(scenario, sim_config, robot_params=robot_params)
        #: simulator steps of one decision (``control_period`` s; None: one dt)
        self.substeps = 1 if control_period is None else substeps_of(control_period,
                                                                     sim_config.dt)
        self.decisions = 0  # decisions of this episode so far
        #: semantic class id of what the agent hit in the last decision (None: nothing)
        self.collision_class: int | None = None
        self.pedestrian_range = pedestrian_range
        self.reward_config = reward
        self.sensors = sensors
        self.episode = -1
        self.episode_start_ns = 0
        self._last_stamp: int | None = None

    @property
    def robot_params(self) -> RobotParams:
        return self.sim.agent.params

    @property
    def dt_ns(self) -> int:
        return round(self.sim.config.dt * 1e9)

    @property
    def control_period(self) -> float:
        """Seconds of one decision (``substeps`` x dt)."""
        return self.substeps * self.sim.config.dt

    def reset(self, seed: int) -> Snapshot:
        """Start the next episode (the first is episode 0) from ``seed``."""
        self.episode += 1
        if self._last_stamp is not None:
            self.episode_start_ns = self._last_stamp + self.dt_ns
        self.sim.reset(seed)
        sc = self.sim.scenario
        self.bounds = EpisodeBounds(float(sc.time_limit), route_length(sc.agent_route),
                                    float(self.sim.config.dt))
        self.decisions = 0
        return self._snapshot(0.0, Outcome.RUNNING, False, False)

    def step(self, command: np.ndarray) -> Snapshot:
        """One decision: ``command`` for up to ``substeps`` steps of dt, stopping at the
        sub-step that terminates or truncates the episode; the sum of their rewards,
        the outcome of the last; the frames of the state it ends in."""
        command = np.asarray(command, dtype=np.float64)
        reward = 0.0
        for _ in range(self.substeps):
            sub_reward, result = self._substep(command)
            reward += sub_reward
            if result.terminated or result.truncated:
                break
        self.decisions += 1
        self.collision_class = result.collision_class
        return self._snapshot(reward, outcome_of(result), result.terminated, result.truncated)

    def _substep(self, command: np.ndarray) -> tuple[float, StepResult]:
        """Apply ``command`` for one dt: the reward (progress along the route) and the
        simulator's result."""
        if self.episode < 0:
            raise RuntimeError('call reset() before step()')
        sim = self.sim
        route = sim.scenario.agent_route
        before = project(route, sim.agent.data.position)[0]
        result = sim.step(np.asarray(command, dtype=np.float64))
        after = project(route, sim.agent.data.position)[0]
        speed = float(np.hypot(*sim.agent.data.velocity))
        reward = step_reward(self.reward_config, result.collision, result.success, speed,
                             before, after, self.bounds)
        return reward, result

    def _pedestrians(self, stamp: int) -> PedestrianSet:
        """The active pedestrians, within ``pedestrian_range`` of the agent when set (what a
        tracker of that range reports)."""
        peds = pedestrian_set(self.sim, stamp)
        if self.pedestrian_range is None:
            return peds
        near = np.hypot(*(peds.position - self.sim.agent.data.position).T) <= \
            self.pedestrian_range
        return PedestrianSet(stamp_ns=stamp, track_id=peds.track_id[near],
                             position=np.compress(near, peds.position, axis=0),
                             yaw=peds.yaw[near], box=np.compress(near, peds.box, axis=0))

    def _snapshot(self, reward: float, outcome: Outcome, terminated: bool,
                  truncated: bool) -> Snapshot:
        sim = self.sim
        stamp = stamp_of(sim, self.episode_start_ns)
        self._last_stamp = stamp
        fpv = bev = None
        if self.sensors is not None:
            fpv_labels, bev_labels = self.sensors.render(sim.agent.data, sim.crowd,
                                                         sim.obstacles, sim.t)
            fpv = SemanticImage(stamp, fpv_labels, frames.CAMERA)
            bev = SemanticImage(stamp, bev_labels, frames.BEV)
        signal = StepSignal(episode=self.episode, step=self.decisions, stamp_ns=stamp,
                            reward=reward, terminated=terminated, truncated=truncated,
                            outcome=outcome)
        return Snapshot(signal=signal, pedestrians=self._pedestrians(stamp),
                        odometry=agent_odometry(sim, stamp), goal=goal_pose(sim, stamp),
                        fpv=fpv, bev=bev, vehicles=vehicle_set(sim, stamp),
                        plan=plan_of(sim, stamp))
