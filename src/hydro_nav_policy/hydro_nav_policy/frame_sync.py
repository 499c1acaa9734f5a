"""Synchronising the contract's sensor inputs by stamp into ``Frames`` (no ROS import).

The policy node and the trainer node receive ``/crowd/pedestrians``, ``/crowd/boxes``,
``/camera/semantic``, ``/bev/semantic`` and ``/odom`` as separate messages; an observation is
the set sharing one header stamp. ``FrameSync`` keeps the last few messages of each input by
stamp, tells which stamps are complete, and decodes a complete set with ``hydro_msgs_py.convert``
(rclpy or rosbags messages alike; the two pedestrian inputs also as CDR bytes, what a raw
subscription delivers, decoded with numpy). ``PlanInput`` keeps a node's latched ``/plan``.


``/crowd/vehicles`` is optional (a robot without a vehicle tracker still runs): it is kept by
stamp like the others and decoded into ``vehicles`` when the set's stamp has it (else None);
with ``vehicles_required`` it is one of the inputs a complete set needs.
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Any

from hydro_msgs_py import cdr, convert, topics
from hydro_msgs_py.data import GoalPose, PedestrianSet, Plan, VehicleSet
from hydro_nav_policy.deployed_policy import Frames, plan_problem

SENSOR_INPUTS = (topics.PEDESTRIANS, topics.BOXES, topics.CAMERA_SEMANTIC, topics.BEV_SEMANTIC,
                 topics.ODOM)
#: inputs a set may lack (a robot without a vehicle tracker); required when configured so
OPTIONAL_INPUTS = (topics.VEHICLES,)
#: every input in the order the simulator publishes one observation, odometry (which
#: completes a set) last: a node subscribes them in this order, since an executor takes the
#: messages of one wait in subscription order, and a set must not be decided on before the
#: vehicles that arrived with it are taken
SUBSCRIPTION_ORDER = (topics.PEDESTRIANS, topics.BOXES, topics.VEHICLES, topics.CAMERA_SEMANTIC,
                      topics.BEV_SEMANTIC, topics.ODOM)

#: the message kind of the inputs that may arrive as CDR bytes
RAW_KINDS = {topics.PEDESTRIANS: 'PoseArray', topics.BOXES: 'MarkerArray',
             topics.VEHICLES: 'MarkerArray'}


def stamp_of(topic: str, msg: Any) -> int | None:
    """The header stamp of an input (a MarkerArray's: its first marker's; None when empty)."""
    if isinstance(msg, bytes):
        return cdr.header_stamp(msg, RAW_KINDS[topic])
    if hasattr(msg, 'header'):
        return convert.time_to_stamp(msg.header.stamp)
    return convert.time_to_stamp(msg.markers[0].header.stamp) if msg.markers else None


class FrameSync:
    """The last ``keep`` messages of each sensor input, by stamp; ``required`` are the
    inputs a complete set needs (``SENSOR_INPUTS``, and ``/crowd/vehicles`` with
    ``vehicles_required``)."""

    def __init__(self, keep: int = 8, vehicles_required: bool = False) -> None:
        if keep < 1:
            raise ValueError(f'keep: must be >= 1, got {keep}')
        self.keep = keep
        self.required = SENSOR_INPUTS + (OPTIONAL_INPUTS if vehicles_required else ())
        self.buffers: dict[str, OrderedDict[int, Any]] = {
            t: OrderedDict() for t in SENSOR_INPUTS + OPTIONAL_INPUTS}

    def add(self, topic: str, msg: Any) -> int | None:
        """Store ``msg`` of input ``topic`` (a message, or CDR bytes of a ``RAW_KINDS``
        input); its stamp (None: no stamp, not stored). A stamp older than the input's newest
        means a new time base: that input starts over."""
        stamp = stamp_of(topic, msg)
        if stamp is None:
            return None
        buf = self.buffers[topic]
        if buf and stamp < next(reversed(buf)):
            buf.clear()
        buf[stamp] = msg
        while len(buf) > self.keep:
            buf.popitem(last=False)
        return stamp

    def complete(self) -> list[int]:
        """Stamps every required input carries, ascending."""
        common = set(self.buffers[self.required[0]])
        for topic in self.required[1:]:
            common &= set(self.buffers[topic])
        return sorted(common)

    def frames(self, stamp: int, goal: GoalPose, plan: Plan | None = None) -> Frames:
        """Decode the complete set at ``stamp`` (with the latched ``goal`` and ``plan``); a
        malformed message raises ValueError."""
        b = self.buffers
        return Frames(
            pedestrians=self.pedestrians(stamp),
            odometry=convert.odometry_from_msg(b[topics.ODOM][stamp]),
            goal=goal,
            fpv=convert.image_from_msg(b[topics.CAMERA_SEMANTIC][stamp],
                                       topic=topics.CAMERA_SEMANTIC),
            bev=convert.image_from_msg(b[topics.BEV_SEMANTIC][stamp],
                                       topic=topics.BEV_SEMANTIC),
            vehicles=self.vehicles(stamp), plan=plan)

    def vehicles(self, stamp: int) -> VehicleSet | None:
        """Decode the vehicles at ``stamp`` (None: no ``/crowd/vehicles`` message with it)."""
        msg = self.buffers[topics.VEHICLES].get(stamp)
        return None if msg is None else convert.vehicles_from_markers(msg)

    def pedestrians(self, stamp: int) -> PedestrianSet:
        """Decode the pedestrian pair at ``stamp`` (ValueError if malformed or mismatched)."""
        return convert.pedestrians_from_msgs(self.buffers[topics.PEDESTRIANS][stamp],
                                             self.buffers[topics.BOXES][stamp])

    def discard_through(self, stamp: int) -> None:
        """Forget every message stamped ``stamp`` or earlier."""
        for buf in self.buffers.values():
            while buf and next(iter(buf)) <= stamp:
                buf.popitem(last=False)


FALLBACK = 'following the straight segment [odometry position, /goal_pose]'


class PlanInput:
    """The latched ``/plan`` of a node (policy, trainer): the newest plan that can be
    followed, else None (the observation's route is then the straight segment to the goal).
    Each problem is said once: a rejected plan when it arrives, no plan at the first
    decision without one."""

    def __init__(self) -> None:
        self.plan: Plan | None = None
        self._noted = False

    def receive(self, msg: Any) -> str | None:
        """Take a ``/plan`` message (rclpy or rosbags); why it is not followed, or None."""
        try:
            plan = convert.plan_from_msg(msg)
        except ValueError as err:
            problem = f'/plan rejected: {err}'
        else:
            problem = plan_problem(plan)
        self.plan = plan if problem is None else None
        if problem is None:
            return None
        self._noted = True
        return f'{problem}: {FALLBACK}'

    def note_missing(self) -> str | None:
        """The once-only note that there is no plan to follow (None: there is one, or it was
        said already)."""
        if self.plan is not None or self._noted:
            return None
        self._noted = True
        return f'no /plan received: {FALLBACK}'
