#!/usr/bin/env python3
r"""Train one of the eleven algorithms on HydroCrowdNav-v0, with or without Hydrodynamics
Regularization and with any ablation of Table II.

Hyperparameters come from config/train.yaml (RL-Zoo style, per algorithm); the env from
config/env.yaml (the paper's training set by default); the regularizer from
config/regularization.yaml. Progress bar, TensorBoard logs in OUT/tensorboard, atomic
checkpoints every `checkpoint_every` steps (OUT/checkpoint.zip; with `keep_checkpoints` or
`--keep-checkpoints K` also a series of the newest K, OUT/checkpoints/step_<steps>.zip, to
choose a model after the run), `--resume` continues an interrupted run; the final model is
OUT/model.zip with its full config in OUT/model.json.

Example: python scripts/train.py maskable_ppo --timesteps 200000 --out runs/mppo_hr_s0

`--warm-from RUN` starts RL from RUN's policy before RL (RUN/imitation.zip) instead of cloning
again, for the runs of one recipe that differ only in the regularizer (without HR, Table II's
ablations): the policy weights are those the run's own warm start would give, in none of its
time. Example (v_Deform ablated, from seed 0's HR run, the same recipe otherwise):
  python scripts/train.py maskable_ppo --ablate deform --warm-from results/train/RUN \
      --out runs/RUN_no_deform --timesteps 139264 --seed 0 ...  (RUN's other settings)
RUN may be another algorithm's with the same policy network: PPO in MaskablePPO's discrete
action space (`--action-space discrete`) starts from the same policy and learns without masks.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch
import yaml

from hydro_msgs_py.params import config_dir
from hydro_nav_policy.env import ACTION_SPACES
from hydro_nav_policy.imitation import EXPERTS, WarmStart
from hydro_nav_policy.training import ABLATIONS, TrainConfig, run_spec, train


def key_values(items: list[str], what: str) -> dict:
    """['a=1', 'b=[1, 2]'] -> {'a': 1, 'b': [1, 2]} (values parsed as YAML)."""
    out = {}
    for item in items:
        key, sep, value = item.partition('=')
        if not sep or not key:
            raise SystemExit(f'train.py: {what} expects KEY=VALUE, got {item!r}')
        out[key] = yaml.safe_load(value)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('algorithm', help='dqn, ppo, sac, a2c, ddpg, td3, qrdqn, trpo, tqc, '
                                          'recurrent_ppo, maskable_ppo')
    parser.add_argument('--out', type=Path, required=True, help='run folder')
    parser.add_argument('--timesteps', type=int, required=True, help='training budget (steps)')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--no-hr', action='store_true',
                        help='train without Hydrodynamics Regularization (upstream algorithm)')
    parser.add_argument('--ablate', nargs='*', default=[], choices=sorted(ABLATIONS),
                        help='switch off these terms of the regularizer (Table II)')
    parser.add_argument('--config', type=Path, default=config_dir() / 'train.yaml')
    parser.add_argument('--env-set', action='append', default=[], metavar='KEY=VALUE',
                        help='override a key of the env config (e.g. per_cell=5)')
    parser.add_argument('--hyper', action='append', default=[], metavar='KEY=VALUE',
                        help='override a hyperparameter (e.g. n_steps=256)')
    parser.add_argument('--warm-start', metavar='BASELINE', default=None,
                        help='behaviour-clone this controller before RL (on-policy '
                             f'actor-critic algorithms): {", ".join(EXPERTS)}')
    parser.add_argument('--warm-set', action='append', default=[], metavar='KEY=VALUE',
                        help='a warm-start setting: steps, epochs, batch_size, learning_rate, '
                             'value_weight; DAgger after the cloning: dagger_rounds (default 0), '
                             'dagger_steps (per round; default steps), dagger_beta (round k '
                             'executes the expert with probability beta**k; default 0.5); '
                             'early stopping: holdout (share of each round held out, its '
                             'latest steps; default 0), patience (epochs without a better '
                             'held-out agreement before stopping; default 0: all)')
    parser.add_argument('--warm-from', type=Path, default=None, metavar='RUN',
                        help="start RL from the run folder RUN's policy before RL "
                             '(RUN/imitation.zip) instead of cloning again: its warm-start '
                             'settings are this run\'s, and every other setting but the '
                             'regularizer\'s (HR, its terms, its weights) and the budget must '
                             'be RUN\'s (e.g. the same recipe without HR, or a Table II '
                             'ablation)')
    parser.add_argument('--continue-from', type=Path, default=None, metavar='RUN',
                        help="train RUN's final model (RUN/model.zip) on: the same recipe "
                             'with more steps. Every setting must be RUN\'s (the regularizer '
                             'too); --timesteps counts RUN\'s steps, --max-minutes this '
                             'command\'s; the optimizer starts afresh where the model was '
                             'kept without its state (keep_models.py)')
    parser.add_argument('--action-space', choices=list(ACTION_SPACES), default=None,
                        help="act in this action space instead of config/train.yaml's for the "
                             'algorithm (PPO, A2C, TRPO, RecurrentPPO: either)')
    parser.add_argument('--n-envs', type=int, default=None, help='override n_envs')
    parser.add_argument('--vec-env', choices=['subproc', 'dummy'], default=None,
                        help='override vec_env (dummy: all envs in this process)')
    parser.add_argument('--threads', type=int, default=1, help='torch threads (default 1)')
    parser.add_argument('--keep-checkpoints', type=int, default=None, metavar='K',
                        help='also keep the newest K periodic checkpoints as '
                             'OUT/checkpoints/step_<steps>.zip (override keep_checkpoints)')
    parser.add_argument('--resume', action='store_true', help='continue from OUT/checkpoint')
    parser.add_argument('--max-minutes', type=float, default=None,
                        help='wall-clock budget from the start of this command (a warm '
                             'start included): stop training then and save the model')
    parser.add_argument('--no-progress', action='store_true', help='no progress bar')
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    try:
        warm = None
        if args.warm_start is not None:
            warm = WarmStart.from_settings(args.warm_start, key_values(args.warm_set,
                                                                       '--warm-set'))
        elif args.warm_set:
            raise ValueError('--warm-set needs --warm-start')
        config = TrainConfig.load(args.config)
        spec = run_spec(config, args.algorithm, args.seed, args.timesteps, hr=not args.no_hr,
                        ablate=tuple(args.ablate),
                        env_overrides=key_values(args.env_set, '--env-set'),
                        hyper_overrides=key_values(args.hyper, '--hyper'), n_envs=args.n_envs,
                        vec_env=args.vec_env, warm_start=warm,
                        keep_checkpoints=args.keep_checkpoints, warm_from=args.warm_from,
                        action_space=args.action_space, continue_from=args.continue_from)
    except (ValueError, TypeError, OSError) as err:
        print(f'train.py: {err}', file=sys.stderr)
        return 2
    label = 'with' if spec.regularization.enabled else 'without'
    print(f'[train] {args.algorithm} {label} Hydrodynamics Regularization'
          f'{" ablating " + ",".join(args.ablate) if args.ablate else ""}, seed {args.seed}, '
          f'{args.timesteps} steps, {spec.n_envs} envs, set {spec.env.scenario_set}'
          f'{", warm start from " + warm.expert if warm else ""}'
          f'{", policy before RL adopted from " + spec.warm_from if spec.warm_from else ""}'
          f'{", continuing " + spec.continue_from if spec.continue_from else ""}')
    try:
        path = train(spec, args.out, resume=args.resume, progress_bar=not args.no_progress,
                     max_minutes=args.max_minutes)
    except (ValueError, FileNotFoundError) as err:
        print(f'train.py: {err}', file=sys.stderr)
        return 2
    print(f'[train] saved {path} (config: {path.with_suffix(".json")})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
