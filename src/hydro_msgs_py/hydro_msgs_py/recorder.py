"""The bag recorder node: raw subscriptions (no deserialisation) into a rosbag2 file.

Subscribes with each contract topic's reliability and durability and a deep queue, so a
best-effort sensor stream is not thinned by the recorder; the bag is closed (readable) on
SIGINT, SIGTERM or the end of ``duration``. MCAP chunks reach the file as they fill and every
``flush_period`` s, so a recorder killed with SIGKILL loses at most the last ``flush_period`` s
or ``hydro_msgs_py.bag.CHUNK_BYTES`` (``hydro_msgs_py.bag.check_bag`` reads the rest).
"""

from __future__ import annotations

import sys

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile

from hydro_msgs_py.backend import RclpyBackend
from hydro_msgs_py.bag import STORAGE_PLUGINS, BagWriter
from hydro_msgs_py.qos import qos_for
from hydro_msgs_py.runtime import run_node
from hydro_msgs_py.topics import BY_NAME, CONTRACT

RECORD_DEPTH = 1000


def recording_qos(topic: str) -> QoSProfile:
    """The contract's QoS for ``topic`` with a keep-last queue of RECORD_DEPTH."""
    base = qos_for(topic)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=max(base.depth, RECORD_DEPTH),
                      reliability=base.reliability, durability=base.durability)


def parse_topic(entry: str) -> tuple[str, str]:
    """'name' (a contract topic) or 'name:pkg/msg/Type' -> (name, type)."""
    name, _, msgtype = entry.partition(':')
    if not msgtype:
        if name not in BY_NAME:
            raise ValueError(
                f'topic {name!r} is not a contract topic: give it as NAME:pkg/msg/Type')
        msgtype = BY_NAME[name].type
    return name, msgtype


class BagRecorder(Node):
    """Records topics to a bag; parameters: output, storage, topics, duration, max_messages,
    flush_period."""

    def __init__(self, **node_kwargs: object) -> None:
        super().__init__('bag_recorder', **node_kwargs)
        output = self.declare_parameter(
            'output', '', ParameterDescriptor(description='bag folder to create (must not exist)')
        ).value
        storage = self.declare_parameter(
            'storage', 'mcap', ParameterDescriptor(description='mcap or sqlite3')).value
        entries = self.declare_parameter(
            'topics', [t.name for t in CONTRACT],
            ParameterDescriptor(description='topics to record: NAME or NAME:pkg/msg/Type')).value
        duration = self.declare_parameter(
            'duration', 0.0, ParameterDescriptor(description='seconds to record, 0 = until stopped')
        ).value
        self.max_messages = self.declare_parameter(
            'max_messages', 0,
            ParameterDescriptor(description='stop after this many messages, 0 = no limit')).value
        flush_period = self.declare_parameter(
            'flush_period', 1.0,
            ParameterDescriptor(description='MCAP: seconds between chunk flushes (the most a '
                                            'killed recorder loses)')).value
        if not output:
            raise SystemExit('bag_recorder: parameter output (bag folder) is required')
        if storage not in STORAGE_PLUGINS:
            raise SystemExit(f'bag_recorder: storage must be one of {sorted(STORAGE_PLUGINS)}')
        if not 0.0 < flush_period <= 3600.0:
            raise SystemExit(f'bag_recorder: flush_period must be in (0, 3600] s, '
                             f'got {flush_period}')
        try:
            topics = [parse_topic(e) for e in entries]
        except ValueError as err:
            raise SystemExit(f'bag_recorder: {err}') from None
        self.writer = BagWriter(output, storage)
        self.subs = []
        for name, msgtype in topics:
            self.writer.add_topic(name, msgtype)
            qos = recording_qos(name) if name in BY_NAME else QoSProfile(depth=RECORD_DEPTH)
            self.subs.append(self.create_subscription(
                RclpyBackend.message_class(msgtype), name,
                lambda data, name=name: self.record(name, data), qos, raw=True))
        self.get_logger().info(f'recording {len(topics)} topics to {output} ({storage})')
        if duration > 0.0:
            self.create_timer(duration, self.stop)
        if storage == 'mcap':
            self.create_timer(flush_period, self.writer.flush)

    def record(self, topic: str, data: bytes) -> None:
        """Write one serialised message, stamped with the node clock (sim time if used)."""
        self.writer.write(topic, self.get_clock().now().nanoseconds, data)
        if self.max_messages and sum(self.writer.counts.values()) >= self.max_messages:
            self.stop()

    def stop(self) -> None:
        """End the recording (the bag is closed in destroy_node)."""
        raise SystemExit(0)

    def destroy_node(self) -> None:
        self.writer.close()
        counts = ', '.join(f'{t} {n}' for t, n in self.writer.counts.items())
        # printed, not logged: after a signal the context (and so /rosout) is already down
        print(f'bag closed: {self.writer.path} ({counts})', flush=True)
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    """Entry point of the ``bag_recorder`` node (parameters: output, storage, topics, duration)."""
    sys.exit(run_node(BagRecorder, args))
