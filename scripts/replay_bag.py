#!/usr/bin/env python3
"""Republish a recorded bag's topics (by default a policy's inputs) with their timing.

For running the policy node open-loop on recorded data: the bag's sensor, odometry, goal and
clock topics go out as recorded (raw bytes, contract QoS), after every topic has a matched
subscriber. Run inside the workspace environment; ROS arguments go after --ros-args.
"""

from __future__ import annotations

import argparse
import sys

from rclpy.parameter import Parameter

from hydro_msgs_py.replayer import POLICY_INPUTS, BagReplayer
from hydro_msgs_py.runtime import run_node


def main() -> int:
    argv = sys.argv[1:]
    ros_args = argv[argv.index('--ros-args'):] if '--ros-args' in argv else []
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('bag', help='rosbag2 folder')
    parser.add_argument('--topics', nargs='+', default=list(POLICY_INPUTS),
                        help='topics to replay (default: the policy inputs)')
    parser.add_argument('--rate', type=float, default=1.0, help='speed factor (default 1)')
    parser.add_argument('--wait-subscribers', type=int, default=1,
                        help='matched subscribers every topic needs before the start')
    parser.add_argument('--delay', type=float, default=0.0,
                        help='seconds to wait after the subscribers matched (their own side of '
                             'discovery: best-effort subscribers drop messages until then)')
    parser.add_argument('--ack-timeout', type=float, default=5.0,
                        help='seconds to wait at the end for reliable topics to be '
                             'acknowledged (default 5)')
    opts = parser.parse_args(argv[:len(argv) - len(ros_args)])
    overrides = [Parameter('bag', value=opts.bag), Parameter('topics', value=opts.topics),
                 Parameter('rate', value=float(opts.rate)),
                 Parameter('wait_subscribers', value=opts.wait_subscribers),
                 Parameter('delay', value=float(opts.delay)),
                 Parameter('ack_timeout', value=float(opts.ack_timeout))]
    return run_node(lambda: BagReplayer(parameter_overrides=overrides),
                    ['replay_bag', *ros_args])


if __name__ == '__main__':
    sys.exit(main())
