"""Pedestrians as deformable bodies: a social-force model on oriented boxes (numba).

Helbing & Molnar (1995), "Social force model for pedestrian dynamics", with the repulsion
evaluated on the actual body shapes rather than on centre distances:

- driving term ``(v0 e - v) / tau`` towards the next waypoint of the pedestrian's route;
- pedestrian-pedestrian repulsion ``A exp(-g / B) w(phi) n`` where ``g`` is the signed
  shape-to-shape gap of the two oriented boxes (``collision.obb_gap``; for pairs farther
  than ``exact_gap_below`` the gap along the centre line, which converges to it), ``n`` the
  unit normal between the closest points and ``w(phi) = lam + (1 - lam)(1 + cos phi)/2``
  the anisotropy of Helbing et al. (2000), phi the angle between the looking direction and
  the neighbour's centre; a linear body-contact term when boxes overlap;
- evasion: a neighbour ahead that one is closing in on also pushes sideways, to the right
  of the walking direction (``evasion`` x the repulsion x cos phi x the closing speed over
  v0, at most 1), the side preference of Helbing & Molnar (1995) that lets opposing streams
  pass instead of deadlocking head-on; people waiting, or walking along together, do not
  close in and are not pushed sideways into their neighbours;
- the same repulsion from walls (segments), static and dynamic obstacles (boxes), and from
  the agent when ``react_to_agent`` (people do not walk through the robot);
- posture: in the free (deformable) mode the torso faces the desired walking direction, so
  a pedestrian pushed sideways side-steps while facing forward, and turns its shoulders
  towards a close neighbour it is passing (up to ``shoulder_turn_max``) with a first-order
  yaw response; the box follows ``posture.posture_box`` (gait and twist). The rigid mode
  locks the yaw to the velocity heading and the box to ``rest_box`` (paper Sec. IV-B); below
  ``heading_min_speed`` the heading is undefined (noise) and the yaw is held. Two modes in
  between lock one of the two (``MODE_LOCKS``), to tell which part of the deformation
  avoids the collisions: ``turn_only`` (the torso turns, the box stays at rest) and
  ``gait_only`` (the yaw is the heading, so no twist: the box changes with the gait alone).

Forces are accelerations (m/s^2); integration is semi-implicit Euler with a speed cap
``max_speed_factor * v0``. Slots with ``reactive = False`` (replayed pedestrians) are not
integrated but still repel the others. A pedestrian whose ``route_index`` reaches
``route_len`` has finished its route and stops (``world`` respawns it).
"""

from __future__ import annotations

import dataclasses
import math
from collections import namedtuple
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hydro_crowd_sim.core.collision import (
    box_gap,
    candidate_pairs,
    point_grid,
    point_segment,
    support,
)
from hydro_crowd_sim.core.jit import kernel
from hydro_crowd_sim.core.posture import advance_gait, posture_box, twist_of
from hydro_crowd_sim.core.state import CrowdData
from hydro_msgs_py.params import bounded, check_ranges, config_dir, load_params


