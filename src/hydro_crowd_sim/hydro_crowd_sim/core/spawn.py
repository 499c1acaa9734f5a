"""Spawning pedestrians at a density without overlap, with routes; respawning them.

Density rho is pedestrians per m^2 of walkable area: n = round(rho * S_ped) (paper Sec.
IV-B). Road worlds use a jittered grid: sites at spacing s = sqrt(A_inner / n) over S_ped
eroded by the largest box's circumradius (so every box lies inside S_ped at any yaw) and
off the crosswalks closed at t = 0; n sites are drawn without replacement, each moved by at
most s/2 - r_i. Neighbouring sites are then tested as oriented boxes (separating axes); an
overlapping pair turns to the grid axes, where boxes no wider than the spacing cannot
overlap. The smallest spacing is the widest rest box, which sets the most pedestrians that
fit; a larger n is an error naming both. All vectorized: 2000 pedestrians in a few tens of
milliseconds.

Routes follow the walk graph: the nearest visible node, then the shortest path to a random
portal (weighted), each waypoint moved within its node's jitter radius. Open-space scenarios
draw starts and goals as CrowdNav does, rejecting overlapping candidates.
"""

from __future__ import annotations

import functools
import math
from typing import TYPE_CHECKING

import numpy as np

from .collision import _sat
from .geometry2d import obb_overlap
from .jit import kernel
from .state import CrowdData
from .traffic import crossing_allowed

if TYPE_CHECKING:
    from .scenario_types import Scenario

GRID_AXES = np.array([0.0, 0.5 * np.pi, np.pi, -0.5 * np.pi])
CANDIDATES = 64  # per respawned pedestrian
OPEN_ATTEMPTS = 200  # candidate draws per pedestrian in open space
SPACING_MARGIN = 0.01  # m added to the widest box for the smallest grid spacing
KEEP_CLEAR_RADIUS = 1.5  # m around keep_clear points (the agent) when respawning


def pedestrian_count(scenario: Scenario, density: float | None, n: int | None = None) -> int:
    """n = round(density * S_ped); open space falls back to its CrowdNav N."""
    if n is not None:
        if n < 0:
            raise ValueError(f'number of pedestrians must be >= 0, got {n}')
        return int(n)
    if density is None:
        if scenario.default_n:
            return scenario.default_n
        raise ValueError(f'{scenario.name}: give a density (pedestrians per m^2)')
    if not np.isfinite(density) or density < 0:
        raise ValueError(f'density must be a finite number >= 0, got {density}')
    return round(float(density) * scenario.walkable_area)


def draw_bodies(scenario: Scenario, n: int, rng: np.random.Generator):
    """Rest boxes (n, 3) and desired speeds (n,) from the scenario's pedestrian ranges."""
    spec = scenario.pedestrians
    box = np.stack([rng.uniform(*spec.depth, n), rng.uniform(*spec.width, n),
                    rng.uniform(*spec.height, n)], axis=1)
    return box, rng.uniform(*spec.speed, n)


def spawn_crowd(
    scenario: Scenario,
    density: float | None,
    rng: np.random.Generator,
    max_waypoints: int = 8,
    n: int | None = None,
) -> CrowdData:
    """A crowd of round(density * S_ped) (or ``n``) non-overlapping pedestrians with routes."""
    if scenario.crowd_layout == 'replay':
        return scenario.replay.crowd(max_waypoints)
    count = pedestrian_count(scenario, density, n)
    crowd = CrowdData.empty(count, max_waypoints)
    if count == 0:
        return crowd
    box, speed = draw_bodies(scenario, count, rng)
    if scenario.crowd_layout == 'graph':
        pos, yaw, wps, lens = _spawn_on_grid(scenario, box, rng, max_waypoints, density)
    else:
        pos, yaw, wps, lens = _spawn_open(scenario, box, rng, max_waypoints)
    crowd.position[:] = pos
    crowd.yaw[:] = yaw
    crowd.box[:] = box
    crowd.rest_box[:] = box
    crowd.desired_speed[:] = speed
    crowd.gait_phase[:] = rng.uniform(0, 2 * np.pi, count)
    crowd.waypoints[:] = wps
    crowd.route_len[:] = lens
    crowd.track_id[:] = np.arange(count)
    crowd.active[:] = True
    return crowd


