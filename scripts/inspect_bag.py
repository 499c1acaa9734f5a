#!/usr/bin/env python3
"""Summarise a rosbag2 bag without rclpy: topics, types, counts, rates, and contract validity.

Every message of a contract topic is decoded with hydro_msgs_py.convert (the same code the
nodes use); the exit code is 1 if any fails to decode, naming the topic and the reason.
A bag without metadata.yaml or MCAP footer (a killed recorder) is read from its complete
chunks, and one line says how much was lost; a file with nothing to read gets one line, exit 1.
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path

from hydro_msgs_py.bag import bag_topics, check_bag, read_bag
from hydro_msgs_py.contract_demo import decode
from hydro_msgs_py.topics import BY_NAME


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('bag', type=Path, help='rosbag2 folder (MCAP or sqlite3)')
    args = parser.parse_args()
    try:
        recovery = check_bag(args.bag)
        types = bag_topics(args.bag)
        times: dict[str, list[int]] = defaultdict(list)
        errors: dict[str, str] = {}
        for m in read_bag(args.bag):
            times[m.topic].append(m.log_time_ns)
            if m.topic in BY_NAME and m.topic not in errors:
                try:
                    decode(m.topic, m.msg)
                except ValueError as err:
                    errors[m.topic] = str(err)
    except ValueError as err:
        print(f'inspect_bag: {err}', file=sys.stderr)
        return 1
    if recovery is not None:
        print(f'recovered: {recovery.line()}')
    print(f'{args.bag}: {len(types)} topics')
    print(f'{"topic":22s} {"type":38s} {"count":>6s} {"rate Hz":>8s}  contract')
    for topic, (msgtype, count) in types.items():
        stamps = times[topic]
        span = (stamps[-1] - stamps[0]) / 1e9 if len(stamps) > 1 else 0.0
        rate = f'{(len(stamps) - 1) / span:8.1f}' if span > 0 else '       -'
        state = ('INVALID: ' + errors[topic]) if topic in errors else (
            'ok' if topic in BY_NAME else 'not a contract topic')
        print(f'{topic:22s} {msgtype:38s} {count:6d} {rate}  {state}')
    return 1 if errors else 0


if __name__ == '__main__':
    sys.exit(main())
