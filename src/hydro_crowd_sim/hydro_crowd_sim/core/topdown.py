"""Top-down pictures of a scenario for people to look at (opencv drawing, RGB uint8).

Shows the semantic map (class palette of ``hydro_msgs_py``), walls, crosswalk gates (green:
pedestrians may enter, red: closed), the pedestrians' walk graph, vehicle lanes, the agent's
start, route and goal (goal circle = goal radius), pedestrians as oriented boxes with a
heading tick (replayed ones in purple), vehicles, the EOA obstacle (dashed before it
appears), the agent's box and heading, and a caption with the time and signal state.
"""

from __future__ import annotations

import itertools
from typing import TYPE_CHECKING

import cv2
import numpy as np

from hydro_msgs_py.classes import CLASS_ID, PALETTE

from .geometry2d import box_corners
from .state import AgentData, CrowdData, DynamicObstacles
from .traffic import crossing_allowed

if TYPE_CHECKING:
    from .scenario_types import Scenario

_SHIFT = 4
_S = float(1 << _SHIFT)
PED_RGB = (220, 20, 60)
REPLAY_RGB = (140, 60, 200)
VEHICLE_RGB = (0, 0, 142)
AGENT_RGB = (255, 200, 0)
ROUTE_RGB = (255, 120, 0)
GOAL_RGB = (0, 170, 0)
WALL_RGB = (40, 40, 40)


class _Canvas:
    """World-to-pixel transform (x right, y up) and subpixel drawing helpers."""

    def __init__(self, bounds: np.ndarray, px_per_m: float) -> None:
        self.x0, self.y1 = float(bounds[0]), float(bounds[3])
        self.ppm = px_per_m
        self.w = round((bounds[2] - bounds[0]) * px_per_m)
        self.h = round((bounds[3] - bounds[1]) * px_per_m)

    def px(self, pts: np.ndarray) -> np.ndarray:
        pts = np.asarray(pts, dtype=np.float64)
        uv = np.stack([(pts[..., 0] - self.x0) * self.ppm, (self.y1 - pts[..., 1]) * self.ppm],
                      -1)
        return np.round(uv * _S).astype(np.int32)

    def lines(self, img, segs, rgb, thick=1) -> None:
        for a, b in self.px(segs):
            cv2.line(img, tuple(a), tuple(b), rgb, thick, cv2.LINE_AA, _SHIFT)

    def poly(self, img, pts, rgb, closed=True, thick=1) -> None:
        cv2.polylines(img, [self.px(pts)], closed, rgb, thick, cv2.LINE_AA, _SHIFT)

    def fill(self, img, pts, rgb) -> None:
        cv2.fillPoly(img, [self.px(pts)], rgb, cv2.LINE_AA, _SHIFT)

    def circle(self, img, c, r_m, rgb, thick=1) -> None:
        cv2.circle(img, tuple(self.px(c)), max(round(r_m * self.ppm * _S), int(3 * _S)), rgb,
                   thick, cv2.LINE_AA, _SHIFT)


def _dashed(canvas: _Canvas, img, pts: np.ndarray, rgb, dash_m: float = 0.6) -> None:
    closed = np.concatenate([pts, pts[:1]])
    for a, b in itertools.pairwise(closed):
        n = max(1, int(np.linalg.norm(b - a) / dash_m))
        t = np.linspace(0, 1, n + 1)
        for k in range(0, n, 2):
            canvas.lines(img, np.array([[a + t[k] * (b - a), a + t[k + 1] * (b - a)]]), rgb, 2)


def _boxes(canvas, img, center, yaw, half, rgb, heading=True) -> None:
    if not len(center):
        return
    corners = box_corners(center, yaw, half)
    for k in range(len(center)):
        canvas.fill(img, corners[k], rgb)
        canvas.poly(img, corners[k], (20, 20, 20), True, 1)
    if heading:
        tip = center + np.stack([np.cos(yaw), np.sin(yaw)], 1) * (half[:, 0:1] + 0.15)
        canvas.lines(img, np.stack([center, tip], 1), (20, 20, 20), 1)


