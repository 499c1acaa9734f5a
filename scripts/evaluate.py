#!/usr/bin/env python3
"""Evaluate a trained model or a baseline on a named scenario set.

A model acts by its distribution's mode, or with ``--sample-seed N`` by draws from it that N
and each scenario's seed fix (``evaluation.PolicyAgent``).

Metrics: SR, AR, TS as in the paper, plus collision rates (pedestrian / other), timeout rate,
path length, minimum clearance to pedestrians, intrusion ratio and jerk
(hydro_nav_policy.metrics). Writes one JSON results file with the command, config, git
revision, a row per episode and aggregates (overall, per environment, per density, per path).

``--scenario ENV PATH DENSITY --seed N --episodes K`` runs instead the K episodes that
``sim_node`` runs on that scenario from seed N (the main job's: 2 SI 1.5, 1000, 5), so that a
launch's bag (``scripts/evaluate_bag.py``) can be set beside the same episodes in-process.

Examples:
  python scripts/evaluate.py --model runs/mppo_hr_s0/model.zip --set test --out results/eval/x.json
  python scripts/evaluate.py --baseline social_force --set test --per-cell 20 --out ...
  python scripts/evaluate.py --model models/default_policy/model.zip --scenario 2 SI 1.5 --out ...
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import torch
import yaml
from results_io import write_results

from hydro_crowd_sim.core.session import parse_env
from hydro_nav_policy.deployed_policy import acting_path, sample_seed_of
from hydro_nav_policy.env import EnvConfig
from hydro_nav_policy.evaluation import (
    BASELINE_NAMES,
    BaselineAgent,
    evaluate,
    hit_counts,
    model_agent,
    model_method,
    summarize,
)
from hydro_nav_policy.splits import SPLIT_NAMES, seeded_run, split
from hydro_nav_policy.tables import candidate_name


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    who = parser.add_mutually_exclusive_group(required=True)
    who.add_argument('--model', type=Path, help='a model.zip written by scripts/train.py')
    who.add_argument('--baseline', choices=sorted(BASELINE_NAMES))
    where = parser.add_mutually_exclusive_group()
    where.add_argument('--set', dest='scenario_set', choices=SPLIT_NAMES, default='test')
    where.add_argument('--scenario', nargs=3, metavar=('ENV', 'PATH', 'DENSITY'),
                       help="one scenario, as sim_node's env, path_type and density")
    parser.add_argument('--seed', type=int, default=1000,
                        help="with --scenario: sim_node's seed (default 1000)")
    parser.add_argument('--episodes', type=int, default=5,
                        help='with --scenario: episodes, from seed, seed + 1, ... (default 5)')
    parser.add_argument('--per-cell', type=int, default=None,
                        help='first k scenarios of each cell (default: all 100)')
    parser.add_argument('--out', type=Path, required=True, help='results JSON')
    parser.add_argument('--env-set', action='append', default=[], metavar='KEY=VALUE',
                        help='override a key of the env config (e.g. mode=rigid)')
    parser.add_argument('--sample-seed', type=int, default=None, metavar='N',
                        help='with --model: act by draws from the policy\'s distribution, '
                             'seeded by N and each scenario\'s seed (default: its mode)')
    parser.add_argument('--label', default=None, help='name of the method in tables')
    parser.add_argument('--no-progress', action='store_true')
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    overrides = {}
    for item in args.env_set:
        key, sep, value = item.partition('=')
        if not sep:
            parser.error(f'--env-set expects KEY=VALUE, got {item!r}')
        overrides[key] = yaml.safe_load(value)
    if args.sample_seed is not None and args.model is None:
        parser.error('--sample-seed is for a --model')
    if args.scenario and args.per_cell is not None:
        parser.error('--per-cell is for a named --set, not for --scenario')
    try:
        if args.scenario:
            env, path_type, density = args.scenario
            specs = seeded_run(parse_env(env), path_type, float(density), args.seed,
                               args.episodes)
            where = {'set': None, 'scenario': specs[0].cell, 'seed': args.seed,
                     'episodes': args.episodes}
        else:
            specs = split(args.scenario_set, args.per_cell)
            where = {'set': args.scenario_set, 'per_cell': args.per_cell}
        if args.model is not None:
            agent, env_cfg = model_agent(str(args.model), overrides, args.sample_seed)
            deployed = sample_seed_of(args.model)
            if deployed is not None and args.sample_seed is None:
                print(f'[evaluate] note: {acting_path(args.model)} says the model acts by '
                      f'seeded draws (sample seed {deployed}), as policy_node runs it; this '
                      f'evaluates its mode (--sample-seed {deployed}: as deployed)')
            method = model_method(args.model, agent, env_cfg)
        else:
            agent = BaselineAgent(args.baseline)
            env_cfg = replace(EnvConfig.from_dict({**EnvConfig.load().to_dict(), **overrides}),
                              action_space='continuous')
            method = {'baseline': args.baseline}
        rows = evaluate(agent, env_cfg, specs, progress=not args.no_progress)
    except (ValueError, FileNotFoundError) as err:
        print(f'evaluate.py: {err}', file=sys.stderr)
        return 2
    summary = summarize(rows, by=('env', 'density', 'path_type'))
    label = args.label or (candidate_name(
        f'{agent.name}{"+HR" if method.get("hydro_regularization") else ""}', args.sample_seed)
        if args.model else args.baseline)
    write_results(args.out, {**where, 'env': env_cfg.to_dict()},
                  method={**method, 'label': label}, aggregate=summary, hits=hit_counts(rows),
                  episodes=rows)
    a = summary['all']
    print(f'[evaluate] {label} on {where.get("scenario") or args.scenario_set} '
          f'({a["episodes"]} episodes): '
          f'SR {a["SR"]:.3f}  AR {a["AR"]:.2f}  TS {a["TS"]:.1f} decisions '
          f'({a["TS_s"]:.1f} s)  ped-collision {a["collision_pedestrian_rate"]:.3f}  '
          f'timeout {a["timeout_rate"]:.3f}  hit {hit_counts(rows) or "nothing"}')
    print(f'[evaluate] results: {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
