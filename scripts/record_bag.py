#!/usr/bin/env python3
"""Record ROS 2 topics to a rosbag2 bag (MCAP by default, sqlite3 as an option).

Raw subscriptions, no deserialisation; the bag is closed and readable after Ctrl-C, SIGTERM
or --duration, and an MCAP bag killed with SIGKILL keeps all but its last chunk
(--flush-period s or 256 KiB; scripts/inspect_bag.py says how much was lost).
Topics are contract topics by name, or any topic as NAME:pkg/msg/Type.
Run inside the workspace environment (scripts/env.sh); ROS arguments go after --ros-args.
"""

from __future__ import annotations

import argparse
import sys

from rclpy.parameter import Parameter

from hydro_msgs_py.recorder import BagRecorder
from hydro_msgs_py.runtime import run_node
from hydro_msgs_py.topics import CONTRACT


def main() -> int:
    argv = sys.argv[1:]
    ros_args = argv[argv.index('--ros-args'):] if '--ros-args' in argv else []
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('output', help='bag folder to create (must not exist)')
    parser.add_argument('--storage', choices=['mcap', 'sqlite3'], default='mcap')
    parser.add_argument('--topics', nargs='+', default=[t.name for t in CONTRACT],
                        help='topics to record (default: every contract topic)')
    parser.add_argument('--duration', type=float, default=0.0,
                        help='seconds to record; 0 = until Ctrl-C / SIGTERM (default)')
    parser.add_argument('--max-messages', type=int, default=0,
                        help='stop after this many messages in all (default 0: no limit)')
    parser.add_argument('--flush-period', type=float, default=1.0,
                        help='MCAP: seconds between chunk flushes, the most a killed recorder '
                             'loses (default 1.0)')
    opts = parser.parse_args(argv[:len(argv) - len(ros_args)])
    overrides = [Parameter('output', value=opts.output), Parameter('storage', value=opts.storage),
                 Parameter('topics', value=opts.topics),
                 Parameter('duration', value=float(opts.duration)),
                 Parameter('max_messages', value=opts.max_messages),
                 Parameter('flush_period', value=float(opts.flush_period))]
    return run_node(lambda: BagRecorder(parameter_overrides=overrides),
                    ['record_bag', *ros_args])


if __name__ == '__main__':
    sys.exit(main())