@dataclass(frozen=True)
class CrowdParams:
    """Social-force and posture parameters (``config/crowd.yaml``)."""

    relaxation_time: float = bounded(0.5, 0.05, 10.0)  # tau, s
    max_speed_factor: float = bounded(1.3, 1.0, 3.0)  # speed cap / desired speed
    waypoint_radius: float = bounded(0.5, 0.05, 5.0)  # m, waypoint counts as reached
    ped_strength: float = bounded(7.0, 0.0, 1000.0)  # A, m/s^2 (H&M: V0/sigma = 2.1/0.3)
    ped_range: float = bounded(0.3, 0.01, 5.0)  # B, m
    anisotropy: float = bounded(0.5, 0.0, 1.0)  # lambda: weight of interactions behind
    evasion: float = bounded(0.6, 0.0, 2.0)  # sideways share of the push from people closed in on
    contact_stiffness: float = bounded(50.0, 0.0, 200.0)  # 1/s^2 per metre of overlap
    neighbor_cutoff: float = bounded(2.0, 0.5, 10.0)  # m, centre distance
    exact_gap_below: float = bounded(1.0, 0.0, 10.0)  # m, exact box distance below this gap
    wall_strength: float = bounded(20.0, 0.0, 1000.0)  # m/s^2
    wall_range: float = bounded(0.2, 0.01, 5.0)  # m
    wall_cutoff: float = bounded(1.5, 0.1, 10.0)  # m, centre-to-wall distance
    agent_strength: float = bounded(7.0, 0.0, 1000.0)  # m/s^2, repulsion from the agent
    agent_range: float = bounded(0.3, 0.01, 5.0)  # m
    shoulder_turn_max: float = bounded(1.3, 0.0, math.pi / 2)  # rad
    shoulder_turn_gap: float = bounded(0.5, 0.0, 5.0)  # m, gap at which turning starts
    yaw_time_constant: float = bounded(0.25, 0.01, 10.0)  # s
    max_yaw_rate: float = bounded(4.0, 0.1, 20.0)  # rad/s
    heading_min_speed: float = bounded(0.3, 0.0, 2.0)  # m/s, rigid: below it yaw is held
    stride_length: float = bounded(1.4, 0.2, 3.0)  # m per gait cycle (two steps)
    stride_depth_gain: float = bounded(0.3, 0.0, 2.0)  # b_x growth at full stride
    shoulder_narrow: float = bounded(0.15, 0.0, 0.9)  # b_y shrink when fully turned
    gait_bob: float = bounded(0.03, 0.0, 0.3)  # b_z dip at full stride
    reference_speed: float = bounded(1.3, 0.1, 5.0)  # m/s, speed of a full stride

    def __post_init__(self) -> None:
        check_ranges(self, 'CrowdParams.')

    @classmethod
    def load(cls, path: str | Path | None = None) -> CrowdParams:
        """Load from YAML (default ``config/crowd.yaml``)."""
        return load_params(cls, path or config_dir() / 'crowd.yaml')

    def kernel(self) -> tuple:
        """The parameters as the homogeneous named tuple the numba kernel reads."""
        return _KernelParams(*(float(getattr(self, f)) for f in _KernelParams._fields))


_KernelParams = namedtuple('_KernelParams', [f.name for f in dataclasses.fields(CrowdParams)])


def body_boxes(crowd: CrowdData) -> np.ndarray:
    """The pedestrians' boxes as rows [cx, cy, yaw, b_x/2, b_y/2] (N, 5)."""
    out = np.empty((crowd.n, 5), dtype=np.float64)
    out[:, 0:2] = crowd.position
    out[:, 2] = crowd.yaw
    out[:, 3:5] = 0.5 * crowd.box[:, 0:2]
    return out


@kernel
def _repulsion(gap: float, strength: float, rng: float, stiffness: float) -> float:
    """Magnitude of the exponential repulsion plus the body-contact term at a signed gap."""
    mag = strength * math.exp(-gap / rng)
    if gap < 0.0:
        mag -= stiffness * gap
    return mag


@kernel
def _unit(x: float, y: float, d: float):
    """(x, y) of length ``d`` normalized; (1, 0) for a zero vector."""
    if d > 1e-9:
        return x / d, y / d
    return 1.0, 0.0


@kernel
def _exact_gap(a: np.ndarray, i: int, b: np.ndarray, j: int):
    """``box_gap`` of rows a[i] and b[j] [cx, cy, cos, sin, hx, hy]."""
    return box_gap(a[i, 0], a[i, 1], a[i, 2], a[i, 3], a[i, 4], a[i, 5],
                   b[j, 0], b[j, 1], b[j, 2], b[j, 3], b[j, 4], b[j, 5])  # fmt: skip


@kernel
def _pair_gap(a: np.ndarray, i: int, b: np.ndarray, j: int, exact_below: float):
    """Gap, normal and unit centre line (both from body b[j] to a[i]) of rows [cx, cy, cos,
    sin, hx, hy]: the gap exact when close, along the centre line when far (where the two
    converge)."""
    ax, ay, ca, sa, ahx, ahy = a[i, 0], a[i, 1], a[i, 2], a[i, 3], a[i, 4], a[i, 5]
    bx, by, cb, sb, bhx, bhy = b[j, 0], b[j, 1], b[j, 2], b[j, 3], b[j, 4], b[j, 5]
    d = math.hypot(ax - bx, ay - by)
    ux, uy = _unit(ax - bx, ay - by, d)
    g = d - support(ahx, ahy, ca, sa, ux, uy) - support(bhx, bhy, cb, sb, ux, uy)
    if g < exact_below:
        g, nx, ny = box_gap(ax, ay, ca, sa, ahx, ahy, bx, by, cb, sb, bhx, bhy)
        return g, nx, ny, ux, uy
    return g, ux, uy, ux, uy


