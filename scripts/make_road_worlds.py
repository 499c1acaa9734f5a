#!/usr/bin/env python3
"""Write the four road worlds ``config/worlds/env{1,2,3,4}.yaml`` from their layout parameters.

The YAML files are the source of truth the simulator reads (a user adds a map by writing
YAML, see ``config/worlds/README.md``); this script is how the three shipped ones were laid
out, so that their widths, radii and crossing positions stay consistent. Environment 1 trains;
2 and 3 test; 4 validates (``splits``' ``val_layout``: a layout neither trained nor tested on,
to choose models for layouts they have not seen). They differ in road and sidewalk widths,
crosswalk positions and roundabout radii; 4's values lie between 1's and 2's or differ from
every other's.
"""

from __future__ import annotations

import argparse
import itertools
import math
from pathlib import Path

import yaml

from hydro_crowd_sim.core.feasibility import TIME_FACTOR
from hydro_nav_policy.env import EnvConfig

ENVS = {
    1: dict(road=7.0, usi_road=5.0, sidewalk=4.0, cw=4.0, cw_off=1.0, extent=20.0,
            island=5.0, ring=6.0, arm=5.0, rab_sw=4.0, rab_cw_off=2.0, rab_extent=24.0,
            lane_sw=3.5, lane_len=40.0, eoa_sw=3.0),
    2: dict(road=5.25, usi_road=4.0, sidewalk=3.0, cw=3.0, cw_off=3.0, extent=18.0,
            island=4.0, ring=5.0, arm=4.0, rab_sw=3.0, rab_cw_off=4.0, rab_extent=21.0,
            lane_sw=2.5, lane_len=36.0, eoa_sw=2.5),
    3: dict(road=8.75, usi_road=6.0, sidewalk=5.0, cw=5.0, cw_off=0.5, extent=22.0,
            island=8.0, ring=7.0, arm=6.0, rab_sw=5.0, rab_cw_off=1.0, rab_extent=28.0,
            lane_sw=4.5, lane_len=44.0, eoa_sw=4.0),
    4: dict(road=6.0, usi_road=4.5, sidewalk=3.5, cw=3.5, cw_off=2.0, extent=19.0,
            island=6.5, ring=6.5, arm=5.5, rab_sw=3.5, rab_cw_off=3.0, rab_extent=24.0,
            lane_sw=3.0, lane_len=42.0, eoa_sw=3.25),
}
ROLES = {1: 'training', 2: 'test', 3: 'test', 4: 'validation'}
PORTAL_MARGIN = 0.1  # m between a portal's jitter disc and the map edge
VEHICLE = [4.5, 1.8, 1.5]
POST_TOP = 0.7  # m from the kerb: the lamp posts of the LANE sites stand at 0.3 .. 0.7 m
EOA_GAP = 0.75  # m free on either side of the EOA obstacle: agent width 0.5 + 0.1 + a margin


def r2(x: float) -> float:
    return round(float(x), 3)


def pt(x: float, y: float) -> list[float]:
    return [r2(x), r2(y)]


def rect(cls: str, x0: float, y0: float, x1: float, y1: float) -> dict:
    return {'class': cls, 'rect': [r2(x0), r2(y0), r2(x1), r2(y1)]}


def line_edges(names: list[str], keys: list[float]) -> list[list[str]]:
    """Edges chaining collinear nodes in order of ``keys``."""
    order = [n for _, n in sorted(zip(keys, names, strict=True))]
    return [[a, b] for a, b in itertools.pairwise(order)]


