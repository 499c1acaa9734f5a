"""The Rigid Body Collision experiment (paper Sec. IV-B, Fig. 4); ``scripts/rbc_experiment.py``
is its command line.

For each environment and crowd density, ``n_repeat`` pairs of runs start from IDENTICAL
initial conditions (the same spawned crowd, vehicles, signal phases and respawn stream, one
seed a pair): the free group (deformable pedestrians: torso turns, posture and gait change
the box) and the rigid group (yaw locked to the velocity heading, box fixed at rest size);
everything else (force model, speeds, routes) is the same. Each run lasts ``t_test``
seconds with no agent; n_free and n_rigid count pedestrian-pedestrian collisions (contact
onsets: a contact that lasts counts once). Then n_rbc = mean(n_rigid) - mean(n_free) and
its share of the rigid collisions, n_rbc / mean(n_rigid). The paper does not say what one
collision is; a second count, ``pairs_free`` and ``pairs_rigid``, takes one collision per
pair of pedestrian slots with at least one contact onset in the run (a pair that touches,
parts and touches again counts once), with its own n_rbc and share.

``groups`` adds the two modes between free and rigid (``crowd.MODE_LOCKS``), run from the
same start: ``turn_only`` (the torso turns, the box stays at rest) and ``gait_only`` (yaw on
the heading, the box changes with the gait). Per cell, the share of the rigid group's
collisions that each avoids, ``(mean(n_rigid) - mean(n_g)) / mean(n_rigid)``, beside the free
group's share, tells which part of the deformation does the avoiding.

Repeat r of an environment uses path type ``path_types[r % len(path_types)]`` (the five
road maps of the environment in turn; each map its own S_ped and n = rho S_ped).

Outputs in ``out`` (the command line's default ``results/rbc/``): ``repeats.csv`` (one row
per pair, appended and flushed as it completes: rerunning skips the pairs already there, so
the experiment is resumable and can be extended with a larger ``n_repeat``),
``summary.csv`` and the same as a Markdown table (``summary.md``), ``meta.json`` (command,
configuration, git revision) and ``fig4_rbc.png``
(box + violin plots of the per-pair n_rigid - n_free by density, one panel per environment,
and all environments).
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from tqdm import tqdm

from hydro_crowd_sim.core.crowd import MODE_LOCKS
from hydro_crowd_sim.core.scenario import PATH_TYPES_ROAD, Scenario, build_scenario, spawn_crowd
from hydro_crowd_sim.core.sim import SimConfig, Simulator
from hydro_msgs_py.params import config_dir
from hydro_msgs_py.provenance import git_revision, repo_relative

#: the paper's two groups; ``RbcConfig.groups`` may add the split modes of ``MODE_LOCKS``
PAPER_GROUPS: tuple[str, ...] = ('free', 'rigid')
#: settings that must match between runs appended to the same repeats.csv
RUN_KEYS = ('t_test', 'dt', 'path_types', 'seed', 'max_waypoints', 'groups')


def fields(groups: tuple[str, ...]) -> list[str]:
    """The columns of ``repeats.csv``: the pair, then the onsets and the touching pairs of
    each group."""
    return (['env', 'density', 'repeat', 'path_type', 'seed', 'n_ped']
            + [f'n_{g}' for g in groups] + [f'pairs_{g}' for g in groups])


@dataclass(frozen=True)
class RbcConfig:
    """One call of the experiment: which cells, how many pairs, and the run settings."""

    n_repeat: int = 1000  # pairs per (env, density) cell
    envs: tuple[int, ...] = (1, 2, 3)
    densities: tuple[float, ...] = (0.5, 1.0, 1.5, 2.0)
    path_types: tuple[str, ...] = PATH_TYPES_ROAD  # maps cycled over the repeats
    t_test: float = 30.0  # seconds per run
    dt: float = 0.1
    max_waypoints: int = 8
    seed: int = 0  # base seed
    groups: tuple[str, ...] = PAPER_GROUPS  # free and rigid first, then split modes

    def __post_init__(self) -> None:
        for name in ('envs', 'densities', 'path_types', 'groups'):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        if self.n_repeat < 1:
            raise ValueError(f'n_repeat: must be >= 1, got {self.n_repeat}')
        for name in ('t_test', 'dt'):
            if not getattr(self, name) > 0:
                raise ValueError(f'{name}: must be > 0, got {getattr(self, name)!r}')
        unknown = sorted(set(self.path_types) - set(PATH_TYPES_ROAD))
        if unknown or not self.path_types:
            raise ValueError(f'path_types: {list(self.path_types)} must be a non-empty subset '
                             f'of {list(PATH_TYPES_ROAD)}')
        extra = self.groups[len(PAPER_GROUPS):]
        if (self.groups[:len(PAPER_GROUPS)] != PAPER_GROUPS or len(set(extra)) != len(extra)
                or not set(extra) <= set(MODE_LOCKS) - set(PAPER_GROUPS)):
            raise ValueError(f'groups: {list(self.groups)} must be {list(PAPER_GROUPS)} followed '
                             f'by distinct modes of {sorted(set(MODE_LOCKS) - set(PAPER_GROUPS))}')

    def run_settings(self) -> dict:
        """The settings of ``RUN_KEYS``, as ``meta.json`` records them."""
        return {k: list(v) if isinstance(v := getattr(self, k), tuple) else v for k in RUN_KEYS}


def pair_seed(base: int, env: int, density: float, repeat: int) -> int:
    """The seed of one free/rigid pair, fixed by (base seed, env, density, repeat)."""
    ss = np.random.SeedSequence([base, env, round(density * 1000), repeat])
    return int(ss.generate_state(1, dtype=np.uint32)[0])


def run_pair(scenario: Scenario, density: float, seed: int, steps: int, dt: float,
             max_waypoints: int, groups: tuple[str, ...] = PAPER_GROUPS) -> dict[str, int]:
    """``n_ped``, and per group the contact onsets ``n_<group>`` and the pairs that touched
    ``pairs_<group>``, for one set of runs from the same initial crowd."""
    rng = np.random.default_rng(seed)
    crowd = spawn_crowd(scenario, density, rng, max_waypoints=max_waypoints)
    counts = {'n_ped': crowd.n}
    for mode in groups:
        cfg = SimConfig(dt=dt, mode=mode, with_agent=False, react_to_agent=False,
                        density=density, max_waypoints=max_waypoints,
                        count_crowd_contacts=True)  # fmt: skip
        sim = Simulator(scenario, cfg)
        sim.reset(seed, crowd=crowd)
        before, touched = sim.crowd_contact_keys, np.zeros(0, dtype=np.int64)
        for _ in range(steps):
            sim.step()
            now = sim.crowd_contact_keys
            touched = np.union1d(touched, np.setdiff1d(now, before, assume_unique=True))
            before = now
        counts[f'n_{mode}'] = sim.crowd_contact_total
        counts[f'pairs_{mode}'] = len(touched)
    return counts


def read_done(path: Path) -> list[dict]:
    """The rows of a ``repeats.csv`` (none if it does not exist yet)."""
    if not path.exists():
        return []
    with path.open() as fh:
        return list(csv.DictReader(fh))


def summarize(rows: list[dict], groups: tuple[str, ...] = PAPER_GROUPS) -> list[dict]:
    """Per (env, density): means, n_rbc, its share, and a 95% CI of n_rbc (paired); per
    split group g, ``avoided_g``: the share of the rigid group's onsets that g avoids."""
    out = []
    keys = sorted({(int(r['env']), float(r['density'])) for r in rows})
    for env, dens in keys:
        sel = [r for r in rows if int(r['env']) == env and float(r['density']) == dens]
        row = {'env': env, 'density': dens, 'n_repeat': len(sel),
               'mean_n_ped': float(np.mean([int(r['n_ped']) for r in sel]))}
        for count, suffix in (('n', ''), ('pairs', '_pairs')):
            free = np.array([int(r[f'{count}_free']) for r in sel], dtype=float)
            rigid = np.array([int(r[f'{count}_rigid']) for r in sel], dtype=float)
            diff = rigid - free
            n_rbc = rigid.mean() - free.mean()
            half = (1.96 * diff.std(ddof=1) / np.sqrt(len(diff)) if len(diff) > 1
                    else float('nan'))
            row |= {f'mean_{count}_free': free.mean(), f'mean_{count}_rigid': rigid.mean(),
                    f'n_rbc{suffix}': n_rbc, f'n_rbc{suffix}_ci95': half,
                    f'rbc_share{suffix}': n_rbc / rigid.mean() if rigid.mean() > 0
                    else float('nan')}  # fmt: skip
        rigid = np.array([int(r['n_rigid']) for r in sel], dtype=float)
        for g in groups[len(PAPER_GROUPS):]:
            onsets = np.array([int(r[f'n_{g}']) for r in sel], dtype=float)
            row |= {f'mean_n_{g}': onsets.mean(),
                    f'avoided_{g}': 1.0 - onsets.mean() / rigid.mean() if rigid.mean() > 0
                    else float('nan')}  # fmt: skip
        out.append(row)
    return out


