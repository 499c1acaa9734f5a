"""Density spawning without overlap (oriented boxes), routes, respawn, open space."""

from __future__ import annotations

import numpy as np
import pytest

from hydro_crowd_sim.core import spawn
from hydro_crowd_sim.core.geometry2d import box_corners, obb_overlap
from hydro_crowd_sim.core.scenario import build_scenario, respawn, spawn_crowd


def overlapping_pairs(crowd) -> np.ndarray:
    """All (i, j) pairs of active pedestrians whose oriented boxes overlap."""
    idx = np.nonzero(crowd.active)[0]
    p = crowd.position[idx]
    r = 0.5 * np.hypot(crowd.box[idx, 0], crowd.box[idx, 1])
    d = np.linalg.norm(p[:, None] - p[None], axis=2)
    i, j = np.nonzero(np.triu(d < r[:, None] + r[None], k=1))
    half = 0.5 * crowd.box[idx, :2]
    hit = obb_overlap(p[i], crowd.yaw[idx][i], half[i], p[j], crowd.yaw[idx][j], half[j])
    return np.stack([idx[i[hit]], idx[j[hit]]], 1)


@pytest.fixture(scope='module')
def si():
    return build_scenario(1, 'SI')


def test_obb_overlap_hand_worked_cases():
    h = np.array([0.5, 0.25])  # a 1.0 x 0.5 box
    c0 = np.zeros(2)
    cases = [  # (centre of the second box, its yaw, overlap?)
        ([0.99, 0.0], 0.0, True), ([1.01, 0.0], 0.0, False),  # end to end
        ([0.0, 0.49], 0.0, True), ([0.0, 0.51], 0.0, False),  # side by side
        ([0.0, 0.70], np.pi / 2, True),  # T: a standing box reaches 0.5 down, gap 0.20
        ([0.0, 0.76], np.pi / 2, False),
        # rotated 45 degrees, corner towards the first box's end: reach 0.75*cos45+0.25*sin45
        ([0.5 + 0.5303 + 0.01, 0.0], np.pi / 4, False),
        ([0.5 + 0.5303 - 0.01, 0.0], np.pi / 4, True),
    ]
    for c1, yaw, expected in cases:
        assert bool(obb_overlap(c0, 0.0, h, np.array(c1), yaw, h)) is expected, (c1, yaw)


@pytest.mark.parametrize('rho', [0.5, 1.0, 1.5, 2.0])
def test_density_count_and_no_overlap(si, rho):
    crowd = spawn_crowd(si, rho, np.random.default_rng(1))
    assert crowd.n == round(rho * si.walkable_area)
    assert crowd.active.all() and crowd.reactive.all()
    assert len(overlapping_pairs(crowd)) == 0
    corners = box_corners(crowd.position, crowd.yaw, 0.5 * crowd.box[:, :2]).reshape(-1, 2)
    assert si.label_map.is_walkable(corners).all()  # every box lies on S_ped
    assert len(np.unique(crowd.track_id)) == crowd.n


def test_beyond_two_per_m2_and_too_dense(si):
    crowd = spawn_crowd(si, 2.25, np.random.default_rng(2))
    assert len(overlapping_pairs(crowd)) == 0
    with pytest.raises(ValueError) as info:
        spawn_crowd(si, 6.0, np.random.default_rng(2))
    msg = str(info.value)
    assert 'density 6.0' in msg and 'at most' in msg and 'max density' in msg


def test_bad_density_values(si):
    for bad in (-0.1, float('nan')):
        with pytest.raises(ValueError, match='density'):
            spawn_crowd(si, bad, np.random.default_rng(0))


def test_two_thousand_pedestrians(si):
    sc = build_scenario(3, 'RAB')
    crowd = spawn_crowd(sc, None, np.random.default_rng(3), n=2000)
    assert crowd.n == 2000 and len(overlapping_pairs(crowd)) == 0


def test_same_seed_same_crowd(si):
    a = spawn_crowd(si, 1.0, np.random.default_rng(7))
    b = spawn_crowd(si, 1.0, np.random.default_rng(7))
    c = spawn_crowd(si, 1.0, np.random.default_rng(8))
    for k, v in a.__dict__.items():
        assert np.array_equal(v, b.__dict__[k]), k
    assert not np.array_equal(a.position, c.position)


