"""Top-down pictures: size, what is drawn where, signal colours, PNG output."""

from __future__ import annotations

import cv2
import numpy as np

from hydro_crowd_sim.core.scenario import build_scenario, obstacles_at, spawn_crowd, start_episode
from hydro_crowd_sim.core.topdown import AGENT_RGB, PED_RGB, render_topdown, save_png


def pixel(img, sc, xy, ppm):
    u = int((xy[0] - sc.bounds[0]) * ppm)
    v = int((sc.bounds[3] - xy[1]) * ppm)
    return tuple(int(c) for c in img[v, u])


def test_picture_shows_crowd_agent_and_vehicles():
    sc = build_scenario(1, 'SI')
    crowd = spawn_crowd(sc, 0.3, np.random.default_rng(0))
    obs = obstacles_at(start_episode(sc, 0), 0.0)
    ppm = 60.0
    img = render_topdown(sc, crowd, obs, t=0.0, px_per_m=ppm, show_graph=False)
    w = round((sc.bounds[2] - sc.bounds[0]) * ppm)
    h = round((sc.bounds[3] - sc.bounds[1]) * ppm)
    assert img.shape == (h, w, 3) and img.dtype == np.uint8
    back = crowd.position - 0.07 * np.stack([np.cos(crowd.yaw), np.sin(crowd.yaw)], 1)
    hits = [pixel(img, sc, p, ppm) == PED_RGB for p in back[:50]]
    assert np.mean(hits) > 0.8  # behind the heading tick, the body is painted
    assert pixel(img, sc, sc.agent_start[:2] + np.array([-0.05, 0.05]), ppm) == AGENT_RGB
    lo, hi = sc.bounds[:2], sc.bounds[2:]
    on_map = obs.active & ((obs.center >= lo) & (obs.center <= hi)).all(1)
    vehicle = obs.center[on_map][0]  # (off the map, on a lane's approach: not drawn)
    assert pixel(img, sc, vehicle, ppm) == (0, 0, 142)


def test_gate_colour_follows_the_signal():
    sc = build_scenario(1, 'SI')
    ppm = 20.0
    east = next(cw for cw in sc.crosswalks if cw.id == 'E')
    mid = east.gates[0].mean(axis=0)
    walk = render_topdown(sc, t=30.0, px_per_m=ppm, show_graph=False)
    stop = render_topdown(sc, t=5.0, px_per_m=ppm, show_graph=False)
    g, r = pixel(walk, sc, mid, ppm), pixel(stop, sc, mid, ppm)
    assert g[1] > 150 and g[0] < 60
    assert r[0] > 200 and r[1] < 60


def test_open_space_and_png(tmp_path):
    sc = build_scenario('open', 'circle', n_pedestrians=6)
    img = render_topdown(sc, spawn_crowd(sc, None, np.random.default_rng(0)))
    path = tmp_path / 'circle.png'
    save_png(path, img)
    back = cv2.imread(str(path))
    assert back is not None and back.shape == img.shape
    assert np.array_equal(back[..., ::-1], img)