def render_topdown(
    scenario: Scenario,
    crowd: CrowdData | None = None,
    obstacles: DynamicObstacles | None = None,
    agent: AgentData | None = None,
    t: float = 0.0,
    px_per_m: float = 20.0,
    show_graph: bool = True,
    caption: str | None = None,
) -> np.ndarray:
    """An RGB (H, W, 3) uint8 top-down picture of the scenario at time t."""
    cv = _Canvas(scenario.bounds, px_per_m)
    base = PALETTE[scenario.label_map.labels[::-1]]
    img = cv2.resize(base, (cv.w, cv.h), interpolation=cv2.INTER_NEAREST)
    img = (0.75 * img + 0.25 * 255).astype(np.uint8)
    for lane in scenario.lanes:
        cv.poly(img, lane.points, (235, 235, 120), False, 1)
    if show_graph and scenario.walk_graph is not None:
        g = scenario.walk_graph
        cv.lines(img, g.nodes[g.edges], (170, 170, 170), 1)
    if len(scenario.geometry.walls):
        cv.lines(img, scenario.geometry.walls, WALL_RGB, 2)
    allowed = crossing_allowed(scenario, t)
    for cw, ok in zip(scenario.crosswalks, allowed, strict=True):
        if len(cw.gates):
            cv.lines(img, cw.gates, (0, 190, 0) if ok else (230, 0, 0), 3)
    cv.poly(img, scenario.agent_route, ROUTE_RGB, False, 2)
    cv.circle(img, scenario.agent_start[:2], 0.25, ROUTE_RGB, 2)
    cv.circle(img, scenario.agent_goal, scenario.goal_radius, GOAL_RGB, 2)
    if obstacles is not None:
        for k in range(len(obstacles.center)):
            rgb = tuple(int(v) for v in PALETTE[obstacles.semantic[k]])
            corners = box_corners(obstacles.center[k : k + 1], obstacles.yaw[k : k + 1],
                                  obstacles.half_extent[k : k + 1])[0]
            if obstacles.active[k]:
                cv.fill(img, corners, rgb)
                cv.poly(img, corners, (0, 0, 0), True, 2)
            elif obstacles.semantic[k] == CLASS_ID['obstacle']:  # EOA, not yet there
                _dashed(cv, img, corners, (90, 90, 90))
    if crowd is not None and crowd.n:
        on = crowd.active
        for mask, rgb in ((on & crowd.reactive, PED_RGB), (on & ~crowd.reactive, REPLAY_RGB)):
            _boxes(cv, img, crowd.position[mask], crowd.yaw[mask], 0.5 * crowd.box[mask, :2],
                   rgb)
    a = agent
    if a is None:
        a = AgentData(position=scenario.agent_start[:2].copy(), yaw=float(scenario.agent_start[2]))
    _boxes(cv, img, a.position[None], np.array([a.yaw]), 0.5 * a.box[None, :2], AGENT_RGB)
    text = caption if caption is not None else _caption(scenario, crowd, t)
    lines = text.split('\n')
    scale = min(0.5, 0.5 * cv.w / 620)
    step = int(20 * scale / 0.5)
    cv2.rectangle(img, (0, 0), (cv.w, 6 + step * len(lines)), (255, 255, 255), -1)
    for i, line in enumerate(lines):
        cv2.putText(img, line, (6, step * (i + 1)), cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0),
                    1, cv2.LINE_AA)
    return img


def _caption(scenario: Scenario, crowd: CrowdData | None, t: float) -> str:
    n = int(crowd.active.sum()) if crowd is not None else 0
    lines = [f'{scenario.name}  t = {t:.1f} s  pedestrians {n}  '
             f'({n / scenario.walkable_area:.2f} per m^2 of S_ped = {scenario.walkable_area:.0f})']
    if scenario.signals is not None:
        allowed = crossing_allowed(scenario, t)
        state = ' '.join(f'{cw.id}:{"walk" if ok else "stop"}'
                         for cw, ok in zip(scenario.crosswalks, allowed, strict=True))
        lines.append(f'pedestrian signals  {state}')
    return '\n'.join(lines)


def save_png(path, image: np.ndarray) -> None:
    """Write an RGB image as PNG."""
    bgr = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
    if not cv2.imwrite(str(path), bgr, [cv2.IMWRITE_PNG_COMPRESSION, 9]):
        raise OSError(f'could not write {path}')