def test_routes_over_sidewalks_and_crosswalks(si):
    crowd = spawn_crowd(si, 1.0, np.random.default_rng(4))
    g = si.walk_graph
    k = crowd.waypoints.shape[1]
    assert ((crowd.route_len >= 1) & (crowd.route_len <= k)).all()
    assert si.label_map.is_walkable(crowd.waypoints.reshape(-1, 2)).all()
    full = crowd.route_len < k  # not truncated: ends within a portal's jitter disc
    last = crowd.waypoints[np.arange(crowd.n), crowd.route_len - 1][full]
    gap = np.linalg.norm(last[:, None] - g.nodes[g.portals][None], axis=2)
    assert (gap <= g.jitter[g.portals][None] + 1e-9).any(1).all()
    crossing = np.zeros(crowd.n, bool)
    for j in range(k - 1):
        mid = 0.5 * (crowd.waypoints[:, j] + crowd.waypoints[:, j + 1])
        crossing |= si.on_crosswalk(mid) >= 0
    assert crossing.mean() > 0.2  # many routes cross the road


@pytest.mark.parametrize('env, path_type', [(1, 'SI'), (2, 'RAB'), (3, 'EOA'), (2, 'LANE')])
def test_every_leg_of_every_route_stays_on_s_ped(env, path_type):
    sc = build_scenario(env, path_type)
    crowd = spawn_crowd(sc, 1.0, np.random.default_rng(11))
    legs = np.concatenate([crowd.position[:, None], crowd.waypoints], axis=1)
    t = np.linspace(0, 1, 200)[None, None, :, None]
    pts = legs[:, :-1, None] + t * (legs[:, 1:] - legs[:, :-1])[:, :, None]
    assert sc.label_map.is_walkable(pts.reshape(-1, 2)).all()
    # string-pulled: no waypoint doubles back within a metre of the previous one
    step = np.linalg.norm(np.diff(crowd.waypoints, axis=1), axis=2)
    real = np.arange(step.shape[1])[None] < (crowd.route_len - 1)[:, None]
    assert (step[real] > 0.5).mean() > 0.95


def test_pulled_paths_by_hand():
    # a line 0 - 1 - 2 - 3 - 4; node 0 sees 2 (not 3 or 4), 2 sees 4
    v = 5
    next_hop = np.array([[j if j == i else i + np.sign(j - i) for j in range(v)]
                         for i in range(v)])
    visible = np.eye(v, k=1, dtype=bool) | np.eye(v, k=-1, dtype=bool)
    visible[0, 2] = visible[2, 4] = True
    nodes, counts = spawn.pulled_paths(np.array([0, 3, 1]), np.array([4, 4, 1]), next_hop, visible)
    assert nodes.tolist() == [[0, 2, 4], [3, 4, 4], [1, 1, 1]]
    assert counts.tolist() == [3, 2, 1]


def test_lane_counter_flow_weights():
    sc = build_scenario(1, 'LANE')
    crowd = spawn_crowd(sc, 1.0, np.random.default_rng(5))
    last = crowd.waypoints[np.arange(crowd.n), crowd.route_len - 1, 0]
    west = (last < 0).mean()  # against the agent, who walks east
    assert 0.55 < west < 0.8


def test_respawn_holds_density_with_new_ids(si):
    rng = np.random.default_rng(6)
    crowd = spawn_crowd(si, 1.5, rng)
    n = crowd.n
    done = np.arange(0, n, 7)
    crowd.route_index[done] = crowd.route_len[done]
    old_max = crowd.track_id.max()
    agent = np.array([[0.0, 9.0]])
    out = respawn(si, crowd, rng, 0.0, keep_clear=agent)
    assert np.array_equal(out, done)
    assert crowd.active.all()
    assert (crowd.route_index[done] == 0).all()
    renewed = done[crowd.track_id[done] > old_max]
    assert len(renewed) > 0 and len(np.unique(crowd.track_id)) == n
    moved = np.linalg.norm(crowd.position[renewed] - agent, axis=1)
    assert (moved > 1.5).all()
    assert len(overlapping_pairs(crowd)) == 0


def test_respawn_never_on_a_closed_crosswalk(si):
    rng = np.random.default_rng(9)
    crowd = spawn_crowd(si, 0.3, rng)
    crowd.active[:] = False  # everyone re-enters
    t = 1.0  # N/S walk, E/W closed
    respawn(si, crowd, rng, t)
    on = si.on_crosswalk(crowd.position[crowd.active])
    closed_ids = {k for k, cw in enumerate(si.crosswalks) if cw.id in ('E', 'W')}
    assert not set(on.tolist()) & closed_ids


def test_respawn_leaves_replayed_slots_alone(si):
    crowd = spawn_crowd(si, 0.2, np.random.default_rng(0))
    crowd.reactive[:5] = False
    crowd.active[:5] = False
    respawn(si, crowd, np.random.default_rng(1), 0.0)
    assert not crowd.active[:5].any()


