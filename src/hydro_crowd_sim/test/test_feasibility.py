"""core.feasibility: the widest passage along a route and the time limit, on synthetic sites."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
import yaml

from hydro_crowd_sim.core.feasibility import check_scenario
from hydro_crowd_sim.core.scenario import build_scenario

RES = 0.05
# A 20 x 4 m sidewalk (y in [0, 4]) between a road and a building; a post across it at
# x in [-0.3, 0.3] leaves a gap of GAP m at the top, the route goes through the gap.
SITE = {
    'bounds': [-10.0, -2.0, 10.0, 6.0],
    'layers': [{'class': 'building', 'rect': [-10.0, -2.0, 10.0, 6.0]},
               {'class': 'road', 'rect': [-10.0, -2.0, 10.0, 0.0]},
               {'class': 'sidewalk', 'rect': [-10.0, 0.0, 10.0, 4.0]}],
    'walk_graph': {'nodes': {'a': [-9.0, 2.0, 0.2], 'b': [-5.0, 2.0, 0.2]},
                   'edges': [['a', 'b']], 'portals': ['a', 'b']},
    'agent': {'start': [-8.0, 2.0, 0.0], 'goal': [8.0, 2.0], 'time_limit': 60.0},
}


def lane_site(tmp_path: Path, gap: float | None, time_limit: float = 60.0) -> Path:
    """The site as a LANE world, with the post leaving ``gap`` m (None: no post)."""
    site = copy.deepcopy(SITE)
    site['agent']['time_limit'] = time_limit
    if gap is not None:
        site['layers'].append({'class': 'obstacle', 'rect': [-0.3, 0.0, 0.3, 4.0 - gap]})
        site['agent']['route'] = [[0.0, 4.0 - gap / 2]]
    path = tmp_path / 'world.yaml'
    path.write_text(yaml.safe_dump({'env_id': 'test', 'dt': 0.1, 'sites': {'LANE': site}}))
    return path


def eoa_site(tmp_path: Path, length: float) -> Path:
    """A straight 2.5 m sidewalk (route along its middle) with an EOA obstacle ``length`` m
    across the route."""
    site = copy.deepcopy(SITE)
    site['layers'][2]['rect'] = [-10.0, 0.0, 10.0, 2.5]
    site['walk_graph']['nodes'] = {'a': [-9.0, 1.25, 0.2], 'b': [9.0, 1.25, 0.2]}
    site['agent'] = {'start': [-8.0, 1.25, 0.0], 'goal': [8.0, 1.25], 'time_limit': 60.0}
    site['eoa'] = {'appear_time': [3.0, 15.0], 'ahead': [4.0, 10.0], 'size': [length, 0.6, 1.0]}
    path = tmp_path / 'world.yaml'
    path.write_text(yaml.safe_dump({'env_id': 'test', 'dt': 0.1, 'sites': {'EOA': site}}))
    return path


def test_a_wide_gap_passes_and_is_measured_within_a_cell(tmp_path):
    r = check_scenario(build_scenario(str(lane_site(tmp_path, 1.0)), 'LANE'), 0.5, 1.0)
    assert r.ok and not r.reasons
    assert 1.0 - 2 * RES <= r.min_clearance <= 1.0  # never wider than the real gap
    assert np.hypot(r.where[0], r.where[1] - 3.5) < 0.5  # found at the gap
    assert r.required_width == pytest.approx(0.6)


def test_a_too_narrow_gap_is_caught(tmp_path):
    r = check_scenario(build_scenario(str(lane_site(tmp_path, 0.5)), 'LANE'), 0.5, 1.0)
    assert not r.ok and len(r.reasons) == 1 and 'widest passage' in r.reasons[0]
    assert r.min_clearance < 0.6 and abs(r.where[0]) < 0.5
    assert 7.5 < r.where_s < 9.0  # the gap is about 8.1 m along the route
    wider = check_scenario(build_scenario(str(lane_site(tmp_path, 0.5)), 'LANE'), 0.3, 1.0)
    assert wider.ok  # a 0.3 m agent (0.4 m with the margin) fits


def test_a_too_short_time_limit_is_caught(tmp_path):
    sc = build_scenario(str(lane_site(tmp_path, None, time_limit=40.0)), 'LANE')
    r = check_scenario(sc, 0.5, 1.0)  # route 16 m: L must be >= 48 s
    assert not r.ok and len(r.reasons) == 1 and 'time limit 40 s' in r.reasons[0]
    assert r.route_length == pytest.approx(16.0) and r.min_time_limit == pytest.approx(48.0)
    assert check_scenario(sc, 0.5, 2.0).ok  # at v* = 2 m/s 24 s suffice
    assert check_scenario(build_scenario(str(lane_site(tmp_path, None, 48.0)), 'LANE'),
                          0.5, 1.0).ok


def test_the_eoa_obstacle_is_checked_where_it_can_appear(tmp_path):
    narrow = check_scenario(build_scenario(str(eoa_site(tmp_path, 1.5)), 'EOA'), 0.5, 1.0)
    assert not narrow.ok and 'EOA obstacle placed' in narrow.reasons[0]
    assert narrow.min_clearance <= 0.5 and 4.0 <= narrow.eoa_s <= 14.0
    fits = check_scenario(build_scenario(str(eoa_site(tmp_path, 1.0)), 'EOA'), 0.5, 1.0)
    assert fits.ok and 0.7 - 2 * RES <= fits.min_clearance <= 0.75
    blocked = check_scenario(build_scenario(str(eoa_site(tmp_path, 3.0)), 'EOA'), 0.5, 1.0)
    assert not blocked.ok and blocked.min_clearance == 0.0


def test_open_space_has_nothing_to_pass(tmp_path):
    r = check_scenario(build_scenario('open', 'circle'), 0.5, 1.0)
    assert r.ok and r.min_clearance is None and r.where is None


def test_bad_parameters_name_themselves(tmp_path):
    sc = build_scenario('open', 'circle')
    for kwargs, name in (({'agent_width': 0.0, 'v_star': 1.0}, 'agent_width'),
                         ({'agent_width': 0.5, 'v_star': float('nan')}, 'v_star')):
        with pytest.raises(ValueError, match=name):
            check_scenario(sc, **kwargs)
