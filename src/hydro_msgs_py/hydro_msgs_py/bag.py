"""rosbag2 files (MCAP or sqlite3) through ``rosbags``: write raw CDR, read contract values.

Reading needs no rclpy: messages are deserialised with the ROS 2 Jazzy typestore, and
``hydro_msgs_py.convert`` decodes them like live rclpy messages.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

STORAGE_PLUGINS = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


class BagWriter:
    """A rosbag2 (version 9) writer that takes serialised messages topic by topic."""

    def __init__(self, path: Path | str, storage: str = 'mcap') -> None:
        if storage not in STORAGE_PLUGINS:
            raise ValueError(f'storage: {storage!r} is not one of {sorted(STORAGE_PLUGINS)}')
        self.path = Path(path)
        self._writer = Writer(self.path, version=9, storage_plugin=STORAGE_PLUGINS[storage])
        self._writer.open()
        self._connections: dict[str, Any] = {}
        self.counts: dict[str, int] = {}

    def add_topic(self, topic: str, msgtype: str) -> None:
        """Register ``topic`` of ``msgtype`` ('pkg/msg/Type', in the Jazzy typestore)."""
        if msgtype not in TYPESTORE.types:
            raise ValueError(f'{topic}: type {msgtype!r} is not a ROS 2 Jazzy message type')
        self._connections[topic] = self._writer.add_connection(topic, msgtype,
                                                               typestore=TYPESTORE)
        self.counts[topic] = 0

    def write(self, topic: str, stamp_ns: int, data: bytes | memoryview) -> None:
        """Append one CDR-serialised message of a registered topic."""
        self._writer.write(self._connections[topic], int(stamp_ns), data)
        self.counts[topic] += 1

    def write_message(self, topic: str, stamp_ns: int, msg: Any) -> None:
        """Serialise a rosbags message of a registered topic and append it."""
        msgtype = self._connections[topic].msgtype
        self.write(topic, stamp_ns, TYPESTORE.serialize_cdr(msg, msgtype))

    def close(self) -> None:
        """Finish the bag (writes metadata.yaml and the storage index); idempotent."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass(frozen=True)
class BagMessage:
    """One message of a bag: topic, type, log time and the deserialised rosbags message."""

    topic: str
    msgtype: str
    log_time_ns: int
    msg: Any


@dataclass(frozen=True)
class RawMessage:
    """One serialised message of a bag: topic, type, log time and its CDR bytes."""

    topic: str
    msgtype: str
    log_time_ns: int
    data: bytes


def read_raw(path: Path | str, topics: Iterable[str] | None = None) -> Iterator[RawMessage]:
    """Serialised messages of a rosbag2 folder in log-time order, optionally only ``topics``."""
    path = Path(path)
    if not (path / 'metadata.yaml').is_file():
        raise ValueError(f'{path}: not a rosbag2 folder (no metadata.yaml)')
    wanted = None if topics is None else set(topics)
    with Reader(path) as reader:
        conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
        if not conns:  # rosbags reads every connection when given none
            return
        for conn, log_time, raw in reader.messages(connections=conns):
            yield RawMessage(conn.topic, conn.msgtype, log_time, bytes(raw))


def read_bag(path: Path | str, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
    """Deserialised messages of a rosbag2 folder in log-time order, optionally only ``topics``."""
    for raw in read_raw(path, topics):
        yield BagMessage(raw.topic, raw.msgtype, raw.log_time_ns,
                         TYPESTORE.deserialize_cdr(raw.data, raw.msgtype))


def bag_topics(path: Path | str) -> dict[str, tuple[str, int]]:
    """topic -> (type, message count) of a bag."""
    with Reader(Path(path)) as reader:
        return {c.topic: (c.msgtype, c.msgcount) for c in reader.connections}
