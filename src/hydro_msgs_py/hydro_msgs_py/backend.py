"""Message factories: one conversion code path for rclpy messages and rosbags messages.

``convert`` builds messages as ``backend.make('geometry_msgs/msg/Pose', position=..., ...)``
and reads them by attribute, which both rclpy and rosbags message classes support. The two
backends differ only in how classes are found, in filling fields left out (rclpy has
defaults, rosbags classes have none) and in the container of primitive arrays.
"""

from __future__ import annotations

import array
import importlib
from functools import cache
from typing import Any, Protocol

import numpy as np


class MessageBackend(Protocol):
    """What ``convert`` needs from a message library."""

    name: str

    def make(self, type_name: str, **fields: Any) -> Any:
        """Build a message of ``type_name`` ('pkg/msg/Type'); fields left out get defaults."""

    def uint8_array(self, data: np.ndarray) -> Any:
        """The value for a ``uint8[]`` field holding ``data``."""

    def float64_array(self, data: np.ndarray) -> Any:
        """The value for a ``float64[]`` / ``float64[N]`` field holding ``data``."""


class RclpyBackend:
    """Messages from the installed ROS 2 Python message packages (rosidl generated)."""

    name = 'rclpy'

    @staticmethod
    @cache
    def message_class(type_name: str) -> type:
        """The rclpy message class of 'pkg/msg/Type'."""
        pkg, kind, cls = type_name.split('/')
        return getattr(importlib.import_module(f'{pkg}.{kind}'), cls)

    def make(self, type_name: str, **fields: Any) -> Any:
        return self.message_class(type_name)(**fields)

    def uint8_array(self, data: np.ndarray) -> Any:
        return array.array('B', np.ascontiguousarray(data, dtype=np.uint8).tobytes())

    def float64_array(self, data: np.ndarray) -> Any:
        return np.ascontiguousarray(data, dtype=np.float64)


_NUMPY_DTYPES = {
    'bool': np.bool_, 'byte': np.uint8, 'char': np.uint8, 'int8': np.int8, 'uint8': np.uint8,
    'int16': np.int16, 'uint16': np.uint16, 'int32': np.int32, 'uint32': np.uint32,
    'int64': np.int64, 'uint64': np.uint64, 'float32': np.float32, 'float64': np.float64,
}


class RosbagsBackend:
    """Messages of a rosbags typestore (default: ROS 2 Jazzy), no rclpy needed."""

    name = 'rosbags'

    def __init__(self, typestore: Any | None = None) -> None:
        if typestore is None:
            from rosbags.typesys import Stores, get_typestore

            typestore = get_typestore(Stores.ROS2_JAZZY)
        self.typestore = typestore

    def make(self, type_name: str, **fields: Any) -> Any:
        try:
            defs = self.typestore.fielddefs[type_name][1]
        except KeyError:
            raise ValueError(f'type {type_name!r} is not in the rosbags typestore') from None
        for fname, desc in defs:
            if fname not in fields:
                fields[fname] = self._default(desc)
        return self.typestore.types[type_name](**fields)

    def _default(self, desc: tuple) -> Any:
        from rosbags.interfaces import Nodetype

        kind, spec = desc
        if kind == Nodetype.BASE:
            ptype = spec[0]
            if ptype == 'string':
                return ''
            return False if ptype == 'bool' else _NUMPY_DTYPES[ptype](0).item()
        if kind == Nodetype.NAME:
            return self.make(spec)
        sub, length = spec
        if sub[0] == Nodetype.BASE and sub[1][0] != 'string':
            return np.zeros(length if kind == Nodetype.ARRAY else 0, dtype=_NUMPY_DTYPES[sub[1][0]])
        return [self._default(sub) for _ in range(length if kind == Nodetype.ARRAY else 0)]

    def uint8_array(self, data: np.ndarray) -> Any:
        return np.ascontiguousarray(data, dtype=np.uint8).ravel()

    def float64_array(self, data: np.ndarray) -> Any:
        return np.ascontiguousarray(data, dtype=np.float64)