def intersection(p: dict, signalized: bool) -> dict:
    w = p['road'] if signalized else p['usi_road']
    s, c, o, e = p['sidewalk'], p['cw'], p['cw_off'], p['extent']
    m, yc, jit = w + s / 2, w + o + c / 2, r2(max(0.2, s / 2 - 0.5))
    inset = jit + PORTAL_MARGIN
    layers = [rect('building', -e, -e, e, e),
              rect('sidewalk', -e, -(w + s), e, w + s), rect('sidewalk', -(w + s), -e, w + s, e),
              rect('road', -e, -w, e, w), rect('road', -w, -e, w, e)]
    sig = (lambda g: {'signal': g}) if signalized else (lambda g: {})
    crosswalks = [
        {'id': 'N', 'rect': [r2(-w), r2(w + o), r2(w), r2(w + o + c)], **sig('ped_ns')},
        {'id': 'S', 'rect': [r2(-w), r2(-(w + o + c)), r2(w), r2(-(w + o))], **sig('ped_ns')},
        {'id': 'E', 'rect': [r2(w + o), r2(-w), r2(w + o + c), r2(w)], **sig('ped_ew')},
        {'id': 'W', 'rect': [r2(-(w + o + c)), r2(-w), r2(-(w + o)), r2(w)], **sig('ped_ew')},
    ]
    nodes, edges, portals = {}, [], []
    for q, sx, sy in (('ne', 1, 1), ('nw', -1, 1), ('se', 1, -1), ('sw', -1, -1)):
        nodes[f'{q}_c'] = [*pt(sx * m, sy * m), jit]
        nodes[f'{q}_xh'] = [*pt(sx * yc, sy * m), jit]
        nodes[f'{q}_ph'] = [*pt(sx * (e - inset), sy * m), jit]
        nodes[f'{q}_xv'] = [*pt(sx * m, sy * yc), jit]
        nodes[f'{q}_pv'] = [*pt(sx * m, sy * (e - inset)), jit]
        edges += line_edges([f'{q}_c', f'{q}_xh', f'{q}_ph'], [m, yc, e])
        edges += line_edges([f'{q}_c', f'{q}_xv', f'{q}_pv'], [m, yc, e])
        portals += [f'{q}_ph', f'{q}_pv']
    edges += [['ne_xh', 'se_xh'], ['nw_xh', 'sw_xh'], ['nw_xv', 'ne_xv'], ['sw_xv', 'se_xv']]
    lo = w / 2
    speed = 8.0 if signalized else 7.0
    lanes = [
        {'path': [pt(-e, -lo), pt(e, -lo)], 'dir': 'ew', 'stop': pt(-(w + o + c) - 1.0, -lo)},
        {'path': [pt(e, lo), pt(-e, lo)], 'dir': 'ew', 'stop': pt(w + o + c + 1.0, lo)},
        {'path': [pt(lo, -e), pt(lo, e)], 'dir': 'ns', 'stop': pt(lo, -(w + o + c) - 1.0)},
        {'path': [pt(-lo, e), pt(-lo, -e)], 'dir': 'ns', 'stop': pt(-lo, w + o + c + 1.0)},
    ]
    lane_specs = []
    for ln in lanes:
        spec = {'path': ln['path'], 'closed': False, 'speed': speed, 'count': 2,
                'vehicle': VEHICLE}
        if signalized:
            spec['stops'] = [{'at': ln['stop'], 'signal': f'veh_{ln["dir"]}'}]
        lane_specs.append(spec)
    site = {
        'description': ('signalized' if signalized else 'unsignalized') + ' four-way '
                       f'intersection, road {2 * w} m, sidewalks {s} m, crosswalks {c} m wide',
        'bounds': [r2(-e), r2(-e), r2(e), r2(e)],
        'layers': layers,
        'crosswalks': crosswalks,
        'lanes': lane_specs,
        'walk_graph': {'nodes': nodes, 'edges': edges, 'portals': portals},
    }
    if signalized:
        site['signals'] = {'cycle': 50.0, 'groups': {
            'veh_ew': [[0.0, 21.0]], 'ped_ns': [[0.0, 12.0]],
            'veh_ns': [[25.0, 46.0]], 'ped_ew': [[25.0, 37.0]]}}
        route = [pt(-yc, -m), pt(-yc, m), pt(-m, m), pt(-m, yc), pt(m, yc)]
        start, goal = [r2(-(e - 3)), r2(-m), 0.0], pt(m, e - 3)
    else:
        route = [pt(-m, yc), pt(m, yc), pt(m, m)]
        start, goal = [r2(-m), r2(e - 3), r2(-math.pi / 2)], pt(e - 3, m)
    site['agent'] = {'start': start, 'goal': goal, 'route': route, 'goal_radius': 0.5,
                     'time_limit': time_limit([start[:2], *route, goal])}
    return site


