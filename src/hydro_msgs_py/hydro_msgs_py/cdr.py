"""The CDR wire form (XCDR1, little endian, as ROS 2 serialises) of the pedestrian messages.

``/crowd/pedestrians`` (PoseArray) and ``/crowd/boxes`` (MarkerArray) hold one message object
a pedestrian; building and parsing hundreds of them in Python is what made a large crowd slow.
rclpy publishes ``bytes`` as an already serialised message and a ``raw=True`` subscription
hands the bytes over unparsed, so this module writes and reads them with numpy: templates
written once a message by a small schema-driven writer, then every pedestrian's numbers filled
in (or gathered) with fancy indexing, no per-pedestrian Python code. The bytes are rclpy's
message: as long as its serialiser's, and they deserialise to the same message (the unit
tests check both; only alignment padding, which rclpy leaves unset, differs). A MarkerArray
from anyone else decodes too: markers that do not share one layout are walked one by one.

Offsets are relative to the body (after the 4-byte encapsulation header), where CDR aligns
each primitive to its size. A string is a uint32 length (NUL included) and the bytes; a
sequence a uint32 count and the elements.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

ENCAPSULATION = b'\x00\x01\x00\x00'  # CDR_LE
HEAD = len(ENCAPSULATION)


@dataclass(frozen=True)
class Seq:
    """An unbounded sequence of ``element`` (a primitive name or a struct schema)."""

    element: object


TIME = (('sec', 'int32'), ('nanosec', 'uint32'))
HEADER = (('stamp', TIME), ('frame_id', 'string'))
POINT = (('x', 'float64'), ('y', 'float64'), ('z', 'float64'))
QUATERNION = (*POINT, ('w', 'float64'))
POSE = (('position', POINT), ('orientation', QUATERNION))
COLOR = tuple((c, 'float32') for c in 'rgba')
MARKER = (  # visualization_msgs/msg/Marker (ROS 2 Jazzy)
    ('header', HEADER), ('ns', 'string'), ('id', 'int32'), ('type', 'int32'),
    ('action', 'int32'), ('pose', POSE), ('scale', POINT), ('color', COLOR),
    ('lifetime', TIME), ('frame_locked', 'bool'), ('points', Seq(POINT)),
    ('colors', Seq(COLOR)), ('texture_resource', 'string'),
    ('texture', (('header', HEADER), ('format', 'string'), ('data', Seq('uint8')))),
    ('uv_coordinates', Seq((('u', 'float32'), ('v', 'float32')))), ('text', 'string'),
    ('mesh_resource', 'string'), ('mesh_file', (('filename', 'string'), ('data', Seq('uint8')))),
    ('mesh_use_embedded_materials', 'bool'),
)
#: fields whose default is not zero (rclpy's): a unit quaternion
DEFAULTS = {'pose.orientation.w': 1.0}
FORMATS = {'bool': '<?', 'uint8': '<B', 'int32': '<i', 'uint32': '<I', 'float32': '<f',
           'float64': '<d'}
POSE_FIELDS = 7  # position x, y, z, orientation x, y, z, w (float64, contiguous)
#: fields whose values decide a marker's layout (string lengths, sequence counts)
_LENGTHS = ('header.frame_id', 'ns', 'points', 'colors', 'texture_resource',
            'texture.header.frame_id', 'texture.format', 'texture.data', 'uv_coordinates',
            'text', 'mesh_resource', 'mesh_file.filename', 'mesh_file.data')


def _align(pos: int, size: int) -> int:
    return pos + (-pos % size)


class Writer:
    """Appends CDR fields to a body; records where each primitive, string and sequence
    count went (``offsets``, by dotted path)."""

    def __init__(self, start: int = 0) -> None:
        self.pos = start
        self.out = bytearray()
        self.offsets: dict[str, int] = {}

    def put(self, fmt: str, value: object, path: str) -> None:
        """Append a primitive (``struct`` format ``fmt``), aligned to its size."""
        size = struct.calcsize(fmt)
        pad = -self.pos % size
        self.out += bytes(pad)
        self.pos += pad
        self.offsets[path] = self.pos
        self.out += struct.pack(fmt, value)
        self.pos += size

    def string(self, value: str, path: str) -> None:
        """Append a string: its length (NUL included), the bytes, the NUL."""
        data = value.encode() + b'\0'
        self.put('<I', len(data), path)
        self.out += data
        self.pos += len(data)

    def struct(self, schema: tuple, values: dict[str, object], prefix: str = '') -> None:
        """Write ``schema``; fields not in ``values`` (dotted paths) are zero / empty."""
        for name, kind in schema:
            path = prefix + name
            if isinstance(kind, tuple):
                self.struct(kind, values, path + '.')
            elif isinstance(kind, Seq):
                if path in values:
                    raise ValueError(f'{path}: writing sequence elements is not supported')
                self.put('<I', 0, path)
            elif kind == 'string':
                self.string(str(values.get(path, '')), path)
            else:
                self.put(FORMATS[kind], values.get(path, DEFAULTS.get(path, 0)), path)


def _u32(body: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """uint32 at each of ``offsets`` (little endian)."""
    return _gather(body, offsets, '<u4', 1)[:, 0]


def _gather(body: np.ndarray, offsets: np.ndarray, dtype: str, count: int) -> np.ndarray:
    """(N, count) values of ``dtype`` starting at each of ``offsets``."""
    dt = np.dtype(dtype)
    width = dt.itemsize * count
    index = np.asarray(offsets, dtype=np.int64)[:, None] + np.arange(width)
    if index.size and index.max() >= body.size:
        raise ValueError(f'message truncated: {body.size} bytes, a field ends at {index.max()}')
    return np.ascontiguousarray(body[index]).view(dt).reshape(len(offsets), count)


def _scatter(body: np.ndarray, offsets: np.ndarray, values: np.ndarray, dtype: str) -> None:
    """Write the rows of ``values`` (N, k) as ``dtype`` at each of ``offsets``."""
    raw = np.ascontiguousarray(values, dtype=dtype).view(np.uint8).reshape(len(offsets), -1)
    body[np.asarray(offsets, dtype=np.int64)[:, None] + np.arange(raw.shape[1])] = raw


class Reader:
    """Walks a CDR body by schema, recording the offset of every field (by dotted path)."""

    def __init__(self, body: memoryview, what: str) -> None:
        self.body, self.what = body, what

    def _get(self, fmt: str, pos: int) -> tuple[object, int]:
        size = struct.calcsize(fmt)
        pos = _align(pos, size)
        if pos + size > len(self.body):
            raise ValueError(f'{self.what}: message truncated at byte {pos}')
        return struct.unpack_from(fmt, self.body, pos)[0], pos

    def struct(self, schema: tuple, pos: int, offsets: dict[str, int] | None,
               prefix: str = '') -> int:
        """Skip ``schema`` starting at ``pos``; the end position."""
        for name, kind in schema:
            path = prefix + name
            if isinstance(kind, tuple):
                pos = self.struct(kind, pos, offsets, path + '.')
                continue
            if isinstance(kind, Seq) or kind == 'string':
                count, pos = self._get('<I', pos)
            else:
                count, pos = None, _align(pos, struct.calcsize(FORMATS[kind]))
            if offsets is not None:
                offsets[path] = pos
            if count is None:
                pos += struct.calcsize(FORMATS[kind])
            elif isinstance(kind, Seq) and isinstance(kind.element, tuple):
                pos += 4
                if pos + count > len(self.body):  # every element takes a byte at least
                    raise ValueError(f'{self.what}: {count} elements at byte {pos} do not fit')
                for _ in range(count):
                    pos = self.struct(kind.element, pos, None)
            else:
                size = 1 if kind == 'string' else struct.calcsize(FORMATS[kind.element])
                pos = _align(pos + 4, size) + count * size
        if pos > len(self.body):
            raise ValueError(f'{self.what}: message truncated at byte {pos}')
        return pos


def _body(data: bytes, what: str) -> np.ndarray:
    """The bytes after the encapsulation header (which must say little-endian CDR)."""
    if len(data) < HEAD + 4 or bytes(data[:2]) != ENCAPSULATION[:2]:
        raise ValueError(f'{what}: not a little-endian CDR message (header {bytes(data[:4])!r})')
    return np.frombuffer(data, dtype=np.uint8, offset=HEAD)


def _string(body: np.ndarray, pos: int, what: str) -> tuple[str, int]:
    """(string at ``pos``, the position after it)."""
    n = int(_u32(body, np.array([pos]))[0])
    if n < 1 or pos + 4 + n > body.size:
        raise ValueError(f'{what}: bad string length {n} at byte {pos}')
    return bytes(body[pos + 4:pos + 3 + n]).decode(), pos + 4 + n


# --- geometry_msgs/PoseArray ------------------------------------------------------------

def pose_array(stamp: tuple[int, int], frame_id: str, poses: np.ndarray) -> bytes:
    """PoseArray of ``poses`` (N, 7): position x, y, z and quaternion x, y, z, w."""
    w = Writer()
    w.struct(HEADER, {'stamp.sec': stamp[0], 'stamp.nanosec': stamp[1], 'frame_id': frame_id})
    w.put('<I', len(poses), 'poses')
    pad = -w.pos % 8 if len(poses) else 0
    data = np.ascontiguousarray(poses, dtype='<f8').reshape(-1, POSE_FIELDS)
    return ENCAPSULATION + bytes(w.out) + bytes(pad) + data.tobytes()


def read_pose_array(data: bytes) -> tuple[int, str, np.ndarray]:
    """(stamp ns, frame_id, poses (N, 7)) of a serialised PoseArray."""
    what = '/crowd/pedestrians'
    body = _body(data, what)
    stamp_ns = header_stamp(data, 'PoseArray')
    frame_id, pos = _string(body, 8, what)
    pos = _align(pos, 4)
    n = int(_u32(body, np.array([pos]))[0])
    start = _align(pos + 4, 8)
    if n and start + n * POSE_FIELDS * 8 > body.size:
        raise ValueError(f'{what}: {body.size} bytes cannot hold {n} poses')
    poses = np.frombuffer(body, dtype='<f8', count=n * POSE_FIELDS,
                          offset=start if n else 0).reshape(n, POSE_FIELDS)
    return stamp_ns, frame_id, poses.astype(np.float64)


# --- visualization_msgs/MarkerArray -----------------------------------------------------

@dataclass(frozen=True)
class MarkerFields:
    """What the pedestrian decoder needs of each marker of a MarkerArray, as arrays."""

    id: np.ndarray  # (N,) int64 (int32 on the wire)
    type: np.ndarray  # (N,) int64
    action: np.ndarray  # (N,) int64
    stamp_ns: np.ndarray  # (N,) int64
    frame_code: np.ndarray  # (N,) index into frame_ids
    frame_ids: list[str]  # the distinct header frame ids
    pose: np.ndarray  # (N, 7)
    scale: np.ndarray  # (N, 3)


def _phases(first: int, sizes: dict[int, int], n: int) -> np.ndarray:
    """Start phase (offset mod 8: 0 or 4) of ``n`` consecutive markers of the sizes
    ``sizes[phase]``: marker k + 1 starts where marker k ends (all start 4-aligned)."""
    second = (first + sizes[first]) % 8
    third = (second + sizes[second]) % 8
    return np.concatenate([[first], np.resize([second, third], max(n - 1, 0))])[:n]


def _template(phase: int, values: dict[str, object]) -> tuple[np.ndarray, dict[str, int], int]:
    """(bytes padded to a 4-byte end, field offsets from its start, unpadded size) of a
    marker starting at ``phase`` (mod 8)."""
    w = Writer(phase)
    w.struct(MARKER, values)
    size = len(w.out)
    padded = np.zeros(_align(w.pos, 4) - phase, dtype=np.uint8)
    padded[:size] = np.frombuffer(bytes(w.out), dtype=np.uint8)
    return padded, {f: o - phase for f, o in w.offsets.items()}, size


def marker_array(stamp: tuple[int, int], frame_id: str, first: dict[str, object],
                 common: dict[str, object], ids: np.ndarray, poses: np.ndarray,
                 scales: np.ndarray) -> bytes:
    """MarkerArray: the marker ``first`` (dotted path -> value), then one marker a row of
    ``ids`` / ``poses`` (N, 7) / ``scales`` (N, 3), all with ``common`` fields; every marker
    carries header ``stamp`` (sec, nanosec) and ``frame_id``."""
    header = {'header.stamp.sec': stamp[0], 'header.stamp.nanosec': stamp[1],
              'header.frame_id': frame_id}
    head = Writer(4)  # after the marker count
    head.struct(MARKER, {**header, **first})
    n = len(ids)
    if not n:
        return ENCAPSULATION + struct.pack('<I', 1) + bytes(head.out)
    templates = {phase: _template(phase, {**header, **common}) for phase in (0, 4)}
    begin = _align(head.pos, 4)
    phases = _phases(begin % 8, {p: t[0].size for p, t in templates.items()}, n)
    strides = np.where(phases == 0, templates[0][0].size, templates[4][0].size)
    starts = begin + np.concatenate([[0], np.cumsum(strides[:-1])]).astype(np.int64)
    body = np.zeros(int(starts[-1]) + templates[int(phases[-1])][2], dtype=np.uint8)
    body[:4] = np.frombuffer(struct.pack('<I', n + 1), dtype=np.uint8)
    body[4:head.pos] = np.frombuffer(bytes(head.out), dtype=np.uint8)
    for phase, (template, offsets, size) in templates.items():
        rows = np.flatnonzero(phases == phase)
        if rows.size:
            at = starts[rows]
            body[at[:, None] + np.arange(size)] = template[:size]
            _scatter(body, at + offsets['id'], ids[rows, None], '<i4')
            _scatter(body, at + offsets['pose.position.x'], poses[rows], '<f8')
            _scatter(body, at + offsets['scale.x'], scales[rows], '<f8')
    return ENCAPSULATION + body.tobytes()


def _uniform_layout(body: np.ndarray, reader: Reader, n: int
                    ) -> tuple[np.ndarray, tuple[dict[str, int], dict[str, int]]] | None:
    """(start of each marker, the layouts (field offsets from a marker's start) of the even
    and of the odd markers) when every even marker is laid out as the first and every odd
    one as the second, else None. Proven, not guessed: a CDR layout
    follows from the start phase and the string lengths and sequence counts, and those are
    compared for every marker."""
    first: dict[str, int] = {}
    second: dict[str, int] = {}
    end0 = reader.struct(MARKER, 4, first)
    start1 = _align(end0, 4)
    end1 = reader.struct(MARKER, start1, second)
    s0, s1 = start1 - 4, _align(end1, 4) - start1
    if (s0 + s1) % 8:
        return None
    k = np.arange(n)
    starts = 4 + (k // 2) * (s0 + s1) + (k % 2) * s0
    if starts[-1] + (end0 - 4 if (n - 1) % 2 == 0 else end1 - start1) > body.size:
        return None
    layouts = ({f: o - 4 for f, o in first.items()}, {f: o - start1 for f, o in second.items()})
    for parity, layout in enumerate(layouts):
        rel = np.array([layout[f] for f in _LENGTHS])
        want = _u32(body, starts[parity] + rel)
        rows = starts[parity::2]
        if not (_u32(body, (rows[:, None] + rel).ravel()).reshape(len(rows), -1) == want).all():
            return None
    return starts, layouts


def read_marker_array(data: bytes) -> MarkerFields:
    """The fields of every marker of a serialised MarkerArray (any content: when the markers
    share a layout they are read at once, else walked one by one)."""
    what = '/crowd/boxes'
    body = _body(data, what)
    n = int(_u32(body, np.array([0]))[0])
    if 4 + 4 * n > body.size:  # a marker takes far more than 4 bytes
        raise ValueError(f'{what}: {body.size} bytes cannot hold {n} markers')
    if n == 0:
        empty = np.zeros(0, dtype=np.int64)
        return MarkerFields(empty, empty, empty, empty, empty, [], np.zeros((0, POSE_FIELDS)),
                            np.zeros((0, 3)))
    reader = Reader(memoryview(body), what)
    uniform = _uniform_layout(body, reader, n) if n >= 3 else None
    if uniform is not None:
        starts, layouts = uniform

        def at(field: str) -> np.ndarray:
            return starts + np.resize([layouts[0][field], layouts[1][field]], n)
    else:
        found: list[dict[str, int]] = []
        pos = 4
        for _ in range(n):
            found.append({})
            pos = reader.struct(MARKER, _align(pos, 4), found[-1])

        def at(field: str) -> np.ndarray:
            return np.array([f[field] for f in found], dtype=np.int64)
    stamps = _gather(body, at('header.stamp.sec'), '<i4', 2).astype(np.int64)
    stamps[:, 1] &= 0xFFFFFFFF  # nanosec is unsigned
    ints = _gather(body, at('id'), '<i4', 3)  # id, type, action: contiguous int32
    code, frame_ids = _strings(body, at('header.frame_id'))
    return MarkerFields(
        id=ints[:, 0].astype(np.int64), type=ints[:, 1].astype(np.int64),
        action=ints[:, 2].astype(np.int64), stamp_ns=stamps[:, 0] * 1_000_000_000 + stamps[:, 1],
        frame_code=code, frame_ids=frame_ids,
        pose=_gather(body, at('pose.position.x'), '<f8', POSE_FIELDS).astype(np.float64),
        scale=_gather(body, at('scale.x'), '<f8', 3).astype(np.float64))


def _strings(body: np.ndarray, offsets: np.ndarray) -> tuple[np.ndarray, list[str]]:
    """(code (N,), distinct strings) of the strings at ``offsets``: strings[code[i]] is the
    i-th; each distinct byte run is decoded once."""
    lengths = _u32(body, offsets)
    code = np.zeros(len(offsets), dtype=np.int64)
    texts: list[str] = []
    for length in np.unique(lengths).tolist():
        rows = np.flatnonzero(lengths == length)
        raw = _gather(body, offsets[rows] + 4, 'u1', length)
        if (raw == raw[0]).all():  # the usual case: one frame id
            uniq, inverse = raw[:1], np.zeros(len(rows), dtype=np.int64)
        else:
            uniq, inverse = np.unique(raw, axis=0, return_inverse=True)
        code[rows] = len(texts) + np.ravel(inverse)
        texts += [bytes(u[:-1]).decode() for u in uniq]
    return code, texts


def header_stamp(data: bytes, kind: str) -> int | None:
    """Header stamp (ns) of a serialised ``kind`` ('PoseArray' or 'MarkerArray': its first
    marker's; None when it has no marker)."""
    body = _body(data, kind)
    at = 0
    if kind == 'MarkerArray':
        if int(_u32(body, np.array([0]))[0]) == 0:
            return None
        at = 4
    sec, nanosec = _gather(body, np.array([at]), '<u4', 2)[0].tolist()
    return int(np.uint32(sec).astype(np.int32)) * 1_000_000_000 + nanosec
