#!/usr/bin/env python3
"""Write PNG strips (top-down scene | first-person semantic image | BEV map) for scenarios.

Each row is one scenario after ``--steps`` simulator steps of a walk along the agent's
route: the top-down view is the label map around the agent with the pedestrians and vehicles
drawn as their boxes (agent in yellow, its view cone in white, BEV extent in
green); the two sensor images are colour-coded with ``hydro_msgs_py.classes.colorize``.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import cv2
import matplotlib
import numpy as np

matplotlib.use('Agg')
import matplotlib.pyplot as plt

from hydro_crowd_sim.core.camera import scene_boxes
from hydro_crowd_sim.core.geometry2d import box_corners
from hydro_crowd_sim.core.route_walk import walk_episode
from hydro_crowd_sim.core.scenario import build_scenario
from hydro_crowd_sim.core.sensors import SemanticSensors
from hydro_crowd_sim.core.sensors_config import SensorsConfig
from hydro_crowd_sim.core.sim import SimConfig, Simulator
from hydro_msgs_py.classes import CLASSES, PALETTE, colorize

DEFAULT_SCENES = ('1:SI', '1:RAB', '1:LANE', '1:EOA', '2:USI')


def top_down(sim: Simulator, cfg: SensorsConfig, half: float, px: int) -> np.ndarray:
    """RGB top-down crop (px x px, north up) of +-half m around the agent."""
    lm = sim.scenario.label_map
    ag = sim.agent.data
    res = 2 * half / px
    xs = ag.position[0] - half + (np.arange(px) + 0.5) * res
    ys = ag.position[1] + half - (np.arange(px) + 0.5) * res
    gx, gy = np.meshgrid(xs, ys)
    img = colorize(lm.class_at(np.stack([gx.ravel(), gy.ravel()], 1)).reshape(px, px)).copy()

    def to_px(p: np.ndarray) -> np.ndarray:
        return np.stack([(p[..., 0] - xs[0]) / res, (ys[0] - p[..., 1]) / res], -1)

    boxes = scene_boxes(sim.crowd, sim.obstacles)
    corners = box_corners(boxes[:, :2], boxes[:, 2], boxes[:, 3:5])
    for b, c in zip(boxes, corners, strict=True):
        colour = tuple(int(v) for v in PALETTE[int(b[6])])
        cv2.fillPoly(img, [np.round(to_px(c)).astype(np.int32)], colour)
    a = box_corners(ag.position[None], np.array([ag.yaw]), 0.5 * ag.box[None, :2])[0]
    cv2.fillPoly(img, [np.round(to_px(a)).astype(np.int32)], (255, 200, 0))
    fov = math.radians(cfg.camera.hfov_deg) / 2
    for s in (-1, 1):
        tip = ag.position + 6.0 * np.array([math.cos(ag.yaw + s * fov), math.sin(ag.yaw + s * fov)])
        cv2.line(img, tuple(np.round(to_px(ag.position)).astype(int)),
                 tuple(np.round(to_px(tip)).astype(int)), (255, 255, 255), 1)  # fmt: skip
    bh, bw = cfg.bev.height * cfg.bev.resolution / 2, cfg.bev.width * cfg.bev.resolution / 2
    sq = box_corners(ag.position[None], np.array([ag.yaw]), np.array([[bh, bw]]))[0]
    cv2.polylines(img, [np.round(to_px(sq)).astype(np.int32)], True, (0, 255, 0), 1)
    goal = to_px(sim.scenario.agent_goal)
    cv2.circle(img, tuple(np.round(goal).astype(int)), 4, (0, 255, 0), -1)
    return img


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--scenes', nargs='+', default=list(DEFAULT_SCENES),
                    help='ENV:PATH_TYPE items (default: %(default)s)')
    ap.add_argument('--density', type=float, default=1.0, help='pedestrians per m^2')
    ap.add_argument('--steps', type=int, default=40, help='simulator steps before the picture')
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--half', type=float, default=12.0, help='top-down half width, m')
    ap.add_argument('--config', type=Path, default=None, help='sensors.yaml (default config/)')
    ap.add_argument('--out', type=Path, default=Path('docs/sensors/sensor_strip.png'))
    args = ap.parse_args()

    cfg = SensorsConfig.load(args.config)
    rows = []
    for item in args.scenes:
        env, path_type = item.split(':')
        sc = build_scenario(int(env), path_type)
        sim = Simulator(sc, SimConfig(density=args.density))
        for _ in walk_episode(sim, args.seed, args.steps, args.steps, restart_on_end=True):
            pass
        sensors = SemanticSensors(sc, cfg)
        fpv, bev = sensors.render(sim.agent.data, sim.crowd, sim.obstacles, sim.t)
        rows.append((sc.name, top_down(sim, cfg, args.half, 384), colorize(fpv), colorize(bev)))

    fig, axes = plt.subplots(len(rows), 3, figsize=(11, 3.6 * len(rows)), squeeze=False)
    for ax_row, (name, td, fpv, bev) in zip(axes, rows, strict=True):
        for ax, img, title in zip(ax_row, (td, fpv, bev),
                                  (f'{name} (top-down, north up)', 'FPV g^t', 'BEV m^t'),
                                  strict=True):  # fmt: skip
            ax.imshow(img, interpolation='nearest')
            ax.set_title(title, fontsize=9)
            ax.set_xticks([])
            ax.set_yticks([])
    handles = [plt.Rectangle((0, 0), 1, 1, color=np.array(c.rgb) / 255) for c in CLASSES]
    fig.legend(handles, [c.name for c in CLASSES], loc='lower center', ncol=6, fontsize=8)
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=80)
    print(f'wrote {args.out}')


if __name__ == '__main__':
    main()
