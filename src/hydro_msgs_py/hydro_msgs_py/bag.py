"""rosbag2 files (MCAP or sqlite3) through ``rosbags``: write raw CDR, read contract values.

Reading needs no rclpy: messages are deserialised with the ROS 2 Jazzy typestore, and
``hydro_msgs_py.convert`` decodes them like live rclpy messages.

MCAP is written in chunks of ``CHUNK_BYTES`` (and on ``BagWriter.flush``), each handed to the
OS as it closes, so a writer killed with SIGKILL loses only the chunk it was filling. A bag
without ``metadata.yaml`` or without the MCAP footer (a killed recorder, a cut copy) is read
from its complete chunks with the ``mcap`` stream reader; ``check_bag`` says what was lost.
"""

from __future__ import annotations

import contextlib
import struct
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import yaml
from mcap.exceptions import InvalidMagic, McapError
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.rosbag2.errors import ReaderError
from rosbags.rosbag2.storage_mcap import McapWriter
from rosbags.typesys import Stores, get_typestore

STORAGE_PLUGINS = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
CHUNK_BYTES = 256 * 1024  # an MCAP chunk closes past this size (rosbags alone: 1 MiB)


class BagError(ValueError):
    """A bag that cannot be read, in one line naming the file and why."""


class _ChunkedMcapWriter(McapWriter):
    """rosbags' MCAP storage with CHUNK_BYTES chunks, each flushed to the OS as it closes."""

    def __init__(self, path: Path, compression: Any) -> None:
        super().__init__(path, compression)
        self.bio.flush()  # the header: a bag killed before its first chunk is still an MCAP

    def write(self, connection: Any, timestamp: int, data: bytes | memoryview) -> None:
        super().write(connection, timestamp, data)
        if self.chunk.bio.tell() > CHUNK_BYTES:
            self.close_chunk()

    def close_chunk(self) -> None:
        super().close_chunk()
        self.bio.flush()

    def flush(self) -> None:
        """Close the chunk being filled, if it holds a message."""
        if self.chunk.msgs:
            self.close_chunk()


class _Writer(Writer):
    """rosbags' rosbag2 writer with the chunked MCAP storage."""

    STORAGE_PLUGINS: ClassVar[Mapping[StoragePlugin, Any]] = {
        **Writer.STORAGE_PLUGINS, StoragePlugin.MCAP: _ChunkedMcapWriter}


class BagWriter:
    """A rosbag2 (version 9) writer that takes serialised messages topic by topic."""

    def __init__(self, path: Path | str, storage: str = 'mcap') -> None:
        if storage not in STORAGE_PLUGINS:
            raise ValueError(f'storage: {storage!r} is not one of {sorted(STORAGE_PLUGINS)}')
        self.path = Path(path)
        self.storage = storage
        self._writer = _Writer(self.path, version=9, storage_plugin=STORAGE_PLUGINS[storage])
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

    def flush(self) -> None:
        """MCAP: close the chunk being filled and hand it to the OS, so a crash keeps it
        (sqlite3 bags commit only at close)."""
        if self.storage == 'mcap':
            self._writer.storage.flush()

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


@dataclass
class Recovery:
    """What a bag without ``metadata.yaml`` or MCAP footer still holds (``check_bag``)."""

    path: Path
    problem: str
    topics: dict[str, tuple[str, int]] = field(default_factory=dict)
    messages: int = 0
    first_ns: int | None = None
    last_ns: int = 0
    lost_bytes: int = 0
    orphans: int = 0
    unfinished: bool = False  # an MCAP file ends without its footer
    recorded: int | None = None  # the message count metadata.yaml gives, where it exists

    def line(self) -> str:
        """One line: why the bag is damaged, what was read, how much was lost."""
        span = (self.last_ns - self.first_ns) / 1e9 if self.first_ns is not None else 0.0
        lost = [f'{self.lost_bytes} trailing bytes (an unfinished chunk)' if self.lost_bytes
                else 'no trailing bytes']
        if self.recorded is not None:
            lost.append(f'{self.recorded - self.messages} of the {self.recorded} messages '
                        'metadata.yaml counts')
        else:
            lost.append('any message the writer still held (at most one chunk)')
        if self.orphans:
            lost.append(f'{self.orphans} messages of channels declared in a lost chunk')
        problem = self.problem + ('; the MCAP has no footer (its writer did not finish)'
                                  if self.unfinished else '')
        return (f'{self.path}: {problem}; recovered {self.messages} messages '
                f'({span:.1f} s) from its complete chunks; lost: {", ".join(lost)}')


