"""Feasibility of a scenario: the agent fits through its route and has time to walk it.

A scenario is feasible when both hold:

(a) **Clearance.** A disc of diameter ``agent_width + margin`` (the agent's rest width b_y
    plus 0.1 m by default) can move from the start to the goal while its centre stays within
    ``corridor`` m of the route polyline and the disc stays on free space: S_ped (sidewalk
    and crosswalk cells of the label map, off buildings, kerbs, vegetation and static
    obstacles; outside the map counts as blocked where the scenario has walls, which
    ``world.wall_segments`` closes at the map edge), off the EOA obstacle. The agent may leave
    the polyline; only the widest passage inside the corridor matters. The EOA obstacle
    (``traffic.place_eoa``) is checked at its worst case: at every placement along the route
    it can take (``eoa.ahead`` beyond any agent position, at most ``EOA_END_MARGIN`` before
    the goal), every ``eoa_step`` m.
(b) **Time.** The time limit L >= ``time_factor`` x route length / v* (3 x by default).

The clearance is measured on the label map's raster: a free cell's passage width is twice the
distance from its centre to the nearest blocked cell's edge (centre distance minus half a
cell; exact distance to the EOA box), and the route's clearance is the bottleneck (maximin)
of that width over 8-connected cell paths from the start cell to the goal cell. It is exact
to within one cell (``resolution``); on axis-aligned layouts it never exceeds the true width
(a gap of an even number of cells reads one cell narrower). The disc of diameter b_y + 0.1 m
also holds the agent's rest box turned any way (its circumscribed diameter, 0.58 m for
0.3 x 0.5 m, is smaller), so at rest the check does not depend on heading; a full stride
lengthens the box (``stride_depth_gain``) beyond that disc.
"""

from __future__ import annotations

import itertools
from dataclasses import asdict, dataclass, replace
from typing import TYPE_CHECKING

import cv2
import numpy as np

from hydro_msgs_py.route import project, route_length

from .traffic import EOA_END_MARGIN, EOA_MIN_AHEAD, Episode, pack_vehicles, place_eoa

if TYPE_CHECKING:
    from .scenario_types import Scenario

MARGIN = 0.1  # m of clearance beyond the agent's width
TIME_FACTOR = 3.0  # L >= TIME_FACTOR x route length / v*
CORRIDOR = 2.0  # m either side of the route the agent's centre may deviate
EOA_STEP = 0.25  # m between the EOA obstacle placements checked (its width along is 0.6 m)


@dataclass(frozen=True)
class Feasibility:
    """The check of one scenario (``check_scenario``); lengths in m, times in s."""

    scenario: str
    ok: bool
    reasons: tuple[str, ...]  # why not (empty when ok)
    route_length: float
    time_limit: float  # L
    min_time_limit: float  # time_factor x route length / v*
    required_width: float  # agent width + margin
    min_clearance: float | None  # widest passage along the route; None: nothing blocks
    where: tuple[float, float] | None  # the bottleneck (x, y)
    where_s: float | None  # arc length of the bottleneck's projection on the route
    eoa_s: float | None  # EOA placement (arc length) of the bottleneck, None if not the EOA

    def to_dict(self) -> dict:
        """Plain mapping for JSON (rounded to mm and ms)."""
        out = asdict(self)
        for key, value in out.items():
            if isinstance(value, float):
                out[key] = round(value, 3)
        out['reasons'] = list(self.reasons)
        if self.where is not None:
            out['where'] = [round(v, 3) for v in self.where]
        return out


