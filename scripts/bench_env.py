#!/usr/bin/env python3
"""Throughput of HydroCrowdNav-v0 with sensors and frozen features: env steps per second.

Runs the training set's five Environment-1 paths at one density (default 1.5) with random
actions (resets included, as in training): one env in this process (one core), then
SubprocVecEnv with N processes (default 2, all cores together), in the same run. Prints
steps/s and writes results/bench_env.json. Load on the machine (uptime) is recorded: other
work on the cores lowers the figures.
"""

from __future__ import annotations

import argparse
import functools
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch
from results_io import REPO, write_results
from stable_baselines3.common.vec_env import SubprocVecEnv

from hydro_nav_policy.env import EnvConfig, HydroCrowdNavEnv
from hydro_nav_policy.splits import PATHS


def single(cfg: EnvConfig, steps: int, seed: int) -> float:
    """Steps/s of one env in this process."""
    env = HydroCrowdNavEnv(cfg)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    start = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(env.action_space.sample() if cfg.action_space ==
                                        'continuous' else int(rng.integers(env.action_space.n)))
        if term or trunc:
            env.reset()
    return steps / (time.perf_counter() - start)


def vectorized(cfg: EnvConfig, steps: int, n: int, seed: int) -> float:
    """Env steps/s (all envs together) of SubprocVecEnv with n processes."""
    venv = SubprocVecEnv([functools.partial(HydroCrowdNavEnv, cfg)] * n)
    venv.seed(seed)
    venv.reset()
    rng = np.random.default_rng(seed)
    venv.step(rng.integers(cfg.actions.n_discrete, size=n))  # warm (numba caches, torch)
    start = time.perf_counter()
    for _ in range(steps // n):
        venv.step(rng.integers(cfg.actions.n_discrete, size=n))
    rate = (steps // n) * n / (time.perf_counter() - start)
    venv.close()
    return rate


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--density', type=float, default=1.5)
    parser.add_argument('--steps', type=int, default=2000, help='steps per measurement')
    parser.add_argument('--processes', type=int, default=2)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--out', type=Path, default=REPO / 'results' / 'bench_env.json')
    args = parser.parse_args()
    torch.set_num_threads(1)
    os.environ.setdefault('OMP_NUM_THREADS', '1')
    base = replace(EnvConfig.load(), scenario_set=None, env=1, density=args.density)
    rows = []
    for path in PATHS:
        cfg = replace(base, path_type=path)
        single(cfg, 50, args.seed)  # warm-up (numba compile / cache load)
        rate = single(cfg, args.steps, args.seed)
        rows.append({'path_type': path, 'single_process_steps_per_s': round(rate, 1)})
        print(f'env1/{path}/rho{args.density:g}: {rate:8.1f} steps/s (one process)')
    mixed = replace(base, scenario_set='train')
    vec = vectorized(mixed, args.steps, args.processes, args.seed)
    print(f'training set, SubprocVecEnv x{args.processes}: {vec:8.1f} env steps/s '
          f'(target 1000 on 2 cores)')
    load = os.getloadavg()
    print(f'load average during the run: {load[0]:.2f}')
    write_results(args.out, {'density': args.density, 'steps': args.steps,
                             'processes': args.processes, 'env': base.to_dict()},
                  single_process=rows, vectorized_steps_per_s=round(vec, 1),
                  load_average_1min=round(load[0], 2))
    print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