def _intact(path: Path) -> str | None:
    """None if rosbags reads the bag folder at ``path``, else why not."""
    if not path.is_dir():
        raise BagError(f'{path}: not a rosbag2 folder')
    if not (path / 'metadata.yaml').is_file():
        return 'no metadata.yaml'
    try:
        with Reader(path):
            return None
    except (ReaderError, OSError, ValueError, KeyError) as err:
        return f'rosbags cannot open it ({str(err).rstrip(".")})'


def _mcap_files(path: Path, problem: str) -> list[Path]:
    files = sorted(path.glob('*.mcap'))
    if not files:
        raise BagError(f'{path}: not a rosbag2 folder to read or recover ({problem}, and no'
                       ' .mcap file; a sqlite3 bag is read only with its metadata.yaml)')
    return files


def _scan(file: Path, wanted: set[str] | None, tally: Recovery) -> Iterator[RawMessage]:
    """The messages of the complete records of one MCAP file, in file order; counts in tally."""
    size = file.stat().st_size
    if size == 0:
        raise BagError(f'{file}: empty file (0 bytes), nothing to recover')
    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, str]] = {}
    kept = 0
    with file.open('rb') as stream:
        try:
            for record in StreamReader(stream, record_size_limit=size).records:
                kept = stream.tell()
                if isinstance(record, Schema):
                    schemas[record.id] = record.name
                elif isinstance(record, Channel):
                    channels[record.id] = (record.topic, schemas.get(record.schema_id, ''))
                    tally.topics.setdefault(record.topic, (channels[record.id][1], 0))
                elif isinstance(record, Message):
                    if record.channel_id not in channels:
                        tally.orphans += 1
                        continue
                    topic, msgtype = channels[record.channel_id]
                    tally.messages += 1
                    tally.topics[topic] = (msgtype, tally.topics[topic][1] + 1)
                    if tally.first_ns is None:
                        tally.first_ns = record.log_time
                    tally.last_ns = max(tally.last_ns, record.log_time)
                    if wanted is None or topic in wanted:
                        yield RawMessage(topic, msgtype, record.log_time, record.data)
            kept = size
        except InvalidMagic:
            if kept == 0:
                raise BagError(f'{file}: not an MCAP file (no MCAP magic at its start)'
                               ) from None
            tally.unfinished = True
        except (McapError, struct.error, ValueError):
            tally.unfinished = True  # a record cut short: what came before it is kept
    tally.lost_bytes += size - kept
    if not tally.messages:
        raise BagError(f'{file}: {tally.problem}, and no complete chunk in its {size} bytes:'
                       ' no message to recover')


def check_bag(path: Path | str) -> Recovery | None:
    """None for an intact bag; for one without metadata.yaml or MCAP footer, what its complete
    chunks hold and how much was lost; ``BagError`` (one line) when nothing can be read."""
    path = Path(path)
    problem = _intact(path)
    if problem is None:
        return None
    tally = Recovery(path, problem)
    if (path / 'metadata.yaml').is_file():
        # a metadata.yaml without a readable count: the loss is given in bytes only
        with contextlib.suppress(yaml.YAMLError, OSError, ValueError, KeyError, TypeError):
            info = yaml.safe_load((path / 'metadata.yaml').read_text())
            tally.recorded = int(info['rosbag2_bagfile_information']['message_count'])
    for file in _mcap_files(path, problem):
        for _ in _scan(file, set(), tally):
            pass
    return tally


def read_raw(path: Path | str, topics: Iterable[str] | None = None) -> Iterator[RawMessage]:
    """Serialised messages of a rosbag2 folder in log-time order, optionally only ``topics``;
    a bag without metadata.yaml or MCAP footer: its complete chunks' messages in file order."""
    path = Path(path)
    wanted = None if topics is None else set(topics)
    problem = _intact(path)
    if problem is not None:
        tally = Recovery(path, problem)
        for file in _mcap_files(path, problem):
            yield from _scan(file, wanted, tally)
        return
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
    """topic -> (type, message count) of a bag (of its complete chunks, if damaged)."""
    recovery = check_bag(path)
    if recovery is not None:
        return recovery.topics
    with Reader(Path(path)) as reader:
        return {c.topic: (c.msgtype, c.msgcount) for c in reader.connections}
