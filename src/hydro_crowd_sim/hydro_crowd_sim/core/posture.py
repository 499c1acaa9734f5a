"""Posture and gait of a walking body: how the box (b_x, b_y, b_z) changes (numba).

Shared by the pedestrians (``crowd``) and the humanoid agent (``agent``) so both deform by
the same rule (paper Sec. III-A: s = {p, v, omega, o, b}, b changing with posture):

- the gait phase advances with the distance walked, one cycle (two steps) per stride;
- b_x (depth) grows with the stride, ``|sin(phase)|`` scaled by speed (feet apart at mid
  stride), seen along the torso only as far as the torso faces the walking direction;
- b_y (width) narrows when the shoulders are turned away from the walking direction;
- b_z (height) dips a little at mid stride (the centre of mass is lowest with the feet apart).
"""

from __future__ import annotations

import math

from hydro_crowd_sim.core.jit import kernel


@kernel
def advance_gait(phase: float, speed: float, stride_length: float, dt: float) -> float:
    """Gait phase (rad, in [0, 2 pi)) after walking ``speed * dt`` metres."""
    return (phase + 2.0 * math.pi * speed * dt / stride_length) % (2.0 * math.pi)


@kernel
def twist_of(yaw: float, vx: float, vy: float, reference_speed: float) -> float:
    """How far the torso is turned from the walking direction, in [0, 1].

    ``|sin(yaw - heading)|`` (0: facing the motion or its reverse, 1: walking sideways),
    faded in with speed so a standing body, whose heading means nothing, has no twist.
    """
    speed = math.hypot(vx, vy)
    if speed < 1e-9:
        return 0.0
    heading = math.atan2(vy, vx)
    return abs(math.sin(yaw - heading)) * min(1.0, speed / reference_speed)


@kernel
def posture_box(
    rest_x: float,
    rest_y: float,
    rest_z: float,
    speed: float,
    phase: float,
    twist: float,
    reference_speed: float,
    stride_depth_gain: float,
    shoulder_narrow: float,
    gait_bob: float,
):
    """The body box (b_x, b_y, b_z) for a speed, gait phase and twist in [0, 1]."""
    stride = min(speed / reference_speed, 1.5) * abs(math.sin(phase))
    bx = rest_x * (1.0 + stride_depth_gain * stride * (1.0 - twist * twist))
    by = rest_y * (1.0 - shoulder_narrow * twist)
    bz = rest_z * (1.0 - gait_bob * stride)
    return bx, by, bz
