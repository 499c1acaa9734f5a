"""The trainer node: experience from the topics into a regularized off-policy SB3 model.

For each namespace in ``namespaces`` (a simulator + policy pair: ``/a`` listens to
``/a/odom``, ``/a/cmd_vel``, ``/a/sim/step``, ...; ``''`` is the root) it builds the env's
observation from the sensor topics and the latched ``/goal_pose`` and ``/plan``
(``ContractObserver``, the policy's code path, ``frame_sync.PlanInput``; the two
pedestrian topics raw, their CDR bytes decoded with numpy as the policy node does), takes the
command the policy sent for each observation (TwistStamped ``/cmd_vel``, stamped with the
observation's stamp: run the pair with ``cmd_stamped:=true``) and the reward and episode ends
of ``/sim/step``, aligns them by step (``experience.StepAligner``) and adds each transition to
the model's replay buffer. A worker thread (not a ROS callback) runs ``model.train`` once
``learning_starts`` transitions are in, ``gradient_steps`` updates per ``train_every`` new
transitions; every ``checkpoint_every`` updates it saves ``out/checkpoint.zip`` + sidecar
atomically (``model_io.save_model``: temporary file, then rename, so a kill mid-save leaves
the previous checkpoint whole) and announces its path with the SHA-256 of the zip it wrote on
``checkpoint_topic`` (latched; ``model_trust.Announcement``: the JSON ``{"path": ...,
"sha256": ...}`` in a ``std_msgs/String``), where policy nodes pick it up and load it only
if the file still hashes to that digest. Off-policy algorithms only (SAC, TD3, DDPG, TQC,
DQN, QR-DQN): an on-policy one learns from rollouts of its current policy, which topics from
several policies of other versions are not.
"""

from __future__ import annotations

import sys
import threading
from pathlib import Path

import numpy as np
import torch as th
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import InvalidParameterTypeException
from rclpy.node import Node
from stable_baselines3.common.logger import configure
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

from hydro_msgs_py import convert, topics
from hydro_msgs_py.backend import RclpyBackend
from hydro_msgs_py.params import robot_box
from hydro_msgs_py.runtime import run_node
from hydro_nav_policy.deployed_policy import (
    OBS_KEY,
    ContractObserver,
    DeploymentConfig,
    load_encoders_for,
)
from hydro_nav_policy.experience import StepAligner, Transition, action_of
from hydro_nav_policy.frame_sync import RAW_KINDS, SENSOR_INPUTS, FrameSync, PlanInput
from hydro_nav_policy.model_io import load_model, save_model
from hydro_nav_policy.model_trust import Announcement, sha256_of
from hydro_nav_policy.policy_node import CHECKPOINT_QOS, input_qos

CHECKPOINT = 'checkpoint'
STEP_MEMORY = 256  # /sim/step signals kept waiting for their observation
#: sidecar keys save_model writes itself
OWN_KEYS = ('format', 'algorithm', 'observation_space', 'action_space', 'num_timesteps',
            'versions')


class Stream:
    """The experience of one simulator + policy pair."""

    def __init__(self, observer: ContractObserver) -> None:
        self.sync = FrameSync(keep=32)
        self.aligner = StepAligner()
        self.observer = observer
        self.goal = None
        self.plans = PlanInput()  # the latched /plan, as the policy node keeps it
        self.steps: dict[int, int] = {}  # stamp -> step index (0 = reset) from /sim/step
        self.transitions = 0

    def observe_ready(self) -> list[Transition]:
        """Build the observations whose sensor set and step signal are both in."""
        out = []
        for stamp in self.sync.complete():
            if stamp not in self.steps or self.goal is None:
                continue
            if self.steps.pop(stamp) == 0:
                self.observer.reset_history()
            frames = self.sync.frames(stamp, self.goal, self.plans.plan)
            out += self.aligner.add_observation(stamp, self.observer.observe(frames))
            self.sync.discard_through(stamp)
        return out


