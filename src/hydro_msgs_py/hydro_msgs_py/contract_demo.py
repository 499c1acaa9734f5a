"""Two tools that speak the whole contract: a synthetic publisher and a checker.

``contract_demo_publisher`` publishes a deterministic synthetic frame of every contract topic
at a fixed rate. ``contract_check`` subscribes to the contract topics with the contract's QoS,
decodes every message with ``hydro_msgs_py.convert`` (so a malformed message is reported with
the reason), and exits 0 once each topic has delivered ``--count`` valid messages, or 1 at
``--timeout``. Pointed at a robot's topics (``--ros-args -r`` remaps) it tells what is missing
or malformed; with ``--expect-demo SEED`` it also checks every value against the publisher's.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from typing import Any

import numpy as np
import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node

from hydro_msgs_py import convert, frames, topics
from hydro_msgs_py.backend import RclpyBackend
from hydro_msgs_py.classes import NUM_CLASSES
from hydro_msgs_py.data import (
    AgentOdometry,
    GoalPose,
    Outcome,
    PedestrianSet,
    Plan,
    SemanticImage,
    StepSignal,
    VehicleSet,
    VelocityCommand,
)
from hydro_msgs_py.qos import qos_for
from hydro_msgs_py.runtime import run_node

PERIOD_NS = 100_000_000  # the demo's 10 Hz frame period; frame k is stamped k * PERIOD_NS


def demo_frame(seed: int, index: int) -> dict[str, Any]:
    """The synthetic values of frame ``index``: topic name -> contract value.

    ``/cmd_vel`` carries a VelocityCommand, ``/hydro/prediction`` a (3,) v_hat, ``/clock``
    the stamp; every other topic its ``hydro_msgs_py.data`` dataclass.
    """
    rng = np.random.default_rng([seed, index])
    stamp = index * PERIOD_NS
    n = int(rng.integers(0, 12))
    m = n % 4  # vehicles
    return {
        'pedestrians': PedestrianSet(
            stamp_ns=stamp, track_id=rng.permutation(500)[:n], position=rng.normal(0, 5, (n, 2)),
            yaw=rng.uniform(-math.pi, math.pi, n), box=rng.uniform(0.2, 1.9, (n, 3))),
        topics.VEHICLES: VehicleSet(
            stamp_ns=stamp, track_id=rng.permutation(50)[:m], position=rng.normal(0, 20, (m, 2)),
            yaw=rng.uniform(-math.pi, math.pi, m), box=rng.uniform(1.5, 5.0, (m, 3))),
        topics.CAMERA_SEMANTIC: SemanticImage(
            stamp_ns=stamp, labels=rng.integers(0, NUM_CLASSES, (48, 64), dtype=np.uint8)),
        topics.BEV_SEMANTIC: SemanticImage(
            stamp_ns=stamp, labels=rng.integers(0, NUM_CLASSES, (64, 64), dtype=np.uint8),
            frame_id=frames.BEV),
        topics.ODOM: AgentOdometry(stamp_ns=stamp, position=rng.normal(0, 10, 2),
                                   yaw=float(rng.uniform(-3, 3)), velocity=rng.normal(0, 1, 2),
                                   yaw_rate=float(rng.normal())),
        topics.GOAL_POSE: GoalPose(stamp_ns=0, position=np.array([float(seed), 10.0])),
        topics.PLAN: Plan(stamp_ns=0, poses=np.array([[0.0, 0.0], [float(seed), 0.0],
                                                      [float(seed), 10.0]])),
        topics.CMD_VEL: VelocityCommand(*(float(v) for v in rng.normal(0, 1, 3))),
        topics.PREDICTION: rng.normal(0, 1, 3),
        topics.SIM_STEP: StepSignal(episode=seed, step=index, stamp_ns=stamp,
                                    reward=float(rng.normal()), terminated=False,
                                    truncated=False, outcome=Outcome.RUNNING),
        topics.CLOCK: stamp,
    }


def encode_frame(frame: dict[str, Any]) -> dict[str, Any]:
    """The rclpy messages of a demo frame: topic name -> message."""
    peds = frame['pedestrians']
    stamp = peds.stamp_ns
    return {
        topics.PEDESTRIANS: convert.pedestrians_to_pose_array(peds),
        topics.BOXES: convert.pedestrians_to_markers(peds),
        topics.VEHICLES: convert.vehicles_to_markers(frame[topics.VEHICLES]),
        topics.CAMERA_SEMANTIC: convert.image_to_msg(frame[topics.CAMERA_SEMANTIC]),
        topics.BEV_SEMANTIC: convert.image_to_msg(frame[topics.BEV_SEMANTIC]),
        topics.ODOM: convert.odometry_to_msg(frame[topics.ODOM]),
        topics.GOAL_POSE: convert.goal_to_msg(frame[topics.GOAL_POSE]),
        topics.PLAN: convert.plan_to_msg(frame[topics.PLAN]),
        topics.CMD_VEL: convert.command_to_twist(frame[topics.CMD_VEL]),
        topics.PREDICTION: convert.prediction_to_msg(frame[topics.PREDICTION], stamp),
        topics.SIM_STEP: convert.step_to_msg(frame[topics.SIM_STEP]),
        topics.CLOCK: convert.clock_to_msg(frame[topics.CLOCK]),
    }


def decode(topic: str, msg: Any) -> tuple[int | None, Any]:
    """Decode a contract message: (its stamp or None, the part the checker compares)."""
    if topic == topics.PEDESTRIANS:
        poses = [convert.pose_xy_yaw(p, f'{topic}.poses[{i}]') for i, p in enumerate(msg.poses)]
        return convert.time_to_stamp(msg.header.stamp), np.array(poses).reshape(-1, 3)[:, :2]
    if topic == topics.BOXES:
        peds = convert.pedestrians_from_markers(msg)
        return peds.stamp_ns, peds.box
    if topic == topics.VEHICLES:
        vehicles = convert.vehicles_from_markers(msg)
        return vehicles.stamp_ns, vehicles.box
    if topic in (topics.CAMERA_SEMANTIC, topics.BEV_SEMANTIC):
        image = convert.image_from_msg(msg, topic=topic)
        return image.stamp_ns, image.labels
    if topic == topics.ODOM:
        odom = convert.odometry_from_msg(msg)
        return odom.stamp_ns, odom.velocity
    if topic == topics.GOAL_POSE:
        return None, convert.goal_from_msg(msg).position
    if topic == topics.PLAN:
        return None, convert.plan_from_msg(msg).poses
    if topic == topics.CMD_VEL:
        return None, convert.command_from_msg(msg).as_array()
    if topic == topics.PREDICTION:
        return convert.prediction_from_msg(msg)
    if topic == topics.SIM_STEP:
        signal = convert.step_from_msg(msg)
        return signal.stamp_ns, signal.reward
    stamp = convert.clock_from_msg(msg)
    return stamp, stamp


def expected_value(seed: int, topic: str, stamp: int | None) -> Any | None:
    """What the demo publisher sent on ``topic`` for the frame of ``stamp``, comparable form."""
    if stamp is None and topic not in (topics.GOAL_POSE, topics.PLAN):
        return None  # /cmd_vel has no stamp: its values are checked for validity only
    frame = demo_frame(seed, 0 if stamp is None else stamp // PERIOD_NS)
    peds = frame['pedestrians']
    return {
        topics.PEDESTRIANS: peds.position,
        topics.BOXES: peds.box,
        topics.VEHICLES: frame[topics.VEHICLES].box,
        topics.CAMERA_SEMANTIC: frame[topics.CAMERA_SEMANTIC].labels,
        topics.BEV_SEMANTIC: frame[topics.BEV_SEMANTIC].labels,
        topics.ODOM: frame[topics.ODOM].velocity,
        topics.GOAL_POSE: frame[topics.GOAL_POSE].position,
        topics.PLAN: frame[topics.PLAN].poses,
        topics.PREDICTION: frame[topics.PREDICTION],
        topics.SIM_STEP: frame[topics.SIM_STEP].reward,
        topics.CLOCK: stamp,
    }[topic]


class ContractDemoPublisher(Node):
    """Publishes demo frames of every contract topic."""

    def __init__(self) -> None:
        super().__init__('contract_demo_publisher')
        self.seed = self.declare_parameter(
            'seed', 0, ParameterDescriptor(description='seed of the synthetic frames')).value
        rate = self.declare_parameter(
            'rate_hz', 10.0, ParameterDescriptor(description='frames per second')).value
        if not 0.0 < rate <= 1000.0:
            raise SystemExit(f'contract_demo_publisher: rate_hz must be in (0, 1000], got {rate}')
        self.index = 0
        self.pubs = {
            spec.name: self.create_publisher(RclpyBackend.message_class(spec.type), spec.name,
                                             qos_for(spec.name))
            for spec in topics.CONTRACT
        }
        self.timer = self.create_timer(1.0 / rate, self.publish_frame)

    def publish_frame(self) -> None:
        for topic, msg in encode_frame(demo_frame(self.seed, self.index)).items():
            self.pubs[topic].publish(msg)
        self.index += 1


class ContractChecker(Node):
    """Counts valid messages on each contract topic; ends the run when all are satisfied."""

    def __init__(self, count: int, timeout: float, expect_seed: int | None,
                 topic_names: list[str]) -> None:
        super().__init__('contract_check')
        self.count, self.expect_seed = count, expect_seed
        self.deadline = time.monotonic() + timeout
        self.valid = dict.fromkeys(topic_names, 0)
        self.errors: dict[str, str] = {}
        self.exit_code = 1
        self.subs = [
            self.create_subscription(
                RclpyBackend.message_class(topics.BY_NAME[name].type), name,
                lambda msg, name=name: self.on_message(name, msg), qos_for(name))
            for name in topic_names
        ]
        self.timer = self.create_timer(0.05, self.check_done)

    def on_message(self, topic: str, msg: Any) -> None:
        try:
            stamp, value = decode(topic, msg)
            if self.expect_seed is not None:
                expected = expected_value(self.expect_seed, topic, stamp)
                if expected is not None and not np.array_equal(value, expected):
                    raise ValueError(f'value differs from the demo frame (stamp {stamp})')
        except ValueError as err:
            self.errors[topic] = str(err)
            return
        self.valid[topic] += 1

    def check_done(self) -> None:
        satisfied = all(c >= self.count for c in self.valid.values())
        if satisfied or self.errors or time.monotonic() > self.deadline:
            for topic, n in self.valid.items():
                state = 'ok' if n >= self.count else 'MISSING'
                if topic in self.errors:
                    state = f'INVALID: {self.errors[topic]}'
                self.get_logger().info(f'{topic:22s} {n:4d} valid  {state}')
            self.exit_code = 0 if satisfied and not self.errors else 1
            self.get_logger().info('contract check ' + ('passed' if self.exit_code == 0
                                                        else 'FAILED'))
            rclpy.try_shutdown(context=self.context)


def main_publisher(args: list[str] | None = None) -> None:
    """Entry point of ``contract_demo_publisher`` (parameters: seed, rate_hz)."""
    sys.exit(run_node(ContractDemoPublisher, args))


def main_check(args: list[str] | None = None) -> None:
    """Entry point of ``contract_check``."""
    argv = sys.argv[1:] if args is None else args
    ros_args = argv[argv.index('--ros-args'):] if '--ros-args' in argv else []
    own = argv[:len(argv) - len(ros_args)]
    parser = argparse.ArgumentParser(
        prog='contract_check', description=__doc__.split('\n\n')[1],
        epilog='ROS arguments (remaps) go after --ros-args.')
    parser.add_argument('--count', type=int, default=3,
                        help='valid messages needed on each topic (default 3)')
    parser.add_argument('--timeout', type=float, default=30.0, help='seconds (default 30)')
    parser.add_argument('--expect-demo', type=int, metavar='SEED', default=None,
                        help="compare values with contract_demo_publisher's frames of SEED")
    parser.add_argument('--topics', nargs='+', default=[t.name for t in topics.CONTRACT],
                        choices=[t.name for t in topics.CONTRACT], metavar='TOPIC',
                        help='contract topics to check (default: all)')
    opts = parser.parse_args(own)
    if opts.count < 1 or opts.timeout <= 0:
        parser.error('--count must be >= 1 and --timeout > 0')
    sys.exit(run_node(lambda: ContractChecker(opts.count, opts.timeout, opts.expect_demo,
                                              opts.topics), ['contract_check', *ros_args]))