def standable(scenario: Scenario, pts: np.ndarray, t: float) -> np.ndarray:
    """(N,) bool: a pedestrian box of any yaw centred there lies on S_ped, and not on a
    crosswalk closed at time t."""
    row, col, inside = scenario.label_map.cells(pts)
    ok = inside & scenario.spawn_mask[row, col]
    if scenario.crosswalks:
        closed = ~crossing_allowed(scenario, t)
        on_cw = scenario.on_crosswalk(pts)
        ok &= ~((on_cw >= 0) & closed[np.maximum(on_cw, 0)])
    return ok


def _grid_sites(scenario: Scenario, spacing: float, offset: np.ndarray):
    """Integer grid indices (M, 2) and centres (M, 2) of the standable grid sites at t = 0."""
    x0, y0, x1, y1 = scenario.bounds
    gx = np.arange(int((x1 - x0 - offset[0]) / spacing) + 1)
    gy = np.arange(int((y1 - y0 - offset[1]) / spacing) + 1)
    ij = np.stack(np.meshgrid(gx, gy, indexing='ij'), -1).reshape(-1, 2)
    pts = np.array([x0, y0]) + offset + ij * spacing
    keep = standable(scenario, pts, 0.0)
    return ij[keep], pts[keep]


def _spawn_on_grid(scenario, box, rng, max_waypoints, density):
    n = len(box)
    area_inner = float(scenario.spawn_mask.sum()) * scenario.label_map.resolution**2
    s_min = scenario.pedestrians.width[1] + SPACING_MARGIN
    offset = rng.uniform(0.0, 1.0, 2)
    cap_ij, _ = _grid_sites(scenario, s_min, offset * s_min)
    if n > len(cap_ij):
        rho = 'the request' if density is None else f'density {density}'
        raise ValueError(
            f'{scenario.name}: {rho} needs {n} pedestrians on S_ped = '
            f'{scenario.walkable_area:.1f} m^2, but at most {len(cap_ij)} fit without overlap '
            f'(max density {len(cap_ij) / scenario.walkable_area:.2f} per m^2)')
    spacing = max(np.sqrt(area_inner / n), s_min)
    for _ in range(60):
        ij, sites = _grid_sites(scenario, spacing, offset * spacing)
        if len(sites) >= n:
            break
        spacing = max(s_min, spacing * min(0.98, np.sqrt(max(len(sites), 1) / n)))
    else:  # pragma: no cover - the capacity check above guarantees the s_min grid fits
        raise RuntimeError('grid spacing search did not converge')
    pick = rng.permutation(len(sites))[:n]
    ij, pos = ij[pick], sites[pick].copy()
    radius = 0.5 * np.hypot(box[:, 0], box[:, 1])
    amp = np.maximum(0.5 * spacing - radius, 0.0)[:, None]
    moved = pos + rng.uniform(-1, 1, (n, 2)) * amp
    ok = standable(scenario, moved, 0.0)
    pos[ok] = moved[ok]
    wps, lens = graph_routes(scenario, pos, rng, max_waypoints)
    yaw = _heading_to(pos, wps) + rng.normal(0.0, 0.15, n)
    _separate_neighbours(ij, pos, yaw, box)
    return pos, yaw, wps, lens


def _separate_neighbours(ij, pos, yaw, box) -> None:
    """Turn overlapping neighbours (oriented boxes) to the nearest grid axis, in place."""
    key = ij[:, 0] * 1_000_003 + ij[:, 1]
    order = np.argsort(key)
    skey = key[order]
    pairs = []
    for dx, dy in ((1, 0), (0, 1), (1, 1), (1, -1)):
        k = np.searchsorted(skey, key + dx * 1_000_003 + dy)
        k = np.minimum(k, len(skey) - 1)
        hit = skey[k] == key + dx * 1_000_003 + dy
        pairs.append(np.stack([np.nonzero(hit)[0], order[k[hit]]], 1))
    pairs = np.concatenate(pairs)
    half = 0.5 * box[:, :2]
    for _ in range(len(GRID_AXES) + 4):
        a, b = pairs[:, 0], pairs[:, 1]
        bad = obb_overlap(pos[a], yaw[a], half[a], pos[b], yaw[b], half[b])
        if not bad.any():
            return
        who = np.unique(pairs[bad].ravel())
        diff = np.abs((yaw[who, None] - GRID_AXES[None] + np.pi) % (2 * np.pi) - np.pi)
        yaw[who] = GRID_AXES[np.argmin(diff, axis=1)]
    raise RuntimeError('overlap repair did not converge')  # pragma: no cover


