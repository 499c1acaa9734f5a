"""The one QoS table of the contract, as rclpy profiles (see ``topics.QOS_CLASSES``)."""

from __future__ import annotations

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

from hydro_msgs_py.topics import BY_NAME

PROFILES: dict[str, QoSProfile] = {
    'sensor': qos_profile_sensor_data,
    'command': QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE),
    'latched': QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL),
    'event': QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE),
    'clock': QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                        reliability=ReliabilityPolicy.BEST_EFFORT,
                        durability=DurabilityPolicy.VOLATILE),
}


def qos_for(topic: str) -> QoSProfile:
    """The contract's QoS profile for ``topic`` (a contract topic name)."""
    try:
        return PROFILES[BY_NAME[topic].qos]
    except KeyError:
        raise ValueError(f'{topic!r} is not a contract topic; known: {sorted(BY_NAME)}') from None
