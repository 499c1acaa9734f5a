"""The simulator node: runs a ``SimSession`` and speaks the topic contract.

Publishes ``/crowd/pedestrians``, ``/crowd/boxes``, ``/crowd/vehicles``, ``/camera/semantic``,
``/bev/semantic`` (``publish_images``), ``/odom``, ``/goal_pose`` and ``/plan`` (the
episode's route, nav_msgs/Path in ``odom``; both latched, on every reset, and acknowledged
by every subscriber before the episode's first observation goes out), ``/clock`` and
``/sim/step`` (``hydro_msgs_py.data.StepSignal``: step 0 = reset, the reward of
``core.reward``); takes
``/cmd_vel`` (Twist, or TwistStamped with ``cmd_stamped``) and offers ``~/reset``
(std_srvs/Trigger: start the next episode now). NaN/inf or out-of-limit commands are rejected
with a logged warning and count as a stop.

Timing (``timing``); one step is one control period (``control_period`` s, sub-stepped at
``dt``, ``SimSession.step``; 0 takes the ``control_period`` of ``env_config``):

- ``realtime``: a steady-clock timer at control_period / real_time_factor steps the
  simulator with the latest command, or zero when there is none or it is older than
  ``command_timeout`` s;
- ``lockstep``: publish an observation, wait for the command for it (a TwistStamped whose
  stamp is the observation's), advance one control period. The sensor streams are published
  reliable (a best-effort reader is still served; a policy with ``reliable_inputs`` loses nothing).
  The command answering a terminal observation is consumed before the next reset, so every
  observation gets exactly one answer. An observation not answered within ``resend_period``
  s is published again (not ``/sim/step``), so a lost message cannot stall the run.

The node starts once every observation topic (goal and plan included) has
``wait_subscribers`` subscribers (and
``/sim/step`` has ``wait_step_subscribers``). Topic names are relative: in a namespace
(``-r __ns:=/a``) every topic, ``/clock`` included, moves under it. After ``episodes``
episodes (0 = forever) it waits for its reliable messages to be acknowledged and exits 0.
Its own timers run on the steady clock (it is the source of ``/clock``); everything else
honours ``use_sim_time``.
"""

from __future__ import annotations

import sys
import time

import numpy as np
import yaml
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

from hydro_crowd_sim.core.agent import RobotParams
from hydro_crowd_sim.core.reward import RewardConfig
from hydro_crowd_sim.core.sensors import SemanticSensors
from hydro_crowd_sim.core.sensors_config import SensorsConfig
from hydro_crowd_sim.core.session import (
    SimSession,
    Snapshot,
    command_violation,
    parse_env,
    scenario_for,
)
from hydro_crowd_sim.core.sim import SimConfig
from hydro_msgs_py import convert, topics
from hydro_msgs_py.backend import RclpyBackend
from hydro_msgs_py.params import config_dir
from hydro_msgs_py.qos import qos_for
from hydro_msgs_py.runtime import check, declare, run_node
from hydro_msgs_py.topics import relative

TIMINGS = ('realtime', 'lockstep')
OBSERVATION_TOPICS = (topics.PEDESTRIANS, topics.BOXES, topics.ODOM, topics.GOAL_POSE,
                      topics.PLAN)
IMAGE_TOPICS = (topics.CAMERA_SEMANTIC, topics.BEV_SEMANTIC)
ACK_TIMEOUT_S = 5.0



