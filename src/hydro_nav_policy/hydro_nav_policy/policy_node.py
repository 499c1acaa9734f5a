"""The policy node: contract inputs -> ``DeployedPolicy`` -> ``/cmd_vel`` and ``/hydro/prediction``.

Subscribes to ``/crowd/pedestrians``, ``/crowd/boxes``, ``/camera/semantic``, ``/bev/semantic``,
``/odom`` (sensor QoS; the two pedestrian topics raw, their CDR bytes decoded with numpy by
``hydro_msgs_py.cdr`` instead of one rclpy object a pedestrian), ``/goal_pose`` and ``/plan``
(latched; on a robot Nav2's planner server publishes ``/plan``). Without a plan (or with one
that is empty, NaN or not in ``odom``: ``frame_sync.PlanInput``) the observation's sub-goal is
taken on the straight segment from the odometry position to ``/goal_pose``, said once in the
log. A decision is made on a complete observation: the newest stamp that all five sensor
topics carry (a malformed one publishes a zero command). The command is published first,
then the predicted velocity. ``/crowd/vehicles`` (raw too) is optional: a robot without a
vehicle tracker still runs (no vehicles, nothing masked); where the set's stamp has one, a
MaskablePPO model's action is masked against the vehicles (``masks.VehicleMask``). With
``vehicles_required`` it is a sixth input a complete observation needs, and the watchdog
covers it. With ``wait_cmd_subscribers:=N`` no decision is made before ``/cmd_vel`` has N
matched subscribers (the simulator and a recorder or trainer: none misses the first command)
and each has acknowledged a zero command stamped with wall time (discovery is one-sided:
a subscription this publisher sees may not see it yet, and would lose the first answers).
``mode``:

- ``event``: decide as soon as a complete observation arrives, each stamp exactly once (what
  a lockstep simulator needs; the command is stamped with the observation's stamp). The
  odometry of the last stamp decided on arriving again (a lockstep simulator republishes an
  observation whose answer it did not get) is answered again with the same command, never
  decided on twice;
- ``timer``: decide at ``control_rate`` Hz on the newest complete observation not yet used.

Watchdog (steady clock, at ``control_rate``): when any sensor input was last received more
than ``input_timeout`` s ago (or never), it publishes a zero velocity and says so, until the
inputs are back. Ages are measured in wall time, so a stalled ``/clock`` cannot hide a stall.
The decision's topics carry no QoS event handlers (each is one more entity in every executor
wait); the warning names instead a stalled input's publishers whose QoS cannot match.
A ``std_msgs/String`` on ``checkpoint_topic`` naming a model file inside ``checkpoint_dir``
(symbolic links resolved; unset: none), with the SHA-256 of that file (JSON
``{"path": ..., "sha256": ...}``: ``model_trust.Announcement``), makes the node load it in a
background thread and switch to it when loaded: the file is read once, hashed and loaded from
those bytes; a digest that differs, or none (unless ``require_digest:=false``, which also
takes a plain path), is refused with a warning, and a bad file is reported; the old model
stays. Odometry and goals are checked against physical bounds (``max_odom_*``: a finite but
impossible value is rejected like a NaN, with a zero command). No exception in a callback
ends the node: it is logged in one line and a zero velocity published; and the node publishes
a zero velocity as its last words on any exit it can catch (SIGINT, SIGTERM, the launcher
stopping the stack).
Topic names are relative to the node's namespace (``-r __ns:=/a``; the checkpoint topic
stays absolute: one trainer serves all). It never imports the simulator.

``controller:=planner`` runs the classical sampling-based local planner
(``hydro_nav_policy.local_planner``, ``planner_config``) in the model's place on the same
complete observations (with the pedestrians decoded before the command), behind the same
watchdog, limits and ``/cmd_vel``; it publishes no ``/hydro/prediction`` and ignores
checkpoints. Its fallbacks on bad input are logged once each.
"""

from __future__ import annotations

