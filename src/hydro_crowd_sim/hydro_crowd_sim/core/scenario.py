"""A built scenario (a world + a path type) and the functions that populate and animate it.

This module is the interface between the world (maps, scenarios, crowds spawned on them) and
the dynamics (``sim.py``). Everything here is a deterministic function of the scenario, an
explicit ``np.random.Generator`` or seed, and the time ``t``.

Public API::

    build_scenario(env, path_type, config_dir=None, **overrides) -> Scenario
        env: 1, 2, 3 (road worlds, ``config/worlds/env<N>.yaml``), a world file path, or
        'open' (CrowdNav open space: path_type 'circle' | 'square').
        Road path types: 'SI', 'USI', 'RAB', 'LANE', 'EOA'. Overrides: time_limit, goal_radius,
        dt, n_pedestrians (open space), radius (circle), width (square).
    build_replay_scenario(path, ...) -> Scenario         (``replay.py``, path_type 'ethucy')
    spawn_crowd(scenario, density, rng, max_waypoints=8, n=None) -> CrowdData
        n = round(density * S_ped) non-overlapping pedestrians (oriented boxes), routes over
        sidewalks and crosswalks; raises ValueError naming the density and the max that fits.
    respawn(scenario, crowd, rng, t, keep_clear=None) -> np.ndarray (indices respawned)
        In place: slots that finished their route (route_index >= route_len), left the
        bounds, or are inactive (among the first n) get a new spawn, route and track id.
    start_episode(scenario, seed) -> Episode       seeded vehicle offsets and EOA appearance
    place_eoa(episode, position) -> Episode        the EOA obstacle ahead of the agent
    obstacles_at(episode, t) -> DynamicObstacles   vehicles (stop on red) + the EOA obstacle
    crossing_allowed(scenario, t) -> (C,) bool     pedestrian signal per crosswalk (walk phase)
    closed_crosswalk_walls(scenario, t) -> (G, 2, 2) gate segments of crosswalks closed at t

Contract with the dynamics: pedestrians walk ``waypoints[i, route_index[i]]`` and the dynamics
advance ``route_index`` when a waypoint is reached; a pedestrian with
``route_index >= route_len`` has finished and is respawned by ``respawn``. Closed crosswalk
gates are walls for pedestrians that are *outside* the crosswalk polygon (use
``on_crosswalk``) so that people already crossing when the signal changes can finish.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from .geometry2d import first_polygon
from .state import StaticGeometry
from .traffic import (
    Episode,
    Lane,
    SignalPlan,
    closed_crosswalk_walls,
    crossing_allowed,
    obstacles_at,
    place_eoa,
    start_episode,
)
from .world import Crosswalk, EoaSpec, LabelMap, PedestrianSpec, WalkGraph, eroded_walkable

PATH_TYPES_ROAD: tuple[str, ...] = ('SI', 'USI', 'RAB', 'LANE', 'EOA')
PATH_TYPES_OPEN: tuple[str, ...] = ('circle', 'square')
PATH_TYPES: tuple[str, ...] = (*PATH_TYPES_ROAD, *PATH_TYPES_OPEN, 'ethucy')


@dataclass(frozen=True, eq=False)
class Scenario:
    """One built scenario: static world, agent task, crowd layout and dynamic obstacles."""

    name: str
    env_id: int | str
    path_type: str  # one of PATH_TYPES
    geometry: StaticGeometry  # walls around S_ped + static obstacles' edges
    walkable_area: float  # S_ped, m^2 (raster count x cell area)
    agent_start: np.ndarray  # (3,) x, y, yaw
    agent_goal: np.ndarray  # (2,)
    goal_radius: float  # m
    agent_route: np.ndarray  # (K, 2) from start to goal
    time_limit: float  # L, s
    dt: float  # simulation step the scenario was designed for, s
    bounds: np.ndarray  # (4,) xmin, ymin, xmax, ymax
    label_map: LabelMap  # top-down raster of class ids (for BEV, pictures, spawning)
    pedestrians: PedestrianSpec  # rest box and desired speed ranges
    crowd_layout: str  # 'graph' (road worlds), 'circle', 'square', 'replay'
    walk_graph: WalkGraph | None = None  # pedestrian routes (road worlds)
    crosswalks: tuple[Crosswalk, ...] = ()
    signals: SignalPlan | None = None  # SI only
    lanes: tuple[Lane, ...] = ()  # vehicle lanes
    eoa: EoaSpec | None = None  # EOA only
    replay: object | None = None  # replay.Replay for 'ethucy'
    open_space_size: float = 0.0  # circle radius / square width (CrowdNav conventions)
    default_n: int = 0  # CrowdNav's N for open space (used when density is None)

    @cached_property
    def sight_mask(self) -> np.ndarray:
        """(H, W) bool: S_ped eroded by one cell, for line-of-sight tests by sampling."""
        return eroded_walkable(self.label_map, self.label_map.resolution)

    @cached_property
    def spawn_mask(self) -> np.ndarray:
        """S_ped eroded by the largest rest box's circumradius: boxes centred there fit."""
        return eroded_walkable(self.label_map, self.pedestrians.max_radius)

    @cached_property
    def spawn_cells(self) -> np.ndarray:
        """(M, 2) centres of the ``spawn_mask`` cells; raises if no pedestrian fits at all."""
        cells = self.label_map.cell_centers(self.spawn_mask)
        if not len(cells):
            raise ValueError(f'{self.name}: S_ped has no room for a single pedestrian box')
        return cells

    @cached_property
    def _crosswalk_polygons(self) -> tuple[np.ndarray, np.ndarray]:
        """The crosswalks' polygons as (vertices, starts) for ``first_polygon``."""
        polys = [np.asarray(cw.polygon, dtype=np.float64) for cw in self.crosswalks]
        starts = np.cumsum([0] + [len(p) for p in polys]).astype(np.int64)
        return (np.concatenate(polys) if polys else np.zeros((0, 2))), starts

    def on_crosswalk(self, points: np.ndarray) -> np.ndarray:
        """(N,) index of the (first) crosswalk containing each point, -1 when on none."""
        return first_polygon(points, *self._crosswalk_polygons)


