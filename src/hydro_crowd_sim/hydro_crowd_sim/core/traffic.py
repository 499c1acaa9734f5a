"""Dynamic obstacles: pedestrian signals, vehicles on lanes, the EOA obstacle.

Everything is a deterministic function of (scenario, seed, t): ``start_episode`` draws the
seeded quantities (vehicle offsets along their lanes, the EOA obstacle's time and place) and
pre-computes every vehicle's arc length on a fixed 0.05 s grid up to the time limit, so
``obstacles_at(episode, t)`` is a lookup with linear interpolation, independent of how often
or in which order it is called.

Vehicles drive at their lane's constant speed, keep a minimum gap to the vehicle ahead, and
stop with their front at a stop line while its signal group is red (SI). Unsignalized stops do
not exist: on USI vehicles yield to nobody; on RAB they circulate. Open lanes (``closed:
false``) carry vehicles in from the map edge and out again over a virtual off-map stretch of
``OFF_MAP`` m: a vehicle leaving the map at the lane's end reappears that far before its
start, on the line of its first segment, and drives in when the lane starts at the map's edge
(so a robot sees it coming, as it would a car up the road, rather than meeting it at the
map's edge).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from hydro_msgs_py.classes import CLASS_ID

from .config_check import Node
from .geometry2d import (
    arclength_segment,
    point_at_arclength,
    point_on_segment,
    polyline_arclength,
    project_on_polyline,
)
from .jit import kernel
from .state import DynamicObstacles

if TYPE_CHECKING:
    from .scenario_types import Scenario

TRAFFIC_STEP = 0.05  # s, grid of the pre-computed vehicle motion
OFF_MAP = 25.0  # m of virtual road after the end of an open lane
ARC_STEP_DEG = 5.0
START_TRIES = 100  # draws of a lane's vehicle offsets to start clear of crosswalks
EOA_END_MARGIN = 2.0  # m, the EOA obstacle never blocks the last metres before the goal
EOA_MIN_AHEAD = 1.5  # m, nor appears closer than this in front of the agent


@dataclass(frozen=True, eq=False)
class SignalPlan:
    """Fixed-time signal plan: a cycle and, per group, its green intervals within the cycle."""

    cycle: float
    groups: dict[str, np.ndarray]  # name -> (I, 2) [start, end) seconds

    def green(self, group: str, t: float) -> bool:
        """Whether ``group`` shows green at time t (``green_at`` of one time, on floats)."""
        tau = float(t) % self.cycle  # Python's float modulo: np.remainder's value
        iv = self.groups[group]
        return bool(((iv[:, 0] <= tau) & (tau < iv[:, 1])).any())

    def green_at(self, group: str, times: np.ndarray) -> np.ndarray:
        """(T,) bool: ``group`` green at each of ``times``."""
        tau = (np.asarray(times, dtype=np.float64) % self.cycle)[:, None]
        iv = self.groups[group]
        return ((iv[None, :, 0] <= tau) & (tau < iv[None, :, 1])).any(1)


@dataclass(frozen=True, eq=False)
class Lane:
    """A vehicle lane: polyline, constant speed, vehicle count and size, signalized stops."""

    points: np.ndarray  # (P, 2)
    cum: np.ndarray  # (P,) arc length
    closed: bool
    speed: float  # m/s
    count: int
    vehicle: np.ndarray  # (3,) length, width, height
    min_gap: float  # m bumper to bumper
    stops: tuple[tuple[float, str], ...]  # (arc length of the stop line, signal group)

    @property
    def period(self) -> float:
        """Length of the lane's cycle of arc length (with the off-map stretch if open)."""
        return float(self.cum[-1]) + (0.0 if self.closed else OFF_MAP)


def parse_signals(node: Node) -> SignalPlan:
    node.mapping(['cycle', 'groups'])
    cycle = node.get('cycle').number(0.0, 3600.0, lo_open=True)
    groups = {}
    for name, iv in node.get('groups').items():
        groups[name] = np.array([x.interval(0.0, cycle) for x in iv.seq(1)], dtype=np.float64)
    return SignalPlan(cycle, groups)


