#!/usr/bin/env python3
"""Throughput of HydroCrowdNav-v0 with sensors and frozen features: env steps per second.

An env step is one decision (a control period, sub-stepped at dt). Runs the training set's
five Environment-1 paths at one density (default 1.5) with random actions (resets included,
as in training), once unmasked and once masked as MaskablePPO steps (the action mask asked
for every decision, a random allowed action taken): each path alone with one env in this
process (one core), for the old task (control_period = dt) and the configured one in the
same run: decisions/s and simulated
seconds per wall-clock second (the control period's gain: sensors, frames and the policy
input once per period, target >= 2x the old task's simulated seconds per second); then, for
the configured task, the five mixed (a seeded random path each episode, as the training set
mixes them; every path's simulator built and warm before timing, as after the first
episodes of a training run) in SubprocVecEnv with N processes (default 2, all cores
together), in the same run. Prints steps/s and writes results/bench_env.json. Load on the
machine (uptime) is recorded: other work on the cores lowers the figures.

Where the time goes, in the same run:
- ``breakdown``: one env of the path mix in this process, stepped as MaskablePPO steps it
  (``action_masks`` then ``step``), with the step's parts timed by wrapping them; each
  part's own time (its children's taken out), per env step, so the parts sum to the total.
- ``old_task_breakdown`` and ``gain_bound``: the same breakdown for the old task, and from it
  the share s of a step the simulator takes (its parts per simulated second do not depend on
  the control period); a period of k dt can then give at most 1 / (s + (1 - s) / k) times the
  simulated seconds per second, and no period more than 1 / s.
- ``worker_busy_fraction``: the share of the vectorized run's wall time each worker spends
  inside ``step``/``reset``; the rest is waiting for the slower worker (the VecEnv steps in
  lockstep) and the pipes.
"""

from __future__ import annotations

import argparse
import functools
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from results_io import REPO, write_results
from stable_baselines3.common.vec_env import SubprocVecEnv

from hydro_crowd_sim.core import session, sim
from hydro_msgs_py.timing import amortization_bound, timed_parts
from hydro_nav_policy import deployed_policy
from hydro_nav_policy.env import EnvConfig, HydroCrowdNavEnv
from hydro_nav_policy.splits import PATHS, REPEATS, ScenarioSpec
from hydro_nav_policy.training import worker_env

# (owner, attribute, label) of the parts of an env step that ``breakdown`` times
PARTS = (
    (HydroCrowdNavEnv, 'step', 'env.step and reset (the rest)'),
    (HydroCrowdNavEnv, 'reset', 'env.step and reset (the rest)'),
    (HydroCrowdNavEnv, 'action_masks', 'action masks (BEV static and vehicle)'),
    (session.SimSession, 'step', 'session: reward and outcome'),
    (session.SimSession, 'reset', 'session: reward and outcome'),
    (sim.Simulator, 'step', 'simulator: agent, contacts, traffic, respawn'),
    (sim.Simulator, 'reset', 'simulator reset: spawning the crowd'),
    (sim, 'step_crowd', 'crowd kernel (social force, numba)'),
    (session.SimSession, '_snapshot', 'sensors and contract frames'),
    (deployed_policy.ContractObserver, 'policy_input', 'encoders FE_r (Eq. 1)'),
    (deployed_policy.ContractObserver, 'hydro', 'hydrodynamic features (Eqs. 3-9)'),
)

#: the parts whose work per simulated second does not change with the control period
PER_SIMULATED_SECOND = ('simulator: agent, contacts, traffic, respawn',
                        'simulator reset: spawning the crowd',
                        'crowd kernel (social force, numba)')



def single(cfg: EnvConfig, steps: int, seed: int, masks: bool = False) -> tuple[float, float]:
    """(decisions/s, simulated seconds per wall-clock second) of one env in this process;
    with ``masks``, each step first asks for the action mask and takes a random allowed
    action, as MaskablePPO steps it."""
    env = HydroCrowdNavEnv(cfg)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    simulated, t = 0.0, 0.0
    start = time.perf_counter()
    for _ in range(steps):
        if masks:
            action = int(rng.choice(np.flatnonzero(env.action_masks())))
        elif cfg.action_space == 'continuous':
            action = env.action_space.sample()
        else:
            action = int(rng.integers(env.action_space.n))
        _, _, term, trunc, info = env.step(action)
        simulated += info['t'] - t
        t = info['t']
        if term or trunc:
            env.reset()
            t = 0.0
    wall = time.perf_counter() - start
    return steps / wall, simulated / wall


class PathMix(gym.Wrapper):
    """The five Environment-1 paths at one density, a seeded random one each episode (as the
    training set mixes them), in steady state: every path's simulator session is built and
    warm before timing, as after the first episodes of a training run. Counts the seconds
    spent inside step and reset (``busy_s``, for the worker busy share)."""

    def __init__(self, env: HydroCrowdNavEnv, density: float) -> None:
        super().__init__(env)
        self.specs = [ScenarioSpec('bench', 1, path, density, k) for path in PATHS
                      for k in range(REPEATS)]
        for path in range(len(PATHS)):  # build (and warm) every path's session
            env.reset(options={'spec': self.specs[path * REPEATS]})
            env.step(np.zeros(env.action_space.shape) if env.action_space.shape else 0)
        self.rng = np.random.default_rng(0)
        self.busy_s = 0.0

    def step(self, action):
        start = time.perf_counter()
        try:
            return self.env.step(action)
        finally:
            self.busy_s += time.perf_counter() - start

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        start = time.perf_counter()
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        spec = self.specs[int(self.rng.integers(len(self.specs)))]
        try:
            return self.env.reset(seed=seed, options={'spec': spec})
        finally:
            self.busy_s += time.perf_counter() - start


