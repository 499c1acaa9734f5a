"""Scenarios: agent tasks, pedestrian signals, vehicles on lanes, the EOA obstacle."""

from __future__ import annotations

import numpy as np
import pytest

from hydro_crowd_sim.core.geometry2d import obb_overlap, point_at_arclength, polyline_arclength
from hydro_crowd_sim.core.scenario import (
    PATH_TYPES_ROAD,
    build_scenario,
    closed_crosswalk_walls,
    crossing_allowed,
    obstacles_at,
    place_eoa,
    start_episode,
)
from hydro_crowd_sim.core.traffic import TRAFFIC_STEP, _argsort_into
from hydro_msgs_py.classes import CLASS_ID


@pytest.fixture(scope='module')
def si():
    return build_scenario(1, 'SI')


@pytest.mark.parametrize('path_type', PATH_TYPES_ROAD)
def test_agent_task(path_type):
    sc = build_scenario(2, path_type)
    assert sc.agent_start.shape == (3,) and sc.agent_goal.shape == (2,)
    assert np.allclose(sc.agent_route[0], sc.agent_start[:2])
    assert np.allclose(sc.agent_route[-1], sc.agent_goal)
    length = polyline_arclength(sc.agent_route)[-1]
    assert sc.time_limit > length / 1.5  # reachable at a walking pace
    assert sc.goal_radius > 0 and sc.dt > 0


def test_routes_cross_the_road_where_the_path_type_says():
    for path_type, n_cross in (('SI', 2), ('USI', 1), ('RAB', 2), ('LANE', 0), ('EOA', 0)):
        sc = build_scenario(1, path_type)
        r = sc.agent_route
        mids = 0.5 * (r[1:] + r[:-1])
        assert len(set(sc.on_crosswalk(mids).tolist()) - {-1}) == n_cross, path_type


def test_overrides(si):
    sc = build_scenario(1, 'SI', time_limit=33.0, goal_radius=0.8)
    assert sc.time_limit == 33.0 and sc.goal_radius == 0.8
    with pytest.raises(ValueError, match='unknown key'):
        build_scenario(1, 'SI', colour='red')
    with pytest.raises(ValueError, match='unknown path_type'):
        build_scenario(1, 'ROUNDABOUT')


def test_signal_phases_and_gates(si):
    ids = [cw.id for cw in si.crosswalks]
    walk_ns = crossing_allowed(si, 5.0)
    walk_ew = crossing_allowed(si, 30.0)
    all_red = crossing_allowed(si, 22.0)
    assert [walk_ns[ids.index(k)] for k in 'NSEW'] == [True, True, False, False]
    assert [walk_ew[ids.index(k)] for k in 'NSEW'] == [False, False, True, True]
    assert not all_red.any()
    assert np.array_equal(crossing_allowed(si, 5.0 + si.signals.cycle), walk_ns)  # periodic
    gates = closed_crosswalk_walls(si, 5.0)
    expected = np.concatenate([si.crosswalks[ids.index(k)].gates for k in 'EW'])
    assert np.allclose(gates, expected) and gates.shape == (4, 2, 2)
    assert closed_crosswalk_walls(si, 22.0).shape == (8, 2, 2)


def test_unsignalized_crosswalks_are_always_open():
    sc = build_scenario(1, 'USI')
    assert sc.signals is None
    for t in (0.0, 13.0, 47.0):
        assert crossing_allowed(sc, t).all()
        assert closed_crosswalk_walls(sc, t).shape == (0, 2, 2)


def test_a_vehicle_that_left_the_map_comes_back_up_its_approach_and_is_seen_coming():
    """Off the map a vehicle drives its lane's OFF_MAP stretch on the approach before the
    lane's start (the line of its first segment, outside the map), so it is perceived coming
    at the lane's speed; where it jumps there (leaving the map) the simulator sweeps nothing."""
    from hydro_crowd_sim.core.sim import JUMP
    from hydro_crowd_sim.core.traffic import OFF_MAP, obstacles_at

    sc = build_scenario(1, 'USI')
    ep = start_episode(sc, 0)
    lo, hi = sc.bounds[:2], sc.bounds[2:]
    seen_off_map = 0
    prev = obstacles_at(ep, 0.0)
    for t in np.arange(0.1, 60.0, 0.1):
        obs = obstacles_at(ep, t)
        veh = obs.semantic == CLASS_ID['vehicle']
        assert obs.active[veh].all()
        off = veh & ((obs.center < lo) | (obs.center > hi)).any(1)
        seen_off_map += int(off.sum())
        # off the map they drive towards it, no farther out than OFF_MAP
        inward = np.einsum('ij,ij->i', obs.velocity[off], np.clip(obs.center[off], lo, hi)
                           - obs.center[off])
        assert (inward >= 0).all()
        outside = np.hypot(*(obs.center[off] - np.clip(obs.center[off], lo, hi)).T)
        assert (outside <= OFF_MAP + 1e-9).all()
        # a step either drives (under JUMP) or jumps from the lane's end far off the map
        step = np.hypot(*(obs.center[veh] - prev.center[veh]).T)
        assert ((step < JUMP) | (step > OFF_MAP - 5.0)).all()
        prev = obs
    assert seen_off_map > 0