@kernel
def _trig_rows(boxes: np.ndarray) -> np.ndarray:
    """Box rows [cx, cy, yaw, hx, hy] as [cx, cy, cos yaw, sin yaw, hx, hy]."""
    out = np.empty((boxes.shape[0], 6))
    for k in range(boxes.shape[0]):
        out[k, 0] = boxes[k, 0]
        out[k, 1] = boxes[k, 1]
        out[k, 2] = math.cos(boxes[k, 2])
        out[k, 3] = math.sin(boxes[k, 2])
        out[k, 4] = boxes[k, 3]
        out[k, 5] = boxes[k, 4]
    return out


@kernel
def _static_forces(pos, bodies, idx, statics, walls, n_always, gated, p, fx, fy):
    """Add the static rows' repulsion to (fx, fy) of the live pedestrians ``idx``.

    Each row visits only the grid cells its cutoff box touches; a row adds one term per
    person, so the visiting order changes no sum.
    """
    gx0, gy0, h, gnx, gny, start, members = point_grid(pos, idx, p.wall_cutoff)
    for w in range(statics.shape[0]):
        c, s = math.cos(statics[w, 2]), math.sin(statics[w, 2])
        ax = statics[w, 0] - c * statics[w, 3]
        ay = statics[w, 1] - s * statics[w, 3]
        bx = statics[w, 0] + c * statics[w, 3]
        by = statics[w, 1] + s * statics[w, 3]
        reach = p.wall_cutoff + statics[w, 4]
        cx0 = max(0, math.floor((min(ax, bx) - reach - gx0) / h))
        cx1 = min(gnx - 1, math.floor((max(ax, bx) + reach - gx0) / h))
        cy0 = max(0, math.floor((min(ay, by) - reach - gy0) / h))
        cy1 = min(gny - 1, math.floor((max(ay, by) + reach - gy0) / h))
        for cx in range(cx0, cx1 + 1):
            for cy in range(cy0, cy1 + 1):
                key = cx * gny + cy
                for u in range(start[key], start[key + 1]):
                    i = members[u]
                    if w >= n_always and not gated[i]:
                        continue
                    d2, _, _ = point_segment(pos[i, 0], pos[i, 1], ax, ay, bx, by)
                    if d2 > reach**2:
                        continue
                    g, nx, ny = _exact_gap(bodies, i, walls, w)
                    mag = _repulsion(g, p.wall_strength, p.wall_range, p.contact_stiffness)
                    fx[i] += mag * nx
                    fy[i] += mag * ny


