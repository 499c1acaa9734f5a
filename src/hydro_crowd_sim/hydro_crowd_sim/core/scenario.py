"""A built scenario (a world + a path type) and the functions that populate and animate it.

This module is the interface between the world (maps, scenarios, crowds spawned on them) and
the dynamics (``sim.py``). Everything here is a deterministic function of the scenario, an
explicit ``np.random.Generator`` or seed, and the time ``t``.

Public API::

    build_scenario(env, path_type, config_dir=None, **overrides) -> Scenario
        env: 1-4 (road worlds, ``config/worlds/env<N>.yaml``), a world file path, or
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

from pathlib import Path

from hydro_msgs_py.params import config_dir

from .open_space import build_open_space
from .road import build_road_scenario
from .scenario_types import PATH_TYPES, PATH_TYPES_OPEN, PATH_TYPES_ROAD, Scenario
from .spawn import respawn, spawn_crowd
from .traffic import (
    Episode,
    closed_crosswalk_walls,
    crossing_allowed,
    obstacles_at,
    place_eoa,
    start_episode,
)


def default_config_dir() -> Path:
    """The world files' folder: ``worlds/`` of ``hydro_msgs_py.params.config_dir()``
    (``$HYDRO_ROOT/config``)."""
    return config_dir() / 'worlds'


def build_scenario(
    env: int | str, path_type: str, config_dir: str | Path | None = None, **overrides: object
) -> Scenario:
    """Build the scenario ``path_type`` of environment ``env`` (see module docstring)."""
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


__all__ = [
    'PATH_TYPES',
    'PATH_TYPES_OPEN',
    'PATH_TYPES_ROAD',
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
