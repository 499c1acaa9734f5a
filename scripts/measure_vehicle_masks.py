#!/usr/bin/env python3
"""Measure the vehicle action mask (``hydro_nav_policy.masks``) on road scenarios.

On the first ``--per-cell`` scenarios of each SI/USI/RAB cell of a named set (default the
training set, Environment 1: not the test set), each controller drives the discrete env with
and without the vehicle mask (the env's ``action_masks()``: static obstacles + vehicles,
against the static part alone):

- ``policy``: the shipped MaskablePPO, deterministic; also how often the vehicle mask changes
  its argmax;
- ``straight_to_goal``: the baseline's command, as the nearest allowed move
  (``masks.nearest_allowed``);
- ``random``: a uniformly drawn allowed move (seeded).

A collision_other episode counts as a vehicle collision when the agent's box overlaps an
active vehicle's box at its end. Writes outcome counts to ``--out`` (JSON with provenance).
"""

from __future__ import annotations

import argparse
from collections import Counter
from dataclasses import replace
from pathlib import Path

import numpy as np
from results_io import REPO, write_results

from hydro_crowd_sim.core.collision import boxes_from_arrays
from hydro_msgs_py.classes import CLASS_ID
from hydro_nav_policy.baselines import BASELINES
from hydro_nav_policy.env import HydroCrowdNavEnv
from hydro_nav_policy.evaluation import model_agent
from hydro_nav_policy.masks import boxes_overlap, combine_masks, nearest_allowed
from hydro_nav_policy.splits import SPLIT_NAMES, split

CONTROLLERS = ('policy', 'straight_to_goal', 'random')
SHIPPED = REPO / 'models' / 'default_policy' / 'model.zip'


def under_a_vehicle(env: HydroCrowdNavEnv) -> bool:
    """Whether the agent's box overlaps an active vehicle (the end of an episode)."""
    o = env.sim.obstacles
    cars = boxes_from_arrays(o.center, o.yaw, o.half_extent)[
        o.active & (o.semantic == CLASS_ID['vehicle'])]
    box = env.sim.agent.box_row()
    grown = box + np.array([0, 0, 0, 0.05, 0.05])  # contact, not only overlap
    return bool(len(cars) and boxes_overlap(grown, cars[:, :5]).any())


def episode(env: HydroCrowdNavEnv, spec, controller: str, masked: bool, agent,
            rng: np.random.Generator) -> dict:
    """One episode; its outcome, decisions and how often the vehicle mask changed the
    policy's argmax."""
    obs, _ = env.reset(options={'spec': spec})
    agent.reset(spec)
    amap = env.config.actions
    changed = decisions = 0
    baseline = BASELINES['straight_to_goal']()
    while True:
        static = env._static_mask()
        static_only = combine_masks(static, np.ones_like(static))
        mask = env.action_masks() if masked else static_only
        if controller == 'policy':
            action = int(agent.model.predict(obs, deterministic=True, action_masks=mask)[0])
            if masked:
                changed += action != int(agent.model.predict(
                    obs, deterministic=True, action_masks=static_only)[0])
        elif controller == 'straight_to_goal':
            action = nearest_allowed(amap, baseline.command(env.sim), mask)
        else:
            action = int(rng.choice(np.flatnonzero(mask)))
        decisions += 1
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    outcome = info['outcome']
    if outcome == 'collision_other' and under_a_vehicle(env):
        outcome = 'collision_vehicle'
    return {'cell': spec.cell, 'seed': spec.seed, 'controller': controller, 'masked': masked,
            'outcome': outcome, 'decisions': decisions, 'argmax_changed': changed}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--set', default='train', choices=SPLIT_NAMES)
    parser.add_argument('--paths', nargs='+', default=['SI', 'USI', 'RAB'])
    parser.add_argument('--per-cell', type=int, default=1, help='scenarios of each cell')
    parser.add_argument('--density', type=float, default=None, help='only this density')
    parser.add_argument('--model', type=Path, default=SHIPPED, help='a MaskablePPO model')
    parser.add_argument('--controllers', nargs='+', default=list(CONTROLLERS),
                        choices=CONTROLLERS)
    parser.add_argument('--seed', type=int, default=0, help='seed of the random controller')
    parser.add_argument('--out', type=Path, default=REPO / 'results' / 'vehicle_masks.json')
    args = parser.parse_args()
    if args.set == 'test':
        parser.error('--set test: measure on scenarios the policy is not tested on')
    specs = [s for s in split(args.set, args.per_cell) if s.path_type in args.paths
             and (args.density is None or s.density == args.density)]
    if not specs:
        parser.error('no scenario of the set has these paths and density')
    agent, env_cfg = model_agent(str(args.model))
    env = HydroCrowdNavEnv(replace(env_cfg, scenario_set=None, per_cell=None))
    rng = np.random.default_rng(args.seed)
    rows = []
    for controller in args.controllers:
        for masked in (False, True):
            for spec in specs:
                rows.append(episode(env, spec, controller, masked, agent, rng))
                r = rows[-1]
                print(f'{controller:16s} {"vehicle mask" if masked else "static only ":12s} '
                      f'{r["cell"]:22s} {r["outcome"]:20s} {r["decisions"]:4d} decisions, '
                      f'argmax changed {r["argmax_changed"]}', flush=True)
    summary = {}
    for controller in args.controllers:
        for masked in (False, True):
            group = [r for r in rows if r['controller'] == controller and r['masked'] == masked]
            key = f'{controller}/{"vehicle_mask" if masked else "static_only"}'
            summary[key] = {'episodes': len(group),
                            'outcomes': dict(Counter(r['outcome'] for r in group)),
                            'decisions': sum(r['decisions'] for r in group),
                            'argmax_changed': sum(r['argmax_changed'] for r in group)}
            print(key, summary[key])
    config = {'set': args.set, 'paths': args.paths, 'per_cell': args.per_cell,
              'density': args.density, 'model': str(Path(args.model).resolve().relative_to(REPO)),
              'controllers': args.controllers, 'seed': args.seed,
              'mask_horizon': env.config.mask_horizon,
              'vehicle_horizon': env.config.vehicle_horizon,
              'vehicle_range': env.config.vehicle_range,
              'vehicle_margin': env.config.vehicle_margin}
    write_results(args.out, config, summary=summary, episodes=rows)


if __name__ == '__main__':
    main()
