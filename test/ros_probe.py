#!/usr/bin/env python3
"""A test probe run as its own process: listens to, publishes on or calls the stack.

- ``listen TOPIC --count N``: print one JSON line per decoded message (contract topics and
  TwistStamped ``/cmd_vel`` with ``--stamped``), exit 0 after N, 1 at ``--timeout``;
- ``command VX VY WZ --count N``: wait until ``/cmd_vel`` is matched, publish N Twist commands
  at 20 Hz (``nan``/``inf`` allowed), exit 0;
- ``subscribed TOPIC --count N``: wait until the graph shows N subscriptions on TOPIC (a
  node's subscriptions exist: the graph, not the words of its log), exit 0, 1 at ``--timeout``;
- ``reset``: call the simulator's ``/sim/reset`` Trigger service, print its answer;
- ``announce PATH [--sha256 HEX]``: publish PATH on ``/hydro/checkpoint`` (latched) until a
  subscriber acks: with its digest as the trainer does (``model_trust.Announcement``), else the
  plain path.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import rclpy
from rclpy.node import Node
from std_srvs.srv import Trigger

from hydro_msgs_py import convert, topics
from hydro_msgs_py.backend import RclpyBackend
from hydro_msgs_py.data import VelocityCommand
from hydro_msgs_py.qos import qos_for


def decode(topic: str, msg) -> dict:
    if topic == topics.SIM_STEP:
        s = convert.step_from_msg(msg)
        return {'episode': s.episode, 'step': s.step, 'stamp_ns': s.stamp_ns,
                'outcome': s.outcome.name}
    if topic == topics.ODOM:
        o = convert.odometry_from_msg(msg)
        return {'stamp_ns': o.stamp_ns, 'velocity': o.velocity.tolist()}
    if topic == topics.PLAN:
        p = convert.plan_from_msg(msg)
        return {'stamp_ns': p.stamp_ns, 'frame_id': p.frame_id, 'poses': p.poses.tolist()}
    if topic == topics.CMD_VEL:
        out = {'command': convert.command_from_msg(msg).as_array().tolist()}
        if hasattr(msg, 'header'):
            out['stamp_ns'] = convert.time_to_stamp(msg.header.stamp)
        return out
    return {}


def spin_until(node: Node, done, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while not done():
        if time.monotonic() > deadline:
            return False
        rclpy.spin_once(node, timeout_sec=0.05)
    return True


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    sub = parser.add_subparsers(dest='what', required=True)
    listen = sub.add_parser('listen')
    listen.add_argument('topic')
    listen.add_argument('--count', type=int, default=1)
    listen.add_argument('--stamped', action='store_true')
    command = sub.add_parser('command')
    for name in ('vx', 'vy', 'wz'):
        command.add_argument(name, type=float)
    command.add_argument('--count', type=int, default=10)
    subscribed = sub.add_parser('subscribed')
    subscribed.add_argument('topic')
    subscribed.add_argument('--count', type=int, default=1)
    sub.add_parser('reset')
    announce = sub.add_parser('announce')
    announce.add_argument('path')
    announce.add_argument('--sha256')
    parser.add_argument('--timeout', type=float, default=30.0)
    opts = parser.parse_args()
    rclpy.init()
    node = Node('probe')
    try:
        if opts.what == 'listen':
            type_name = ('geometry_msgs/msg/TwistStamped' if opts.stamped
                         else topics.BY_NAME[opts.topic].type)
            got = []

            def on_msg(msg):
                got.append(1)
                print(json.dumps(decode(opts.topic, msg)), flush=True)

            node.create_subscription(RclpyBackend.message_class(type_name), opts.topic, on_msg,
                                     qos_for(opts.topic))
            return 0 if spin_until(node, lambda: len(got) >= opts.count, opts.timeout) else 1
        if opts.what == 'subscribed':
            done = spin_until(node, lambda: node.count_subscribers(opts.topic) >= opts.count,
                              opts.timeout)
            return 0 if done else 1
        if opts.what == 'command':
            pub = node.create_publisher(RclpyBackend.message_class('geometry_msgs/msg/Twist'),
                                        topics.CMD_VEL, qos_for(topics.CMD_VEL))
            if not spin_until(node, lambda: pub.get_subscription_count() > 0, opts.timeout):
                return 1
            cmd = VelocityCommand.__new__(VelocityCommand)  # NaN on purpose: skip validation
            object.__setattr__(cmd, 'v_forward', opts.vx)
            object.__setattr__(cmd, 'v_lateral', opts.vy)
            object.__setattr__(cmd, 'yaw_rate', opts.wz)
            for _ in range(opts.count):
                pub.publish(convert.command_to_twist(cmd))
                time.sleep(0.05)
            pub.wait_for_all_acked()
            print('sent', flush=True)
            return 0
        if opts.what == 'announce':
            from hydro_nav_policy.model_trust import Announcement
            from hydro_nav_policy.policy_node import CHECKPOINT_QOS

            pub = node.create_publisher(RclpyBackend.message_class('std_msgs/msg/String'),
                                        '/hydro/checkpoint', CHECKPOINT_QOS)
            if not spin_until(node, lambda: pub.get_subscription_count() > 0, opts.timeout):
                return 1
            text = (Announcement(opts.path, opts.sha256).encode() if opts.sha256
                    else opts.path)
            pub.publish(RclpyBackend.message_class('std_msgs/msg/String')(data=text))
            pub.wait_for_all_acked()
            print('announced', flush=True)
            return 0
        client = node.create_client(Trigger, '/sim/reset')
        if not client.wait_for_service(timeout_sec=opts.timeout):
            return 1
        future = client.call_async(Trigger.Request())
        if not spin_until(node, future.done, opts.timeout):
            return 1
        print(json.dumps({'success': future.result().success,
                          'message': future.result().message}), flush=True)
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
