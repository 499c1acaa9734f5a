#!/usr/bin/env python3
"""The Rigid Body Collision experiment (paper Sec. IV-B, Fig. 4): the command line over
``hydro_crowd_sim.rbc`` (its docstring says what runs and what is written to ``--out``).

Resumable: a second call with the same settings runs only the pairs not yet in
``--out/repeats.csv``; a larger ``--n-repeat`` extends it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hydro_crowd_sim.core.scenario import PATH_TYPES_ROAD
from hydro_crowd_sim.rbc import PAPER_GROUPS, RbcConfig, run_experiment

ROOT = Path(__file__).resolve().parents[1]
D = RbcConfig  # the defaults


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--n-repeat', type=int, default=D.n_repeat,
                    help=f'pairs per cell (default {D.n_repeat})')
    ap.add_argument('--envs', type=int, nargs='+', default=list(D.envs))
    ap.add_argument('--densities', type=float, nargs='+', default=list(D.densities))
    ap.add_argument('--path-types', nargs='+', default=list(D.path_types),
                    choices=PATH_TYPES_ROAD, help='maps cycled over the repeats')  # fmt: skip
    ap.add_argument('--t-test', type=float, default=D.t_test,
                    help=f'seconds per run (default {D.t_test:g})')
    ap.add_argument('--dt', type=float, default=D.dt)
    ap.add_argument('--max-waypoints', type=int, default=D.max_waypoints)
    ap.add_argument('--seed', type=int, default=D.seed, help='base seed')
    ap.add_argument('--split', action='store_true',
                    help='also run turn_only (torso turns, rest box) and gait_only (yaw on the '
                         'heading, gait box) from the same starts: which part of the '
                         'deformation avoids the collisions (use another --out)')
    ap.add_argument('--out', type=Path, default=ROOT / 'results' / 'rbc')
    args = ap.parse_args()
    try:
        cfg = RbcConfig(n_repeat=args.n_repeat, envs=args.envs, densities=args.densities,
                        path_types=args.path_types, t_test=args.t_test, dt=args.dt,
                        max_waypoints=args.max_waypoints, seed=args.seed,
                        groups=PAPER_GROUPS + (('turn_only', 'gait_only') if args.split else ()))
    except ValueError as err:
        ap.error(str(err))
    command = ' '.join([Path(sys.argv[0]).name, *sys.argv[1:]])
    try:
        summary = run_experiment(cfg, args.out, command)
    except ValueError as err:  # results of other settings in --out
        print(f'rbc_experiment: {err}', file=sys.stderr)
        return 2
    for s in summary:
        print(f'env {s["env"]} rho {s["density"]:.1f}: n_ped {s["mean_n_ped"]:.0f}  '
              f'n_free {s["mean_n_free"]:.2f}  n_rigid {s["mean_n_rigid"]:.2f}  '
              f'n_rbc {s["n_rbc"]:+.2f} +- {s["n_rbc_ci95"]:.2f}  '
              f'share {100 * s["rbc_share"]:.1f}% (pairs that touched: '
              f'{100 * s["rbc_share_pairs"]:.1f}%)  ({s["n_repeat"]} pairs)'
              + ''.join(f'  {k[len("avoided_"):]} avoids {100 * v:.1f}%' for k, v in s.items()
                        if k.startswith('avoided_')))  # fmt: skip
    return 0


if __name__ == '__main__':
    sys.exit(main())