import gc
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch as th
import yaml
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from hydro_msgs_py import convert, topics
from hydro_msgs_py.backend import RclpyBackend
from hydro_msgs_py.data import GoalPose, VelocityCommand
from hydro_msgs_py.params import config_dir, robot_box
from hydro_msgs_py.qos import qos_for
from hydro_msgs_py.runtime import check, declare, run_node
from hydro_msgs_py.topics import relative
from hydro_nav_policy.actions import ActionMap
from hydro_nav_policy.deployed_policy import DeployedPolicy, sample_seed_of
from hydro_nav_policy.frame_sync import (
    RAW_KINDS,
    SUBSCRIPTION_ORDER,
    FrameSync,
    PlanInput,
)
from hydro_nav_policy.input_bounds import InputBounds, check_goal, check_odometry
from hydro_nav_policy.local_planner import LocalPlanner, PlannerConfig
from hydro_nav_policy.model_trust import Announcement, DigestError, verified_bytes

MODES = ('event', 'timer')
CONTROLLERS = ('model', 'planner')  # the learned policy or the classical local planner


def _env_yaml() -> dict:
    """``config/env.yaml`` as a mapping (read without the env module, which imports the
    simulator)."""
    return yaml.safe_load((config_dir() / 'env.yaml').read_text()) or {}


def configured_action_limits() -> tuple[np.ndarray, np.ndarray]:
    """The command ranges of ``config/env.yaml``'s ``actions`` (``actions.ActionMap``): the
    local planner's command grid here, as in ``evaluate.py --baseline local_planner``."""
    amap = ActionMap.from_dict(_env_yaml().get('actions') or {})
    return amap.low, amap.high


def configured_control_period() -> float:
    """``control_period`` of ``config/env.yaml`` (its ``dt`` when unset): the period of the
    simulator's observations, the planner's default ``frame_period`` (a shorter one would take
    every decision for a gap in the frames and forget the objects' velocities)."""
    env = _env_yaml()
    return float(env.get('control_period') or env.get('dt', 0.1))


KEEP_STAMPS = 8  # messages kept per input while waiting for the rest of an observation
#: checkpoint announcements: reliable and latched, so a policy started late gets the newest
CHECKPOINT_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.TRANSIENT_LOCAL)
ZERO = VelocityCommand(0.0, 0.0, 0.0)
STOP_ACK_S = 1.0  # how long the last zero command waits for its subscribers' acknowledgement
NO_SUBSCRIPTION_EVENTS = SubscriptionEventCallbacks(use_default_callbacks=False)
NO_PUBLISHER_EVENTS = PublisherEventCallbacks(use_default_callbacks=False)


