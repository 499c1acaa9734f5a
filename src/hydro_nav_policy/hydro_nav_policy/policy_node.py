"""The policy node: contract inputs -> ``DeployedPolicy`` -> ``/cmd_vel`` and ``/hydro/prediction``.

Subscribes to ``/crowd/pedestrians``, ``/crowd/boxes``, ``/camera/semantic``, ``/bev/semantic``,
``/odom`` (sensor QoS; the two pedestrian topics raw, their CDR bytes decoded with numpy by
``hydro_msgs_py.cdr`` instead of one rclpy object a pedestrian) and ``/goal_pose`` (latched).
A decision is made on a complete observation: the newest stamp that all five sensor topics
carry. ``/crowd/vehicles`` (raw too) is optional: a robot without a vehicle tracker still
runs (no vehicles, nothing masked); where the set's stamp has one, a MaskablePPO model's
action is masked against the vehicles (``masks.VehicleMask``). With ``vehicles_required`` it
is a sixth input a complete observation needs, and the watchdog covers it. The command is
published first; the pedestrians (which the network never sees) are decoded after it, for
the predicted velocity (a malformed pedestrian pair costs that prediction, not the command).
``mode``:

- ``event``: decide as soon as a complete observation arrives, each stamp exactly once (what
  a lockstep simulator needs; the command is stamped with the observation's stamp);
- ``timer``: decide at ``control_rate`` Hz on the newest complete observation not yet used.

Watchdog (steady clock, at ``control_rate``): when any sensor input was last received more
than ``input_timeout`` s ago (or never), it publishes a zero velocity and says so, until the
inputs are back. Ages are measured in wall time, so a stalled ``/clock`` cannot hide a stall.
The decision's topics carry no QoS event handlers (each is one more entity in every executor
wait); the warning names instead a stalled input's publishers whose QoS cannot match.
A ``std_msgs/String`` on ``checkpoint_topic`` naming a model file makes the node load it in
a background thread and switch to it when loaded (a bad file is reported, the old model
stays). Topic names are relative to the node's namespace (``-r __ns:=/a``; the checkpoint
topic stays absolute: one trainer serves all). It never imports the simulator.
"""

from __future__ import annotations

import gc
import sys
import threading
import time
from collections.abc import Callable

import numpy as np
import torch as th
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from hydro_msgs_py import convert, topics
from hydro_msgs_py.backend import RclpyBackend
from hydro_msgs_py.data import VelocityCommand
from hydro_msgs_py.qos import qos_for
from hydro_msgs_py.runtime import check, declare, run_node
from hydro_msgs_py.topics import relative
from hydro_nav_policy.deployed_policy import DeployedPolicy
from hydro_nav_policy.frame_sync import OPTIONAL_INPUTS, RAW_KINDS, SENSOR_INPUTS, FrameSync

MODES = ('event', 'timer')
KEEP_STAMPS = 8  # messages kept per input while waiting for the rest of an observation
#: checkpoint announcements: reliable and latched, so a policy started late gets the newest
CHECKPOINT_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.TRANSIENT_LOCAL)
ZERO = VelocityCommand(0.0, 0.0, 0.0)
NO_SUBSCRIPTION_EVENTS = SubscriptionEventCallbacks(use_default_callbacks=False)
NO_PUBLISHER_EVENTS = PublisherEventCallbacks(use_default_callbacks=False)