def _length(points: list[list[float]]) -> float:
    return sum(math.dist(a, b) for a, b in itertools.pairwise(points))


def time_limit(points: list[list[float]]) -> float:
    """L of the route through ``points``: TIME_FACTOR x its length / v* (config/env.yaml),
    whole seconds up (``core/feasibility.py`` checks L >= that). At 3 x the agent has twice
    its walking time for waits and detours: at SI up to 38 s of red at each of its two
    crossings."""
    return float(math.ceil(TIME_FACTOR * _length(points) / EnvConfig.load().reward.v_star
                           - 1e-9))


def roundabout(p: dict) -> dict:
    ri, ro = p['island'], p['island'] + p['ring']
    a, s, c, o, e = p['arm'], p['rab_sw'], p['cw'], p['rab_cw_off'], p['rab_extent']
    rm, jit = ro + s / 2, r2(max(0.2, s / 2 - 0.5))
    inset = jit + PORTAL_MARGIN
    xc = ro + o + c / 2
    layers = [rect('building', -e, -e, e, e),
              {'class': 'sidewalk', 'circle': {'center': [0.0, 0.0], 'radius': r2(ro + s)}},
              rect('sidewalk', -e, -(a + s), e, a + s), rect('sidewalk', -(a + s), -e, a + s, e),
              {'class': 'road', 'circle': {'center': [0.0, 0.0], 'radius': r2(ro)}},
              rect('road', -e, -a, e, a), rect('road', -a, -e, a, e),
              {'class': 'vegetation', 'circle': {'center': [0.0, 0.0], 'radius': r2(ri)}}]
    crosswalks = [
        {'id': 'E', 'rect': [r2(ro + o), r2(-a), r2(ro + o + c), r2(a)]},
        {'id': 'W', 'rect': [r2(-(ro + o + c)), r2(-a), r2(-(ro + o)), r2(a)]},
        {'id': 'N', 'rect': [r2(-a), r2(ro + o), r2(a), r2(ro + o + c)]},
        {'id': 'S', 'rect': [r2(-a), r2(-(ro + o + c)), r2(a), r2(-(ro + o))]},
    ]
    y_arm = a + s / 2
    th0 = math.degrees(math.asin(y_arm / rm))
    n_seg = max(1, math.ceil((90 - 2 * th0) / 22.5))
    nodes, edges, portals = {}, [], []
    for q, base in (('ne', 0), ('nw', 90), ('sw', 180), ('se', 270)):
        ring = []
        for k in range(n_seg + 1):
            ang = math.radians(base + th0 + k * (90 - 2 * th0) / n_seg)
            name = f'{q}_r{k}'
            nodes[name] = [*pt(rm * math.cos(ang), rm * math.sin(ang)), jit]
            ring.append(name)
        edges += [[u, v] for u, v in itertools.pairwise(ring)]
        # arm sidewalk leaving from each end of this quadrant's ring arc
        for end, arm_ang in ((ring[0], base), (ring[-1], base + 90)):
            ux, uy = round(math.cos(math.radians(arm_ang))), round(math.sin(math.radians(arm_ang)))
            side = 1 if end == ring[0] else -1  # which side of the arm the quadrant lies on
            nx, ny = -uy * side, ux * side
            x_name, p_name = f'{q}_x{arm_ang % 360}', f'{q}_p{arm_ang % 360}'
            nodes[x_name] = [*pt(ux * xc + nx * y_arm, uy * xc + ny * y_arm), jit]
            nodes[p_name] = [*pt(ux * (e - inset) + nx * y_arm,
                                 uy * (e - inset) + ny * y_arm), jit]
            r_along = rm * math.cos(math.radians(th0))
            edges += line_edges([end, x_name, p_name], [r_along, xc, e])
            portals.append(p_name)
    edges += [['ne_x0', 'se_x0'], ['nw_x180', 'sw_x180'], ['ne_x90', 'nw_x90'],
              ['sw_x270', 'se_x270']]
    rl, r_in = ri + 0.75 * p['ring'], ri + 0.25 * p['ring']
    d1 = math.degrees(math.asin((a / 2) / rl))
    lanes = [
        {'path': [pt(e, a / 2), {'arc': {'center': [0.0, 0.0], 'radius': r2(rl),
                                         'from_deg': r2(d1), 'to_deg': r2(180 - d1)}},
                  pt(-e, a / 2)], 'closed': False, 'speed': 6.0, 'count': 2, 'vehicle': VEHICLE},
        {'path': [pt(a / 2, -e), {'arc': {'center': [0.0, 0.0], 'radius': r2(rl),
                                          'from_deg': r2(-90 + d1), 'to_deg': r2(-d1)}},
                  pt(e, -a / 2)], 'closed': False, 'speed': 6.0, 'count': 2, 'vehicle': VEHICLE},
        {'path': [{'arc': {'center': [0.0, 0.0], 'radius': r2(r_in), 'from_deg': 0.0,
                           'to_deg': 360.0}}], 'closed': True, 'speed': 5.0, 'count': 3,
         'vehicle': VEHICLE},
    ]
    ring_ne = [nodes[f'ne_r{k}'][:2] for k in range(n_seg + 1)]
    route = [pt(xc, -y_arm), pt(xc, y_arm), *ring_ne, pt(y_arm, xc), pt(-y_arm, xc)]
    start, goal = [r2(e - 3), r2(-y_arm), r2(math.pi)], pt(-y_arm, e - 3)
    return {
        'description': f'roundabout, island radius {ri} m, ring road {p["ring"]} m, arms '
                       f'{2 * a} m, sidewalks {s} m, unsignalized crosswalks',
        'bounds': [r2(-e), r2(-e), r2(e), r2(e)],
        'layers': layers, 'crosswalks': crosswalks, 'lanes': lanes,
        'walk_graph': {'nodes': nodes, 'edges': edges, 'portals': portals},
        'agent': {'start': start, 'goal': goal, 'route': route, 'goal_radius': 0.5,
                  'time_limit': time_limit([start[:2], *route, goal])},
    }


