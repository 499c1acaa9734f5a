"""Shared fixtures: the rosbags backend and the CDR round trips both ways."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest
from rclpy.serialization import deserialize_message, serialize_message

from hydro_msgs_py.backend import RclpyBackend, RosbagsBackend


@pytest.fixture(scope='session')
def rosbags() -> RosbagsBackend:
    return RosbagsBackend()


@pytest.fixture(scope='session')
def via_cdr(rosbags: RosbagsBackend) -> Callable[[Callable[[Any], Any], str, Any], list[Any]]:
    """Return ``f(to_msg, type_name, value)`` -> [rclpy->CDR->rosbags msg, rosbags->CDR->rclpy msg].

    ``to_msg(backend)`` builds the message with the given backend.
    """
    store = rosbags.typestore

    def round_trips(to_msg: Callable[[Any], Any], type_name: str) -> list[Any]:
        from_rclpy = store.deserialize_cdr(serialize_message(to_msg(RclpyBackend())), type_name)
        cdr = bytes(store.serialize_cdr(to_msg(rosbags), type_name))
        from_rosbags = deserialize_message(cdr, RclpyBackend.message_class(type_name))
        return [from_rclpy, from_rosbags]

    return round_trips
