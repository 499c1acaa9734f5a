"""The built scenario (``Scenario``) and the path type names: the piece the world builders
(``road``, ``open_space``, ``replay``), spawning, traffic and feasibility share.

It imports the world's data types, never the builders, so every core module can import it
and ``scenario`` (the public interface) can import them all without an import cycle.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .geometry2d import first_polygon
from .state import StaticGeometry
from .traffic import Lane, SignalPlan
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
