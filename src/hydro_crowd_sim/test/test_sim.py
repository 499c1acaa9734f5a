"""The Simulator on the real scenarios: stepping, outcomes, collisions, replay, determinism."""

import dataclasses
import math
from functools import cache

import numpy as np
import pytest

from hydro_crowd_sim.core.crowd import CrowdParams
from hydro_crowd_sim.core.replay import build_replay_scenario
from hydro_crowd_sim.core.scenario import build_scenario
from hydro_crowd_sim.core.sim import SimConfig, Simulator
from hydro_crowd_sim.core.state import CrowdData, StaticGeometry
from hydro_msgs_py.classes import CLASS_ID
from hydro_msgs_py.params import project_path

ETH_UCY = project_path('data/eth_ucy')


@cache
def scenario(env, path_type, **kw):
    return build_scenario(env, path_type, **kw)


def lone_pedestrian(x, y, yaw=0.0):
    """A crowd of one standing, non-reactive pedestrian."""
    c = CrowdData.empty(1, 2)
    c.position[0] = [x, y]
    c.yaw[0] = yaw
    c.rest_box[0] = c.box[0] = [0.3, 0.5, 1.7]
    c.desired_speed[0] = 1.3
    c.active[0] = True
    c.reactive[0] = False
    return c


def snapshot(sim):
    a = sim.agent.data
    return [*(v.copy() for v in sim.crowd.__dict__.values()), a.position.copy(),
            a.velocity.copy(), np.array([a.yaw, a.yaw_rate]), a.box.copy(),
            sim.obstacles.center.copy(), sim.obstacles.active.copy()]  # fmt: skip


def run(sc, seed, steps, cfg=None, cmd=(0.8, 0.1, 0.05)):
    sim = Simulator(sc, cfg or SimConfig(density=1.0))
    sim.reset(seed)
    out = [snapshot(sim)]
    for _ in range(steps):
        sim.step(np.array(cmd))
        out.append(snapshot(sim))
    return sim, out


def test_same_seed_same_trajectories_bit_for_bit():
    sc = scenario(1, 'SI')  # signals, vehicles, respawns
    _, a = run(sc, 7, 60)
    _, b = run(sc, 7, 60)
    for sa, sb in zip(a, b, strict=True):
        for x, y in zip(sa, sb, strict=True):
            assert np.array_equal(x, y)
    _, c = run(sc, 8, 5)
    assert not np.array_equal(a[5][0], c[5][0])  # another seed, another crowd


def test_step_advances_time_agent_and_crowd():
    sc = scenario(1, 'LANE')
    sim = Simulator(sc, SimConfig(density=0.5))
    sim.reset(1)
    p0, c0 = sim.agent.data.position.copy(), sim.crowd.position.copy()
    r = sim.step([1.0, 0.0, 0.0])
    assert r.t == pytest.approx(0.1) and r.step == 1 and sim.t == r.t
    assert not np.array_equal(sim.agent.data.position, p0)
    assert not np.array_equal(sim.crowd.position, c0)
    assert sim.crowd.n == round(0.5 * sc.walkable_area)


def test_walking_into_a_pedestrian_is_a_pedestrian_collision():
    sc = scenario(1, 'LANE')
    x, y, yaw = sc.agent_start
    ahead = np.array([x, y]) + 0.8 * np.array([math.cos(yaw), math.sin(yaw)])
    sim = Simulator(sc, SimConfig(react_to_agent=False, respawn=False))
    sim.reset(0, crowd=lone_pedestrian(*ahead))
    for _ in range(30):
        r = sim.step([1.5, 0.0, 0.0])
        if r.terminated:
            break
    assert r.collision == 'pedestrian' and r.collision_class == CLASS_ID['pedestrian']
    assert r.collision_index == 0 and r.terminated and not r.success