def sidewalk_lane(p: dict) -> dict:
    s, half = p['lane_sw'], p['lane_len'] / 2
    y_walk = (POST_TOP + s) / 2  # centre of the free band between the lamp posts and the wall
    jit = r2(max(0.2, (s - POST_TOP) / 2 - 0.3))
    inset = jit + PORTAL_MARGIN
    layers = [rect('building', -half, -7.0, half, s + 3.0), rect('road', -half, -7.0, half, 0.0),
              rect('sidewalk', -half, 0.0, half, s)]
    posts = [x for x in range(-int(half) + 6, int(half) - 3, 8)]
    layers += [rect('obstacle', x - 0.2, 0.3, x + 0.2, POST_TOP) for x in posts]
    xs = [-(half - inset)] + [x + 4.0 for x in posts[:-1]] + [half - inset]
    names = [f'n{k}' for k in range(len(xs))]
    nodes = {n: [*pt(x, y_walk), jit] for n, x in zip(names, xs, strict=True)}
    return {
        'description': f'straight sidewalk lane {s} m wide beside a two-lane road, lamp posts '
                       'at the kerb; two thirds of the pedestrians walk against the agent',
        'bounds': [r2(-half), -7.0, r2(half), r2(s + 3.0)],
        'layers': layers,
        'lanes': [
            {'path': [pt(-half, -5.25), pt(half, -5.25)], 'speed': 10.0, 'count': 2,
             'vehicle': VEHICLE},
            {'path': [pt(half, -1.75), pt(-half, -1.75)], 'speed': 10.0, 'count': 2,
             'vehicle': VEHICLE}],
        'walk_graph': {'nodes': nodes, 'edges': line_edges(names, xs),
                       'portals': [names[0], names[-1]], 'portal_weights': [2.0, 1.0]},
        'agent': {'start': [r2(-(half - 2)), r2(y_walk), 0.0], 'goal': pt(half - 2, y_walk),
                  'goal_radius': 0.5,
                  'time_limit': time_limit([[-(half - 2), y_walk], [half - 2, y_walk]])},
    }