def _heading_to(pos: np.ndarray, wps: np.ndarray) -> np.ndarray:
    """Yaw towards the first waypoint at least 0.3 m away (else the last one)."""
    d = wps - pos[:, None, :]
    far = np.linalg.norm(d, axis=2) > 0.3
    k = np.where(far.any(1), far.argmax(1), wps.shape[1] - 1)
    v = d[np.arange(len(pos)), k]
    return np.arctan2(v[:, 1], v[:, 0])


def _segments_walkable(scenario: Scenario, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n,) bool: the straight legs a -> b (n, 2 each) stay on S_ped: samples one cell apart
    all fall in ``sight_mask`` (S_ped eroded by a cell), so no corner is clipped between."""
    lm = scenario.label_map
    steps = int(np.ceil(np.linalg.norm(b - a, axis=1).max(initial=0.0) / lm.resolution)) + 2
    return _samples_on_mask((a - lm.origin).astype(np.float32), (b - a).astype(np.float32),
                            _leg_fractions(steps), np.float32(lm.resolution),
                            scenario.sight_mask)  # fmt: skip


@functools.lru_cache(maxsize=256)
def _leg_fractions(steps: int) -> np.ndarray:
    """``steps`` fractions 0 .. 1 of a leg (float32, read-only: shared by the calls)."""
    t = np.linspace(0.0, 1.0, steps, dtype=np.float32)
    t.flags.writeable = False
    return t


@kernel
def _samples_on_mask(start, leg, t, resolution, mask):
    """(n,) bool: every point start + t_k leg (float32, map frame) lies on a True cell."""
    h, w = mask.shape
    out = np.ones(start.shape[0], dtype=np.bool_)
    for i in range(start.shape[0]):
        for k in range(t.shape[0]):
            cx = int(np.floor((start[i, 0] + t[k] * leg[i, 0]) / resolution))
            cy = int(np.floor((start[i, 1] + t[k] * leg[i, 1]) / resolution))
            if cx < 0 or cx >= w or cy < 0 or cy >= h or not mask[cy, cx]:
                out[i] = False
                break
    return out


def graph_routes(scenario: Scenario, starts: np.ndarray, rng: np.random.Generator,
                 max_waypoints: int):
    """Waypoints (n, K, 2) and route lengths (n,) over the walk graph.

    From the nearest node the start sees to a random portal (``portal_weights``) along the
    shortest path, string-pulled: a node is skipped when the next-but-one is in clear sight
    with room for the jitter (``WalkGraph.visible``). Each pedestrian keeps one lateral
    offset (a point of the unit disc, times each node's jitter radius), so people walk in
    parallel lanes instead of zig-zagging (no offset when the start would not see its first
    waypoint); the first waypoint is dropped when the start already sees the second.
    Routes longer than K are cut (``respawn`` continues them)."""
    g = scenario.walk_graph
    n, v = len(starts), len(g.nodes)
    rows = np.arange(n)
    d = np.linalg.norm(starts[:, None, :] - g.nodes[None], axis=2)
    cand = np.argsort(d, axis=1)[:, : min(4, v)]
    seen = np.stack([_segments_walkable(scenario, starts, g.nodes[cand[:, j]])
                     for j in range(cand.shape[1])], 1)
    start_nodes = cand[rows, np.where(seen.any(1), seen.argmax(1), 0)]
    portals = g.portals
    dest = portals[rng.choice(len(portals), n, p=g.portal_p)]
    same = dest == start_nodes
    if same.any():  # already at the drawn portal: go to another one
        p_other = np.where(portals[None, :] == start_nodes[same][:, None], 0.0, g.portal_p[None])
        cum = np.cumsum(p_other, axis=1)
        u = rng.uniform(0, 1, same.sum()) * cum[:, -1]
        dest[same] = portals[np.minimum((cum < u[:, None]).sum(1), len(portals) - 1)]
    nodes, n_pulled = pulled_paths(start_nodes.astype(np.int64), dest.astype(np.int64),
                                   g.next_hop, g.visible)
    ang = rng.uniform(0, 2 * np.pi, n)
    offset = np.stack([np.cos(ang), np.sin(ang)], 1) * np.sqrt(rng.uniform(0, 1, n))[:, None]
    wps = g.nodes[nodes] + g.jitter[nodes][..., None] * offset[:, None, :]
    blind = ~_segments_walkable(scenario, starts, wps[:, 0])  # the start sees the node only
    wps[blind] = g.nodes[nodes[blind]]
    skip = (n_pulled > 1) & _segments_walkable(scenario, starts, wps[:, min(1, wps.shape[1] - 1)])
    wps[skip, :-1] = wps[skip, 1:]
    n_pulled = n_pulled - skip
    lens = np.minimum(n_pulled, max_waypoints)
    k = np.minimum(np.arange(max_waypoints)[None], (lens - 1)[:, None])
    return wps[rows[:, None], np.minimum(k, wps.shape[1] - 1)], lens


@kernel
def pulled_paths(start, dest, next_hop, visible):
    """String-pulled shortest paths: node indices (n, P) and counts (n,) of the paths from
    ``start`` to ``dest`` (n,) over ``next_hop`` (V, V), each node followed by the farthest
    later node of its shortest path that it sees (``visible``; at least the next one); rows
    shorter than the longest are padded with their last node."""
    n = start.shape[0]
    lens = np.ones(n, dtype=np.int64)  # nodes of each full shortest path
    for r in range(n):
        node = start[r]
        while node != dest[r]:
            node = next_hop[node, dest[r]]
            lens[r] += 1
    seq = np.empty((n, max(lens.max(), 1) if n else 1), dtype=np.int64)
    n_pulled = np.ones(n, dtype=np.int64)
    for r in range(n):
        seq[r, 0] = start[r]
        for k in range(1, lens[r]):
            seq[r, k] = next_hop[seq[r, k - 1], dest[r]]
        idx = 0  # pulled in place: seq[r, :n_pulled[r]] (never past idx) is the pulled path
        while idx < lens[r] - 1:
            far = idx + 1
            for c in range(lens[r] - 1, idx + 1, -1):
                if visible[seq[r, idx], seq[r, c]]:
                    far = c
                    break
            idx = far
            seq[r, n_pulled[r]] = seq[r, idx]
            n_pulled[r] += 1
    out = np.empty((n, max(n_pulled.max(), 1) if n else 1), dtype=np.int64)
    for r in range(n):
        for k in range(out.shape[1]):
            out[r, k] = seq[r, min(k, n_pulled[r] - 1)]
    return out, n_pulled


def _open_candidates(scenario: Scenario, m: int, rng: np.random.Generator):
    """``m`` CrowdNav start and goal candidates, (m, 2) each."""
    size = scenario.open_space_size
    if scenario.crowd_layout == 'circle':
        ang = rng.uniform(0, 2 * np.pi, m)
        noise = rng.uniform(-0.5, 0.5, (m, 2))  # CrowdNav: (rand - 0.5) * v_pref, v_pref = 1
        start = size * np.stack([np.cos(ang), np.sin(ang)], 1) + noise
        return start, -start
    sign = np.where(rng.uniform(0, 1, m) < 0.5, -1.0, 1.0)
    start = np.stack([rng.uniform(0, 1, m) * size * 0.5 * sign,
                      (rng.uniform(0, 1, m) - 0.5) * size], 1)
    goal = np.stack([rng.uniform(0, 1, m) * size * 0.5 * -sign,
                     (rng.uniform(0, 1, m) - 0.5) * size], 1)
    return start, goal


def _spawn_open(scenario, box, rng, max_waypoints):
    """CrowdNav-style sequential rejection: a start box must not overlap the boxes placed so
    far, and start and goal keep clear of the others' goals and of the robot's start/goal."""
    n = len(box)
    half = 0.5 * box[:, :2]
    radius = np.hypot(half[:, 0], half[:, 1])
    robot = np.stack([scenario.agent_start[:2], scenario.agent_goal])
    robot_r = 0.5 * float(np.hypot(0.3, 0.5))
    pos, goal, yaw = np.zeros((n, 2)), np.zeros((n, 2)), np.zeros(n)
    for i in range(n):
        s, g = _open_candidates(scenario, OPEN_ATTEMPTS, rng)
        y = np.arctan2(g[:, 1] - s[:, 1], g[:, 0] - s[:, 0])
        ok = np.ones(OPEN_ATTEMPTS, bool)
        for pt in robot:
            ok &= np.linalg.norm(s - pt, axis=1) > radius[i] + robot_r
            ok &= np.linalg.norm(g - pt, axis=1) > radius[i] + robot_r
        if i:
            ok &= ~obb_overlap(s[:, None], y[:, None], half[i][None, None], pos[None, :i],
                               yaw[None, :i], half[None, :i]).any(1)
            ok &= (np.linalg.norm(g[:, None] - goal[None, :i], axis=2)
                   > radius[i] + radius[None, :i]).all(1)
        if not ok.any():
            raise ValueError(
                f'{scenario.name}: cannot place pedestrian {i + 1} of {n} without overlap; at '
                f'most about {i} fit (size {scenario.open_space_size} m)')
        k = int(np.argmax(ok))
        pos[i], goal[i], yaw[i] = s[k], g[k], y[k]
    wps = np.repeat(goal[:, None, :], max_waypoints, axis=1)
    return pos, yaw, wps, np.ones(n, dtype=np.int64)


def respawn(
    scenario: Scenario,
    crowd: CrowdData,
    rng: np.random.Generator,
    t: float,
    keep_clear: np.ndarray | None = None,
) -> np.ndarray:
    """Respawn, in place, the reactive slots that finished their route, left the bounds, or
    are inactive; return their indices. Graph worlds: a route that ended short of a portal
    (truncated to K waypoints) continues from where the pedestrian stands, same track id;
    everyone else re-enters as a new person (new box, speed and track id) at a free spot,
    portals first, never on a crosswalk closed at ``t`` and at least 1.5 m from the
    ``keep_clear`` points (e.g. the agent). A slot with no free spot stays inactive."""
    if scenario.crowd_layout == 'replay' or crowd.n == 0:
        return np.zeros(0, dtype=np.int64)
    x0, y0, x1, y1 = scenario.bounds
    p = crowd.position
    outside = (p[:, 0] < x0) | (p[:, 0] > x1) | (p[:, 1] < y0) | (p[:, 1] > y1)
    done = crowd.reactive & (~crowd.active | outside | (crowd.route_index >= crowd.route_len))
    idx = np.nonzero(done)[0]
    if len(idx) == 0:
        return idx
    k_max = crowd.waypoints.shape[1]
    renew = idx
    if scenario.crowd_layout == 'graph':
        g = scenario.walk_graph
        last = crowd.waypoints[idx, np.maximum(crowd.route_len[idx] - 1, 0)]
        gap = np.linalg.norm(last[:, None] - g.nodes[g.portals][None], axis=2)
        at_portal = (gap <= g.jitter[g.portals][None] + 1e-6).any(1)
        cont = crowd.active[idx] & ~outside[idx] & ~at_portal
        if cont.any():
            c = idx[cont]
            wps, lens = graph_routes(scenario, p[c], rng, k_max)
            crowd.waypoints[c], crowd.route_len[c], crowd.route_index[c] = wps, lens, 0
        renew = idx[~cont]
    for i in renew:
        _renew_one(scenario, crowd, int(i), rng, t, keep_clear)
    return idx


def _renew_one(scenario, crowd, i, rng, t, keep_clear) -> None:
    box, speed = draw_bodies(scenario, 1, rng)
    half = 0.5 * box[0, :2]
    k_max = crowd.waypoints.shape[1]
    goals = None
    if scenario.crowd_layout == 'graph':
        g = scenario.walk_graph
        n_portal = CANDIDATES // 2
        which = g.portals[rng.integers(0, len(g.portals), n_portal)]
        ang = rng.uniform(0, 2 * np.pi, n_portal)
        rad = g.jitter[which] * np.sqrt(rng.uniform(0, 1, n_portal))
        at_portal = g.nodes[which] + np.stack([np.cos(ang), np.sin(ang)], 1) * rad[:, None]
        cells = scenario.spawn_cells
        anywhere = cells[rng.integers(0, len(cells), CANDIDATES - n_portal)]
        # where the leaving person stands first: someone else enters right there
        cand = np.concatenate([crowd.position[i : i + 1], at_portal, anywhere])
        ok = standable(scenario, cand, t)
    else:
        cand, goals = _open_candidates(scenario, CANDIDATES, rng)
        ok = np.ones(len(cand), bool)
    others = np.nonzero(crowd.active & (np.arange(crowd.n) != i))[0]
    if keep_clear is not None and len(keep_clear):
        kc = np.asarray(keep_clear, dtype=np.float64).reshape(-1, 2)
        ok &= (np.linalg.norm(cand[:, None] - kc[None], axis=2) > KEEP_CLEAR_RADIUS).all(1)
    crowd.active[i] = False
    k = _first_free(cand, ok, half, crowd, others)
    if k < 0:
        return
    pos = cand[k : k + 1]
    if goals is None:
        wps, lens = graph_routes(scenario, pos, rng, k_max)
    else:
        wps, lens = np.repeat(goals[k][None, None], k_max, axis=1), np.ones(1, np.int64)
    yaw = _heading_to(pos, wps)[0]
    if len(others) and not _fits(pos[0], yaw, half, crowd, others):
        yaw = 0.0  # the box was tested at yaw 0
    crowd.position[i] = pos[0]
    crowd.velocity[i] = 0.0
    crowd.yaw[i] = yaw
    crowd.yaw_rate[i] = 0.0
    crowd.box[i] = crowd.rest_box[i] = box[0]
    crowd.desired_speed[i] = speed[0]
    crowd.gait_phase[i] = rng.uniform(0, 2 * np.pi)
    crowd.waypoints[i], crowd.route_len[i], crowd.route_index[i] = wps[0], lens[0], 0
    crowd.track_id[i] = int(crowd.track_id.max()) + 1
    crowd.active[i] = True


def _first_free(cand, ok, half, crowd, others) -> int:
    """Index of the first candidate with ``ok`` where a box ``half`` at yaw 0 overlaps none of
    the ``others`` pedestrians, or -1 (candidates are tested in order, only until one fits)."""
    return _first_fitting(cand, ok, 0.0, half, crowd.position[others], crowd.yaw[others],
                          0.5 * crowd.box[others, :2])  # fmt: skip


def _fits(pos, yaw, half, crowd, others) -> bool:
    """The box (pos, yaw, half) overlaps none of the ``others`` pedestrians."""
    return _first_fitting(pos[None], np.ones(1, dtype=bool), yaw, half, crowd.position[others],
                          crowd.yaw[others], 0.5 * crowd.box[others, :2]) == 0  # fmt: skip


@kernel
def _first_fitting(cand, ok, yaw, half, pos_o, yaw_o, half_o) -> int:
    """First k with ``ok[k]`` where the box (cand[k], yaw, half) overlaps none of the boxes
    (pos_o, yaw_o, half_o), or -1: the separating-axis test (touching counts as overlap, as
    in ``geometry2d.obb_overlap``), only for boxes whose circumcircles meet."""
    c1, s1 = math.cos(yaw), math.sin(yaw)
    r1 = math.hypot(half[0], half[1])
    for k in range(cand.shape[0]):
        if not ok[k]:
            continue
        free = True
        for j in range(pos_o.shape[0]):
            dx, dy = pos_o[j, 0] - cand[k, 0], pos_o[j, 1] - cand[k, 1]
            # r1 + hx + hy bounds the circumradii's sum: a coordinate beyond it puts the
            # circles apart without a hypot (the test below would skip the pair too)
            bound = r1 + half_o[j, 0] + half_o[j, 1]
            if abs(dx) > bound or abs(dy) > bound:
                continue
            if math.hypot(dx, dy) > r1 + math.hypot(half_o[j, 0], half_o[j, 1]):
                continue
            sep = _sat(cand[k, 0], cand[k, 1], c1, s1, half[0], half[1], pos_o[j, 0],
                       pos_o[j, 1], math.cos(yaw_o[j]), math.sin(yaw_o[j]), half_o[j, 0],
                       half_o[j, 1])[0]  # fmt: skip
            if sep <= 0.0:  # touching counts
                free = False
                break
        if free:
            return k
    return -1