def test_vehicles_stop_at_the_line_on_red(si):
    ep = start_episode(si, 0)
    moved_on_red = 0
    waited = 0
    for lane, traj in zip(si.lanes, ep.lane_s, strict=True):
        (s_stop, group), = lane.stops
        front = traj + 0.5 * lane.vehicle[0]
        for k in range(len(traj) - 1):
            if si.signals.green(group, k * TRAFFIC_STEP):
                continue
            before = front[k] <= s_stop + 1e-9
            crossed = before & (front[k + 1] > s_stop + 1e-9)
            moved_on_red += int(crossed.sum())
            waited += int((before & (np.abs(front[k] - s_stop) < 1e-3)).sum())
    assert moved_on_red == 0
    assert waited > 0  # someone actually queued at a line


@pytest.mark.parametrize('path_type', ['SI', 'RAB', 'EOA'])
def test_vehicles_are_placed_lane_by_lane_on_their_polylines(path_type):
    """All lanes in one pass of array operations: each vehicle where its own lane's
    polyline puts it, bit for bit, between grid instants and past the horizon."""
    sc = build_scenario(3, path_type)
    ep = start_episode(sc, 2)
    for t in (0.0, 7.33, 31.05, 1e4):
        obs, k = obstacles_at(ep, t), 0
        tau = t / TRAFFIC_STEP
        for lane, traj in zip(sc.lanes, ep.lane_s, strict=True):
            i = min(int(tau), len(traj) - 2)
            ds = (traj[i + 1] - traj[i]) % lane.period
            s = (traj[i] + min(tau - i, 1.0) * ds) % lane.period
            pos, tan = point_at_arclength(lane.points, lane.cum, s)
            # past the end: on the approach before a start at the map's edge (all open lanes
            # of these worlds start there), the lane's first direction
            t0 = lane.points[1] - lane.points[0]
            t0 = t0 / np.linalg.norm(t0)
            away = s > lane.cum[-1]
            pos[away] = lane.points[0] - t0 * (lane.period - s[away])[:, None]
            tan[away] = t0
            rows = slice(k, k + lane.count)
            np.testing.assert_array_equal(obs.center[rows], pos)
            np.testing.assert_array_equal(obs.velocity[rows], tan * (ds / TRAFFIC_STEP)[:, None])
            assert obs.active[rows].all()
            np.testing.assert_array_equal(obs.half_extent[rows], np.tile(0.5 * lane.vehicle[:2],
                                                                         (lane.count, 1)))
            k += lane.count
        assert k == len(obs.active) - (sc.eoa is not None)


def test_the_lanes_sort_their_vehicles_as_a_stable_argsort():
    rng = np.random.default_rng(0)
    for m in (0, 1, 2, 3, 15, 16, 40):
        for a in (rng.normal(size=m), rng.integers(0, 3, m).astype(float)):  # ties too
            order = _argsort_into(a, np.empty(m, dtype=np.int64))
            assert np.array_equal(a[order], np.sort(a))
            if m <= 15:  # numba's argsort of so few: an insertion sort, stable
                assert np.array_equal(order, np.argsort(a, kind='stable'))


def test_vehicles_keep_their_gap_and_move(si):
    ep = start_episode(si, 1)
    for lane, traj in zip(si.lanes, ep.lane_s, strict=True):
        srt = np.sort(traj, axis=1)
        gaps = np.diff(np.concatenate([srt, srt[:, :1] + lane.period], 1), axis=1)
        assert (gaps >= lane.vehicle[0] + lane.min_gap - 1e-6).all()
        assert np.ptp(traj) > 0


def test_vehicles_do_not_start_on_crosswalks():
    for path_type in ('SI', 'USI', 'RAB'):
        sc = build_scenario(3, path_type)
        for seed in range(5):
            obs = obstacles_at(start_episode(sc, seed), 0.0)
            on = obs.active & (obs.semantic == CLASS_ID['vehicle'])
            assert not (sc.on_crosswalk(obs.center[on]) >= 0).any()