def summary_markdown(summary: list[dict], t_test: float, meta: dict,
                     groups: tuple[str, ...] = PAPER_GROUPS) -> str:
    """``summary`` as a Markdown table: per cell the pairs run, the crowd, the collisions
    of each group (onsets, and per pedestrian and minute in the free group), n_rbc with its
    95% interval and its share, for both counts, and the share each split group avoids; the
    command and revision below."""
    split = groups[len(PAPER_GROUPS):]
    lines = ['| env | rho | pairs | pedestrians | n_free | n_rigid | free onsets / ped / min '
             '| n_rbc (95% CI) | share of n_rigid | share, pairs that touched |'
             + ''.join(f' n_{g} | share avoided by {g} |' for g in split),
             '|---|---|---|---|---|---|---|---|---|---|' + '---|---|' * len(split)]
    for r in summary:
        rate = r['mean_n_free'] / r['mean_n_ped'] / (t_test / 60.0) if r['mean_n_ped'] else 0.0
        lines.append(
            f"| {r['env']} | {r['density']:g} | {r['n_repeat']} | {r['mean_n_ped']:.0f} "
            f"| {r['mean_n_free']:.1f} | {r['mean_n_rigid']:.1f} | {rate:.2f} "
            f"| {r['n_rbc']:.1f} +- {r['n_rbc_ci95']:.1f} | {100 * r['rbc_share']:.1f}% "
            f"| {100 * r['rbc_share_pairs']:.1f}% |"
            + ''.join(f" {r[f'mean_n_{g}']:.1f} | {100 * r[f'avoided_{g}']:.1f}% |"
                      for g in split))  # fmt: skip
    lines += ['', f"`{meta['command']}` at {meta['git_rev']}; t_test {t_test:g} s; the "
              "paper's share is 5-10% at every density (n_repeat 1000)."]
    return '\n'.join(lines) + '\n'