class TrainerNode(Node):
    """The trainer node (module docstring)."""

    def __init__(self, **node_kwargs: object) -> None:
        super().__init__('trainer', **node_kwargs)
        p = self._declare
        model_path = p('model', '', 'off-policy model to continue training (.zip + sidecar)')
        self.out = Path(p('out', '', 'folder for checkpoint.zip (+ .json)'))
        namespaces = p('namespaces', [''], 'namespaces of the simulator + policy pairs')
        self.learning_starts = p('learning_starts', 100, 'transitions before training, >= 1')
        self.train_every = p('train_every', 1, 'new transitions between updates, >= 1')
        self.gradient_steps = p('gradient_steps', 1, 'gradient steps per update, >= 1')
        self.batch_size = p('batch_size', 64, 'minibatch size, >= 1')
        self.checkpoint_every = p('checkpoint_every', 100, 'gradient steps between checkpoints')
        device = p('device', 'cpu', 'torch device')
        box = p('agent_box', list(robot_box()), 'robot box b_x, b_y, b_z (m), as the policy')
        reliable = p('reliable_inputs', False, 'subscribe to the sensor topics reliably')
        threads = p('torch_threads', 1, 'CPU threads of torch, >= 1')
        announce = p('checkpoint_topic', '/hydro/checkpoint', 'where checkpoints are announced')
        check = self._check
        check(bool(model_path), 'parameter model (an off-policy model file) is required')
        check(str(self.out) not in ('', '.'), 'parameter out (a checkpoint folder) is required')
        for name in ('learning_starts', 'train_every', 'gradient_steps', 'batch_size',
                     'checkpoint_every'):
            check(getattr(self, name) >= 1, f'{name} must be >= 1')
        check(threads >= 1, 'torch_threads must be >= 1')
        th.set_num_threads(threads)
        try:
            self.model, meta = load_model(model_path, device=device)
            config = DeploymentConfig.from_meta(meta, Path(model_path))
            encoders = load_encoders_for(config, self.model.observation_space[OBS_KEY].shape[0],
                                         model_path)
        except (ValueError, OSError, KeyError) as err:
            raise SystemExit(f'trainer: cannot load model {model_path}: {err}') from None
        check(isinstance(self.model, OffPolicyAlgorithm),
              f'{meta["algorithm"]} is on-policy: the trainer node trains off-policy '
              'algorithms (sac, td3, ddpg, tqc, dqn, qrdqn) from a replay buffer')
        self.algorithm, self.config = meta['algorithm'], config
        self.meta = {k: v for k, v in meta.items() if k not in OWN_KEYS}
        self.meta['trained_from'] = str(model_path)
        self.model.set_logger(configure(None, []))
        self.out.mkdir(parents=True, exist_ok=True)

        self.lock = threading.Lock()
        self.wake = threading.Condition(self.lock)
        self.stopping = False
        self.added = self.new = self.updates = self.saved = 0
        self.announce_pub = self.create_publisher(
            RclpyBackend.message_class('std_msgs/msg/String'), announce, CHECKPOINT_QOS)
        self.streams = {}
        for ns in namespaces:
            stream = Stream(ContractObserver(encoders, config, np.array(box, dtype=np.float64)))
            self.streams[ns] = stream
            self.subscribe(ns.rstrip('/'), stream, reliable)
        self.worker = threading.Thread(target=self.train_loop, daemon=True)
        self.worker.start()
        self.get_logger().info(
            f'{self.algorithm} from {model_path}: experience of {len(namespaces)} namespace(s) '
            f'{list(namespaces)}, training after {self.learning_starts} transitions')

    # -- parameters ------------------------------------------------------------------------

    def _declare(self, name: str, default: object, description: str) -> object:
        """Declare a parameter; a value of the wrong type fails naming it."""
        try:
            return self.declare_parameter(name, default,
                                          ParameterDescriptor(description=description)).value
        except InvalidParameterTypeException as err:
            raise SystemExit(f'trainer: parameter {name}: {err} ({description})') from None

    @staticmethod
    def _check(ok: bool, message: str) -> None:
        if not ok:
            raise SystemExit(f'trainer: {message}')

    # -- inputs ----------------------------------------------------------------------------

    def subscribe(self, prefix: str, stream: Stream, reliable: bool) -> None:
        def sub(topic: str, type_name: str, callback, qos, raw: bool = False) -> None:
            self.create_subscription(RclpyBackend.message_class(type_name), prefix + topic,
                                     callback, qos, raw=raw)

        # the goal and the plan first, as the policy node subscribes them (an executor takes
        # one wait's messages in subscription order)
        sub(topics.GOAL_POSE, topics.BY_NAME[topics.GOAL_POSE].type,
            lambda msg: self.on_goal(stream, msg), input_qos(topics.GOAL_POSE, False))
        sub(topics.PLAN, topics.BY_NAME[topics.PLAN].type,
            lambda msg: self.on_plan(stream, msg), input_qos(topics.PLAN, False))
        for name in SENSOR_INPUTS:  # the pedestrian inputs raw, as the policy node takes them
            sub(name, topics.BY_NAME[name].type,
                lambda msg, name=name: self.on_sensor(stream, name, msg),
                input_qos(name, reliable), raw=name in RAW_KINDS)
        sub(topics.CMD_VEL, 'geometry_msgs/msg/TwistStamped',
            lambda msg: self.on_command(stream, msg), input_qos(topics.CMD_VEL, False))
        sub(topics.SIM_STEP, topics.BY_NAME[topics.SIM_STEP].type,
            lambda msg: self.on_step(stream, msg), input_qos(topics.SIM_STEP, False))

    def on_sensor(self, stream: Stream, name: str, msg: object) -> None:
        try:
            stamp = stream.sync.add(name, msg)
        except ValueError as err:  # raw bytes that are not a valid message
            self.get_logger().warning(f'{name} rejected: {err}', throttle_duration_sec=1.0)
            return
        if stamp is not None:
            self.guarded(stream, stream.observe_ready)

    def on_goal(self, stream: Stream, msg: object) -> None:
        stream.goal = convert.goal_from_msg(msg)
        self.guarded(stream, stream.observe_ready)

    def on_plan(self, stream: Stream, msg: object) -> None:
        problem = stream.plans.receive(msg)
        if problem is not None:
            self.get_logger().warning(problem)

    def on_command(self, stream: Stream, msg: object) -> None:
        stamp = convert.time_to_stamp(msg.header.stamp)
        self.guarded(stream, lambda: stream.aligner.add_command(
            stamp, convert.command_from_msg(msg).as_array()))

    def on_step(self, stream: Stream, msg: object) -> None:
        signal = convert.step_from_msg(msg)
        missing = stream.plans.note_missing() if signal.step > 0 else None  # after a reset's
        if missing is not None:  # latched /goal_pose and /plan
            self.get_logger().info(missing)
        stream.steps[signal.stamp_ns] = signal.step
        while len(stream.steps) > STEP_MEMORY:  # steps whose sensor set never completed
            del stream.steps[min(stream.steps)]
        self.guarded(stream, lambda: stream.aligner.add_signal(signal) + stream.observe_ready())

    def guarded(self, stream: Stream, produce) -> None:
        """Run ``produce`` (a list of transitions); a malformed input is reported, skipped."""
        try:
            transitions = produce()
        except ValueError as err:
            self.get_logger().warning(f'input skipped: {err}', throttle_duration_sec=1.0)
            return
        for transition in transitions:
            stream.transitions += 1
            self.add(transition)

    def add(self, t: Transition) -> None:
        """One transition into the replay buffer (n_envs = 1)."""
        action = action_of(t.command, self.config.action_space, self.config.actions)
        done = t.terminated or t.truncated
        with self.wake:
            self.model.replay_buffer.add(
                {k: v[None] for k, v in t.obs.items()}, {k: v[None] for k, v in t.next_obs.items()},
                action[None], np.array([t.reward]), np.array([done]),
                [{'TimeLimit.truncated': t.truncated and not t.terminated}])
            self.model.num_timesteps += 1
            self.model._on_step()  # DQN family: target network and exploration schedule
            self.added += 1
            self.new += 1
            self.wake.notify()
        if self.added in (1, self.learning_starts) or self.added % 500 == 0:
            self.get_logger().info(f'{self.added} transitions in the replay buffer')

    # -- training (worker thread) ----------------------------------------------------------

    def train_loop(self) -> None:
        while True:
            with self.wake:
                self.wake.wait_for(lambda: self.stopping or (
                    self.added >= self.learning_starts and self.new >= self.train_every))
                if self.stopping:
                    return
                self.new = 0
                self.model.train(gradient_steps=self.gradient_steps, batch_size=self.batch_size)
                self.updates += self.gradient_steps
                if self.updates - self.saved * self.checkpoint_every >= self.checkpoint_every:
                    self.saved += 1
                    path = save_model(self.model, self.out / CHECKPOINT, self.algorithm,
                                      {**self.meta, 'trainer_updates': self.updates})
                    announced = Announcement(str(path), sha256_of(path.read_bytes()))
                else:
                    announced = None
            if announced is not None:
                self.announce_pub.publish(
                    RclpyBackend.message_class('std_msgs/msg/String')(data=announced.encode()))
                by_ns = {ns or '/': s.transitions for ns, s in self.streams.items()}
                self.get_logger().info(f'checkpoint {self.saved} ({self.updates} gradient '
                                       f'steps, {self.added} transitions {by_ns}): '
                                       f'{announced.path}')

    def destroy_node(self) -> None:
        with self.wake:
            self.stopping = True
            self.wake.notify()
        self.worker.join(timeout=30)
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    """Entry point of the ``trainer_node`` executable."""
    sys.exit(run_node(TrainerNode, args))
