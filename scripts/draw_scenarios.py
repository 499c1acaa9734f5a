#!/usr/bin/env python3
"""Draw top-down PNGs of the 15 road scenarios, the open-space ones and an ETH/UCY replay.

The crowd is spawned at ``--density`` and, with ``--seconds`` > 0, stepped by the simulator
(``core/sim.py``, agent standing at its start) so the picture shows people walking, vehicles
driving and signals changing; ``--seconds 0`` draws the spawned crowd.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from tqdm import tqdm

from hydro_crowd_sim.core.replay import build_replay_scenario
from hydro_crowd_sim.core.scenario import (
    PATH_TYPES_OPEN,
    PATH_TYPES_ROAD,
    build_scenario,
    obstacles_at,
    spawn_crowd,
    start_episode,
)
from hydro_crowd_sim.core.sim import SimConfig, Simulator
from hydro_crowd_sim.core.topdown import render_topdown, save_png

REPO = Path(__file__).resolve().parents[1]
MIN_WIDTH_PX = 640


def picture(scenario, density, seed, seconds, px_per_m):
    """Render one scenario after ``seconds`` of simulation (0: as spawned); density None:
    the open-space N or the replayed crowd."""
    crowd = spawn_crowd(scenario, density, np.random.default_rng(seed))
    if seconds <= 0:
        obstacles = obstacles_at(start_episode(scenario, seed), 0.0)
        return render_topdown(scenario, crowd, obstacles, t=0.0, px_per_m=px_per_m)
    sim = Simulator(scenario, SimConfig(dt=scenario.dt))
    sim.reset(seed, crowd)
    for _ in range(round(seconds / scenario.dt)):
        sim.step(np.zeros(3))
    return render_topdown(scenario, sim.crowd, sim.obstacles, sim.agent.data, t=sim.t,
                          px_per_m=px_per_m)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--density', type=float, default=1.0, help='pedestrians per m^2 of S_ped')
    ap.add_argument('--open-n', type=int, default=20, help='pedestrians in open space')
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--seconds', type=float, default=4.0, help='simulated time before drawing')
    ap.add_argument('--px-per-m', type=float, default=20.0, help='at least; small scenes '
                    f'are drawn {MIN_WIDTH_PX} px wide')
    ap.add_argument('--replay', type=Path, default=REPO / 'data' / 'eth_ucy'
                    / 'crowds_zara01.txt', help='ETH/UCY file for the replay picture')
    ap.add_argument('--out', type=Path, default=REPO / 'docs' / 'scenarios')
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    jobs = [(f'env{e}_{p}', lambda e=e, p=p: build_scenario(e, p), args.density)
            for e in (1, 2, 3) for p in PATH_TYPES_ROAD]
    jobs += [(f'open_{p}', lambda p=p: build_scenario('open', p, n_pedestrians=args.open_n),
              None) for p in PATH_TYPES_OPEN]
    if args.replay.is_file():
        jobs.append((f'ethucy_{args.replay.stem}', lambda: build_replay_scenario(args.replay),
                     None))
    for name, make, density in tqdm(jobs, desc='scenarios'):
        scenario = make()
        width = float(scenario.bounds[2] - scenario.bounds[0])
        ppm = max(args.px_per_m, MIN_WIDTH_PX / width)  # small scenes drawn larger
        img = picture(scenario, density, args.seed, args.seconds, ppm)
        save_png(args.out / f'{name}.png', img)
    print(f'wrote {len(jobs)} pictures to {args.out}')


if __name__ == '__main__':
    main()