def plot(rows: list[dict], path: Path) -> None:
    """Fig. 4: box + violin plots of per-pair n_rigid - n_free by density, per env + all."""
    envs = sorted({int(r['env']) for r in rows})
    dens = sorted({float(r['density']) for r in rows})
    fig = Figure(figsize=(4.2 * (len(envs) + 1), 4))
    axes = fig.subplots(1, len(envs) + 1, squeeze=False)
    axes = axes[0]

    def diff(sel):
        return np.array([int(r['n_rigid']) - int(r['n_free']) for r in sel], dtype=float)

    for ax, env in zip(axes, envs, strict=False):
        data = [diff([r for r in rows if int(r['env']) == env and float(r['density']) == d])
                for d in dens]  # fmt: skip
        pos = np.arange(1, len(dens) + 1)
        keep = [k for k, v in enumerate(data) if len(v)]
        if any(len(data[k]) > 1 for k in keep):
            ax.violinplot([data[k] for k in keep], positions=pos[keep], showextrema=False)
        ax.boxplot([data[k] for k in keep], positions=pos[keep], widths=0.25)
        ax.set_xticks(pos, [f'{d:g}' for d in dens])
        ax.set_yscale('symlog', linthresh=10.0)  # counts span orders of magnitude
        ax.set_xlabel('crowd density rho (1/m^2)')
        ax.set_title(f'Environment {env}')
    axes[0].set_ylabel('Rigid Body Collisions per run (n_rigid - n_free)')
    ax = axes[-1]
    data = [diff([r for r in rows if int(r['env']) == env]) for env in envs]
    pos = np.arange(1, len(envs) + 1)
    if all(len(v) > 1 for v in data):
        ax.violinplot(data, positions=pos, showextrema=False)
    ax.boxplot(data, positions=pos, widths=0.25)
    ax.set_xticks(pos, [f'Env {e}' for e in envs])
    ax.set_yscale('symlog', linthresh=10.0)
    ax.set_title('All densities')
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def run_experiment(cfg: RbcConfig, out: Path, command: str, progress: bool = True) -> list[dict]:
    """Run the pairs of ``cfg`` not yet in ``out/repeats.csv`` (appended and flushed one by
    one), then write ``summary.csv``, ``meta.json`` (``command``, the git revision, the
    settings) and ``fig4_rbc.png`` over the cells of ``cfg``; the summary rows. Raises
    ValueError when ``out`` holds results of other run settings."""
    rev = git_revision()  # the code that runs the pairs of this call
    out.mkdir(parents=True, exist_ok=True)
    run_cfg = cfg.run_settings()
    meta_path = out / 'meta.json'
    if meta_path.exists():
        old = json.loads(meta_path.read_text())['run']
        old.setdefault('groups', list(PAPER_GROUPS))  # written before the split groups
        if old != run_cfg:
            raise ValueError(f'{meta_path}: existing results were made with {old}, not '
                             f'{run_cfg}; use another output folder to start afresh')
    repeats_path = out / 'repeats.csv'
    done = {(int(r['env']), float(r['density']), int(r['repeat']))
            for r in read_done(repeats_path)}  # fmt: skip
    todo = [(e, d, r) for e in cfg.envs for d in cfg.densities for r in range(cfg.n_repeat)
            if (e, d, r) not in done]  # fmt: skip
    steps = round(cfg.t_test / cfg.dt)
    scenarios = {}
    new_file = not repeats_path.exists()
    with repeats_path.open('a', newline='') as fh:
        writer = csv.DictWriter(fh, fieldnames=fields(cfg.groups))
        if new_file:
            writer.writeheader()
        for env, dens, rep in tqdm(todo, desc='RBC pairs', disable=not (todo and progress)):
            path_type = cfg.path_types[rep % len(cfg.path_types)]
            key = (env, path_type)
            if key not in scenarios:
                scenarios[key] = build_scenario(env, path_type)
            seed = pair_seed(cfg.seed, env, dens, rep)
            counts = run_pair(scenarios[key], dens, seed, steps, cfg.dt, cfg.max_waypoints,
                              cfg.groups)
            writer.writerow({'env': env, 'density': dens, 'repeat': rep, 'path_type': path_type,
                             'seed': seed, **counts})
            fh.flush()

    rows = [r for r in read_done(repeats_path)
            if int(r['env']) in cfg.envs and float(r['density']) in cfg.densities
            and int(r['repeat']) < cfg.n_repeat]  # fmt: skip
    summary = summarize(rows, cfg.groups)
    with (out / 'summary.csv').open('w', newline='') as fh:
        writer = csv.DictWriter(fh, fieldnames=list(summary[0]))
        writer.writeheader()
        writer.writerows(summary)
    meta = {
        'command': command,
        'git_rev': rev,
        'run': run_cfg,
        'last_call': {'n_repeat': cfg.n_repeat, 'envs': list(cfg.envs),
                      'densities': list(cfg.densities)},
        'crowd_config': repo_relative(str(config_dir() / 'crowd.yaml'), config_dir().parent),
    }
    meta_path.write_text(json.dumps(meta, indent=2) + '\n')
    (out / 'summary.md').write_text(summary_markdown(summary, cfg.t_test, meta, cfg.groups))
    plot(rows, out / 'fig4_rbc.png')
    return summary