def path_mix(cfg: EnvConfig, density: float) -> PathMix:
    """A worker's env as training makes it (``worker_env``: one torch thread; module level:
    SubprocVecEnv pickles the factory)."""
    return PathMix(worker_env(cfg), density)


def breakdown(cfg: EnvConfig, density: float, steps: int, seed: int) -> dict:
    """Own time per env step (ms) of each part of ``PARTS`` on the path mix, masks then step
    as MaskablePPO steps."""
    env = path_mix(cfg, density)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    with timed_parts(PARTS) as own:
        start = time.perf_counter()
        for _ in range(steps):
            env.unwrapped.action_masks()
            _, _, term, trunc, _ = env.step(int(rng.integers(env.action_space.n)))
            if term or trunc:
                env.reset()
        total = time.perf_counter() - start
    parts = {label: round(1e3 * t / steps, 4) for label, t in own.most_common()}
    return {'steps': steps, 'total_ms_per_step': round(1e3 * total / steps, 4),
            'parts_ms_per_step': parts}


def vectorized(cfg: EnvConfig, density: float, steps: int, n: int, seed: int
               ) -> tuple[float, list[float]]:
    """Env steps/s (all envs together) of SubprocVecEnv with n processes on the path mix,
    and each worker's busy share of the wall time."""
    venv = SubprocVecEnv([functools.partial(path_mix, cfg, density)] * n)
    venv.seed(seed)
    venv.reset()
    rng = np.random.default_rng(seed)
    busy0 = venv.get_attr('busy_s')
    start = time.perf_counter()
    for _ in range(steps // n):
        venv.step(rng.integers(cfg.actions.n_discrete, size=n))
    wall = time.perf_counter() - start
    busy = [(b - b0) / wall for b, b0 in zip(venv.get_attr('busy_s'), busy0)]
    venv.close()
    return (steps // n) * n / wall, busy


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--density', type=float, default=1.5)
    parser.add_argument('--steps', type=int, default=2000,
                        help='decisions (env steps) per measurement')
    parser.add_argument('--processes', type=int, default=2)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--out', type=Path, default=REPO / 'results' / 'bench_env.json')
    args = parser.parse_args()
    torch.set_num_threads(1)  # this process plays one worker
    base = replace(EnvConfig.load(), scenario_set=None, env=1, density=args.density)
    tasks = {'old (control_period = dt)': replace(base, control_period=base.dt),
             f'new (control_period = {base.control_period:g} s)': base}
    rows, gains = [], {}
    for masks, how in ((False, 'random actions'), (True, 'masked, as MaskablePPO')):
        for path in PATHS:
            for task, cfg in tasks.items():
                cfg = replace(cfg, path_type=path)
                single(cfg, 50, args.seed, masks)  # warm-up (numba compile / cache load)
                rate, simulated = single(cfg, args.steps, args.seed, masks)
                rows.append({'path_type': path, 'task': task, 'actions': how,
                             'control_period': cfg.control_period,
                             'single_process_steps_per_s': round(rate, 1),
                             'simulated_s_per_wall_s': round(simulated, 2)})
                print(f'env1/{path}/rho{args.density:g} {task}, {how}: {rate:8.1f} '
                      f'decisions/s, {simulated:6.2f} simulated s per s (one process)')
        mine = [r for r in rows if r['actions'] == how]
        old, new = (np.mean([r['simulated_s_per_wall_s'] for r in mine if r['task'] == task])
                    for task in tasks)
        gains[how] = round(float(new / old), 2)
        print(f'{how}: simulated s per s, new / old: {gains[how]:.2f}x (target >= 2x)')
    per_task = {f'{task}, {how}': {
        key: round(float(np.mean([r[key] for r in rows
                                  if r['task'] == task and r['actions'] == how])), 2)
        for key in ('single_process_steps_per_s', 'simulated_s_per_wall_s')}
        for how in gains for task in tasks}
    gain = gains['random actions']
    mix = f'five paths at rho {args.density:g}'
    parts = breakdown(base, args.density, args.steps, args.seed)
    print(f'{mix}, one process, masks + step: {parts["total_ms_per_step"]:.3f} ms per env '
          f'step, of which (own time):')
    for label, ms in parts['parts_ms_per_step'].items():
        print(f'  {ms:7.3f} ms  {label}')
    old_parts = breakdown(tasks['old (control_period = dt)'], args.density, args.steps,
                          args.seed)
    bound = amortization_bound(old_parts['parts_ms_per_step'], PER_SIMULATED_SECOND,
                               base.control_period / base.dt)
    print(f'old task: the simulator takes {bound["fixed_share"]:.0%} of a step; the gain a '
          f'{base.control_period:g} s period can give is at most {bound["at_factor"]:.2f}x, '
          f'any period at most {bound["any_factor"]:.2f}x')
    vec, busy = vectorized(base, args.density, args.steps, args.processes, args.seed)
    print(f'{mix}, SubprocVecEnv x{args.processes}: {vec:8.1f} decisions/s; workers busy '
          f'{", ".join(f"{b:.0%}" for b in busy)} of the wall time')
    load = os.getloadavg()
    print(f'load average during the run: {load[0]:.2f}')
    write_results(args.out, {'density': args.density, 'steps': args.steps,
                             'processes': args.processes, 'env': base.to_dict()},
                  single_process=rows, single_process_mean=per_task,
                  simulated_seconds_gain_new_over_old=gain,
                  simulated_seconds_gain_by_actions=gains, breakdown=parts,
                  old_task_breakdown=old_parts, gain_bound=bound,
                  vectorized_steps_per_s=round(vec, 1),
                  worker_busy_fraction=[round(b, 3) for b in busy],
                  load_average_1min=round(load[0], 2))
    print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