def _lane_path(node: Node) -> np.ndarray:
    """Polyline from a list of [x, y] points and {arc: {center, radius, from_deg, to_deg}}."""
    pts: list[np.ndarray] = []
    for item in node.seq(1):
        if isinstance(item.value, dict):
            arc = item.mapping(['arc']).get('arc').mapping(['center', 'radius', 'from_deg',
                                                             'to_deg'])
            c, r = arc.get('center').vector(2), arc.get('radius').number(0, lo_open=True)
            a0, a1 = arc.get('from_deg').number(), arc.get('to_deg').number()
            n = max(2, int(abs(a1 - a0) / ARC_STEP_DEG) + 1)
            ang = np.radians(np.linspace(a0, a1, n))
            pts.extend(c + r * np.stack([np.cos(ang), np.sin(ang)], 1))
        else:
            pts.append(item.vector(2))
    out = np.array(pts, dtype=np.float64)
    keep = np.concatenate([[True], np.linalg.norm(np.diff(out, axis=0), axis=1) > 1e-9])
    out = out[keep]
    if len(out) < 2:
        raise node.error('a lane path needs at least two distinct points')
    return out


def parse_lanes(node: Node, signals: SignalPlan | None) -> tuple[Lane, ...]:
    lanes = []
    for ln in node.seq():
        ln.mapping(['path', 'closed', 'speed', 'count', 'vehicle', 'min_gap', 'stops'])
        closed = ln.get('closed', False).boolean()
        pts = _lane_path(ln.get('path'))
        if closed and np.linalg.norm(pts[0] - pts[-1]) > 1e-6:
            pts = np.concatenate([pts, pts[:1]])
        cum = polyline_arclength(pts)
        vehicle = ln.get('vehicle', [4.5, 1.8, 1.5]).vector(3)
        if (vehicle <= 0).any():
            raise ln.error(f'vehicle sizes must be > 0, got {vehicle.tolist()}', 'vehicle')
        count = ln.get('count', 1).integer(0, 100)
        min_gap = ln.get('min_gap', 2.0).number(0.0, 50.0)
        period = float(cum[-1]) + (0.0 if closed else OFF_MAP)
        if count * (vehicle[0] + min_gap) > period:
            raise ln.error(f'{count} vehicles of length {vehicle[0]} m with gap {min_gap} m do '
                           f'not fit on a lane of {period:.1f} m', 'count')
        stops = []
        for st in ln.get('stops', []).seq():
            st.mapping(['at', 'signal'])
            group = st.get('signal').string()
            if signals is None or group not in signals.groups:
                known = [] if signals is None else sorted(signals.groups)
                raise st.error(f'unknown signal group {group!r}; groups: {known}', 'signal')
            stops.append((project_on_polyline(pts, cum, st.get('at').vector(2)), group))
        lanes.append(Lane(pts, cum, closed, ln.get('speed').number(0.0, 40.0, lo_open=True),
                          count, vehicle, min_gap, tuple(stops)))
    return tuple(lanes)


def check_signal_conflicts(node: Node, lanes: tuple[Lane, ...], crosswalks, signals) -> None:
    """Vehicles must meet every signalized crosswalk behind a stop line whose green never
    overlaps that crosswalk's walk phase; otherwise raise naming the lane and crosswalk."""
    for li, lane in enumerate(lanes):
        s = np.arange(0.0, lane.cum[-1], 0.25)
        pts, _ = point_at_arclength(lane.points, lane.cum, s)
        hit = np.full(len(s), -1)
        for k, cw in enumerate(crosswalks):
            hit[(hit < 0) & cw.contains(pts)] = k
        for k in np.unique(hit[hit >= 0]):
            cw = crosswalks[k]
            if cw.signal is None:
                continue
            s_in = float(s[np.argmax(hit == k)])
            before = [(st, g) for st, g in lane.stops if st <= s_in]
            if not before:
                raise node.error(f'crosses signalized crosswalk {cw.id!r} with no stop line '
                                 'before it', li)
            group = max(before)[1]
            a, b = signals.groups[group], signals.groups[cw.signal]
            overlap = (np.maximum(a[:, None, 0], b[None, :, 0])
                       < np.minimum(a[:, None, 1], b[None, :, 1]))
            if overlap.any():
                raise node.error(f'vehicle signal {group!r} is green while crosswalk {cw.id!r} '
                                 f'({cw.signal!r}) shows walk', li)