def test_walking_into_a_wall_is_other_and_cannot_tunnel():
    # one thin wall 0.75 m ahead; dt = 1 s at full speed jumps the box clean across it
    sc = scenario(1, 'LANE')
    x, y, yaw = sc.agent_start
    f, l_ = np.array([math.cos(yaw), math.sin(yaw)]), np.array([-math.sin(yaw), math.cos(yaw)])
    c = np.array([x, y]) + 0.75 * f
    wall = np.array([[c - 3 * l_, c + 3 * l_]])
    geo = StaticGeometry(walls=wall, wall_semantic=np.array([CLASS_ID['building']], np.uint8))
    thin = dataclasses.replace(sc, geometry=geo)
    sim = Simulator(thin, SimConfig(dt=1.0, respawn=False))
    sim.reset(0, crowd=CrowdData.empty(0, 2))
    sim.agent.data.velocity = 1.5 * f  # already at top speed
    r = sim.step([1.5, 0.0, 0.0])
    assert np.dot(sim.agent.data.position - c, f) > 0.5  # the end pose is past the wall
    assert r.collision == 'other' and r.collision_class == CLASS_ID['building']


def test_vehicle_hit_is_other_with_the_vehicle_class():
    sc = scenario(1, 'RAB')
    sim = Simulator(sc, SimConfig(respawn=False))
    sim.reset(2, crowd=CrowdData.empty(0, 2))
    from hydro_crowd_sim.core.scenario import obstacles_at

    nxt = obstacles_at(sim.episode, sim.config.dt)
    k = int(np.nonzero(nxt.active & (nxt.semantic == CLASS_ID['vehicle']))[0][0])
    sim.agent.reset(*nxt.center[k], 0.0)  # stand where a vehicle will be
    r = sim.step([0.0, 0.0, 0.0])
    assert r.collision == 'other' and r.collision_class == CLASS_ID['vehicle']


def test_success_and_timeout():
    sc = scenario(1, 'USI')
    sim = Simulator(sc, SimConfig(respawn=False))
    sim.reset(0, crowd=CrowdData.empty(0, 2))
    sim.agent.reset(*sc.agent_goal, 0.0)
    r = sim.step([0.0, 0.0, 0.0])
    assert r.success and r.terminated and not r.truncated and r.collision is None
    short = build_scenario(1, 'USI', time_limit=0.5)
    sim = Simulator(short, SimConfig(respawn=False))
    sim.reset(0, crowd=CrowdData.empty(0, 2))
    results = [sim.step([0.0, 0.0, 0.0]) for _ in range(5)]
    assert [r.timeout for r in results] == [False] * 4 + [True]
    assert results[-1].truncated and not results[-1].terminated


def test_rigid_mode_locks_yaw_to_heading_and_box_to_rest():
    sc = scenario(1, 'LANE')
    sim, _ = run(sc, 3, 20, SimConfig(density=0.8, mode='rigid'))
    c = sim.crowd
    moving = c.active & (np.hypot(*c.velocity.T) > sim.crowd_params.heading_min_speed)
    heading = np.arctan2(c.velocity[moving, 1], c.velocity[moving, 0])
    assert np.allclose(np.sin(c.yaw[moving] - heading), 0.0, atol=1e-12)
    assert np.array_equal(c.box[c.active], c.rest_box[c.active])
    free, _ = run(sc, 3, 20, SimConfig(density=0.8, mode='free'))
    assert not np.array_equal(free.crowd.box[free.crowd.active],
                              free.crowd.rest_box[free.crowd.active])  # fmt: skip


def test_react_to_agent_switch_changes_the_crowd():
    sc = scenario(1, 'LANE')
    on, _ = run(sc, 4, 40, SimConfig(density=1.0, react_to_agent=True), cmd=(1.2, 0, 0))
    off, _ = run(sc, 4, 40, SimConfig(density=1.0, react_to_agent=False), cmd=(1.2, 0, 0))
    assert not np.array_equal(on.crowd.position, off.crowd.position)


def test_replayed_pedestrians_follow_the_replay_each_step():
    sc = build_replay_scenario(ETH_UCY / 'biwi_hotel.txt', dt=0.1, t_offset=20.0)
    sim = Simulator(sc, SimConfig(density=None))
    sim.reset(0)
    assert not sim.crowd.reactive.any()
    for _ in range(10):
        sim.step([0.5, 0.0, 0.0])
    ref = sc.replay.crowd(sim.config.max_waypoints)
    sc.replay.apply(ref, sim.t)
    assert np.array_equal(sim.crowd.active, ref.active)
    assert np.array_equal(sim.crowd.position[ref.active], ref.position[ref.active])
    assert np.array_equal(sim.crowd.yaw[ref.active], ref.yaw[ref.active])


