#!/usr/bin/env python3
"""Decision time of the sampling-based local planner (hydro_nav_policy.local_planner) at rho 1.5.

The planner drives the agent in ``HydroCrowdNavEnv`` on the first ``--scenarios`` test
scenarios at rho 1.5 (Environments 2 and 3) for up to ``--steps`` steps each; every
``LocalPlanner.decide`` on the env's contract frames is timed (perf_counter, this process,
one thread). Writes the median, p99 and max with the number of perceived pedestrians to
``--out`` (default results/bench_planner.json; command, config, git rev, load average).

Example: python scripts/bench_planner.py --scenarios 4 --steps 50
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path

import numpy as np
import torch
from results_io import REPO, write_results

from hydro_msgs_py.timing import summary_ms
from hydro_nav_policy.env import EnvConfig, HydroCrowdNavEnv
from hydro_nav_policy.local_planner import LocalPlanner, PlannerConfig
from hydro_nav_policy.splits import split


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--scenarios', type=int, default=4, help='test scenarios at rho 1.5')
    parser.add_argument('--steps', type=int, default=50, help='decisions per scenario at most')
    parser.add_argument('--out', type=Path, default=REPO / 'results' / 'bench_planner.json')
    args = parser.parse_args(argv)
    if args.scenarios < 1 or args.steps < 1:
        parser.error('--scenarios and --steps must be >= 1')
    torch.set_num_threads(1)
    env = HydroCrowdNavEnv(EnvConfig.load(), scenario_set=None, action_space='continuous')
    limits = (env.config.actions.low, env.config.actions.high)
    cfg = PlannerConfig.load()
    specs = [s for s in split('test', 1) if s.density == 1.5][:args.scenarios]
    times, crowd = [], []
    for spec in specs:
        env.reset(options={'spec': spec})
        planner = LocalPlanner(limits, env.sensors_config.bev.resolution, cfg)
        for _ in range(args.steps):
            frames = env.frames
            t0 = time.perf_counter()
            command = planner.command(frames)
            times.append(time.perf_counter() - t0)
            crowd.append(len(frames.pedestrians))
            *_, terminated, truncated, _ = env.step(env.config.actions.velocity_to_box(command))
            if terminated or truncated:
                break
    stats = summary_ms(times[1:])  # the first call compiles the wavefront (numba cache)
    summary = {'decisions': stats['samples'], 'median_ms': stats['median_ms'],
               'p99_ms': stats['p99_ms'], 'max_ms': stats['max_ms'],
               'pedestrians_mean': float(np.mean(crowd)), 'load_average': os.getloadavg()}
    write_results(args.out, {'scenarios': [s.cell for s in specs], 'steps': args.steps,
                             'planner': dataclasses.asdict(cfg)}, decision_time=summary)
    print(f'[bench_planner] {summary["decisions"]} decisions: median '
          f'{summary["median_ms"]:.1f} ms, '
          f'p99 {summary["p99_ms"]:.1f} ms ({summary["pedestrians_mean"]:.0f} pedestrians '
          f'on the contract frames); {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