@dataclass(frozen=True, eq=False)
class Vehicles:
    """Every vehicle of an episode in one set of arrays (lane after lane), so that
    ``obstacles_at`` places them all with one pass of array operations."""

    s: np.ndarray  # (T, V) arc length of each vehicle's centre on the TRAFFIC_STEP grid
    period: np.ndarray  # (V,) its lane's period
    end: np.ndarray  # (V,) its lane's on-map length
    first: np.ndarray  # (V,) index of its lane's first point in ``points``
    lanes: tuple[tuple[slice, np.ndarray], ...]  # the vehicles and cumulative lengths of a lane
    points: np.ndarray  # (P, 2) every lane's polyline, one after the other
    cum: np.ndarray  # (P,) each lane's own cumulative arc lengths
    half_extent: np.ndarray  # (V, 2)
    height: np.ndarray  # (V,)
    start: np.ndarray  # (V, 2) its lane's first point
    heading_in: np.ndarray  # (V, 2) unit direction of its lane's first segment
    #: (V,) its lane starts at the map's edge, coming in: off the map it drives the approach
    enters: np.ndarray


def pack_vehicles(lanes: tuple[Lane, ...], lane_s: tuple[np.ndarray, ...],
                  bounds: np.ndarray) -> Vehicles:
    """``Vehicles`` of the lanes with vehicles, their arc lengths ``lane_s``, on a map of
    ``bounds`` (xmin, ymin, xmax, ymax)."""
    used = [(lane, s) for lane, s in zip(lanes, lane_s, strict=True) if lane.count]
    counts = [lane.count for lane, _ in used]
    starts = np.cumsum([0] + [len(lane.points) for lane, _ in used])[:-1]
    cuts = np.cumsum([0, *counts])
    p0 = np.array([lane.points[0] for lane, _ in used]).reshape(-1, 2)
    t0 = np.array([lane.points[1] - lane.points[0] for lane, _ in used]).reshape(-1, 2)
    t0 = t0 / np.linalg.norm(t0, axis=1, keepdims=True)
    back = p0 - 0.5 * t0  # just before the start: off the map for a lane coming in
    enters = ((back < bounds[:2]) | (back > bounds[2:])).any(1)
    return Vehicles(
        s=np.hstack([s for _, s in used]) if used else np.zeros((2, 0)),
        period=np.repeat([lane.period for lane, _ in used], counts),
        end=np.repeat([float(lane.cum[-1]) for lane, _ in used], counts),
        first=np.repeat(starts, counts).astype(np.int64),
        lanes=tuple((slice(cuts[j], cuts[j + 1]), lane.cum) for j, (lane, _) in
                    enumerate(used)),
        points=np.concatenate([lane.points for lane, _ in used]) if used else np.zeros((0, 2)),
        cum=np.concatenate([lane.cum for lane, _ in used]) if used else np.zeros(0),
        half_extent=np.repeat([0.5 * lane.vehicle[:2] for lane, _ in used], counts, axis=0)
        if used else np.zeros((0, 2)),
        height=np.repeat([lane.vehicle[2] for lane, _ in used], counts),
        start=np.repeat(p0, counts, axis=0),
        heading_in=np.repeat(t0, counts, axis=0),
        enters=np.repeat(enters, counts),
    )


@dataclass(frozen=True, eq=False)
class Episode:
    """Seeded dynamic-obstacle plan of one episode (see ``start_episode``)."""

    scenario: Scenario
    seed: int
    lane_s: tuple[np.ndarray, ...]  # per lane (T, count) arc length of each vehicle's centre
    eoa_time: float  # s (inf when the scenario has no EOA obstacle, or it will not appear)
    eoa_ahead: float  # m along the agent route beyond the agent when the obstacle appears
    eoa_center: np.ndarray  # (2,), set by ``place_eoa``
    eoa_yaw: float
    vehicles: Vehicles  # lane_s and the lanes packed (``pack_vehicles``)