def test_roundabout_vehicles_circulate():
    sc = build_scenario(1, 'RAB')
    k = next(i for i, lane in enumerate(sc.lanes) if lane.closed)
    ring = [sc.lanes[k]]
    assert ring[0].count > 0
    ep = start_episode(sc, 0)
    n_before = sum(lane.count for lane in sc.lanes[:k])
    o0, o1 = obstacles_at(ep, 0.0), obstacles_at(ep, 1.0)
    sl = slice(n_before, n_before + ring[0].count)
    r0 = np.linalg.norm(o0.center[sl], axis=1)
    r1 = np.linalg.norm(o1.center[sl], axis=1)
    assert np.allclose(r0, r1, atol=0.1)  # stays on the ring
    ang = np.arctan2(o1.center[sl, 1], o1.center[sl, 0]) - np.arctan2(o0.center[sl, 1],
                                                                       o0.center[sl, 0])
    assert ((ang + np.pi) % (2 * np.pi) - np.pi > 0).all()  # counter-clockwise


def test_obstacles_are_a_function_of_seed_and_time(si):
    a, b, c = start_episode(si, 5), start_episode(si, 5), start_episode(si, 6)
    for t in (0.0, 3.3, 17.05):
        oa, ob = obstacles_at(a, t), obstacles_at(b, t)
        assert np.array_equal(oa.center, ob.center) and np.array_equal(oa.active, ob.active)
    later_first = obstacles_at(a, 9.0).center
    obstacles_at(a, 1.0)
    assert np.array_equal(obstacles_at(a, 9.0).center, later_first)  # no hidden state
    assert not np.array_equal(obstacles_at(c, 3.3).center, obstacles_at(a, 3.3).center)


def test_vehicle_velocity_matches_motion(si):
    ep = start_episode(si, 2)
    o0, o1 = obstacles_at(ep, 2.0), obstacles_at(ep, 2.0 + TRAFFIC_STEP)
    both = o0.active & o1.active
    v = (o1.center - o0.center)[both] / TRAFFIC_STEP
    assert np.allclose(v, o0.velocity[both], atol=1e-6)


def test_eoa_obstacle_appears_on_the_route():
    sc = build_scenario(1, 'EOA')
    times = []
    for seed in range(6):
        ep = start_episode(sc, seed)
        times.append(ep.eoa_time)
        assert sc.eoa.appear_time[0] <= ep.eoa_time <= sc.eoa.appear_time[1]
        before, after = obstacles_at(ep, ep.eoa_time - 0.05), obstacles_at(ep, ep.eoa_time)
        assert not before.active[-1] and after.active[-1]
        assert after.semantic[-1] == CLASS_ID['obstacle']
        r = sc.agent_route
        d = min(_point_segment(after.center[-1], r[i], r[i + 1]) for i in range(len(r) - 1))
        assert d < 1e-6  # centred on the agent's route
        # placed from the route start (no agent yet): ``ahead`` metres along it
        along = np.linalg.norm(after.center[-1] - r[0])
        assert sc.eoa.ahead[0] - 1e-6 <= along <= sc.eoa.ahead[1] + 1e-6
        # across the route: the agent cannot pass straight through
        probe = obb_overlap(after.center[-1], after.yaw[-1], after.half_extent[-1],
                            after.center[-1], 0.0, np.array([0.01, 0.01]))
        assert probe
    assert len(set(times)) == 6


def _point_segment(p, a, b) -> float:
    t = np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0, 1)
    return float(np.linalg.norm(a + t * (b - a) - p))


def test_no_eoa_obstacle_elsewhere(si):
    obs = obstacles_at(start_episode(si, 0), 50.0)
    assert (obs.semantic == CLASS_ID['vehicle']).all()


def test_eoa_obstacle_appears_ahead_of_the_agent():
    """Wherever the agent is when the obstacle appears, it appears ``ahead`` metres in front
    of it on the route, never on it; near the goal it does not appear at all."""
    sc = build_scenario(1, 'EOA')
    ep = start_episode(sc, 3)
    r = sc.agent_route
    cum = polyline_arclength(r)
    for s_agent in (0.0, 7.5, 0.5 * cum[-1]):
        k = int(np.searchsorted(cum, s_agent, side='right')) - 1
        pos = r[k] + (s_agent - cum[k]) / (cum[k + 1] - cum[k]) * (r[k + 1] - r[k])
        placed = place_eoa(ep, pos + np.array([0.2, -0.1]))  # near the route, not on it
        obs = obstacles_at(placed, placed.eoa_time)
        assert obs.active[-1]
        gap = np.linalg.norm(obs.center[-1] - pos)
        assert gap >= ep.eoa_ahead - 0.5  # about eoa_ahead along a straight stretch
    assert not np.isfinite(place_eoa(ep, r[-1]).eoa_time)  # at the goal: no obstacle
