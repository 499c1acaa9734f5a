"""CrowdNav's open-space scenarios: circle crossing and square crossing.

Conventions follow CrowdNav (Chen et al. 2019, ``crowd_sim.py``): circle radius 4 m with each
pedestrian starting on the circle (position noise up to +-0.5 m) and heading to the opposite
point; square width 10 m with start and goal on opposite sides; the robot starts at (0, -4)
and goes to (0, 4); time limit 25 s; default N = 5. The arena has no walls; its walkable area
(used for densities) is the square arena: side 2 * (radius + 2) for the circle, width + 2
for the square.
"""

from __future__ import annotations

import numpy as np

from hydro_msgs_py.classes import CLASS_ID

from .scenario_types import Scenario
from .state import StaticGeometry
from .world import LabelMap, PedestrianSpec

ROBOT_OFFSET = 4.0  # CrowdNav: robot at (0, -circle_radius), goal (0, circle_radius)


def build_open_space(
    path_type: str,
    n_pedestrians: int = 5,
    radius: float = 4.0,
    width: float = 10.0,
    time_limit: float = 25.0,
    goal_radius: float = 0.3,
    dt: float = 0.1,
    resolution: float = 0.05,
) -> Scenario:
    """The 'circle' or 'square' crossing scenario (see module docstring)."""
    checks = {'n_pedestrians': (n_pedestrians, 0, 100000), 'radius': (radius, 0.5, 100.0),
              'width': (width, 0.5, 200.0), 'time_limit': (time_limit, 1e-3, 3600.0),
              'goal_radius': (goal_radius, 0.01, 10.0), 'dt': (dt, 1e-4, 1.0),
              'resolution': (resolution, 0.005, 1.0)}
    for key, (v, lo, hi) in checks.items():
        if not lo <= v <= hi:
            raise ValueError(f'open space {path_type}: {key} must be in [{lo}, {hi}], got {v}')
    if path_type == 'circle':
        half, size = radius + 2.0, radius
    elif path_type == 'square':
        half, size = width / 2 + 1.0, width
    else:
        raise ValueError(f'unknown open-space path type {path_type!r}; use circle or square')
    offset = min(ROBOT_OFFSET, half - 0.5)
    cells = round(2 * half / resolution)
    labels = np.full((cells, cells), CLASS_ID['sidewalk'], np.uint8)
    labels.setflags(write=False)
    start = np.array([0.0, -offset, np.pi / 2])
    goal = np.array([0.0, offset])
    return Scenario(
        name=f'open_{path_type}',
        env_id='open',
        path_type=path_type,
        geometry=StaticGeometry(np.zeros((0, 2, 2)), np.zeros(0, np.uint8)),
        walkable_area=float((cells * resolution) ** 2),
        agent_start=start,
        agent_goal=goal,
        goal_radius=float(goal_radius),
        agent_route=np.stack([start[:2], goal]),
        time_limit=float(time_limit),
        dt=float(dt),
        bounds=np.array([-half, -half, half, half]),
        label_map=LabelMap(labels, np.array([-half, -half]), resolution),
        pedestrians=PedestrianSpec(speed=(1.0, 1.0)),  # CrowdNav: v_pref = 1 m/s
        crowd_layout=path_type,
        open_space_size=float(size),
        default_n=int(n_pedestrians),
    )
