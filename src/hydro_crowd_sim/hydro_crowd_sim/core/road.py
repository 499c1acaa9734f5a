"""A road scenario from a site of a world file (``config/worlds/env<N>.yaml``; the schema and
the raster pieces are in ``world``): layers rasterised to the label map, S_ped and its walls,
crosswalks with their gates and signals, vehicle lanes, the walk graph and the agent's task.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hydro_msgs_py.classes import CLASS_ID, class_id

from .config_check import Node, load_yaml
from .scenario_types import Scenario
from .traffic import check_signal_conflicts, parse_lanes, parse_signals
from .world import (
    LAYER_CLASSES,
    Crosswalk,
    Shape,
    crosswalk_gates,
    inside_bounds,
    parse_eoa,
    parse_pedestrians,
    parse_shape,
    parse_walk_graph,
    rasterize,
    segment_walkable,
    wall_segments,
)

WORLD_KEYS = ('env_id', 'description', 'dt', 'resolution', 'pedestrians', 'sites')
SITE_KEYS = ('description', 'bounds', 'layers', 'crosswalks', 'signals', 'lanes', 'walk_graph',
             'agent', 'eoa')
AGENT_KEYS = ('start', 'goal', 'route', 'goal_radius', 'time_limit')


def _value(over: Node, node: Node, key: str, lo: float, hi: float, default=...) -> float:
    """``key`` from the keyword overrides if given there, else from the file; in (lo, hi]."""
    src = over if over.has(key) else node
    return src.get(key, default).number(lo, hi, lo_open=True)


def build_road_scenario(path: str | Path, path_type: str, **overrides: object) -> Scenario:
    """Load ``path`` and build the site ``path_type``; any error names the file and key."""
    root = load_yaml(path).mapping(WORLD_KEYS)
    env_id = root.get('env_id').value
    if not isinstance(env_id, int | str) or isinstance(env_id, bool):
        raise root.error(f'expected an integer or a string, got {env_id!r}', 'env_id')
    over = Node(overrides, f'{path} (overrides)')
    dt = _value(over, root, 'dt', 0.0, 1.0)
    res = root.get('resolution', 0.05).number(0.005, 1.0)
    peds = parse_pedestrians(root.get('pedestrians', {}))
    sites = root.get('sites')
    if not sites.has(path_type):
        names = [k for k, _ in sites.items()]
        raise sites.error(f'no site for path type {path_type!r}; this file has {names}')
    site = sites.get(path_type).mapping(SITE_KEYS)

    bounds = site.get('bounds').vector(4)
    if bounds[2] <= bounds[0] or bounds[3] <= bounds[1]:
        raise site.error('expected [xmin, ymin, xmax, ymax] with max > min', 'bounds')
    layers = []
    for layer in site.get('layers').seq(1):
        layer.mapping(['class', 'rect', 'polygon', 'circle', 'ring'])
        name = layer.get('class').string()
        if name not in LAYER_CLASSES:
            try:
                class_id(name)
            except ValueError as exc:
                raise layer.error(str(exc), 'class') from None
            raise layer.error(f'class {name!r} is not a map layer; layers: {list(LAYER_CLASSES)}',
                              'class')
        layers.append((CLASS_ID[name], inside_bounds(parse_shape(layer), bounds, layer)))
    cw_nodes = site.get('crosswalks', []).seq()
    cw_polys = []
    for cw in cw_nodes:
        cw.mapping(['id', 'rect', 'polygon', 'signal'])
        cw_polys.append(inside_bounds(parse_shape(cw), bounds, cw).polygon)
    layers += [(CLASS_ID['crosswalk'], Shape(p)) for p in cw_polys]
    label_map = rasterize(bounds, res, layers)
    walkable_area = float(label_map.walkable().sum()) * res * res
    if walkable_area <= 0:
        raise site.error('the site has no walkable area (no sidewalk or crosswalk)', 'layers')

    signals = parse_signals(site.get('signals')) if site.has('signals') else None
    crosswalks = []
    for cw, poly in zip(cw_nodes, cw_polys, strict=True):
        sig = cw.get('signal', None).value
        if sig is not None and (signals is None or sig not in signals.groups):
            known = [] if signals is None else sorted(signals.groups)
            raise cw.error(f'unknown signal group {sig!r}; groups: {known}', 'signal')
        crosswalks.append(Crosswalk(str(cw.get('id').value), poly, sig,
                                    crosswalk_gates(label_map, poly)))
    lanes = parse_lanes(site.get('lanes', []), signals)
    check_signal_conflicts(site.get('lanes', []), lanes, crosswalks, signals)

    agent = site.get('agent').mapping(AGENT_KEYS)
    start = agent.get('start').vector(3)
    goal = agent.get('goal').vector(2)
    via = agent.get('route', []).points(0) if agent.get('route', []).value else np.zeros((0, 2))
    route = np.concatenate([start[None, :2], via, goal[None]])
    for k in range(len(route) - 1):
        if not segment_walkable(label_map, route[k], route[k + 1]):
            raise agent.error(f'route leg {k} {route[k].tolist()} -> {route[k + 1].tolist()} '
                              'leaves S_ped', 'route')
    goal_radius = _value(over, agent, 'goal_radius', 0.05, 10.0, default=0.5)
    time_limit = _value(over, agent, 'time_limit', 0.0, 3600.0)
    over.mapping(['dt', 'goal_radius', 'time_limit'])
    eoa = parse_eoa(site.get('eoa')) if site.has('eoa') else None
    if path_type == 'EOA' and eoa is None:
        raise site.error('an EOA site needs an eoa: section', 'eoa')

    return Scenario(
        name=f'env{env_id}_{path_type}',
        env_id=env_id,
        path_type=path_type,
        geometry=wall_segments(label_map),
        walkable_area=walkable_area,
        agent_start=start,
        agent_goal=goal,
        goal_radius=goal_radius,
        agent_route=route,
        time_limit=time_limit,
        dt=dt,
        bounds=bounds,
        label_map=label_map,
        pedestrians=peds,
        crowd_layout='graph',
        walk_graph=parse_walk_graph(site.get('walk_graph'), label_map),
        crosswalks=tuple(crosswalks),
        signals=signals,
        lanes=lanes,
        eoa=eoa,
    )