@kernel
def _step_kernel(
    pos, vel, yaw, yaw_rate, box, rest_box, v0, phase, waypoints, route_len, route_index,
    active, reactive, statics, n_always, gated, agent, agent_on, p, lock_yaw, lock_box, dt,
):  # fmt: skip
    """One social-force step of the live (active, reactive) slots, in place (module doc)."""
    n = pos.shape[0]
    fx = np.zeros(n)
    fy = np.zeros(n)
    ex = np.zeros(n)
    ey = np.zeros(n)
    has_goal = np.zeros(n, dtype=np.bool_)
    near_gap = np.full(n, 1e300)
    near_x = np.zeros(n)
    near_y = np.zeros(n)
    live = active & reactive

    # driving term towards the next waypoint
    for i in range(n):
        if not live[i]:
            continue
        k = route_index[i]
        d = 0.0
        while k < route_len[i]:
            d = math.hypot(waypoints[i, k, 0] - pos[i, 0], waypoints[i, k, 1] - pos[i, 1])
            if d >= p.waypoint_radius:
                break
            k += 1
        route_index[i] = k
        if k < route_len[i]:
            has_goal[i] = True
            ex[i] = (waypoints[i, k, 0] - pos[i, 0]) / d
            ey[i] = (waypoints[i, k, 1] - pos[i, 1]) / d
        fx[i] = (v0[i] * ex[i] - vel[i, 0]) / p.relaxation_time
        fy[i] = (v0[i] * ey[i] - vel[i, 1]) / p.relaxation_time

    bodies = np.empty((n, 6))
    for i in range(n):
        bodies[i, 0] = pos[i, 0]
        bodies[i, 1] = pos[i, 1]
        bodies[i, 2] = math.cos(yaw[i])
        bodies[i, 3] = math.sin(yaw[i])
        bodies[i, 4] = 0.5 * box[i, 0]
        bodies[i, 5] = 0.5 * box[i, 1]
    walls = _trig_rows(statics)

    # the direction a pedestrian looks in, for the anisotropy and the shoulder turn
    lookx = ex.copy()
    looky = ey.copy()
    for i in range(n):
        if not has_goal[i]:
            lookx[i] = bodies[i, 2]
            looky[i] = bodies[i, 3]

    # pedestrian-pedestrian repulsion on the body shapes
    lam = p.anisotropy
    pairs = candidate_pairs(pos, active, p.neighbor_cutoff)
    for k in range(pairs.shape[0]):
        i, j = pairs[k, 0], pairs[k, 1]
        if not (live[i] or live[j]):
            continue
        g, nx, ny, ux, uy = _pair_gap(bodies, i, bodies, j, p.exact_gap_below)
        mag = _repulsion(g, p.ped_strength, p.ped_range, p.contact_stiffness)
        cos_i = -(lookx[i] * ux + looky[i] * uy)  # where j is seen from i
        cos_j = lookx[j] * ux + looky[j] * uy
        wi = lam + (1.0 - lam) * 0.5 * (1.0 + cos_i)
        wj = lam + (1.0 - lam) * 0.5 * (1.0 + cos_j)
        fx[i] += mag * wi * nx
        fy[i] += mag * wi * ny
        fx[j] -= mag * wj * nx
        fy[j] -= mag * wj * ny
        # evasion: someone ahead whom one is closing in on also pushes to the right of the
        # walking direction (the side preference that lets counter-flows pass instead of
        # deadlocking head-on); people waiting or walking along together do not close in
        if cos_i > 0.0 and has_goal[i]:
            closing = v0[i] * cos_i + vel[j, 0] * ux + vel[j, 1] * uy
            if closing > 0.0:
                e = p.evasion * mag * wi * cos_i * min(closing / max(v0[i], 0.1), 1.0)
                fx[i] += e * looky[i]
                fy[i] -= e * lookx[i]
        if cos_j > 0.0 and has_goal[j]:
            closing = v0[j] * cos_j - vel[i, 0] * ux - vel[i, 1] * uy
            if closing > 0.0:
                e = p.evasion * mag * wj * cos_j * min(closing / max(v0[j], 0.1), 1.0)
                fx[j] += e * looky[j]
                fy[j] -= e * lookx[j]
        if cos_i > 0.0 and g < near_gap[i]:
            near_gap[i], near_x[i], near_y[i] = g, -ux, -uy
        if cos_j > 0.0 and g < near_gap[j]:
            near_gap[j], near_x[j], near_y[j] = g, ux, uy

    # the agent as one more body to avoid and pass
    agent2 = _trig_rows(agent.reshape(1, 5))
    if agent_on:
        for i in range(n):
            dx, dy = pos[i, 0] - agent[0], pos[i, 1] - agent[1]
            # a coordinate beyond the cutoff puts the distance beyond it (no hypot needed)
            if not live[i] or abs(dx) > p.neighbor_cutoff or abs(dy) > p.neighbor_cutoff:
                continue
            if math.hypot(dx, dy) > p.neighbor_cutoff:
                continue
            g, nx, ny, ux, uy = _pair_gap(bodies, i, agent2, 0, p.exact_gap_below)
            mag = _repulsion(g, p.agent_strength, p.agent_range, p.contact_stiffness)
            cos_i = -(lookx[i] * ux + looky[i] * uy)
            wi = lam + (1.0 - lam) * 0.5 * (1.0 + cos_i)
            fx[i] += mag * wi * nx
            fy[i] += mag * wi * ny
            if cos_i > 0.0 and g < near_gap[i]:
                near_gap[i], near_x[i], near_y[i] = g, -ux, -uy

    # walls (segments) and obstacles (boxes), isotropic; rows from n_always on
    # (gates of closed crosswalks) only for the pedestrians marked in ``gated``
    idx = np.nonzero(live)[0]
    if idx.shape[0] and statics.shape[0]:
        _static_forces(pos, bodies, idx, statics, walls, n_always, gated, p, fx, fy)

    # integrate, then posture
    for i in range(n):
        if not live[i]:
            continue
        old_yaw = yaw[i]
        vx = vel[i, 0] + fx[i] * dt
        vy = vel[i, 1] + fy[i] * dt
        speed = math.hypot(vx, vy)
        vmax = p.max_speed_factor * v0[i]
        if speed > vmax:
            vx *= vmax / speed
            vy *= vmax / speed
            speed = vmax
        vel[i, 0] = vx
        vel[i, 1] = vy
        pos[i, 0] += vx * dt
        pos[i, 1] += vy * dt
        phase[i] = advance_gait(phase[i], speed, p.stride_length, dt)
        if lock_yaw:
            if speed > p.heading_min_speed:
                yaw[i] = math.atan2(vy, vx)
            yaw_rate[i] = ((yaw[i] - old_yaw + math.pi) % (2.0 * math.pi) - math.pi) / dt
        else:
            target = math.atan2(looky[i], lookx[i])
            if near_gap[i] < p.shoulder_turn_gap:
                urgency = 1.0 - max(near_gap[i], 0.0) / p.shoulder_turn_gap
                side = lookx[i] * near_y[i] - looky[i] * near_x[i]
                target += (1.0 if side >= 0.0 else -1.0) * p.shoulder_turn_max * urgency
            err = (target - old_yaw + math.pi) % (2.0 * math.pi) - math.pi
            rate = min(p.max_yaw_rate, max(-p.max_yaw_rate, err / p.yaw_time_constant))
            if abs(rate * dt) > abs(err):
                rate = err / dt
            yaw[i] = (old_yaw + rate * dt + math.pi) % (2.0 * math.pi) - math.pi
            yaw_rate[i] = rate
        if lock_box:
            box[i, 0] = rest_box[i, 0]
            box[i, 1] = rest_box[i, 1]
            box[i, 2] = rest_box[i, 2]
        else:
            tw = twist_of(yaw[i], vx, vy, p.reference_speed)
            bx, by, bz = posture_box(
                rest_box[i, 0], rest_box[i, 1], rest_box[i, 2], speed, phase[i], tw,
                p.reference_speed, p.stride_depth_gain, p.shoulder_narrow, p.gait_bob,
            )  # fmt: skip
            box[i, 0] = bx
            box[i, 1] = by
            box[i, 2] = bz