def check_scenario(scenario: Scenario, agent_width: float, v_star: float, *,
                   margin: float = MARGIN, time_factor: float = TIME_FACTOR,
                   corridor: float = CORRIDOR, eoa_step: float = EOA_STEP) -> Feasibility:
    """Check ``scenario`` for an agent of rest width ``agent_width`` (b_y) walking at
    ``v_star`` (module docstring for the definitions)."""
    for name, value, lo in (('agent_width', agent_width, 0.0), ('v_star', v_star, 0.0),
                            ('corridor', corridor, 0.0), ('eoa_step', eoa_step, 0.0),
                            ('time_factor', time_factor, 0.0), ('margin', margin, -1.0)):
        if not (np.isfinite(value) and value > lo):
            raise ValueError(f'{name}: must be a finite number > {lo:g}, got {value!r}')
    route = np.asarray(scenario.agent_route, dtype=np.float64)
    length = route_length(route)
    min_limit = time_factor * length / v_star
    required = agent_width + margin
    free = Passages(scenario, corridor)
    worst, eoa_s = free.bottleneck(), None
    for s, center, yaw in eoa_placements(scenario, eoa_step):
        found = free.bottleneck((center, yaw, 0.5 * np.asarray(scenario.eoa.size[:2])),
                                below=worst[0])
        if found is not None and found[0] < worst[0]:
            worst, eoa_s = found, s
    width, cell = worst
    where = None if cell is None else tuple(float(v) for v in free.point(cell))
    where_s = None if where is None else project(route, np.array(where))[0]
    reasons = []
    if width < required:
        at = '' if where is None else f' at ({where[0]:.2f}, {where[1]:.2f}), {where_s:.1f} m ' \
            'along the route'
        eoa = '' if eoa_s is None else f', EOA obstacle placed {eoa_s:.2f} m along the route'
        reasons.append(f'widest passage {width:.2f} m{at}{eoa} < agent width {agent_width:g} m '
                       f'+ {margin:g} m = {required:g} m')
    if scenario.time_limit < min_limit - 1e-9:
        reasons.append(f'time limit {scenario.time_limit:g} s < {time_factor:g} x route length '
                       f'{length:.2f} m / v* {v_star:g} m/s = {min_limit:.1f} s')
    return Feasibility(
        scenario=scenario.name, ok=not reasons, reasons=tuple(reasons), route_length=length,
        time_limit=float(scenario.time_limit), min_time_limit=min_limit,
        required_width=required, min_clearance=None if np.isinf(width) else float(width),
        where=where, where_s=where_s, eoa_s=eoa_s)


def eoa_placements(scenario: Scenario, step: float):
    """(arc length, centre (2,), yaw) of every EOA obstacle placement ``place_eoa`` can make,
    every ``step`` m: ``eoa.ahead[0]`` beyond the start up to EOA_END_MARGIN before the goal
    (an agent further on moves the same range forward; nothing when no EOA)."""
    if scenario.eoa is None:
        return
    end = route_length(scenario.agent_route) - EOA_END_MARGIN
    lo = max(min(scenario.eoa.ahead[0], end), EOA_MIN_AHEAD)
    if end < lo:
        return
    episode = Episode(scenario, 0, (), 0.0, 0.0, np.zeros(2), 0.0,
                      pack_vehicles((), (), scenario.bounds))
    for s in np.append(np.arange(lo, end, step), end):
        placed = place_eoa(replace(episode, eoa_ahead=float(s)), scenario.agent_route[0])
        yield float(s), placed.eoa_center, placed.eoa_yaw