def test_crowd_contacts_are_counted_as_onsets():
    # two people walking through each other (no repulsion): one contact lasting many steps
    sc = scenario('open', 'circle')
    c = CrowdData.empty(2, 2)
    c.position[:] = [[-2.0, 0.0], [2.0, 0.05]]
    c.waypoints[:, 0] = [[3.0, 0.0], [-3.0, 0.05]]
    c.waypoints[:, 1] = c.waypoints[:, 0]
    c.route_len[:] = 1
    c.rest_box[:] = c.box[:] = [0.3, 0.5, 1.7]
    c.desired_speed[:] = 1.0
    c.active[:] = True
    ghost = dataclasses.replace(CrowdParams.load(), ped_strength=0.0, contact_stiffness=0.0)
    sim = Simulator(sc, SimConfig(with_agent=False, respawn=False, count_crowd_contacts=True),
                    crowd_params=ghost)
    sim.reset(0, crowd=c)
    overlapping, onsets = 0, []
    for _ in range(60):
        r = sim.step()
        onsets.append(r.new_crowd_contacts)
        overlapping += len(sim.crowd_contact_keys) > 0
    assert sum(onsets) == 1 == sim.crowd_contact_total
    assert overlapping > 3
    off = Simulator(sc, SimConfig(with_agent=False, respawn=False), crowd_params=ghost)
    off.reset(0, crowd=c)
    assert sum(off.step().new_crowd_contacts for _ in range(60)) == 0  # off by default


def test_bad_config_fails_naming_the_key():
    with pytest.raises(ValueError, match='dt'):
        SimConfig(dt=-0.1)
    with pytest.raises(ValueError, match='mode'):
        SimConfig(mode='jelly')
    with pytest.raises(ValueError, match='density'):
        SimConfig(density=-1.0)
    assert SimConfig.load().dt > 0


class _Appearing:
    """A replay whose one person appears on the far side of the agent at t = 0.2 s."""

    def __init__(self, where):
        self.where = where

    def apply(self, crowd, t):
        crowd.active[0] = t >= 0.2 - 1e-9
        if crowd.active[0]:
            crowd.position[0] = self.where


def test_people_appearing_in_a_replay_are_not_swept_across_the_map():
    sc = scenario(1, 'LANE')
    x, y, yaw = sc.agent_start
    f = np.array([math.cos(yaw), math.sin(yaw)])
    c = lone_pedestrian(*(np.array([x, y]) - 5 * f))  # stale slot behind the agent
    c.active[0] = False
    sim = Simulator(dataclasses.replace(sc, replay=_Appearing(np.array([x, y]) + 5 * f)),
                    SimConfig(respawn=False))  # fmt: skip
    sim.reset(0, crowd=c)
    results = [sim.step([0.0, 0.0, 0.0]) for _ in range(3)]
    assert sim.crowd.active[0]
    assert all(r.collision is None for r in results)


@pytest.mark.parametrize(('env', 'path_type'), [(1, 'EOA'), (2, 'EOA'), (3, 'EOA'), (1, 'RAB')])
def test_vehicles_entering_the_map_and_the_eoa_obstacle_never_hit_a_standing_agent(env,
                                                                                  path_type):
    """A vehicle leaving the map jumps from its lane's end to its approach (far off the map)
    and the EOA obstacle pops up: neither is swept across the map (a standing agent far from
    both is not hit: on RAB the agent starts beside a lane's end), and the obstacle appears
    ahead of the agent, not on it."""
    sc = build_scenario(env, path_type)
    for seed in range(1000, 1006):
        sim = Simulator(sc, SimConfig(dt=0.1, density=0.0))
        sim.reset(seed)
        for _ in range(200):
            r = sim.step(np.zeros(3))
            assert r.collision is None, (seed, r)
        if path_type != 'EOA':
            continue
        eoa = sim.obstacles.active[-1]
        assert eoa and np.hypot(*(sim.obstacles.center[-1] - sim.agent.data.position)) >= 2.0
