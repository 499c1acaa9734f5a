"""BEV map orientation and layers: x forward = image up, y left = image left (64 px, 0.125 m)."""

import math

import numpy as np
import pytest

from hydro_crowd_sim.core.bev import BevRenderer, goal_pixel
from hydro_crowd_sim.core.scenario import build_scenario, spawn_crowd
from hydro_crowd_sim.core.sensors import SemanticSensors
from hydro_crowd_sim.core.sensors_config import BevConfig, SensorsConfig
from hydro_crowd_sim.core.state import AgentData
from hydro_crowd_sim.core.traffic import obstacles_at, start_episode
from hydro_crowd_sim.core.world import LabelMap
from hydro_msgs_py.classes import CLASS_ID, NUM_CLASSES

PED, VEH, AGENT = CLASS_ID['pedestrian'], CLASS_ID['vehicle'], CLASS_ID['agent']
GOAL, SIDEWALK, ROAD = CLASS_ID['goal'], CLASS_ID['sidewalk'], CLASS_ID['road']
CFG = BevConfig(width=64, height=64, resolution=0.125, goal_radius_px=1.5, draw_agent=True)
RES = 0.05


def flat_map():
    labels = np.full((400, 400), SIDEWALK, np.uint8)
    labels[:, 300:] = ROAD  # x >= 5 m
    return LabelMap(labels, np.array([-10.0, -10.0]), RES)


def render(boxes=(), pose=(0.0, 0.0, 0.0), goal=None, agent=None, cfg=CFG):
    b = np.array(boxes, dtype=np.float64).reshape(-1, 7)
    return BevRenderer(cfg).render(np.array(pose), flat_map(), b, goal, agent)


def centroid(mask):
    rows, cols = np.nonzero(mask)
    return rows.mean(), cols.mean()


def test_pedestrian_left_appears_left_and_ahead_appears_up():
    left = render([[0.0, 2.0, 0.0, 0.15, 0.25, 1.7, PED]])
    r, c = centroid(left == PED)
    assert c == pytest.approx(32 - 2.0 / 0.125, abs=0.6) and r == pytest.approx(32, abs=0.6)
    ahead = render([[2.0, 0.0, 0.0, 0.15, 0.25, 1.7, PED]])
    r, c = centroid(ahead == PED)
    assert r == pytest.approx(32 - 2.0 / 0.125, abs=0.6) and c == pytest.approx(32, abs=0.6)


def test_map_turns_with_the_agent():
    # agent at (1.5, 0) facing +y (yaw 90 deg): a pedestrian at world (1.5, 2) is straight
    # ahead (up), a car at world (-0.5, 0) on its left
    img = render([[1.5, 2.0, 0.0, 0.15, 0.25, 1.7, PED], [-0.5, 0.0, 0.0, 0.5, 0.5, 1.5, VEH]],
                 pose=(1.5, 0.0, math.pi / 2))
    r, c = centroid(img == PED)
    assert r < 20 and c == pytest.approx(32, abs=0.6)
    r, c = centroid(img == VEH)
    assert c < 20 and r == pytest.approx(32, abs=0.6)
    # road (world x >= 5) is to the agent's right: column 63 at body y = -3.94 m, world x = 5.44 m
    assert img[32, 63] == ROAD and img[32, 0] == SIDEWALK


def test_oriented_box_shape_and_static_layer():
    # a 2 m x 0.5 m car ahead, turned 90 deg: long side across the image (columns)
    img = render([[2.0, 0.0, math.pi / 2, 1.0, 0.25, 1.5, VEH]])
    rows, cols = np.nonzero(img == VEH)
    assert np.ptp(cols) + 1 == 16 and np.ptp(rows) + 1 == 4
    # road for x >= 5 m: rows with body x > 5 lie above row 32 - 40 = -8: none; behind: sidewalk
    assert (img[img != VEH] == SIDEWALK).all()
    img = render(pose=(3.0, 0.0, 0.0))  # x >= 5 m now starts 2 m ahead: rows < 16
    assert (img[:16] == ROAD).all() and (img[16:] == SIDEWALK).all()


def test_agent_box_and_goal_marker():
    img = render(goal=np.array([1.0, -1.0]), agent=np.array([0.15, 0.25]))
    r, c = centroid(img == AGENT)
    assert r == pytest.approx(31.5, abs=0.01) and c == pytest.approx(31.5, abs=0.01)
    r, c = centroid(img == GOAL)
    assert r == pytest.approx(32 - 8, abs=0.6) and c == pytest.approx(32 + 8, abs=0.6)
    # a goal off the map is drawn on the border in its direction
    far = render(goal=np.array([100.0, 0.0]))
    r, c = centroid(far == GOAL)
    assert r < 2 and c == pytest.approx(32, abs=1)
    assert goal_pixel(np.array([0.0, 100.0]), CFG) == pytest.approx((32.0, 0.5))
    assert goal_pixel(np.array([-100.0, -100.0]), CFG) == pytest.approx((63.5, 63.5))


def test_scenario_sensors_render_valid_class_images():
    sc = build_scenario(1, 'SI')
    crowd = spawn_crowd(sc, 0.5, np.random.default_rng(3))
    obs = obstacles_at(start_episode(sc, 3), 0.0)
    sensors = SemanticSensors(sc, SensorsConfig.load())
    agent = AgentData(position=sc.agent_start[:2].copy(), yaw=float(sc.agent_start[2]))
    fpv, bev = sensors.render(agent, crowd, obs, 0.0)
    for img in (fpv, bev):
        assert img.shape == (64, 64) and img.dtype == np.uint8 and img.max() < NUM_CLASSES
    assert (bev == AGENT).any() and (bev == GOAL).any()
    assert (fpv == CLASS_ID['sky']).any() and (fpv == SIDEWALK).any()
