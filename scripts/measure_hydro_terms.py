#!/usr/bin/env python3
r"""How fast each Helmholtz term of the speed regularizer's target is along a model's rollouts.

Plays the model on a scenario set (as scripts/evaluate.py does) and records the "hydro" key
of every step: the speeds of v_Trans, v_Deform and v_Rotate (Eq. 10) and of v_hat with every
term and with each switched off (Table II's ablations), mean, median and 95th percentile.
L_speed (Eq. 12) pulls the speed the action commands towards v_hat: a variant far slower
than v_hat pulls the policy towards standing still. Writes OUT/terms.json (command, config,
git revision, the speeds, the episodes' SR) and OUT/summary.md: with OUT a folder directly
under results/, ``make_tables.py`` fills the README block named after it.

Example (the shipped recipe's HR model on the validation set, by its draws):
  python scripts/measure_hydro_terms.py \
      --model results/train/mppo_dagger4_es_lp_hr_sfpv_s0/model.zip --set val --per-cell 1 \
      --sample-seed 0 --out results/hydro_terms
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch
from results_io import write_results

from hydro_nav_policy.evaluation import model_agent, summarize
from hydro_nav_policy.splits import SPLIT_NAMES, split
from hydro_nav_policy.term_sizes import measure_term_speeds, summary_table


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--model', type=Path, required=True,
                        help='a model.zip written by scripts/train.py')
    parser.add_argument('--set', dest='scenario_set', choices=SPLIT_NAMES, default='val')
    parser.add_argument('--per-cell', type=int, default=1,
                        help='first k scenarios of each cell (default 1)')
    parser.add_argument('--sample-seed', type=int, default=None, metavar='N',
                        help='act by draws seeded by N (default: the mode)')
    parser.add_argument('--out', type=Path, required=True,
                        help='folder for terms.json and summary.md')
    parser.add_argument('--no-progress', action='store_true')
    args = parser.parse_args(argv)
    if args.per_cell < 1:
        parser.error(f'--per-cell must be >= 1, got {args.per_cell}')
    torch.set_num_threads(1)
    agent, env_cfg = model_agent(str(args.model), sample_seed=args.sample_seed)
    specs = split(args.scenario_set, per_cell=args.per_cell)
    speeds, rows = measure_term_speeds(agent, env_cfg, specs, not args.no_progress)
    sr = summarize(rows)['all']['SR']
    config = {'model': str(args.model), 'set': args.scenario_set, 'per_cell': args.per_cell,
              'sample_seed': args.sample_seed, 'env': env_cfg.to_dict()}
    write_results(args.out / 'terms.json', config, speeds=speeds,
                  episodes=len(rows), SR=sr)
    acting = 'its mode' if args.sample_seed is None else f'draws (sample seed {args.sample_seed})'
    (args.out / 'summary.md').write_text(
        f'{summary_table(speeds)}\n\nAlong {len(rows)} episodes of `{args.model}` on '
        f'`{args.scenario_set}` (the first {args.per_cell} of each cell), acting by {acting} '
        f'(SR {sr:.2f}): `{args.out.as_posix()}/terms.json`.\n')
    print(summary_table(speeds))
    print(f'[hydro_terms] {len(rows)} episodes, SR {sr:.2f}; results: {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
