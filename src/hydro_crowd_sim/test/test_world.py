"""World YAML schema, S_ped raster, walls, crosswalk gates, walk graph and bad input."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
import yaml

from hydro_crowd_sim.core.config_check import ConfigError
from hydro_crowd_sim.core.scenario import PATH_TYPES_ROAD, build_scenario
from hydro_crowd_sim.core.world import LAYER_CLASSES
from hydro_msgs_py.classes import CLASS_ID

# A 20 x 10 m site: a 4 m sidewalk along y in [0, 4] between a road (y < 0) and a building.
SITE = {
    'bounds': [-10.0, -4.0, 10.0, 6.0],
    'layers': [{'class': 'building', 'rect': [-10.0, -4.0, 10.0, 6.0]},
               {'class': 'road', 'rect': [-10.0, -4.0, 10.0, 0.0]},
               {'class': 'sidewalk', 'rect': [-10.0, 0.0, 10.0, 4.0]}],
    'crosswalks': [{'id': 'c', 'rect': [2.0, -4.0, 5.0, 0.0]}],
    'walk_graph': {'nodes': {'a': [-9.0, 2.0, 0.8], 'b': [0.0, 2.0], 'c': [9.0, 2.0, 0.8]},
                   'edges': [['a', 'b'], ['b', 'c']], 'portals': ['a', 'c']},
    'agent': {'start': [-8.0, 2.0, 0.0], 'goal': [8.0, 2.0], 'time_limit': 30.0},
}
WORLD = {'env_id': 'test', 'dt': 0.1, 'sites': {'LANE': SITE}}


def write_world(tmp_path: Path, world: dict) -> Path:
    path = tmp_path / 'world.yaml'
    path.write_text(yaml.safe_dump(world))
    return path


def test_walkable_area_is_exact_for_rectangles(tmp_path):
    sc = build_scenario(str(write_world(tmp_path, WORLD)), 'LANE')
    assert sc.walkable_area == pytest.approx(20 * 4 + 3 * 4)  # sidewalk + crosswalk


def test_walkable_area_of_a_disc_within_half_a_percent(tmp_path):
    world = copy.deepcopy(WORLD)
    world['sites']['LANE']['layers'].append(
        {'class': 'sidewalk', 'circle': {'center': [0.0, 1.0], 'radius': 3.0}})
    world['sites']['LANE']['crosswalks'] = []
    sc = build_scenario(str(write_world(tmp_path, world)), 'LANE')
    assert sc.walkable_area == pytest.approx(80 + _disc_below(3.0, 1.0), rel=5e-3)


def _disc_below(r: float, yc: float) -> float:
    """Area of the part of a disc (centre height yc, radius r) below y = 0 (a circular cap)."""
    h = r - yc
    return r * r * np.arccos((r - h) / r) - (r - h) * np.sqrt(2 * r * h - h * h)


def test_walls_bound_the_sidewalk_and_name_the_other_side(tmp_path):
    world = copy.deepcopy(WORLD)
    world['sites']['LANE']['crosswalks'] = []
    sc = build_scenario(str(write_world(tmp_path, world)), 'LANE')
    walls, cls = sc.geometry.walls, sc.geometry.wall_semantic
    length = np.linalg.norm(walls[:, 1] - walls[:, 0], axis=1)
    assert length.sum() == pytest.approx(2 * (20 + 4), abs=0.5)
    mid = walls.mean(axis=1)
    kerb = np.abs(mid[:, 1] - 0.0) < 0.1
    face = np.abs(mid[:, 1] - 4.0) < 0.1
    assert set(cls[kerb]) == {CLASS_ID['road']}
    assert set(cls[face]) == {CLASS_ID['building']}
    assert set(cls[~kerb & ~face]) == {CLASS_ID['unknown']}  # the map's edge


def test_crosswalk_gates_are_its_edges_on_the_sidewalk(tmp_path):
    sc = build_scenario(str(write_world(tmp_path, WORLD)), 'LANE')
    gates = sc.crosswalks[0].gates
    assert len(gates) == 1  # the other end is the map edge, not sidewalk
    assert np.allclose(np.sort(gates[0][:, 0]), [2.0, 5.0]) and np.allclose(gates[0][:, 1], 0.0)
    assert sc.on_crosswalk(np.array([[3.0, -2.0], [0.0, 2.0]])).tolist() == [0, -1]


def test_obstacles_cut_holes_in_s_ped(tmp_path):
    world = copy.deepcopy(WORLD)
    world['sites']['LANE']['layers'].append({'class': 'obstacle', 'rect': [-5.0, 3.0, -4.0,
                                                                            4.0]})
    sc = build_scenario(str(write_world(tmp_path, world)), 'LANE')
    assert sc.walkable_area == pytest.approx(92 - 1)
    assert CLASS_ID['obstacle'] in sc.geometry.wall_semantic


@pytest.mark.parametrize('env', [1, 2, 3, 4])
def test_shipped_worlds_build_every_path_type(env):
    for path_type in PATH_TYPES_ROAD:
        sc = build_scenario(env, path_type)
        assert sc.path_type == path_type and sc.env_id == env
        assert sc.walkable_area > 50
        assert sc.label_map.is_walkable(sc.agent_route).all()
        assert sc.walk_graph is not None and len(sc.walk_graph.portals) >= 2


def test_training_test_and_validation_environments_differ_in_layout():
    for path_type in PATH_TYPES_ROAD:
        areas = {build_scenario(env, path_type).walkable_area for env in (1, 2, 3, 4)}
        assert len(areas) == 4


def test_walk_graph_shortest_paths():
    g = build_scenario(1, 'USI').walk_graph
    names = list(g.names)
    path = [names[i] for i in g.path(names.index('sw_ph'), names.index('ne_pv'))]
    assert path[0] == 'sw_ph' and path[-1] == 'ne_pv'
    legs = np.linalg.norm(np.diff(g.nodes[[names.index(n) for n in path]], axis=0), axis=1)
    assert legs.sum() == pytest.approx(g.dist[names.index('sw_ph'), names.index('ne_pv')])


def _error(tmp_path, world, path_type='LANE', **kw) -> str:
    with pytest.raises(ConfigError) as info:
        build_scenario(str(write_world(tmp_path, world)), path_type, **kw)
    return str(info.value)


def test_a_self_intersecting_polygon_fails_naming_it(tmp_path):
    world = copy.deepcopy(WORLD)
    world['sites']['LANE']['layers'].append(  # a bow tie: edges 0 and 2 cross at (1, 1)
        {'class': 'obstacle', 'polygon': [[0.0, 0.5], [2.0, 3.5], [2.0, 0.5], [0.0, 3.5]]})
    msg = _error(tmp_path, world)
    assert 'sites.LANE.layers[3].polygon' in msg and 'crosses itself' in msg
    assert 'edge 0' in msg and 'edge 2' in msg
    world = copy.deepcopy(WORLD)
    world['sites']['LANE']['crosswalks'][0] = {
        'id': 'c', 'polygon': [[2.0, -4.0], [5.0, 0.0], [5.0, -4.0], [2.0, 0.0]]}
    assert 'sites.LANE.crosswalks[0].polygon' in _error(tmp_path, world)


def test_a_shape_outside_the_bounds_fails_naming_it(tmp_path):
    world = copy.deepcopy(WORLD)
    world['sites']['LANE']['layers'].append(
        {'class': 'obstacle', 'polygon': [[8.0, 1.0], [12.0, 1.0], [8.0, 3.0]]})
    msg = _error(tmp_path, world)
    assert 'sites.LANE.layers[3]' in msg and 'spans [8, 1, 12, 3]' in msg
    assert 'outside the site bounds [-10.0, -4.0, 10.0, 6.0]' in msg
    world = copy.deepcopy(WORLD)
    world['sites']['LANE']['crosswalks'][0]['rect'] = [2.0, -5.0, 5.0, 0.0]
    assert 'sites.LANE.crosswalks[0]: the shape spans' in _error(tmp_path, world)


def test_missing_key_names_the_key_and_file(tmp_path):
    world = copy.deepcopy(WORLD)
    del world['sites']['LANE']['agent']['time_limit']
    msg = _error(tmp_path, world)
    assert 'world.yaml' in msg and 'sites.LANE.agent.time_limit' in msg and 'missing' in msg


def test_negative_dt_is_rejected(tmp_path):
    world = copy.deepcopy(WORLD)
    world['dt'] = -0.1
    msg = _error(tmp_path, world)
    assert 'dt' in msg and '-0.1' in msg


def test_unknown_class_lists_the_known_ones(tmp_path):
    world = copy.deepcopy(WORLD)
    world['sites']['LANE']['layers'][0]['class'] = 'lava'
    msg = _error(tmp_path, world)
    assert 'sites.LANE.layers[0].class' in msg and 'lava' in msg and 'sidewalk' in msg


def test_non_layer_class_is_rejected(tmp_path):
    world = copy.deepcopy(WORLD)
    world['sites']['LANE']['layers'][0]['class'] = 'vehicle'
    msg = _error(tmp_path, world)
    assert 'not a map layer' in msg and all(c in msg for c in LAYER_CLASSES)


def test_typo_key_is_rejected(tmp_path):
    world = copy.deepcopy(WORLD)
    world['sites']['LANE']['agnet'] = world['sites']['LANE'].pop('agent')
    assert 'agnet' in _error(tmp_path, world)


def test_edge_leaving_s_ped_is_rejected(tmp_path):
    world = copy.deepcopy(WORLD)
    world['sites']['LANE']['walk_graph']['nodes']['d'] = [3.5, -2.0]
    world['sites']['LANE']['walk_graph']['edges'].append(['a', 'd'])
    msg = _error(tmp_path, world)
    assert 'edge a-d leaves S_ped' in msg


def test_disconnected_graph_and_unknown_node(tmp_path):
    world = copy.deepcopy(WORLD)
    world['sites']['LANE']['walk_graph']['edges'] = [['a', 'b']]
    assert 'not connected' in _error(tmp_path, world)
    world['sites']['LANE']['walk_graph']['edges'] = [['a', 'zz']]
    assert "unknown node 'zz'" in _error(tmp_path, world)


def test_route_off_s_ped_and_unknown_signal(tmp_path):
    world = copy.deepcopy(WORLD)
    world['sites']['LANE']['agent']['route'] = [[0.0, -2.0]]
    assert 'route leg 0' in _error(tmp_path, world)
    world = copy.deepcopy(WORLD)
    world['sites']['LANE']['crosswalks'][0]['signal'] = 'nope'
    assert "unknown signal group 'nope'" in _error(tmp_path, world)


def test_bad_numbers_name_key_and_range(tmp_path):
    world = copy.deepcopy(WORLD)
    world['sites']['LANE']['lanes'] = [{'path': [[-10, -2], [10, -2]], 'speed': -3.0}]
    msg = _error(tmp_path, world)
    assert 'sites.LANE.lanes[0].speed' in msg and '-3.0' in msg
    world['sites']['LANE']['lanes'] = [{'path': [[-10, -2], [10, -2]], 'speed': 5.0,
                                        'count': 40}]
    assert 'do not fit' in _error(tmp_path, world)


def test_missing_site_and_missing_file(tmp_path):
    msg = _error(tmp_path, WORLD, path_type='RAB')
    assert "no site for path type 'RAB'" in msg and 'LANE' in msg
    with pytest.raises(ConfigError, match='no such file'):
        build_scenario(str(tmp_path / 'absent.yaml'), 'SI')


def test_overrides_are_checked_like_the_file(tmp_path):
    path = str(write_world(tmp_path, WORLD))
    for key, bad in (('dt', -1.0), ('dt', 0.0), ('time_limit', -5.0), ('goal_radius', 0.0)):
        with pytest.raises(ConfigError, match=f'overrides.*{key}'):
            build_scenario(path, 'LANE', **{key: bad})
    assert build_scenario(path, 'LANE', dt=0.05, time_limit=12.0).dt == 0.05
    with pytest.raises(ConfigError, match='unknown key'):
        build_scenario(path, 'LANE', colour='red')


def test_vehicle_green_must_not_overlap_the_walk_phase(tmp_path):
    world = copy.deepcopy(WORLD)
    site = world['sites']['LANE']
    site['signals'] = {'cycle': 20.0, 'groups': {'walk': [[0.0, 8.0]], 'veh': [[10.0, 18.0]]}}
    site['crosswalks'][0]['signal'] = 'walk'
    site['lanes'] = [{'path': [[-10.0, -2.0], [10.0, -2.0]], 'speed': 5.0,
                      'stops': [{'at': [0.0, -2.0], 'signal': 'veh'}]}]
    assert build_scenario(str(write_world(tmp_path, world)), 'LANE').signals is not None
    site['signals']['groups']['veh'] = [[6.0, 18.0]]
    msg = _error(tmp_path, world)
    assert 'sites.LANE.lanes[0]' in msg and "'veh' is green while crosswalk 'c'" in msg
    site['lanes'][0]['stops'] = []
    assert 'no stop line' in _error(tmp_path, world)


def test_edge_must_leave_room_for_the_jitter(tmp_path):
    world = copy.deepcopy(WORLD)
    world['sites']['LANE']['layers'].append({'class': 'obstacle', 'rect': [-5.0, 2.6, -4.0,
                                                                            3.0]})
    msg = _error(tmp_path, world)  # 0.6 m from the edge a-b, whose node a has jitter 0.8
    assert 'sites.LANE.walk_graph.edges[0]' in msg and 'jitter radius 0.8' in msg
    world['sites']['LANE']['walk_graph']['nodes']['a'] = [-9.0, 2.0, 0.5]
    assert build_scenario(str(write_world(tmp_path, world)), 'LANE').walk_graph.visible[0, 1]
