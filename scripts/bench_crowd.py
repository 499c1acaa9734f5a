#!/usr/bin/env python3
"""Benchmark: pedestrian update + collision detection, single core, open space.

A square open space (walls on its four sides) at the densities that give N = 20, 100, 400,
1000 pedestrians, then the same N at one fixed density (``--fixed-density``, the area grows
with N) to show the cost per pedestrian stays flat. Non-overlapping starts on a jittered grid,
long random routes so nobody finishes during the run. One timed step =
``crowd.step_crowd`` (social force on box shapes, posture) + ``collision.crowd_contacts``
(swept SAT contacts of the step, grid broad phase).
Where ``pysocialforce`` is installed (``requirements-bench.txt``), it is timed on the same
scenes (same starts, goals and walls) in the same run and the ratio is printed. So is
``pyrvo`` (RVO2's C++ ORCA, pinned in ``requirements.txt``), driven as CrowdNav drives it: one
simulator holding every pedestrian (neighbour distance 10 m, 10 neighbours, time horizons
5 s, radius of the box's circumscribed circle + 0.01 m, max speed the desired speed), each step
a preferred velocity towards the first goal (desired speed, shorter within 1 m) set per agent
and one ``do_step``; the square's walls are its four RVO obstacle segments.

Numbers depend on the machine and on what else runs on it; this prints them, it asserts
nothing. Writes ``results/bench_crowd.json`` (command, config, git revision, figures).
"""

from __future__ import annotations

import os

for _var in ('NUMBA_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS', 'OPENBLAS_NUM_THREADS'):
    os.environ[_var] = '1'

import argparse  # noqa: E402
import json  # noqa: E402
import logging  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pyrvo  # noqa: E402
from tqdm import tqdm  # noqa: E402

from hydro_crowd_sim.core.collision import crowd_contacts, segments_as_boxes  # noqa: E402
from hydro_crowd_sim.core.crowd import CrowdParams, body_boxes, step_crowd  # noqa: E402
from hydro_crowd_sim.core.state import CrowdData  # noqa: E402
from hydro_msgs_py.provenance import git_revision  # noqa: E402
from hydro_msgs_py.timing import rate_within  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def square_walls(side: float) -> np.ndarray:
    """The four walls (4, 2, 2) of a square [0, side]^2."""
    c = np.array([[0, 0], [side, 0], [side, side], [0, side]], dtype=np.float64)
    return np.stack([c, np.roll(c, -1, axis=0)], axis=1)