class PolicyNode(Node):
    """The policy node (module docstring)."""

    def __init__(self, **node_kwargs: object) -> None:
        super().__init__('policy', **node_kwargs)
        p = self._declare
        self.controller = p('controller', 'model', 'model (the learned policy) or planner '
                            '(hydro_nav_policy.local_planner)')
        self.model_path = p('model', '', 'trained model (.zip with its .json sidecar)')
        planner_config = p('planner_config', '', 'planner YAML ("" = config/local_planner.yaml)')
        bev_resolution = p('bev_resolution', 0.125, 'm per BEV pixel (the planner and the '
                           "learned policy's static mask read off the BEV), > 0")
        frame_period = p('frame_period', 0.0, 's between observations (the planner), >= 0; 0 = '
                         'the control_period of config/env.yaml (what the simulator steps)')
        if frame_period == 0.0:
            frame_period = configured_control_period()
        self.device = p('device', 'cpu', 'torch device: cpu, cuda, cuda:0, ...')
        self.mode = p('mode', 'event', 'event (each observation once) or timer')
        rate = p('control_rate', 10.0, 'Hz of the timer mode and of the watchdog, (0, 1000]')
        self.input_timeout = p('input_timeout', 0.5, 'a sensor input older than this (s) '
                               'stops the robot, > 0')
        limits = [p('max_forward_speed', 1.5, 'm/s, commands are clipped to it, > 0'),
                  p('max_backward_speed', 0.5, 'm/s, >= 0'),
                  p('max_lateral_speed', 0.5, 'm/s, >= 0'),
                  p('max_yaw_rate', 1.5, 'rad/s, > 0')]
        self.cmd_stamped = p('cmd_stamped', False, 'publish TwistStamped (else Twist)')
        fpv_encoder = p('fpv_encoder', '', 'FPV encoder file ("" = the model sidecar\'s)')
        bev_encoder = p('bev_encoder', '', 'BEV encoder file ("" = the model sidecar\'s)')
        box = p('agent_box', list(robot_box()),
                'robot box b_x, b_y, b_z (m): v_hat (Eq. 4), the planner\'s footprint')
        self.deterministic = p('deterministic', True, 'deterministic actions')
        self.requested_seed = p(
            'sample_seed', -1, "-1: as the model's acting file says (model.acting.json beside "
            'model.zip: seeded draws, chosen on the validation set; none: the mode); -2: the '
            'mode; N >= 0: seeded draws, episode k from (N, episode_seed + k), what '
            'evaluate.py --sample-seed N draws on the scenario of that seed')
        self.episode_seed = p('episode_seed', 0, "the first episode's seed (sim_node's "
                              'seed); each new goal starts the next episode, >= 0')
        reliable = p('reliable_inputs', False, 'subscribe to the sensor topics reliably (a '
                     'lockstep simulator; a best-effort publisher then does not match)')
        threads = p('torch_threads', 1, 'CPU threads of torch (small networks: 1 is fastest '
                    'on a shared machine), >= 1')
        vehicles_required = p('vehicles_required', False, 'a complete observation needs '
                              '/crowd/vehicles and the watchdog covers it (else optional)')
        self.wait_cmd_subscribers = p('wait_cmd_subscribers', 0, 'decide only once /cmd_vel '
                                      'has this many matched subscribers (a recorder or '
                                      'trainer that must see every command counts), >= 0')
        checkpoint_topic = p('checkpoint_topic', '/hydro/checkpoint',
                             'std_msgs/String with a new model file to load')
        checkpoint_dir = p('checkpoint_dir', '', 'only model files inside this folder are '
                           'loaded from checkpoint_topic ("" = none: announcements are refused)')
        self.require_digest = p('require_digest', True, 'a checkpoint announcement must carry '
                                'the SHA-256 of its model file (false: a plain path is loaded '
                                'too; a digest given is always checked)')
        bounds = (p('max_odom_position', 1.0e4, 'm, |x| and |y| of /odom and /goal_pose, '
                    'beyond it an input is rejected, > 0'),
                  p('max_odom_speed', 10.0, 'm/s, each /odom velocity component, beyond it '
                    'the observation is rejected, > 0'),
                  p('max_odom_yaw_rate', 10.0, 'rad/s, /odom yaw rate, beyond it the '
                    'observation is rejected, > 0'))
        check = self._check
        # a launch file's --ros-args reach every node (the simulator's scenario keys too), so
        # an unknown parameter is said, not fatal
        unknown = sorted(set(self._parameter_overrides) - set(self._parameters))
        if unknown:
            self.get_logger().warning(f'ignoring unknown parameter(s) {unknown}; known: '
                                      f'{sorted(self._parameters)}')
        check(self.controller in CONTROLLERS, f'controller must be one of {list(CONTROLLERS)}')
        check(self.controller == 'planner' or bool(self.model_path),
              'parameter model (a trained model file) is required')
        check(bev_resolution > 0 and frame_period > 0, 'bev_resolution and frame_period must '
              'be > 0')
        try:
            device = th.device(self.device)
        except RuntimeError as err:
            check(False, f'device {self.device!r}: {" ".join(str(err).split())}')
        check(device.type != 'cuda' or th.cuda.is_available(),
              f'device {self.device!r}: torch sees no CUDA device here')
        check(self.mode in MODES, f'mode must be one of {list(MODES)}')
        check(0.0 < rate <= 1000.0, 'control_rate must be in (0, 1000]')
        check(self.input_timeout > 0.0, 'input_timeout must be > 0')
        check(limits[0] > 0 and limits[3] > 0 and min(limits) >= 0,
              'velocity limits must be >= 0 (max_forward_speed and max_yaw_rate > 0)')
        check(threads >= 1, 'torch_threads must be >= 1')
        check(self.wait_cmd_subscribers >= 0, 'wait_cmd_subscribers must be >= 0')
        check(self.requested_seed >= -2 and self.episode_seed >= 0,
              'sample_seed must be >= -2 and episode_seed >= 0')
        self.episode = 0  # episodes started (new goals) since the first
        th.set_num_threads(threads)
        check(len(box) == 3 and min(box) > 0, 'agent_box must be three extents > 0')
        try:
            self.bounds = InputBounds(*bounds)
        except ValueError as err:
            check(False, f'odometry bounds: {err}')
        self.limits = (np.array([-limits[1], -limits[2], -limits[3]]),
                       np.array([limits[0], limits[2], limits[3]]))
        self.agent_box = np.array(box, dtype=np.float64)
        self.encoder_files = (fpv_encoder or None, bev_encoder or None)
        self.checkpoint_dir = Path(checkpoint_dir).resolve() if checkpoint_dir else None
        self.bev_resolution = bev_resolution
        self.planner: LocalPlanner | None = None  # the classical controller, if chosen
        if self.controller == 'planner':
            try:
                low, high = configured_action_limits()  # evaluate.py's grid, within limits
                grid = (np.clip(low, *self.limits), np.clip(high, *self.limits))
                self.planner = LocalPlanner(grid, bev_resolution,
                                            PlannerConfig.load(planner_config or None),
                                            log=self.get_logger().warning,
                                            footprint=(box[0], box[1]))
            except (ValueError, OSError) as err:
                raise SystemExit(f'policy: bad planner config: {err}') from None
            self.policy = self.planner
            self.model_path = 'local_planner'
            self.dt_ns = round(frame_period * 1e9)
        else:
            try:
                self.policy = self.load_policy(self.model_path)
            except (ValueError, OSError, KeyError) as err:
                raise SystemExit(f'policy: cannot load model {self.model_path}: {err}') from None
            self.dt_ns = round(self.policy.config.dt * 1e9)

        twist = 'geometry_msgs/msg/TwistStamped' if self.cmd_stamped else 'geometry_msgs/msg/Twist'
        # no QoS event handlers on the decision's topics: each is one more entity in every
        # executor wait (the watchdog and the subscriber count log name QoS mismatches)
        self.cmd_pub = self.create_publisher(RclpyBackend.message_class(twist),
                                             relative(topics.CMD_VEL), qos_for(topics.CMD_VEL),
                                             event_callbacks=NO_PUBLISHER_EVENTS)
        self.prediction_pub = self.create_publisher(
            RclpyBackend.message_class(topics.BY_NAME[topics.PREDICTION].type),
            relative(topics.PREDICTION), qos_for(topics.PREDICTION),
            event_callbacks=NO_PUBLISHER_EVENTS)
        # the goal and the plan subscribed first: an executor takes the messages of one wait
        # in the order the subscriptions were made, so an episode's goal and plan (which the
        # simulator has delivered before its first observation) are taken before the sensor
        # set they belong to completes
        self.goal = None
        self.create_subscription(RclpyBackend.message_class(topics.BY_NAME[topics.GOAL_POSE].type),
                                 relative(topics.GOAL_POSE), self.guarded(self.on_goal),
                                 qos_for(topics.GOAL_POSE))
        self.plans = PlanInput()
        self.create_subscription(RclpyBackend.message_class(topics.BY_NAME[topics.PLAN].type),
                                 relative(topics.PLAN), self.guarded(self.on_plan),
                                 qos_for(topics.PLAN))
        self.sync = FrameSync(KEEP_STAMPS, vehicles_required)
        self.received = dict.fromkeys(SUBSCRIPTION_ORDER, -np.inf)  # monotonic receive times
        # the pedestrian and vehicle inputs raw: decoded with numpy, not rclpy; no QoS event
        # handlers
        self.input_qos = {name: input_qos(name, reliable) for name in SUBSCRIPTION_ORDER}
        for name in SUBSCRIPTION_ORDER:
            self.create_subscription(RclpyBackend.message_class(topics.BY_NAME[name].type),
                                     relative(name),
                                     self.guarded(lambda msg, name=name:
                                                  self.on_input(name, msg)),
                                     self.input_qos[name], raw=name in RAW_KINDS,
                                     event_callbacks=NO_SUBSCRIPTION_EVENTS)
        self.create_subscription(RclpyBackend.message_class('std_msgs/msg/String'),
                                 checkpoint_topic, self.guarded(self.on_checkpoint),
                                 CHECKPOINT_QOS)
        self.last_stamp: int | None = None  # stamp of the last observation decided on
        self.last_command: VelocityCommand | None = None  # the answer to last_stamp
        self.last_goal: GoalPose | None = None  # the goal of the last decision
        self.stalled = False
        self.stall_note = ''  # the QoS mismatches the last watchdog warning named
        self.cmd_matched = 0
        self.held = False  # an observation waits for wait_cmd_subscribers
        self.cmd_heard = self.wait_cmd_subscribers == 0  # every subscriber acknowledged one
        self.cmd_probed = False  # the zero command they acknowledge was published
        self.decisions = 0
        self.loading: threading.Thread | None = None
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.wall_clock = Clock(clock_type=ClockType.SYSTEM_TIME)
        self.create_timer(1.0 / rate, self.guarded(self.tick), clock=steady)
        what = ('the local planner' if self.planner else
                f'model {self.model_path} ({self.policy.config.action_space} actions)')
        self.get_logger().info(f'{what}, mode {self.mode}, watchdog {self.input_timeout:g} s')

    # -- parameters ------------------------------------------------------------------------

    def _declare(self, name: str, default: object, description: str) -> object:
        return declare(self, 'policy', name, default, description)

    @staticmethod
    def _check(ok: bool, message: str) -> None:
        check(ok, 'policy', message)

    def guarded(self, callback: Callable[..., None]) -> Callable[..., None]:
        """``callback`` such that no exception in it ends the node or leaves the last
        command standing: it is logged in one line and a zero velocity published."""
        def run(*args: object) -> None:
            try:
                callback(*args)
            except Exception as err:  # any failure stops the robot, not the node
                self.get_logger().error(f'{type(err).__name__} in a callback: {err}: '
                                        'publishing zero velocity')
                self.publish_command(ZERO, self.wall_clock.now().nanoseconds)
        return run

    def stop_robot(self) -> None:
        """The last words of the node (``run_node`` calls it on any exit it can catch):
        a zero velocity, waited for until the command's subscribers acknowledge it."""
        self.publish_command(ZERO, self.wall_clock.now().nanoseconds)
        self.cmd_pub.wait_for_all_acked(Duration(seconds=STOP_ACK_S))
        self.get_logger().info('stopping: published zero velocity')

    def load_policy(self, path: str, data: bytes | None = None) -> DeployedPolicy:
        """Load a model (``data``: its zip's bytes, already checked); then everything alive
        (torch, the model) leaves the cyclic garbage collector's full passes (``gc.freeze``:
        ~0.2-0.3 s each on this heap of ~350k objects, a stalled decision whenever one
        runs)."""
        seed = (sample_seed_of(path) if self.requested_seed == -1
                else None if self.requested_seed == -2 else self.requested_seed)
        policy = DeployedPolicy.load(path, self.agent_box, self.device, self.limits,
                                     *self.encoder_files, deterministic=self.deterministic,
                                     data=data, bev_resolution=self.bev_resolution,
                                     sample_seed=seed)
        policy.start_episode(self.episode_seed + self.episode)
        self.get_logger().info(f'{path}: acting by its mode' if seed is None else
                               f'{path}: acting by seeded draws, sample seed {seed}')
        gc.freeze()
        return policy

    # -- inputs ----------------------------------------------------------------------------

    def on_input(self, name: str, msg: object) -> None:
        try:
            stamp = self.sync.add(name, msg)
            if stamp is None:
                return  # an empty MarkerArray carries no stamp; the simulator always sends one
        except ValueError as err:  # raw bytes that are not a valid message
            self.get_logger().warning(f'{name} rejected: {err}')
            return
        self.received[name] = time.monotonic()
        if self.mode != 'event':
            return
        if name == topics.ODOM and self.last_command is not None and stamp == self.last_stamp:
            self.publish_command(self.last_command, stamp)  # a resent observation: same answer
            self.get_logger().info(f'observation {stamp} received again: the same command '
                                   'sent again', once=True)
            return
        self.decide()

    def on_goal(self, msg: object) -> None:
        try:
            goal = convert.goal_from_msg(msg)
            check_goal(goal, self.bounds)
            self.goal = goal
        except ValueError as err:
            self.get_logger().warning(f'/goal_pose rejected: {err}')

    def on_plan(self, msg: object) -> None:
        problem = self.plans.receive(msg)
        if problem is not None:
            self.get_logger().warning(problem)

    def on_checkpoint(self, msg: object) -> None:
        if self.planner is not None:
            self.get_logger().warning(f'checkpoint {msg.data} ignored: controller is planner')
            return
        try:
            announced = Announcement.decode(msg.data)
        except ValueError as err:
            self.get_logger().error(f'checkpoint announcement {msg.data!r} refused: {err}')
            return
        path = announced.path
        if self.checkpoint_dir is None or not Path(path).resolve().is_relative_to(
                self.checkpoint_dir):
            self.get_logger().error(f'checkpoint {path} refused: not inside checkpoint_dir '
                                    f'({self.checkpoint_dir or "unset: none are loaded"})')
            return
        if self.loading is not None and self.loading.is_alive():
            self.get_logger().warning(f'checkpoint {path} ignored: still loading one')
            return
        self.loading = threading.Thread(target=self.reload, args=(announced,), daemon=True)
        self.loading.start()

    def reload(self, announced: Announcement) -> None:
        """Check and load the announced file off the executor thread and switch to it (the
        old model stays on failure)."""
        path = announced.path
        try:
            policy = self.load_policy(path, verified_bytes(announced, self.require_digest))
        except DigestError as err:
            self.get_logger().warning(f'checkpoint {path} refused: {err}: keeping the '
                                      'running model')
            return
        except Exception as err:  # any failure keeps the running model
            self.get_logger().error(f'checkpoint {path} not loaded: {err}')
            return
        self.policy = policy
        self.get_logger().info(f'switched to checkpoint {path}')

    # -- decisions -------------------------------------------------------------------------

    def complete_stamp(self) -> int | None:
        """The newest stamp all sensor inputs carry, if not decided on yet."""
        complete = self.sync.complete()
        if not complete or complete[-1] == self.last_stamp:
            return None
        if self.last_stamp is not None and complete[-1] < self.last_stamp:
            self.get_logger().info('time went backwards (a new simulator?): starting over')
        return complete[-1]

    def stale_inputs(self) -> list[str]:
        """Required sensor inputs not received for more than ``input_timeout`` s (or never)."""
        now = time.monotonic()
        return [t for t in self.sync.required if now - self.received[t] > self.input_timeout]

    def decide(self) -> None:
        if self.goal is None or (self.stalled and self.stale_inputs()):
            return
        stamp = self.complete_stamp()
        if stamp is None:
            return
        self.held = not self.commands_heard()
        if self.held:
            return  # the watchdog's tick tries again
        missing = self.plans.note_missing()
        if missing is not None:
            self.get_logger().info(missing)
        try:
            frames = self.sync.frames(stamp, self.goal, self.plans.plan)
            check_odometry(frames.odometry, self.bounds)
        except ValueError as err:
            self.get_logger().warning(f'observation {stamp} rejected: {err}: stopping')
            self.last_stamp = stamp
            self.answer_with(ZERO, stamp)
            return
        gap = self.last_stamp is None or not 0 < stamp - self.last_stamp <= 2 * self.dt_ns
        # a new goal message (a new episode may keep the same goal, with a new stamp) starts
        # the history over, as an in-process episode's reset does
        new_goal = self.last_goal is not None and (
            self.last_goal.stamp_ns != self.goal.stamp_ns
            or not np.array_equal(self.last_goal.position, self.goal.position))
        if new_goal:
            self.episode += 1
            if self.planner is None:
                self.policy.start_episode(self.episode_seed + self.episode)
        if gap or new_goal:
            self.policy.reset_history()
        self.last_stamp, self.last_goal = stamp, self.goal
        try:
            if self.planner is not None:
                command = self.planner.command(frames)
            else:
                command, _ = self.policy.command(frames)
        except ValueError as err:
            self.get_logger().warning(f'observation {stamp} rejected: {err}: stopping')
            self.answer_with(ZERO, stamp)
            return
        self.answer_with(VelocityCommand(*(float(v) for v in command)), stamp)
        if self.decisions == 0:
            self.get_logger().info(f'first decision, on the observation stamped {stamp}')
        self.decisions += 1
        if self.planner is not None:
            return  # no v_hat: that is the learned policy's regularizer
        try:  # after the command: the action does not depend on the pedestrians
            v_hat = self.policy.prediction(frames.pedestrians, frames.odometry)
            prediction = convert.prediction_to_msg(v_hat, stamp)
        except ValueError as err:
            self.get_logger().warning(f'pedestrians {stamp} rejected: {err}: no prediction')
            self.policy.reset_history()
            return
        self.prediction_pub.publish(prediction)

    def commands_heard(self) -> bool:
        """``/cmd_vel`` has ``wait_cmd_subscribers`` matched subscribers and every one has
        acknowledged a zero command (checked without waiting; the watchdog's tick asks again)."""
        if self.cmd_heard:
            return True
        if self.cmd_pub.get_subscription_count() < self.wait_cmd_subscribers:
            return False
        if not self.cmd_probed:  # wall-stamped: no lockstep simulator takes it for an answer
            self.publish_command(ZERO, self.wall_clock.now().nanoseconds)
            self.cmd_probed = True
        self.cmd_heard = self.cmd_pub.wait_for_all_acked(Duration(seconds=0))
        return self.cmd_heard

    def answer_with(self, cmd: VelocityCommand, stamp_ns: int) -> None:
        """Publish the command deciding on the observation ``stamp_ns`` and keep it (the
        answer to that observation resent)."""
        self.last_command = cmd
        self.publish_command(cmd, stamp_ns)

    def publish_command(self, cmd: VelocityCommand, stamp_ns: int) -> None:
        if self.cmd_stamped:
            self.cmd_pub.publish(convert.command_to_twist_stamped(cmd, stamp_ns))
        else:
            self.cmd_pub.publish(convert.command_to_twist(cmd))

    def qos_mismatches(self, names: list[str]) -> str:
        """The publishers of the inputs ``names`` whose QoS these subscriptions cannot match,
        as rclpy's default incompatible-QoS handlers would report them ('' if none)."""
        notes = ''
        for name in names:
            topic = self.resolve_topic_name(relative(name))
            notes += incompatible(self.get_publishers_info_by_topic(topic),
                                  lambda qos, n=name: mismatch(qos, self.input_qos[n]),
                                  f'{topic} from ')
        return notes

    def tick(self) -> None:
        """Watchdog, and the timer mode's decision."""
        matched = self.cmd_pub.get_subscription_count()
        if matched != self.cmd_matched:
            topic, qos = self.cmd_pub.topic_name, self.cmd_pub.qos_profile
            unmatched = incompatible(self.get_subscriptions_info_by_topic(topic),
                                     lambda other: mismatch(qos, other))
            self.get_logger().info(f'{topic}: {matched} subscriber(s){unmatched}')
            self.cmd_matched = matched
        stale = self.stale_inputs()
        if stale:
            mismatches = self.qos_mismatches(stale)  # said again when discovery finds more
            if not self.stalled or mismatches != self.stall_note:
                self.get_logger().warning(
                    f'watchdog: no {", ".join(stale)} for more than {self.input_timeout:g} s: '
                    f'publishing zero velocity{mismatches}')
            self.stalled, self.stall_note = True, mismatches
            # stamped with wall time: never mistaken for the answer to a sim-time observation
            self.publish_command(ZERO, self.wall_clock.now().nanoseconds)
            return
        if self.stalled:
            self.get_logger().info('watchdog: inputs are back')
            self.stalled = False
        if self.mode == 'timer' or self.held:
            self.decide()