#: the degrees of freedom each simulation mode locks: (yaw to the velocity heading, box to
#: ``rest_box``); free and rigid are the paper's two groups (Sec. IV-B), the other two split
#: the deformation into the torso's turn and the gait's change of the box
MODE_LOCKS: dict[str, tuple[bool, bool]] = {
    'free': (False, False), 'rigid': (True, True),
    'turn_only': (False, True), 'gait_only': (True, False),
}
_NO_AGENT = np.zeros(5)
_NO_STATICS = np.zeros((0, 5))
_NO_GATED = np.zeros(0, dtype=bool)


def step_crowd(
    crowd: CrowdData,
    params: CrowdParams,
    dt: float,
    statics: np.ndarray | None = None,
    agent_box: np.ndarray | None = None,
    mode: str = 'free',
    kernel_params: tuple | None = None,
    gates: np.ndarray | None = None,
    gated: np.ndarray | None = None,
) -> None:
    """Advance the reactive, active pedestrians by ``dt`` seconds, in place.

    ``statics``: wall segments and obstacles as box rows (S, 5) (``collision.
    segments_as_boxes`` / ``boxes_from_arrays``); ``agent_box``: the agent's box row (5,)
    when pedestrians react to it, else None; ``mode``: which of the body's degrees of freedom
    are locked (``MODE_LOCKS``: ``rigid`` locks the yaw to the heading and the box to rest).
    ``kernel_params``: ``params.kernel()`` cached by the caller (saves a few microseconds).
    ``gates`` (G, 5): walls that act only on the pedestrians where ``gated`` (N,) is True
    (closed crosswalks, for the people not already on them).
    """
    if not dt > 0.0:
        raise ValueError(f'dt: must be > 0, got {dt}')
    if mode not in MODE_LOCKS:
        raise ValueError(f'mode: {mode!r} is not one of {list(MODE_LOCKS)}')
    rows = _NO_STATICS if statics is None else statics
    n_always = rows.shape[0]
    if gates is not None and len(gates):
        rows = np.concatenate([rows, gates])
        if gated is None or gated.shape != (crowd.n,):
            raise ValueError('gated: a (N,) bool mask is required with gates')
    else:
        gated = _NO_GATED
    _step_kernel(
        crowd.position, crowd.velocity, crowd.yaw, crowd.yaw_rate, crowd.box, crowd.rest_box,
        crowd.desired_speed, crowd.gait_phase, crowd.waypoints, crowd.route_len,
        crowd.route_index, crowd.active, crowd.reactive, rows, n_always, gated,
        _NO_AGENT if agent_box is None else agent_box, agent_box is not None,
        kernel_params or params.kernel(), *MODE_LOCKS[mode], float(dt),
    )  # fmt: skip