def _simulate_lane(lane: Lane, signals: SignalPlan | None, s0: np.ndarray, horizon: float):
    """(T, count) vehicle centre arc lengths on the TRAFFIC_STEP grid, with car following."""
    n_t = int(np.ceil(horizon / TRAFFIC_STEP)) + 2
    times = np.arange(n_t) * TRAFFIC_STEP
    stop_s = np.array([st for st, _ in lane.stops], dtype=np.float64)
    red = np.zeros((n_t, len(lane.stops)), dtype=np.bool_)
    if signals is not None:
        for j, (_, group) in enumerate(lane.stops):
            red[:, j] = ~signals.green_at(group, times)
    return _lane_kernel(s0.astype(np.float64), lane.period, float(lane.vehicle[0]),
                        lane.min_gap, lane.speed * TRAFFIC_STEP, stop_s, red)


@kernel
def _lane_kernel(s0, period, length, min_gap, step, stop_s, red):  # pragma: no cover - numba
    """Constant-speed vehicles on a loop of ``period`` m: each advances ``step`` a tick, at
    most up to ``min_gap`` behind its leader, and holds its front at a stop line while red."""
    n_t, m = red.shape[0], s0.shape[0]
    out = np.empty((n_t, m))
    s = s0.copy()
    adv = np.empty(m)
    order = np.empty(m, dtype=np.int64)
    for k in range(n_t):
        out[k] = s
        order = _argsort_into(s, order)
        for a in range(m):
            adv[a] = step
        if m > 1:
            for r in range(m):
                i, lead = order[r], order[(r + 1) % m]
                gap = (s[lead] - s[i]) % period
                adv[i] = min(adv[i], max(gap - length - min_gap, 0.0))
        for j in range(stop_s.shape[0]):
            if red[k, j]:
                for i in range(m):
                    dist = (stop_s[j] - (s[i] + 0.5 * length)) % period
                    if dist < adv[i]:
                        adv[i] = max(dist - 1e-6, 0.0)
        for i in range(m):
            s[i] = (s[i] + adv[i]) % period
    return out


@kernel
def _argsort_into(a, order):  # pragma: no cover - numba
    """``np.argsort(a)`` in numba, in ``order`` up to 15 items: numba sorts so few by an
    insertion sort from the identity (no partition), here without its allocations."""
    m = a.shape[0]
    if m > 15:
        return np.argsort(a)
    for i in range(m):
        order[i] = i
    for i in range(1, m):
        k, j = order[i], i
        while j > 0 and a[k] < a[order[j - 1]]:
            order[j] = order[j - 1]
            j -= 1
        order[j] = k
    return order


def _on_crosswalk(scenario: Scenario, lane: Lane, s: np.ndarray) -> bool:
    """Whether any of the vehicles at arc lengths ``s`` covers a crosswalk (5 probes each)."""
    if not scenario.crosswalks:
        return False
    probes = (s[:, None] + 0.5 * lane.vehicle[0] * np.linspace(-1, 1, 5)[None]).ravel()
    on_map = (probes >= 0) & (probes <= lane.cum[-1])
    pts, _ = point_at_arclength(lane.points, lane.cum, probes[on_map])
    return bool((scenario.on_crosswalk(pts) >= 0).any())


def start_episode(scenario: Scenario, seed: int) -> Episode:
    """Draw the seeded dynamic-obstacle quantities of one episode and pre-compute vehicles."""
    rng = np.random.default_rng([int(seed), 0x7AFF1C])
    horizon = scenario.time_limit + 1.0
    lane_s = []
    for lane in scenario.lanes:
        period = lane.period
        slot = period / max(lane.count, 1)
        jitter = max(slot - lane.vehicle[0] - lane.min_gap, 0.0)
        for _ in range(START_TRIES):  # no vehicle starts on a crosswalk (people stand there)
            s0 = (rng.uniform(0, period) + slot * np.arange(lane.count)
                  + rng.uniform(0, 1, lane.count) * 0.5 * jitter) % period
            if not _on_crosswalk(scenario, lane, s0):
                break
        lane_s.append(_simulate_lane(lane, scenario.signals, s0, horizon))
    episode = Episode(scenario, int(seed), tuple(lane_s), np.inf, 0.0, np.zeros(2), 0.0,
                      pack_vehicles(scenario.lanes, tuple(lane_s), scenario.bounds))
    if scenario.eoa is None:
        return episode
    eoa_time = float(rng.uniform(*scenario.eoa.appear_time))
    ahead = float(rng.uniform(*scenario.eoa.ahead))
    episode = replace(episode, eoa_time=eoa_time, eoa_ahead=ahead)
    return place_eoa(episode, scenario.agent_route[0])