def emergency_obstacle(p: dict) -> dict:
    s = p['eoa_sw']
    layers = [rect('building', -22.0, -8.0, 8.0, 22.0),
              rect('sidewalk', -22.0, -s, s, 0.0), rect('sidewalk', 0.0, -s, s, 22.0),
              rect('road', -22.0, -8.0, 8.0, -s), rect('road', s, -8.0, 8.0, 22.0)]
    jit = r2(max(0.2, s / 2 - 0.5))
    inset = jit + PORTAL_MARGIN
    hx = [-(22 - inset), -14.0, -7.0, s / 2]
    vy = [-s / 2, 7.0, 14.0, 22 - inset]
    nodes = {f'h{k}': [*pt(x, -s / 2), jit] for k, x in enumerate(hx)}
    nodes.update({f'v{k}': [*pt(s / 2, y), jit] for k, y in enumerate(vy[1:], start=1)})
    names = [f'h{k}' for k in range(4)] + ['v1', 'v2', 'v3']
    edges = [[a, b] for a, b in itertools.pairwise(names)]
    yc, xc = -(s + 8.0) / 2, (s + 8.0) / 2
    start, goal = [-20.0, r2(-s / 2), 0.0], pt(s / 2, 20.0)
    route = [pt(s / 2, -s / 2)]
    return {
        'description': f'L-shaped sidewalk {s} m wide around a building corner; an obstacle '
                       'appears on the agent route at a random moment',
        'bounds': [-22.0, -8.0, 8.0, 22.0],
        'layers': layers,
        'lanes': [{'path': [pt(-22.0, yc), pt(xc, yc), pt(xc, 22.0)], 'speed': 8.0, 'count': 2,
                   'vehicle': VEHICLE}],
        'walk_graph': {'nodes': nodes, 'edges': edges, 'portals': ['h0', 'v3']},
        'agent': {'start': start, 'goal': goal, 'route': route, 'goal_radius': 0.5,
                  'time_limit': time_limit([start[:2], *route, goal])},
        # across the sidewalk (the route runs along its middle), EOA_GAP free on either side
        'eoa': {'appear_time': [3.0, 15.0], 'ahead': [4.0, 10.0],
                'size': [r2(min(0.6 * s, 2.0, s - 2 * EOA_GAP)), 0.6, 1.0]},
    }


def world(env: int) -> dict:
    p = ENVS[env]
    return {
        'env_id': env,
        'description': f'Environment {env} ({ROLES[env]}): five road '
                       'structures of the paper (Fig. 3). Generated by scripts/make_road_worlds.py',
        'dt': 0.1,
        'resolution': 0.05,
        'pedestrians': {'depth': [0.22, 0.32], 'width': [0.40, 0.52], 'height': [1.55, 1.90],
                        'speed': [1.0, 1.5]},
        'sites': {'SI': intersection(p, True), 'USI': intersection(p, False),
                  'RAB': roundabout(p), 'LANE': sidewalk_lane(p), 'EOA': emergency_obstacle(p)},
    }


class _FlowLists(yaml.SafeDumper):
    def ignore_aliases(self, data) -> bool:
        return True


def _repr_list(dumper: yaml.SafeDumper, data: list):
    flow = all(not isinstance(x, dict | list) for x in data) or all(
        isinstance(x, list) and all(not isinstance(y, dict | list) for y in x) for x in data)
    return dumper.represent_sequence('tag:yaml.org,2002:seq', data, flow_style=flow)


_FlowLists.add_representer(list, _repr_list)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--out', type=Path, default=Path(__file__).resolve().parents[1] / 'config'
                    / 'worlds', help='folder for env1.yaml .. env4.yaml')
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    for env in ENVS:
        path = args.out / f'env{env}.yaml'
        text = yaml.dump(world(env), Dumper=_FlowLists, sort_keys=False, width=100)
        path.write_text(f'# Environment {env}: generated by scripts/make_road_worlds.py\n' + text)
        print(f'wrote {path}')


if __name__ == '__main__':
    main()