def mismatch(publisher: QoSProfile, subscription: QoSProfile) -> str:
    """Why a ``publisher`` cannot match a ``subscription`` by the reliability and durability
    rules of DDS ('' if it can). (Not ``rclpy.qos.qos_check_compatible``: on profiles read off
    the graph it reports deadlines and leases that neither side set.)"""
    if (publisher.reliability == ReliabilityPolicy.BEST_EFFORT
            and subscription.reliability == ReliabilityPolicy.RELIABLE):
        return 'best effort publisher, reliable subscription'
    if (publisher.durability == DurabilityPolicy.VOLATILE
            and subscription.durability == DurabilityPolicy.TRANSIENT_LOCAL):
        return 'volatile publisher, transient local subscription'
    return ''


def incompatible(endpoints: list, check: Callable[[QoSProfile], str], source: str = '') -> str:
    """'; incompatible QoS: <source><node>: <reason>' for each of the ``endpoints`` (rclpy
    TopicEndpointInfo) whose QoS profile ``check`` finds a reason not to match ('' if none)."""
    notes = ''
    for info in endpoints:
        reason = check(info.qos_profile)
        if reason:
            node = f'{info.node_namespace.rstrip("/")}/{info.node_name}'
            notes += f'; incompatible QoS: {source}{node}: {reason}'
    return notes


def input_qos(topic: str, reliable: bool) -> QoSProfile:
    """The contract's QoS of an input, made reliable when asked."""
    qos = qos_for(topic)
    if not reliable:
        return qos
    return QoSProfile(history=qos.history, depth=qos.depth, durability=qos.durability,
                      reliability=ReliabilityPolicy.RELIABLE)


def main(args: list[str] | None = None) -> None:
    """Entry point of the ``policy_node`` executable."""
    sys.exit(run_node(PolicyNode, args, last_words=PolicyNode.stop_robot))