def place_eoa(episode: Episode, position: np.ndarray) -> Episode:
    """The episode with its EOA obstacle across the agent route, ``eoa_ahead`` metres beyond
    the route point nearest ``position`` (the agent's place when the obstacle appears), at
    most EOA_END_MARGIN before the goal; no obstacle if that leaves less than EOA_MIN_AHEAD
    in front of the agent (it is past every place the obstacle could block)."""
    route = episode.scenario.agent_route
    cum = polyline_arclength(route)
    s_agent = project_on_polyline(route, cum, np.asarray(position, dtype=np.float64))
    s = min(s_agent + episode.eoa_ahead, cum[-1] - EOA_END_MARGIN)
    if s < s_agent + EOA_MIN_AHEAD:
        return replace(episode, eoa_time=np.inf)
    p, tan = point_at_arclength(route, cum, np.array([s]))
    yaw = float(np.arctan2(tan[0, 1], tan[0, 0]) + np.pi / 2)
    return replace(episode, eoa_center=p[0], eoa_yaw=yaw)


def obstacles_at(episode: Episode, t: float) -> DynamicObstacles:
    """Vehicles (M slots: on the map, or off it on the approach) and the EOA obstacle (last
    slot) at t."""
    sc, v = episode.scenario, episode.vehicles
    k = v.period.shape[0]  # vehicles, lane after lane
    has_eoa = sc.eoa is not None
    obs = DynamicObstacles.empty(k + int(has_eoa))
    if k:
        tau = max(float(t), 0.0) / TRAFFIC_STEP
        i = min(int(tau), len(v.s) - 2)
        frac = min(tau - i, 1.0)
        ds = (v.s[i + 1] - v.s[i]) % v.period
        s = (v.s[i] + frac * ds) % v.period
        on, seg = np.empty(k), np.empty(k, dtype=np.int64)
        for lane, cum in v.lanes:
            on[lane], seg[lane] = arclength_segment(cum, s[lane])
        pos, tan = point_on_segment(v.points, v.cum, on, seg + v.first)
        # past the lane's end: on the approach, ``period - s`` m before a lane's start at the
        # map's edge (a lane starting inside the map has none: the vehicle is away)
        away = s > v.end
        coming = away & v.enters
        pos[coming] = v.start[coming] - v.heading_in[coming] * (v.period - s)[coming, None]
        tan[coming] = v.heading_in[coming]
        obs.center[:k] = pos
        obs.yaw[:k] = np.arctan2(tan[:, 1], tan[:, 0])
        obs.half_extent[:k] = v.half_extent
        obs.height[:k] = v.height
        obs.velocity[:k] = tan * (ds / TRAFFIC_STEP)[:, None]
        obs.semantic[:k] = CLASS_ID['vehicle']
        obs.active[:k] = ~away | coming
    if has_eoa:
        obs.center[k] = episode.eoa_center
        obs.yaw[k] = episode.eoa_yaw
        obs.half_extent[k] = 0.5 * sc.eoa.size[:2]
        obs.height[k] = sc.eoa.size[2]
        obs.semantic[k] = CLASS_ID['obstacle']
        obs.active[k] = t >= episode.eoa_time
    return obs


def crossing_allowed(scenario: Scenario, t: float) -> np.ndarray:
    """(C,) bool per crosswalk: True when pedestrians may enter it (unsignalized: always)."""
    sig = scenario.signals
    return np.array(
        [cw.signal is None or (sig is not None and sig.green(cw.signal, t))
         for cw in scenario.crosswalks], dtype=bool)


def closed_crosswalk_walls(scenario: Scenario, t: float) -> np.ndarray:
    """(G, 2, 2) gate segments of the crosswalks pedestrians may not enter at t."""
    allowed = crossing_allowed(scenario, t)
    gates = [cw.gates for cw, ok in zip(scenario.crosswalks, allowed, strict=True) if not ok]
    return np.concatenate(gates) if gates else np.zeros((0, 2, 2))