class SimNode(Node):
    """The simulator node (module docstring)."""

    def __init__(self, **node_kwargs: object) -> None:
        super().__init__('sim', **node_kwargs)
        p = self._declare
        env = parse_env(str(p('env', '1', 'road world 1, 2, 3, 4, open, or an ETH/UCY file',
                              dynamic=True)))
        path_type = p('path_type', 'SI', 'SI, USI, RAB, LANE, EOA, circle, square, ethucy')
        density = p('density', 1.0, 'rho per m^2 (open space: pedestrian count), [0, 1000]')
        self.seed = p('seed', 0, 'seed of episode 0; episode k uses seed + k, >= 0')
        dt = p('dt', 0.1, 'simulation step, s, [0.001, 1]')
        period = p('control_period', 0.0, 'one decision, s: an integer multiple of dt in '
                   '[dt, 2]; 0 = the control_period of env_config')
        mode = p('mode', 'free', 'pedestrians deformable (free) or rigid')
        react = p('react_to_agent', True, 'pedestrians avoid the agent')
        self.timing = p('timing', 'realtime', 'realtime or lockstep')
        rtf = p('real_time_factor', 1.0, 'realtime: sim seconds per wall second, (0, 100]')
        self.command_timeout = p('command_timeout', 0.5,
                                 'realtime: a command older than this (s) counts as zero, > 0')
        self.resend_period = p('resend_period', 1.0,
                               'lockstep: republish an unanswered observation after (s), > 0')
        images = p('publish_images', True, 'render and publish the semantic images')
        ped_range = p('pedestrian_range', 0.0, 'publish only the pedestrians within this many '
                      'm of the agent (a tracker\'s range), 0 = everyone')
        self.episodes = p('episodes', 0, 'episodes to run before exiting, 0 = forever')
        self.cmd_stamped = p('cmd_stamped', False, '/cmd_vel is TwistStamped (else Twist)')
        self.wait_subscribers = p('wait_subscribers', 1,
                                  'subscribers each observation topic needs before the start')
        self.wait_step_subscribers = p('wait_step_subscribers', 0,
                                       'subscribers /sim/step needs before the start')
        env_config = p('env_config', '', 'YAML whose reward: section sets Eq. 2 (and '
                       'control_period the default period; default: config/env.yaml)')
        self._check(self.timing in TIMINGS, f'timing must be one of {list(TIMINGS)}')
        self._check(0.0 < rtf <= 100.0, 'real_time_factor must be in (0, 100]')
        self._check(self.command_timeout > 0.0, 'command_timeout must be > 0')
        self._check(self.resend_period > 0.0, 'resend_period must be > 0')
        self._check(self.episodes >= 0, 'episodes must be >= 0')
        self._check(self.seed >= 0, 'seed must be >= 0')
        self._check(ped_range >= 0.0, 'pedestrian_range must be >= 0 (0 = everyone)')
        self._check(self.timing != 'lockstep' or self.cmd_stamped,
                    'lockstep needs cmd_stamped:=true (a command names the observation it '
                    'answers by its stamp)')
        try:
            scenario, spawn_density = scenario_for(env, path_type, density, dt, self.seed)
            sim_config = SimConfig(dt=dt, mode=mode, react_to_agent=react, density=spawn_density)
            sensors = SemanticSensors(scenario, SensorsConfig.load()) if images else None
            reward = load_reward(env_config or None)
            period = period or load_control_period(env_config or None)
            self.session = SimSession(scenario, sim_config, reward, sensors, RobotParams.load(),
                                      ped_range or None, control_period=period)
        except (ValueError, TypeError, OSError, KeyError) as err:
            raise SystemExit(f'sim: {err}') from None

        self.pubs = {t.name: self.create_publisher(RclpyBackend.message_class(t.type),
                                                   relative(t.name), self.publisher_qos(t.name))
                     for t in topics.CONTRACT
                     if t.name not in (topics.CMD_VEL, topics.PREDICTION)
                     and (images or t.name not in IMAGE_TOPICS)}
        cmd_type = 'geometry_msgs/msg/TwistStamped' if self.cmd_stamped else \
            'geometry_msgs/msg/Twist'
        self.create_subscription(RclpyBackend.message_class(cmd_type), relative(topics.CMD_VEL),
                                 self.on_command, qos_for(topics.CMD_VEL))
        self.create_service(Trigger, '~/reset', self.on_reset)
        self.wait_topics = [t for t in (*OBSERVATION_TOPICS, *IMAGE_TOPICS) if t in self.pubs]

        self.snapshot: Snapshot | None = None
        self.command = np.zeros(3)
        self.command_time = -np.inf
        self.last_rejection: str | None = None
        self.awaiting: int | None = None  # lockstep: stamp of the observation to be answered
        self.published_at = 0.0
        self.finished = 0
        self.exit_code = 0
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        tick = (self.session.control_period / rtf if self.timing == 'realtime'
                else min(self.resend_period, 0.05))
        self.timer = self.create_timer(tick, self.tick, clock=steady)
        self.get_logger().info(
            f'{path_type} in env {env} (density {density:g}, seed {self.seed}, dt {dt:g} s, '
            f'control period {self.session.control_period:g} s, '
            f'{self.timing}{f" x{rtf:g}" if self.timing == "realtime" else ""}); waiting for '
            f'{self.wait_subscribers} subscriber(s) on the observation topics')

    # -- parameters ------------------------------------------------------------------------

    def _declare(self, name: str, default: object, description: str,
                 dynamic: bool = False) -> object:
        return declare(self, 'sim', name, default, description, dynamic)

    @staticmethod
    def _check(ok: bool, message: str) -> None:
        check(ok, 'sim', message)

    def publisher_qos(self, topic: str) -> QoSProfile:
        """The contract's QoS; in lockstep the sensor streams are reliable (a reliable writer
        still serves best-effort readers), so a reliable reader loses no observation."""
        qos = qos_for(topic)
        if self.timing != 'lockstep' or qos.reliability == ReliabilityPolicy.RELIABLE:
            return qos
        return QoSProfile(history=qos.history, depth=qos.depth, durability=qos.durability,
                          reliability=ReliabilityPolicy.RELIABLE)

    # -- the loop --------------------------------------------------------------------------

    def ready(self) -> bool:
        """Every observation topic (and /sim/step) has the subscribers asked for."""
        return (all(self.pubs[t].get_subscription_count() >= self.wait_subscribers
                    for t in self.wait_topics)
                and self.pubs[topics.SIM_STEP].get_subscription_count()
                >= self.wait_step_subscribers)

    def tick(self) -> None:
        if self.snapshot is None:
            if self.ready():
                self.get_logger().info('subscribers matched: starting episode 0')
                self.start_episode()
            return
        if self.timing == 'realtime':
            fresh = time.monotonic() - self.command_time <= self.command_timeout
            self.advance(self.command if fresh else np.zeros(3))
        elif self.awaiting is not None and \
                time.monotonic() - self.published_at > self.resend_period:
            self.publish_observation(self.snapshot)

    def start_episode(self) -> None:
        """Reset (episode k from seed + k) and publish the first observation."""
        episode = self.session.episode + 1
        self.snapshot = self.session.reset(self.seed + episode)
        self.pubs[topics.GOAL_POSE].publish(convert.goal_to_msg(self.snapshot.goal))
        self.pubs[topics.PLAN].publish(convert.plan_to_msg(self.snapshot.plan))
        # delivered before the first observation: a policy that decided on it with the last
        # episode's goal, or with no plan yet, would make a run irreproducible
        self.wait_acked(topics.GOAL_POSE, topics.PLAN)
        self.publish(self.snapshot)

    def advance(self, command: np.ndarray) -> None:
        """One control period under ``command``; at an episode's end, the next episode (or
        the exit)."""
        if self.snapshot.done:  # lockstep: the answer to a terminal observation
            self.end_episode()
            return
        self.snapshot = self.session.step(command)
        self.publish(self.snapshot)
        if self.snapshot.done and self.timing == 'realtime':
            self.end_episode()

    def end_episode(self) -> None:
        s = self.snapshot.signal
        self.finished += 1
        seconds = (s.stamp_ns - self.session.episode_start_ns) / 1e9
        self.get_logger().info(f'episode {s.episode} ended: {s.outcome.name.lower()} after '
                               f'{s.step} decisions ({seconds:g} s)')
        if self.episodes and self.finished >= self.episodes:
            self.stop()
        else:
            self.start_episode()

    def stop(self) -> None:
        """Wait for the reliable messages to be acknowledged, then end the run (exit 0)."""
        self.timer.cancel()
        self.awaiting = None
        self.wait_acked(topics.SIM_STEP, topics.GOAL_POSE, topics.PLAN)
        self.get_logger().info(f'{self.finished} episode(s) done')
        raise SystemExit(0)

    def wait_acked(self, *names: str) -> None:
        """Wait until every subscriber has acknowledged the reliable messages of ``names``
        (``ACK_TIMEOUT_S`` each at most; a timeout is logged, not fatal)."""
        for name in names:
            if not self.pubs[name].wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S)):
                self.get_logger().warning(f'{name} not acknowledged by every subscriber '
                                          f'within {ACK_TIMEOUT_S:g} s')

    # -- publishing ------------------------------------------------------------------------

    def publish(self, snap: Snapshot) -> None:
        """/clock, the observation and /sim/step of one state."""
        stamp = snap.signal.stamp_ns
        self.pubs[topics.CLOCK].publish(convert.clock_to_msg(stamp))
        self.publish_observation(snap)
        self.pubs[topics.SIM_STEP].publish(convert.step_to_msg(snap.signal))

    def publish_observation(self, snap: Snapshot) -> None:
        """The sensor topics of ``snap`` (odometry last: a complete set ends with it)."""
        p = self.pubs
        # serialised with numpy (hydro_msgs_py.cdr): no Python message a pedestrian
        p[topics.PEDESTRIANS].publish(convert.pedestrians_to_pose_array_cdr(snap.pedestrians))
        p[topics.BOXES].publish(convert.pedestrians_to_markers_cdr(snap.pedestrians))
        p[topics.VEHICLES].publish(convert.vehicles_to_markers_cdr(snap.vehicles))
        if snap.fpv is not None:
            p[topics.CAMERA_SEMANTIC].publish(convert.image_to_msg(snap.fpv))
            p[topics.BEV_SEMANTIC].publish(convert.image_to_msg(snap.bev))
        p[topics.ODOM].publish(convert.odometry_to_msg(snap.odometry))
        if self.timing == 'lockstep':
            self.awaiting = snap.signal.stamp_ns
            self.published_at = time.monotonic()

    # -- inputs ----------------------------------------------------------------------------

    def on_command(self, msg: object) -> None:
        try:
            command = convert.command_from_msg(msg).as_array()
            reason = command_violation(command, self.session.robot_params)
        except ValueError as err:
            command, reason = None, str(err)
        if reason is not None:
            if reason != self.last_rejection:  # each new reason once, not every message
                self.get_logger().warning(f'/cmd_vel rejected ({reason}): the robot stops')
            self.last_rejection = reason
            self.command, self.command_time = np.zeros(3), -np.inf
            return
        self.last_rejection = None
        if self.timing == 'realtime':
            self.command, self.command_time = command, time.monotonic()
            return
        stamp = convert.time_to_stamp(msg.header.stamp)
        if self.awaiting is None or stamp != self.awaiting:
            return  # not the answer to the observation in hand (e.g. a watchdog stop)
        self.awaiting = None
        self.advance(command)

    def on_reset(self, request: Trigger.Request, response: Trigger.Response
                 ) -> Trigger.Response:
        if self.snapshot is None:
            response.success, response.message = False, 'not started: waiting for subscribers'
            return response
        self.start_episode()
        response.success = True
        response.message = f'episode {self.session.episode} started'
        return response


def load_reward(path: str | None) -> RewardConfig:
    """Eq. 2's weights from the ``reward:`` section of an env YAML (default config/env.yaml)."""
    file = path or str(config_dir() / 'env.yaml')
    with open(file) as f:
        data = yaml.safe_load(f) or {}
    try:
        return RewardConfig.from_dict(data.get('reward') or {})
    except ValueError as err:
        raise ValueError(f'{file}: {err}') from None


def load_control_period(path: str | None) -> float | None:
    """The ``control_period`` of an env YAML (default config/env.yaml; absent: None, one
    decision a dt, as the env); ``SimSession`` validates it against dt."""
    file = path or str(config_dir() / 'env.yaml')
    with open(file) as f:
        data = yaml.safe_load(f) or {}
    value = data.get('control_period')
    if value is not None and (isinstance(value, bool) or not isinstance(value, int | float)):
        raise ValueError(f'{file}: control_period: {value!r} is not a number of seconds')
    return value


def main(args: list[str] | None = None) -> None:
    """Entry point of the ``sim_node`` executable."""
    sys.exit(run_node(SimNode, args))