def default_config_dir() -> Path:
    """``<repo>/config/worlds`` resolved from this file (symlink-install keeps the source)."""
    here = Path(__file__).resolve()
    for parent in here.parents:
        cand = parent / 'config' / 'worlds'
        if cand.is_dir():
            return cand
    raise FileNotFoundError(f'config/worlds not found above {here}')


def build_scenario(
    env: int | str, path_type: str, config_dir: str | Path | None = None, **overrides: object
) -> Scenario:
    """Build the scenario ``path_type`` of environment ``env`` (see module docstring)."""
    from .open_space import build_open_space
    from .world import build_road_scenario

    if path_type in PATH_TYPES_OPEN:
        return build_open_space(path_type, **overrides)
    if path_type not in PATH_TYPES_ROAD:
        raise ValueError(f'unknown path_type {path_type!r}; known: {", ".join(PATH_TYPES)}')
    if isinstance(env, str) and (env.endswith('.yaml') or '/' in env):
        path = Path(env)
    else:
        path = Path(config_dir) if config_dir is not None else default_config_dir()
        path = path / f'env{env}.yaml'
    return build_road_scenario(path, path_type, **overrides)


from .spawn import respawn, spawn_crowd  # noqa: E402  (spawn imports Scenario lazily)

__all__ = [
    'PATH_TYPES',
    'Episode',
    'Scenario',
    'build_scenario',
    'closed_crosswalk_walls',
    'crossing_allowed',
    'obstacles_at',
    'place_eoa',
    'respawn',
    'spawn_crowd',
    'start_episode',
]
