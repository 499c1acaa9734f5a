"""The bag replayer node: republishes a bag's messages with their recorded timing.

Messages go out as the serialised bytes they were recorded as (no decoding), on each topic's
contract QoS, spaced by their log times divided by ``rate``. It waits until every replayed
topic has at least ``wait_subscribers`` matched subscribers, then ``delay`` seconds more
(``ros2 bag play --delay``): a publisher sees its match before the subscriber's side has
matched it, and a best-effort subscriber drops what comes from a writer it has not matched
yet. After the last message it waits up to ``ack_timeout`` s until every reliable topic's
messages are acknowledged (``ros2 bag play --wait-for-all-acked``), then ends the run.
"""

from __future__ import annotations

import sys
import time

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import QoSProfile

from hydro_msgs_py.backend import RclpyBackend
from hydro_msgs_py.bag import bag_topics, read_raw
from hydro_msgs_py.qos import qos_for
from hydro_msgs_py.runtime import run_node
from hydro_msgs_py.topics import BY_NAME

#: what a policy node consumes: the default topics to replay for open-loop runs
POLICY_INPUTS = ('/crowd/pedestrians', '/crowd/boxes', '/camera/semantic', '/bev/semantic',
                 '/odom', '/goal_pose', '/clock')


class BagReplayer(Node):
    """Replays a bag; parameters: bag, topics, rate, wait_subscribers, delay, ack_timeout."""

    def __init__(self, **node_kwargs: object) -> None:
        super().__init__('bag_replayer', **node_kwargs)
        path = self.declare_parameter(
            'bag', '', ParameterDescriptor(description='rosbag2 folder to replay')).value
        wanted = self.declare_parameter(
            'topics', list(POLICY_INPUTS),
            ParameterDescriptor(description='topics to replay (those in the bag)')).value
        self.rate = self.declare_parameter(
            'rate', 1.0, ParameterDescriptor(description='speed factor, > 0')).value
        self.wait_subscribers = self.declare_parameter(
            'wait_subscribers', 1,
            ParameterDescriptor(description='matched subscribers each topic needs before start')
        ).value
        self.delay = self.declare_parameter(
            'delay', 0.0,
            ParameterDescriptor(description='seconds to wait after the subscribers matched, '
                                            'in [0, 60]')).value
        self.ack_timeout = self.declare_parameter(
            'ack_timeout', 5.0,
            ParameterDescriptor(description='seconds to wait at the end for reliable topics '
                                            'to be acknowledged, in [0, 60]')).value
        if not path:
            raise SystemExit('bag_replayer: parameter bag is required')
        if not 0.0 < self.rate <= 1000.0:
            raise SystemExit(f'bag_replayer: rate must be in (0, 1000], got {self.rate}')
        for name in ('delay', 'ack_timeout'):
            if not 0.0 <= getattr(self, name) <= 60.0:
                raise SystemExit(f'bag_replayer: {name} must be in [0, 60] s, '
                                 f'got {getattr(self, name)}')
        try:
            available = bag_topics(path)
        except (ValueError, OSError) as err:
            raise SystemExit(f'bag_replayer: {err}') from None
        topics = [t for t in wanted if t in available]
        if not topics:
            raise SystemExit(f'bag_replayer: none of {wanted} is in {path} '
                             f'(it has {sorted(available)})')
        self.pubs = {
            t: self.create_publisher(RclpyBackend.message_class(available[t][0]), t,
                                     qos_for(t) if t in BY_NAME else QoSProfile(depth=100))
            for t in topics
        }
        self.messages = read_raw(path, topics)
        self.pending = next(self.messages, None)
        self.matched_at: float | None = None
        self.t0_bag: int | None = None
        self.t0_wall = 0.0
        self.sent = 0
        self.get_logger().info(f'replaying {len(topics)} topics of {path} at rate {self.rate:g}')
        self.timer = self.create_timer(0.001, self.tick)

    def tick(self) -> None:
        if self.t0_bag is None:
            if self.matched_at is None:
                if any(p.get_subscription_count() < self.wait_subscribers
                       for p in self.pubs.values()):
                    return
                self.matched_at = time.monotonic()
            if time.monotonic() < self.matched_at + self.delay:
                return
            self.t0_bag, self.t0_wall = self.pending.log_time_ns, time.monotonic()
        now_bag = self.t0_bag + (time.monotonic() - self.t0_wall) * self.rate * 1e9
        while self.pending is not None and self.pending.log_time_ns <= now_bag:
            self.pubs[self.pending.topic].publish(self.pending.data)
            self.sent += 1
            self.pending = next(self.messages, None)
        if self.pending is None:
            unacked = [t for t, p in self.pubs.items()
                       if not p.wait_for_all_acked(Duration(seconds=self.ack_timeout))]
            self.get_logger().info(f'replay finished: {self.sent} messages'
                                   + (f' ({unacked} not acknowledged)' if unacked else ''))
            raise SystemExit(0)


def main(args: list[str] | None = None) -> None:
    """Entry point of the ``bag_replayer`` node."""
    sys.exit(run_node(BagReplayer, args))
