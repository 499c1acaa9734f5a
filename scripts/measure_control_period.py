#!/usr/bin/env python3
"""Choose the control period by measurement: the baselines' SR and the throughput per period.

For each control period (default 0.1, 0.2, 0.3, 0.4 s; dt stays the env config's) runs the
baselines (default straight_to_goal and social_force, through the continuous action space as
scripts/evaluate.py runs them) on a scenario set that is not the test set (default the
training set's first 2 scenarios of every cell) and records SR, the outcome rates, TS in
decisions and in seconds, and the evaluation's throughput: decisions and simulated seconds
per wall-clock second (one process; the baseline's own compute included, load recorded).
Writes results/control_period.json and prints a table.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

import torch
from results_io import REPO, write_results

from hydro_nav_policy.baselines import BASELINES
from hydro_nav_policy.env import EnvConfig
from hydro_nav_policy.evaluation import BaselineAgent, evaluate, summarize
from hydro_nav_policy.splits import SPLIT_NAMES, split


def measure(baseline: str, cfg: EnvConfig, specs: list) -> dict:
    """SR, outcome rates, TS and throughput of ``baseline`` on ``specs`` under ``cfg``."""
    start = time.perf_counter()
    rows = evaluate(BaselineAgent(baseline), cfg, specs, progress=False)
    wall = time.perf_counter() - start
    a = summarize(rows)['all']
    decisions = sum(r['steps'] for r in rows)
    seconds = sum(r['seconds'] for r in rows)
    keys = ('episodes', 'SR', 'collision_pedestrian_rate', 'collision_other_rate',
            'timeout_rate', 'AR', 'TS', 'TS_s')
    return {**{k: a[k] for k in keys}, 'decisions_per_s': round(decisions / wall, 1),
            'sim_seconds_per_s': round(seconds / wall, 2), 'wall_s': round(wall, 1)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--periods', type=float, nargs='+', default=[0.1, 0.2, 0.3, 0.4])
    parser.add_argument('--baselines', nargs='+', choices=sorted(BASELINES),
                        default=['straight_to_goal', 'social_force'])
    parser.add_argument('--set', dest='scenario_set', choices=[s for s in SPLIT_NAMES
                                                               if s != 'test'], default='train')
    parser.add_argument('--per-cell', type=int, default=2)
    parser.add_argument('--out', type=Path, default=REPO / 'results' / 'control_period.json',
                        help='results JSON (default results/control_period.json)')
    args = parser.parse_args()
    torch.set_num_threads(1)
    specs = split(args.scenario_set, args.per_cell)
    base = replace(EnvConfig.load(), action_space='continuous')
    rows = []
    for period in args.periods:
        try:
            cfg = replace(base, control_period=period)
        except ValueError as err:
            parser.error(str(err))
        for name in args.baselines:
            row = {'control_period': period, 'baseline': name, **measure(name, cfg, specs)}
            rows.append(row)
            print(f'{period:4.2f} s {name:17s} SR {row["SR"]:.3f}  '
                  f'ped {row["collision_pedestrian_rate"]:.3f}  '
                  f'other {row["collision_other_rate"]:.3f}  timeout {row["timeout_rate"]:.3f}  '
                  f'TS {row["TS"]:6.1f} ({row["TS_s"]:5.1f} s)  {row["decisions_per_s"]:7.1f} '
                  f'decisions/s  {row["sim_seconds_per_s"]:6.2f} sim s/s', flush=True)
    load = os.getloadavg()
    write_results(args.out, {'set': args.scenario_set, 'per_cell': args.per_cell,
                             'periods': args.periods, 'baselines': args.baselines,
                             'env': base.to_dict()},
                  rows=rows, load_average_1min=round(load[0], 2))
    print(f'load average: {load[0]:.2f}; wrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
