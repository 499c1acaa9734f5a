"""The walk signal is observable: a crosswalk whose pedestrian signal is red renders as
'crosswalk_closed' in both sensors, one pedestrians may enter as 'crosswalk'."""

import numpy as np

from hydro_crowd_sim.core.scenario import build_scenario
from hydro_crowd_sim.core.sensors import SemanticSensors, crosswalk_cells
from hydro_crowd_sim.core.sensors_config import SensorsConfig
from hydro_crowd_sim.core.state import AgentData
from hydro_crowd_sim.core.traffic import crossing_allowed
from hydro_msgs_py.classes import CLASS_ID

CROSSWALK, CLOSED = CLASS_ID['crosswalk'], CLASS_ID['crosswalk_closed']


def _red_and_green_times(scenario, k: int) -> tuple[float, float]:
    times = np.arange(0.0, 2 * scenario.signals.cycle, 0.5)
    allowed = np.array([crossing_allowed(scenario, t)[k] for t in times])
    assert allowed.any() and not allowed.all()
    return float(times[~allowed][0]), float(times[allowed][0])


def test_red_crosswalk_renders_closed_and_green_renders_crosswalk():
    sc = build_scenario(1, 'SI')  # signalized crossings
    sensors = SemanticSensors(sc, SensorsConfig.load())
    before = sc.label_map.labels.copy()
    for k, cw in enumerate(sc.crosswalks):
        assert cw.signal is not None
        centre = np.asarray(cw.polygon, dtype=np.float64).mean(0)
        long_axis = np.ptp(cw.polygon, axis=0)
        yaw = 0.0 if long_axis[0] >= long_axis[1] else np.pi / 2  # look along the crossing
        agent = AgentData(position=centre.copy(), yaw=yaw)
        red, green = _red_and_green_times(sc, k)
        for t, want, other in ((red, CLOSED, CROSSWALK), (green, CROSSWALK, CLOSED)):
            fpv, bev = sensors.render(agent, None, None, t)
            h, w = bev.shape
            centre_px = bev[h // 2 - 4 : h // 2 + 4, w // 2 + 4 : w // 2 + 8]  # beside the agent
            assert (centre_px == want).all(), (cw.id, t)
            assert fpv[-1, fpv.shape[1] // 2] == want, (cw.id, t)  # the ground at its feet
            assert not (centre_px == other).any()
    assert np.array_equal(sc.label_map.labels, before)  # the scenario's map is untouched


def test_every_crosswalk_cell_belongs_to_its_crosswalk():
    for path in ('SI', 'USI', 'RAB'):
        sc = build_scenario(1, path)
        cells = crosswalk_cells(sc)
        assert sum(len(c) for c in cells) == int((sc.label_map.labels == CROSSWALK).sum())
        assert len(np.unique(np.concatenate(cells))) == sum(len(c) for c in cells)


def test_unsignalized_crosswalks_always_render_open():
    sc = build_scenario(1, 'RAB')
    sensors = SemanticSensors(sc, SensorsConfig.load())
    assert sensors.label_map_at(0.0) is sc.label_map
    assert sensors.label_map_at(37.3) is sc.label_map