class Passages:
    """Free space of a scenario on its raster and the widest passage from start to goal."""

    def __init__(self, scenario: Scenario, corridor: float) -> None:
        lm = scenario.label_map
        self.origin, self.res = lm.origin, lm.resolution
        free = lm.walkable().astype(np.uint8)
        walled = len(scenario.geometry.walls) > 0
        padded = np.pad(free, 1, constant_values=0 if walled else 1)
        h, w = free.shape
        ys = self.origin[1] + (np.arange(h) + 0.5) * self.res
        xs = self.origin[0] + (np.arange(w) + 0.5) * self.res
        self.centers = np.stack(np.meshgrid(xs, ys), -1)  # (H, W, 2)
        if padded.all():
            self.static = np.full(free.shape, np.inf)
        else:
            d = cv2.distanceTransform(padded, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[1:-1, 1:-1]
            self.static = np.where(free > 0, 2.0 * (d - 0.5) * self.res, 0.0)
        route = np.asarray(scenario.agent_route, dtype=np.float64)
        self.allowed = _polyline_distance(self.centers, route) <= corridor
        self.start, self.goal = (self._cell(p) for p in (route[0], route[-1]))

    def _cell(self, p: np.ndarray) -> tuple[int, int]:
        rc = np.floor((p - self.origin) / self.res).astype(int)
        h, w = self.static.shape
        return int(np.clip(rc[1], 0, h - 1)), int(np.clip(rc[0], 0, w - 1))

    def point(self, cell: tuple[int, int]) -> np.ndarray:
        """World (x, y) of a cell's centre."""
        return self.centers[cell]

    def bottleneck(self, box=None, below: float = np.inf):
        """(width, cell): the widest passage from start to goal inside the corridor (with the
        oriented box ``(centre, yaw, half extents)`` as an obstacle if given) and a cell where
        it is that narrow (None: unbounded); width 0 when no passage exists (the cell is then
        where the start's reach ends nearest the goal). None when the passage is at least
        ``below`` wide (one connectivity test: a cheap skip when only a minimum is wanted)."""
        width = self.static
        if box is not None:
            width = np.minimum(width, 2.0 * _box_distance(self.centers, *box))
        width = np.where(self.allowed, width, 0.0)
        a, b = self.start, self.goal
        cap = min(width[a], width[b])
        if np.isfinite(below) and cap >= below and _joined(width, below, a, b):
            return None
        if np.isinf(cap):
            return np.inf, None
        if cap <= 0:
            return 0.0, a if width[a] <= 0 else b
        values = np.unique(width[(width > 0) & (width <= min(cap, below))])
        if not _joined(width, values[0], a, b):
            return 0.0, _reach_end(width, values[0], a, b)
        lo, hi = 0, len(values) - 1
        while lo < hi:  # largest threshold that still joins start and goal
            mid = (lo + hi + 1) // 2
            lo, hi = (mid, hi) if _joined(width, values[mid], a, b) else (lo, mid - 1)
        t = float(values[lo])
        for end in (a, b):
            if width[end] <= t:
                return t, end
        return t, _narrowest(width, t, a, b)


def _narrowest(width: np.ndarray, t: float, a, b) -> tuple[int, int]:
    """Where start ``a`` and goal ``b`` (apart at widths > t, joined at >= t) meet: both
    regions grow one cell a step through the cells of width t, swallowing whole regions
    wider than t they touch; the first cell both reach is the middle of the narrowest
    stretch (not the cells of width t along every wall)."""
    _, above = cv2.connectedComponents((width > t).astype(np.uint8), connectivity=8)
    passable = width >= t
    kernel = np.ones((3, 3), np.uint8)
    grow = [above == above[a], above == above[b]]
    for _ in range(passable.sum()):
        for k in range(2):
            reach = (cv2.dilate(grow[k].astype(np.uint8), kernel) > 0) & passable
            wide = np.unique(above[reach & (above > 0)])
            grow[k] = reach | np.isin(above, wide)
        meet = grow[0] & grow[1]
        if meet.any():
            rows, cols = np.nonzero(meet)
            return int(rows[0]), int(cols[0])
    raise AssertionError('start and goal are joined at this width')  # pragma: no cover


def _joined(width: np.ndarray, t: float, a, b) -> bool:
    _, labels = cv2.connectedComponents((width >= t).astype(np.uint8), connectivity=8)
    return bool(labels[a] == labels[b])


def _reach_end(width: np.ndarray, t: float, a, b) -> tuple[int, int]:
    """The cell of the start's component (free at ``t``) nearest the goal."""
    _, labels = cv2.connectedComponents((width >= t).astype(np.uint8), connectivity=8)
    rows, cols = np.nonzero(labels == labels[a])
    k = int(np.argmin((rows - b[0]) ** 2 + (cols - b[1]) ** 2))
    return int(rows[k]), int(cols[k])


def _polyline_distance(points: np.ndarray, route: np.ndarray) -> np.ndarray:
    """(...,) distance from each of ``points`` (..., 2) to the polyline ``route`` (K, 2)."""
    best = np.linalg.norm(points - route[0], axis=-1)
    for p, q in itertools.pairwise(route):
        d = q - p
        t = np.clip(((points - p) @ d) / max(float(d @ d), 1e-24), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(points - (p + t[..., None] * d), axis=-1))
    return best


def _box_distance(points: np.ndarray, center, yaw: float, half) -> np.ndarray:
    """(...,) distance from ``points`` (..., 2) to an oriented box (0 inside)."""
    c, s = np.cos(yaw), np.sin(yaw)
    rel = points - np.asarray(center, dtype=np.float64)
    local = np.stack([rel[..., 0] * c + rel[..., 1] * s, -rel[..., 0] * s + rel[..., 1] * c], -1)
    out = np.maximum(np.abs(local) - np.asarray(half, dtype=np.float64), 0.0)
    return np.linalg.norm(out, axis=-1)