def test_circle_crossing_conventions():
    sc = build_scenario('open', 'circle', n_pedestrians=10)
    crowd = spawn_crowd(sc, None, np.random.default_rng(0))
    assert crowd.n == 10
    r = np.linalg.norm(crowd.position, axis=1)
    assert ((r > 4.0 - 0.75) & (r < 4.0 + 0.75)).all()
    goal = crowd.waypoints[:, 0]
    assert np.allclose(goal, -crowd.position)
    assert np.allclose(sc.agent_start[:2], [0, -4]) and np.allclose(sc.agent_goal, [0, 4])
    assert len(overlapping_pairs(crowd)) == 0
    assert sc.walkable_area == pytest.approx(12.0**2)


def test_square_crossing_conventions():
    sc = build_scenario('open', 'square', n_pedestrians=20)
    crowd = spawn_crowd(sc, None, np.random.default_rng(0))
    goal = crowd.waypoints[:, 0]
    assert (np.abs(crowd.position) <= 5.0 + 1e-9).all() and (np.abs(goal) <= 5.0 + 1e-9).all()
    assert (np.sign(crowd.position[:, 0]) != np.sign(goal[:, 0])).all()
    assert len(overlapping_pairs(crowd)) == 0


def test_open_space_density_and_capacity():
    sc = build_scenario('open', 'circle')
    assert spawn_crowd(sc, 0.1, np.random.default_rng(0)).n == round(0.1 * 144)
    with pytest.raises(ValueError, match='at most about'):
        spawn_crowd(sc, None, np.random.default_rng(0), n=400)


def test_open_space_respawn():
    sc = build_scenario('open', 'circle', n_pedestrians=8)
    rng = np.random.default_rng(1)
    crowd = spawn_crowd(sc, None, rng)
    crowd.route_index[:3] = 1
    respawn(sc, crowd, rng, 0.0)
    assert crowd.active.all() and (crowd.track_id[:3] >= 8).all()
    assert np.allclose(crowd.waypoints[:3, 0], -crowd.position[:3])


def test_free_spot_search_agrees_with_the_separating_axis_test():
    rng = np.random.default_rng(3)
    crowd = type('Crowd', (), {})()
    half = np.array([0.14, 0.24])
    for _ in range(400):
        m = int(rng.integers(1, 30))
        crowd.position, crowd.yaw = rng.uniform(0, 3, (m, 2)), rng.uniform(-3, 3, m)
        crowd.box = np.column_stack([rng.uniform(0.2, 0.35, m), rng.uniform(0.4, 0.55, m),
                                     np.ones(m)])  # fmt: skip
        cand, ok, yaw = rng.uniform(0, 3, (12, 2)), rng.random(12) < 0.8, rng.uniform(-3, 3)
        free = [not obb_overlap(c[None], np.array([yaw]), half[None], crowd.position,
                                crowd.yaw, 0.5 * crowd.box[:, :2]).any() for c in cand]  # fmt: skip
        assert spawn._fits(cand[0], yaw, half, crowd, np.arange(m)) == free[0]
        free0 = [not obb_overlap(c[None], np.zeros(1), half[None], crowd.position, crowd.yaw,
                                 0.5 * crowd.box[:, :2]).any() for c in cand]  # fmt: skip
        first = next((k for k in range(12) if ok[k] and free0[k]), -1)
        assert spawn._first_free(cand, ok, half, crowd, np.arange(m)) == first


@pytest.mark.parametrize('path_type', ['LANE', 'EOA'])  # maps not symmetric in x and y
def test_sight_test_equals_sampling_the_legs_with_numpy(path_type):
    si = build_scenario(1, path_type)
    lm, mask = si.label_map, si.sight_mask
    rng = np.random.default_rng(4)
    x0, y0, x1, y1 = si.bounds
    a, b = rng.uniform([x0, y0], [x1, y1], (300, 2)), rng.uniform([x0, y0], [x1, y1], (300, 2))
    b[:150] = a[:150] + rng.normal(0.0, 2.0, (150, 2))  # short legs, some of them clear
    a[0], b[0] = [x0 - 1.0, y0], [x0 + 1.0, y0]  # leaves the map
    # reference: the same float32 samples one cell apart, all at once
    steps = int(np.ceil(np.linalg.norm(b - a, axis=1).max() / lm.resolution)) + 2
    t = np.linspace(0.0, 1.0, steps, dtype=np.float32)[None, :, None]
    pts = (a[:, None] - lm.origin).astype(np.float32) + t * (b - a)[:, None].astype(np.float32)
    cell = np.floor(pts / np.float32(lm.resolution)).astype(np.int32)
    h, w = mask.shape
    inside = (cell[..., 0] >= 0) & (cell[..., 0] < w) & (cell[..., 1] >= 0) & (cell[..., 1] < h)
    hit = mask[np.clip(cell[..., 1], 0, h - 1), np.clip(cell[..., 0], 0, w - 1)]
    got = spawn._segments_walkable(si, a, b)
    assert np.array_equal(got, (hit & inside).all(1))
    assert not got[0] and 20 < got.sum() < 280