class PolicyNode(Node):
    """The policy node (module docstring)."""

    def __init__(self, **node_kwargs: object) -> None:
        super().__init__('policy', **node_kwargs)
        p = self._declare
        self.model_path = p('model', '', 'trained model (.zip with its .json sidecar)')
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
        box = p('agent_box', [0.3, 0.5, 1.6], 'robot box b_x, b_y, b_z (m) for v_hat (Eq. 4)')
        self.deterministic = p('deterministic', True, 'deterministic actions')
        reliable = p('reliable_inputs', False, 'subscribe to the sensor topics reliably (a '
                     'lockstep simulator; a best-effort publisher then does not match)')
        threads = p('torch_threads', 1, 'CPU threads of torch (small networks: 1 is fastest '
                    'on a shared machine), >= 1')
        vehicles_required = p('vehicles_required', False, 'a complete observation needs '
                              '/crowd/vehicles and the watchdog covers it (else optional)')
        checkpoint_topic = p('checkpoint_topic', '/hydro/checkpoint',
                             'std_msgs/String with a new model file to load')
        check = self._check
        check(bool(self.model_path), 'parameter model (a trained model file) is required')
        check(self.mode in MODES, f'mode must be one of {list(MODES)}')
        check(0.0 < rate <= 1000.0, 'control_rate must be in (0, 1000]')
        check(self.input_timeout > 0.0, 'input_timeout must be > 0')
        check(limits[0] > 0 and limits[3] > 0 and min(limits) >= 0,
              'velocity limits must be >= 0 (max_forward_speed and max_yaw_rate > 0)')
        check(threads >= 1, 'torch_threads must be >= 1')
        th.set_num_threads(threads)
        check(len(box) == 3 and min(box) > 0, 'agent_box must be three extents > 0')
        self.limits = (np.array([-limits[1], -limits[2], -limits[3]]),
                       np.array([limits[0], limits[2], limits[3]]))
        self.agent_box = np.array(box, dtype=np.float64)
        self.encoder_files = (fpv_encoder or None, bev_encoder or None)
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
        self.sync = FrameSync(KEEP_STAMPS, vehicles_required)
        inputs = SENSOR_INPUTS + OPTIONAL_INPUTS
        self.received = dict.fromkeys(inputs, -np.inf)  # monotonic receive times
        # the pedestrian and vehicle inputs raw: decoded with numpy, not rclpy; no QoS event
        # handlers
        self.input_qos = {name: input_qos(name, reliable) for name in inputs}
        for name in inputs:
            self.create_subscription(RclpyBackend.message_class(topics.BY_NAME[name].type),
                                     relative(name),
                                     lambda msg, name=name: self.on_input(name, msg),
                                     self.input_qos[name], raw=name in RAW_KINDS,
                                     event_callbacks=NO_SUBSCRIPTION_EVENTS)
        self.goal = None
        self.create_subscription(RclpyBackend.message_class(topics.BY_NAME[topics.GOAL_POSE].type),
                                 relative(topics.GOAL_POSE), self.on_goal,
                                 qos_for(topics.GOAL_POSE))
        self.create_subscription(RclpyBackend.message_class('std_msgs/msg/String'),
                                 checkpoint_topic, self.on_checkpoint, CHECKPOINT_QOS)
        self.last_stamp: int | None = None  # stamp of the last observation decided on
        self.last_goal: np.ndarray | None = None
        self.stalled = False
        self.stall_note = ''  # the QoS mismatches the last watchdog warning named
        self.cmd_matched = 0
        self.decisions = 0
        self.loading: threading.Thread | None = None
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.wall_clock = Clock(clock_type=ClockType.SYSTEM_TIME)
        self.create_timer(1.0 / rate, self.tick, clock=steady)
        self.get_logger().info(f'model {self.model_path} ({self.policy.config.action_space} '
                               f'actions), mode {self.mode}, watchdog {self.input_timeout:g} s')

    # -- parameters ------------------------------------------------------------------------

    def _declare(self, name: str, default: object, description: str) -> object:
        return declare(self, 'policy', name, default, description)

    @staticmethod
    def _check(ok: bool, message: str) -> None:
        check(ok, 'policy', message)

    def load_policy(self, path: str) -> DeployedPolicy:
        """Load a model; then everything alive (torch, the model) leaves the cyclic garbage
        collector's full passes (``gc.freeze``: ~0.2-0.3 s each on this heap of ~350k
        objects, a stalled decision whenever one runs)."""
        policy = DeployedPolicy.load(path, self.agent_box, self.device, self.limits,
                                     *self.encoder_files, deterministic=self.deterministic)
        gc.freeze()
        return policy

    # -- inputs ----------------------------------------------------------------------------

    def on_input(self, name: str, msg: object) -> None:
        try:
            if self.sync.add(name, msg) is None:
                return  # an empty MarkerArray carries no stamp; the simulator always sends one
        except ValueError as err:  # raw bytes that are not a valid message
            self.get_logger().warning(f'{name} rejected: {err}')
            return
        self.received[name] = time.monotonic()
        if self.mode == 'event':
            self.decide()

    def on_goal(self, msg: object) -> None:
        try:
            self.goal = convert.goal_from_msg(msg)
        except ValueError as err:
            self.get_logger().warning(f'/goal_pose rejected: {err}')

    def on_checkpoint(self, msg: object) -> None:
        if self.loading is not None and self.loading.is_alive():
            self.get_logger().warning(f'checkpoint {msg.data} ignored: still loading one')
            return
        self.loading = threading.Thread(target=self.reload, args=(msg.data,), daemon=True)
        self.loading.start()

    def reload(self, path: str) -> None:
        """Load ``path`` off the executor thread and switch to it (the old model stays on
        failure)."""
        try:
            policy = self.load_policy(path)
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
        try:
            frames = self.sync.agent_frames(stamp, self.goal)
        except ValueError as err:
            self.get_logger().warning(f'observation {stamp} rejected: {err}: stopping')
            self.last_stamp = stamp
            self.publish_command(ZERO, stamp)
            return
        gap = self.last_stamp is None or not 0 < stamp - self.last_stamp <= 2 * self.dt_ns
        goal_moved = self.last_goal is not None and not np.array_equal(self.last_goal,
                                                                       self.goal.position)
        if gap or goal_moved:
            self.policy.reset_history()
        self.last_stamp, self.last_goal = stamp, self.goal.position
        try:
            command, _ = self.policy.command(frames)
        except ValueError as err:
            self.get_logger().warning(f'observation {stamp} rejected: {err}: stopping')
            self.publish_command(ZERO, stamp)
            return
        self.publish_command(VelocityCommand(*(float(v) for v in command)), stamp)
        if self.decisions == 0:
            self.get_logger().info(f'first decision, on the observation stamped {stamp}')
        self.decisions += 1
        try:  # after the command: the action does not depend on the pedestrians
            v_hat = self.policy.prediction(self.sync.pedestrians(stamp), frames.odometry)
        except ValueError as err:
            self.get_logger().warning(f'pedestrians {stamp} rejected: {err}: no prediction')
            self.policy.reset_history()
            return
        self.prediction_pub.publish(convert.prediction_to_msg(v_hat, stamp))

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
        if self.mode == 'timer':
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
    sys.exit(run_node(PolicyNode, args))
