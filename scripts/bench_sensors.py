#!/usr/bin/env python3
"""Benchmark the semantic sensors and the observation builder on one core.

For each density (default 0.5 and 2.0) and each training path type of Environment 1, a
Simulator episode is walked along the agent's route and ``--states`` scene states are kept
(agent pose + scene boxes). Then, single-threaded (numba kernels are serial, torch is set to
one thread): renders/s of the FPV camera, of the BEV map and of both including the box
extraction from the simulator state (``SemanticSensors.render``), and the observation
builder's obs/s at batch 1 and 8 (both frozen encoders + the state vector). Timings are the
median over ``--rounds`` passes; the machine may be shared, so the load average is recorded.
Writes ``results/bench_sensors.json`` (command, config, git rev, numbers).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np
import torch as th
from results_io import REPO, write_results
from tqdm import tqdm

from hydro_crowd_sim.core.camera import scene_boxes
from hydro_crowd_sim.core.route_walk import walk_episode
from hydro_crowd_sim.core.scenario import build_scenario
from hydro_crowd_sim.core.sensors import SemanticSensors
from hydro_crowd_sim.core.sensors_config import SensorsConfig
from hydro_crowd_sim.core.sim import SimConfig, Simulator
from hydro_msgs_py.timing import median_rate
from hydro_nav_policy.observation import build_observation, load_sensor_encoders, world_to_body
from hydro_nav_policy.splits import PATHS


def snapshot_states(sc, density: float, n: int, seed: int) -> list[dict]:
    """``n`` scene states of a walk: agent copy, crowd copy, obstacles, boxes and time."""
    sim = Simulator(sc, SimConfig(density=density))
    states = []
    for s in walk_episode(sim, seed, steps=4 * n, every=2, look_around=0.8, restart_on_end=True):
        states.append({'agent': s.agent.data.copy(), 'crowd': s.crowd.copy(),
                       'obstacles': s.obstacles, 't': s.t,
                       'boxes': scene_boxes(s.crowd, s.obstacles)})  # fmt: skip
        if len(states) == n:
            break
    return states


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--densities', type=float, nargs='+', default=[0.5, 2.0])
    ap.add_argument('--path-types', nargs='+', default=list(PATHS))
    ap.add_argument('--states', type=int, default=200, help='scene states per scenario')
    ap.add_argument('--rounds', type=int, default=5)
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--config', type=Path, default=None, help='sensors.yaml (default config/)')
    ap.add_argument('--out', type=Path, default=REPO / 'results/bench_sensors.json')
    args = ap.parse_args()

    th.set_num_threads(1)
    cfg = SensorsConfig.load(args.config)
    load0 = os.getloadavg()
    rows = []
    fpv_all, bev_all, states_all = [], [], []
    for density in args.densities:
        for path_type in tqdm(args.path_types, desc=f'density {density}', unit='scenario'):
            sc = build_scenario(1, path_type)
            sensors = SemanticSensors(sc, cfg)
            states = snapshot_states(sc, density, args.states, args.seed)
            sensors.render(states[0]['agent'], states[0]['crowd'], states[0]['obstacles'],
                           states[0]['t'])
            row = {
                'density': density, 'scenario': sc.name, 'states': len(states),
                'pedestrians': int(states[0]['crowd'].active.sum()),
                'fpv_renders_per_s': median_rate(
                    lambda s, z=sensors: z.fpv(s['agent'], s['boxes'], s['t']),
                    states, args.rounds),
                'bev_renders_per_s': median_rate(
                    lambda s, z=sensors: z.bev(s['agent'], s['boxes'], s['t']),
                    states, args.rounds),
                'both_from_state_per_s': median_rate(
                    lambda s, z=sensors: z.render(s['agent'], s['crowd'], s['obstacles'], s['t']),
                    states, args.rounds),
            }  # fmt: skip
            rows.append(row)
            for s in states[:16]:
                f, b = sensors.render(s['agent'], s['crowd'], s['obstacles'], s['t'])
                fpv_all.append(f)
                bev_all.append(b)
                states_all.append(s['agent'])
            tqdm.write(f"{row['scenario']} density {density} ({row['pedestrians']} peds): "
                       f"FPV {row['fpv_renders_per_s']:.0f}/s, "
                       f"BEV {row['bev_renders_per_s']:.0f}/s, "
                       f"both from state {row['both_from_state_per_s']:.0f}/s")

    summary = {}
    for density in args.densities:
        sel = [r for r in rows if r['density'] == density]
        summary[str(density)] = {k: min(r[k] for r in sel) for k in
                                 ('fpv_renders_per_s', 'bev_renders_per_s',
                                  'both_from_state_per_s')}  # fmt: skip

    encoders = load_sensor_encoders(fpv_shape=(cfg.camera.height, cfg.camera.width),
                                    bev_shape=(cfg.bev.height, cfg.bev.width))  # fmt: skip
    fpv_all, bev_all = np.stack(fpv_all), np.stack(bev_all)
    pos = np.stack([a.position for a in states_all])
    yaw = np.array([a.yaw for a in states_all])
    vel = world_to_body(np.stack([a.velocity for a in states_all]), yaw)
    rate_w = np.array([a.yaw_rate for a in states_all])
    subgoal, remaining = np.zeros_like(pos), np.zeros(len(pos))
    obs_rates = {}
    for batch in (1, 8):
        batches = [slice(k, k + batch) for k in range(0, len(pos) - batch + 1, batch)]

        def call(sl, enc=encoders):
            return build_observation(enc, fpv_all[sl], bev_all[sl], pos[sl], yaw[sl],
                                     vel[sl], rate_w[sl], subgoal[sl],
                                     remaining[sl])  # fmt: skip

        call(batches[0])
        obs_rates[f'batch_{batch}'] = batch * median_rate(call, batches, args.rounds)
        print(f'observation builder, batch {batch}: {obs_rates[f"batch_{batch}"]:.0f} obs/s')

    config = {'sensors': {'camera': vars(cfg.camera), 'bev': vars(cfg.bev),
                          'prisms': vars(cfg.prisms)},
              'args': {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()}}
    result = {
        'threads': {'numba': 'serial kernels', 'torch': th.get_num_threads()},
        'cpu_count': os.cpu_count(),
        'loadavg_before': load0,
        'loadavg_after': os.getloadavg(),
        'note': 'one core; the other core of this shared machine may be busy (see loadavg)',
        'per_scenario': rows,
        'worst_scenario_renders_per_s': summary,
        'observation_obs_per_s': obs_rates,
    }
    write_results(args.out, config, **result)
    for d, s in summary.items():
        print(f'density {d}: worst scenario FPV {s["fpv_renders_per_s"]:.0f}/s, '
              f'BEV {s["bev_renders_per_s"]:.0f}/s, both from state '
              f'{s["both_from_state_per_s"]:.0f}/s')
    print(f'wrote {args.out}')


if __name__ == '__main__':
    main()