def open_space_crowd(n: int, side: float, rng: np.random.Generator, k: int) -> CrowdData:
    """N pedestrians on a jittered grid (no overlap) with K random waypoints each."""
    m = int(np.ceil(np.sqrt(n)))
    pitch = (side - 1.0) / m
    if pitch < 0.65:
        raise ValueError(f'N={n} does not fit in a {side} m square without overlap')
    cells = rng.permutation(m * m)[:n]
    grid = np.column_stack([cells % m, cells // m]) * pitch + 0.5 + 0.5 * pitch
    jitter = 0.5 * (pitch - 0.6)
    c = CrowdData.empty(n, k)
    c.position[:] = grid + rng.uniform(-jitter, jitter, (n, 2))
    c.yaw[:] = rng.uniform(-np.pi, np.pi, n)
    c.rest_box[:] = np.column_stack([rng.uniform(0.25, 0.32, n), rng.uniform(0.42, 0.52, n),
                                     rng.uniform(1.55, 1.85, n)])  # fmt: skip
    c.box[:] = c.rest_box
    c.desired_speed[:] = np.clip(rng.normal(1.34, 0.26, n), 0.6, 2.0)
    c.waypoints[:] = rng.uniform(1.0, side - 1.0, (n, k, 2))
    c.route_len[:] = k
    c.track_id[:] = np.arange(n)
    c.active[:] = True
    return c


def time_ours(crowd: CrowdData, walls: np.ndarray, params: CrowdParams, dt: float,
              steps: int, mode: str) -> tuple[float, int]:  # fmt: skip
    """Steps per second of crowd update + contact detection, and contacts seen."""
    kp = params.kernel()
    prev = body_boxes(crowd)
    contacts = 0
    t0 = time.perf_counter()
    for _ in range(steps):
        step_crowd(crowd, params, dt, walls, mode=mode, kernel_params=kp)
        now = body_boxes(crowd)
        contacts += len(crowd_contacts(prev, now, crowd.active, 2.0 * 0.13 * 2.0))
        prev = now
    return steps / (time.perf_counter() - t0), contacts


def time_pysocialforce(crowd: CrowdData, side: float, dt: float, budget_s: float,
                       max_steps: int) -> float | None:  # fmt: skip
    """Steps per second of pysocialforce on the same starts, first goals and walls."""
    cwd = os.getcwd()
    with tempfile.TemporaryDirectory() as scratch:
        os.chdir(scratch)  # on import pysocialforce opens ./file.log: not in the caller's folder
        try:
            import pysocialforce as psf
        except ImportError:
            return None
        finally:
            os.chdir(cwd)
    logging.getLogger().setLevel(logging.WARNING)
    state = np.column_stack([crowd.position, crowd.velocity, crowd.waypoints[:, 0]])
    obstacles = [[0, side, 0, 0], [side, side, 0, side], [0, side, side, side], [0, 0, 0, side]]
    sim = psf.Simulator(state, obstacles=obstacles)
    sim.peds.step_width = dt
    sim.step(1)  # first call: numba compile inside pysocialforce
    return rate_within(lambda: sim.step(1), budget_s, max_steps)


def time_pyrvo(crowd: CrowdData, side: float, dt: float, budget_s: float,
               max_steps: int) -> float:  # fmt: skip
    """Steps per second of pyrvo (ORCA) driven as CrowdNav drives it (module docstring)."""
    rvo = pyrvo.RVOSimulator()
    rvo.set_time_step(dt)
    for wall in square_walls(side):
        rvo.add_obstacle([tuple(wall[0]), tuple(wall[1])])
    rvo.process_obstacles()
    radius = 0.5 * np.hypot(crowd.box[:, 0], crowd.box[:, 1]) + 0.01
    for i in range(crowd.n):
        rvo.add_agent(tuple(crowd.position[i]), 10.0, 10, 5.0, 5.0, float(radius[i]),
                      float(crowd.desired_speed[i]), tuple(crowd.velocity[i]))
    goal, speed = crowd.waypoints[:, 0], crowd.desired_speed

    def step() -> None:
        pos = np.array([rvo.get_agent_position(i).to_tuple() for i in range(crowd.n)])
        to_goal = goal - pos
        dist = np.hypot(to_goal[:, 0], to_goal[:, 1])
        pref = to_goal * (speed / np.maximum(dist, 1.0))[:, None]
        for i in range(crowd.n):
            rvo.set_agent_pref_velocity(i, tuple(pref[i]))
        rvo.do_step()

    step()
    return rate_within(step, budget_s, max_steps)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--sizes', type=int, nargs='+', default=[20, 100, 400, 1000])
    ap.add_argument('--side', type=float, default=30.0, help='open space side, m (default 30)')
    ap.add_argument('--dt', type=float, default=0.1)
    ap.add_argument('--seconds', type=float, default=3.0, help='timed seconds per N (ours)')
    ap.add_argument('--psf-seconds', type=float, default=5.0, help='budget per N, pysocialforce')
    ap.add_argument('--rvo-seconds', type=float, default=5.0, help='budget per N, pyrvo')
    ap.add_argument('--fixed-density', type=float, default=1.0,
                    help='density of the linearity series, 1/m^2 (default 1.0)')  # fmt: skip
    ap.add_argument('--rigid', action='store_true', help='rigid mode instead of free')
    ap.add_argument('--no-psf', action='store_true', help='skip pysocialforce')
    ap.add_argument('--no-rvo', action='store_true', help='skip pyrvo')
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--out', type=Path, default=ROOT / 'results' / 'bench_crowd.json')
    args = ap.parse_args()

    params = CrowdParams.load()
    warm = open_space_crowd(20, args.side, np.random.default_rng(0), 4)
    walls = segments_as_boxes(square_walls(args.side))
    mode = 'rigid' if args.rigid else 'free'
    time_ours(warm, walls, params, args.dt, 3, mode)  # compile / load the numba cache

    def measure(n: int, side: float, peers: bool) -> dict:
        rng = np.random.default_rng(args.seed)
        walls = segments_as_boxes(square_walls(side))
        crowd = open_space_crowd(n, side, rng, 64)
        fresh = crowd.copy()
        time_ours(crowd, walls, params, args.dt, 20, mode)  # settle caches
        probe, _ = time_ours(crowd, walls, params, args.dt, 20, mode)
        steps = max(50, int(probe * args.seconds))
        rate, contacts = time_ours(crowd, walls, params, args.dt, steps, mode)
        psf_rate = rvo_rate = None
        if peers and not args.no_psf:
            psf_rate = time_pysocialforce(fresh, side, args.dt, args.psf_seconds, 2000)
        if peers and not args.no_rvo:
            rvo_rate = time_pyrvo(fresh, side, args.dt, args.rvo_seconds, 20000)
        return {
            'n': n,
            'side_m': side,
            'density': n / side**2,
            'steps': steps,
            'steps_per_s': rate,
            'us_per_ped_step': 1e6 / (rate * n),
            'contacts_counted': contacts,
            'pysocialforce_steps_per_s': psf_rate,
            'ratio_vs_pysocialforce': None if psf_rate is None else rate / psf_rate,
            'pyrvo_steps_per_s': rvo_rate,
            'ratio_vs_pyrvo': None if rvo_rate is None else rate / rvo_rate,
        }

    def show(row: dict) -> None:
        psf = row['pysocialforce_steps_per_s']
        peer_txt = '' if psf is None else (
            f'   pysocialforce {psf:9.2f} steps/s   ratio {row["ratio_vs_pysocialforce"]:7.1f}x')
        rvo = row['pyrvo_steps_per_s']
        peer_txt += '' if rvo is None else (
            f'   pyrvo {rvo:9.1f} steps/s   ratio {row["ratio_vs_pyrvo"]:6.1f}x')
        tqdm.write(f'N={row["n"]:5d} side={row["side_m"]:5.1f} m rho={row["density"]:.3f}/m^2  '
                   f'ours {row["steps_per_s"]:9.1f} steps/s  '
                   f'({row["us_per_ped_step"]:.2f} us per pedestrian-step){peer_txt}')  # fmt: skip

    tqdm.write(f'-- one open space ({args.side} m square), density grows with N')
    rows = []
    for n in tqdm(args.sizes, desc='fixed area'):
        rows.append(measure(n, args.side, True))
        show(rows[-1])
    rho = args.fixed_density
    tqdm.write(f'-- fixed density {rho:.3f}/m^2, area grows with N (linearity check)')
    scaling = []
    for n in tqdm(args.sizes, desc='fixed density'):
        scaling.append(measure(n, float(np.sqrt(n / rho)), False))
        show(scaling[-1])

    result = {
        'command': ' '.join([Path(sys.argv[0]).name, *sys.argv[1:]]),
        'git_rev': git_revision(),
        'machine': {
            'platform': platform.platform(),
            'processor': platform.processor(),
            'cpu_count': os.cpu_count(),
            'threads': 1,
            'load_average_1_5_15_min': os.getloadavg(),  # what else ran on the machine
        },
        'config': {
            'side_m': args.side,
            'dt': args.dt,
            'mode': mode,
            'seed': args.seed,
            'crowd_params': params.__dict__,
        },
        'results': rows,
        'fixed_density_scaling': scaling,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + '\n')
    print(f'wrote {args.out}')


if __name__ == '__main__':
    main()
