"""Tables I and II, Fig. 6, the paired comparison and the training curves from results files.

The library side of ``scripts/make_tables.py`` (its docstring says what each table holds):
results files of ``scripts/evaluate.py`` in, Markdown and PNG out. No number is typed in:
everything comes from the files, whose command and git revision are listed under each table.
Statistics come from ``hydro_nav_policy.statistics``, TensorBoard scalars from tensorboard's
own event reader.
"""

from __future__ import annotations

import json
import math
import re
from collections import defaultdict
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from matplotlib.figure import Figure

from hydro_nav_policy.statistics import (
    PairedDifference,
    mcnemar_p,
    mean_ci,
    paired_sr_difference,
    scenario_flip_test,
)

TERMS = ('trans', 'deform', 'rotate', 'posture')


def cell(values: list[float], fmt: str) -> str:
    """``mean ± half-width`` of the values (``fmt`` for both), the mean alone for one, '-'
    for none."""
    m, h = mean_ci(values)
    if math.isnan(m):
        return '-'
    return fmt.format(m) + (f' ± {fmt.format(h)}' if h > 0 else '')


def relative_name(path: Path, root: Path) -> str:
    """``path`` relative to ``root`` when inside it, as it is otherwise."""
    return str(path.relative_to(root) if path.is_relative_to(root) else path)


def load_named(paths: Sequence[Path], root: Path) -> list[tuple[str, dict]]:
    """(name relative to ``root``, contents) of each JSON file of ``paths``: what
    ``encoder_table`` (results of ``scripts/pretrain_encoder.py``) and ``launch_table`` read."""
    return [(relative_name(p.resolve(), root), json.loads(p.read_text())) for p in paths]


def load(paths: Sequence[Path], root: Path) -> tuple[list[dict], list[Path]]:
    """(results of ``scripts/evaluate.py`` among ``paths``, the other JSON files); each run
    gets ``path``: its file, relative to ``root`` when inside it."""
    runs, skipped = [], []
    for path in paths:
        data = json.loads(path.read_text())
        if 'aggregate' not in data or 'method' not in data:
            skipped.append(path)
            continue
        data['path'] = relative_name(path, root)
        model = data['method'].get('model')
        bev = data.get('config', {}).get('env', {}).get('bev_encoder')
        if model and bev and (root / bev).exists():  # which encoder set the model sees
            data['method'].setdefault('encoders', encoder_set(root / bev))
        sidecar = (root / model).with_suffix('.json') if model else None
        if sidecar is not None and sidecar.is_file():  # DAgger rounds of the warm start
            meta = json.loads(sidecar.read_text())
            warm = meta.get('warm_start') or {}
            data['method'].setdefault('dagger_rounds', warm.get('dagger_rounds', 0))
            # a cloning that chose its epochs on held-out steps is another recipe
            data['method'].setdefault('cloning_holdout', warm.get('holdout', 0.0))
            data['method'].setdefault('rl_again', rl_again(meta, root))
            # a model trained on another scenario set (``train_mix``) is another method
            data['method'].setdefault('trained_on', meta.get('env', {}).get('scenario_set'))
            # a run that trained another run's final model on (``--continue-from``)
            data['method'].setdefault('continued', bool(meta.get('continue_from')))
        runs.append(data)
    return runs, skipped


def rl_again(meta: dict, root: Path) -> bool:
    """Whether a model's sidecar ``meta`` is of a run that adopted (``train.py --warm-from``)
    the policy before RL of a run of its own algorithm and regularizer: the same recipe's RL
    run again from the same weights, meeting other crowds (a control for Table II's ablations,
    which adopt so too), not another seed of it."""
    source = meta.get('warm_from')
    path = root / source / 'imitation.json' if source else None
    if path is None or not path.is_file():
        return False
    theirs = json.loads(path.read_text())
    return (theirs.get('algorithm'), theirs.get('regularization')) == (
        meta.get('algorithm'), meta.get('regularization'))


def encoder_set(path: Path) -> str:
    """The name of the encoder set a model's BEV encoder file is (through its link): '' for
    the package's shipped ``encoder_bev.pt``, the suffix of another (``12class_r64``)."""
    return path.resolve().stem.removeprefix('encoder_bev').lstrip('_')


def method_key(run: dict) -> tuple:
    """(kind, name, HR on, terms switched off) of a run: what makes it a method of its own
    (a model acting by seeded draws, ``sample_seed``, is one per seed)."""
    m = run['method']
    if 'baseline' in m:
        return ('baseline', m['baseline'], None, None)
    clone = (f'BC({m.get("warm_start")})' + (' + DAgger' if m.get('dagger_rounds') else '')
             + (' early-stopped' if m.get('cloning_holdout') else ''))
    seen = f' [{m["encoders"]} encoders]' if m.get('encoders') else ''  # another input
    if m.get('action_space'):  # an algorithm of either space (PPO): which one it acted in
        seen += f' [{m["action_space"]} actions]'
    if m.get('trained_on') not in (None, 'train'):  # other crowds to learn from
        seen += f' [trained on {m["trained_on"]}]'
    drawn = '' if m.get('sample_seed') is None else f', sampled({m["sample_seed"]})'
    if m.get('warm_start') and m.get('rl_timesteps') == 0:  # behaviour cloning, no RL
        return ('imitation', f'{m["algorithm"]} {clone}{seen}{drawn}', None, None)
    terms = tuple(sorted(t for t, on in m.get('terms', {}).items() if not on))
    again = ', RL again' if m.get('rl_again') else ''  # its own recipe's weights, RL again
    longer = ', RL continued' if m.get('continued') else ''  # a trained model, RL on
    name = (m['algorithm'] + (f' + {clone}' if m.get('warm_start') else '') + seen + again
            + longer + drawn)
    return ('model', name, bool(m['hydro_regularization']), terms)


def method_label(key: tuple) -> str:
    """A ``method_key`` as a legend or row label: the name, '+ HR' and the terms switched off."""
    if key[0] != 'model':
        return key[1]
    return key[1] + (' + HR' if key[2] else '') + (f' (no {", ".join(key[3])})'
                                                   if key[3] else '')


def episodes(rs: list[dict]) -> str:
    """The test episodes behind a row (per seed; '-' where a file does not say)."""
    counts = sorted({r['aggregate']['all'].get('episodes') for r in rs}, key=str)
    return '-' if None in counts else '/'.join(str(c) for c in counts)


def newest_per_model(runs: list[dict]) -> list[dict]:
    """One run per method, training seed and model file (or baseline): the newest. The same
    model evaluated again at another revision, to pair it with others there, is not another
    seed."""
    def key(r: dict) -> tuple:
        return method_key(r), r['method'].get('seed'), r['method'].get('model')

    newest: dict[tuple, dict] = {}
    for r in runs:
        k = key(r)
        if k not in newest or r.get('created_utc', '') > newest[k].get('created_utc', ''):
            newest[k] = r
    return [r for r in runs if newest[key(r)] is r]


def table_one(runs: list[dict]) -> str:
    """Table I: SR, AR, TS per test environment of each method with and without HR (each
    model once: ``newest_per_model``) and HR's change; where both variants ran seeds paired at
    one git revision, the change of the SR over both environments is ``hr_changes``' (with
    its 95% interval and, in the seeds column, the seed pairs), else the difference of the
    variants' means."""
    test = newest_per_model([r for r in runs if r['config']['set'] == 'test'])
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for r in test:
        key = method_key(r)
        if key[0] != 'model' or not key[3]:  # full HR or plain; ablations go to Table II
            groups[key].append(r)
    lines = ['| method | HR | Env 2 SR | Env 2 AR | Env 2 TS | Env 3 SR | Env 3 AR | Env 3 TS |'
             ' SR (both) | seeds | episodes per seed |', '|' + '---|' * 11]
    algos = sorted({k[1] for k in groups if k[0] == 'model'})
    paired = {c.name: c.diff for c in hr_changes(runs)}
    for algo in algos:
        for hr in (False, True):
            rs = groups.get(('model', algo, hr, ()), [])
            if not rs:
                continue
            row = [algo, 'yes' if hr else 'no']
            for env in ('2', '3'):
                agg = [r['aggregate'].get(f'env={env}', {}) for r in rs]
                row += [cell([a.get('SR') for a in agg], '{:.2f}'),
                        cell([a.get('AR') for a in agg], '{:.1f}'),
                        cell([a.get('TS') for a in agg], '{:.1f}')]
            row.append(cell([r['aggregate']['all']['SR'] for r in rs], '{:.3f}'))
            lines.append('| ' + ' | '.join([*row, str(len(rs)), episodes(rs)]) + ' |')
        plain = groups.get(('model', algo, False, ()))
        hr_runs = groups.get(('model', algo, True, ()))
        if plain and hr_runs:
            row = [algo, 'change']
            for env in ('2', '3'):
                for metric, fmt in (('SR', '{:+.2f}'), ('AR', '{:+.1f}'), ('TS', '{:+.1f}')):
                    a, b = (mean_ci([r['aggregate'].get(f'env={env}', {}).get(metric)
                                     for r in rs])[0] for rs in (hr_runs, plain))
                    row.append('-' if math.isnan(a - b) else fmt.format(a - b))
            d = paired.get(algo)
            row.append(change_cell(d) if d else '{:+.3f}'.format(
                mean_ci([r['aggregate']['all']['SR'] for r in hr_runs])[0]
                - mean_ci([r['aggregate']['all']['SR'] for r in plain])[0]))
            lines.append('| ' + ' | '.join([*row, str(d.seeds) if d else '', '']) + ' |')
    others = sorted(((k, v) for k, v in groups.items() if k[0] != 'model'),
                    key=lambda kv: (kv[0][0] == 'baseline', kv[0][1]))
    for key, rs in others:
        kind = 'baseline' if key[0] == 'baseline' else 'imitation only, no RL'
        row = [f'{key[1]} ({kind})', '-']
        for env in ('2', '3'):
            agg = [r['aggregate'].get(f'env={env}', {}) for r in rs]
            row += [cell([a.get(m) for a in agg], f) for m, f in
                    (('SR', '{:.2f}'), ('AR', '{:.1f}'), ('TS', '{:.1f}'))]
        row.append(cell([r['aggregate']['all']['SR'] for r in rs], '{:.3f}'))
        lines.append('| ' + ' | '.join([*row, str(len(rs)), episodes(rs)]) + ' |')
    return '\n'.join(lines)


def successes(run: dict) -> dict[tuple, bool]:
    """Success of each scenario (env, path type, density, seed) of a run."""
    return {(e['env'], e['path_type'], e['density'], e['seed']): bool(e['success'])
            for e in run['episodes']}


def run_where(run: dict) -> tuple[str, str, str]:
    """(git revision, platform, CPU) a results file was made at: runs pair only where all
    three agree, since other code, or the same code on another host's CPU
    (``provenance.numpy_simd``), may meet other crowds from the same seed. Older files name
    no CPU; their platform string (with the kernel) tells their hosts apart."""
    machine = run.get('machine') or {}
    return run['git_revision'], machine.get('platform', ''), machine.get('cpu', '')


def where_label(run: dict) -> str:
    """'5f3cffa on 6.18.44-fc-v5725': the revision and host (its kernel; a CPU where the file
    names one) of ``run_where``, for a row's 'run at' cell."""
    revision, platform, cpu = run_where(run)
    kernel = re.sub(r'^Linux-|-(x86_64|aarch64|arm64).*$', '', platform)
    return f'{revision[:7]} on {kernel or "?"}' + (f' ({cpu})' if cpu else '')


def paired_table(runs: list[dict]) -> str:
    """Each test-set model against each baseline of the same git revision and host
    (``run_where``) on their common scenarios, with the exact McNemar p; '' when no pair
    exists."""
    test = [r for r in runs if r['config']['set'] == 'test' and r['episodes']]
    baselines = [r for r in test if method_key(r)[0] == 'baseline']
    lines = ['| method | seed | against | scenarios | SR | SR against | only method | '
             'only against | McNemar p | run at |', '|' + '---|' * 10]
    for r in sorted((r for r in test if method_key(r)[0] != 'baseline'), key=lambda r: r['path']):
        key = method_key(r)
        name = method_label(key)
        mine = successes(r)
        for b in baselines:
            if run_where(b) != run_where(r):
                continue
            theirs = successes(b)
            common = sorted(mine.keys() & theirs.keys())
            if not common:
                continue
            only_a = sum(mine[k] and not theirs[k] for k in common)
            only_b = sum(theirs[k] and not mine[k] for k in common)
            lines.append(f'| {name} | {r["method"].get("seed", "-")} | {method_key(b)[1]} | '
                         f'{len(common)} | {np.mean([mine[k] for k in common]):.3f} | '
                         f'{np.mean([theirs[k] for k in common]):.3f} | {only_a} | {only_b} | '
                         f'{mcnemar_p(only_a, only_b):.3f} | {where_label(r)} |')
    return '\n'.join(lines) if len(lines) > 2 else ''


def pooled_against_baselines(runs: list[dict]) -> str:
    """Each test-set model method with two or more seeds against each baseline, pooled over
    the seeds evaluated at the baseline's git revision and host (``run_where``; per seed and
    per baseline there the newest file): the method's SR minus the baseline's with its 95%
    BCa interval over scenarios (``paired_sr_difference``, the baseline's one run beside
    every seed) and the paired permutation test over scenarios (``scenario_flip_test``: the
    seeds share the baseline's outcomes, so the scenario is the unit), on the scenarios all
    of them played; '' when no method has two seeds beside a baseline."""
    test = [r for r in runs if r['config']['set'] == 'test' and r['episodes']]
    baselines: dict[tuple, dict] = {}
    methods: dict[tuple, dict] = defaultdict(dict)
    for r in sorted(test, key=lambda r: r.get('created_utc', '')):  # the newest last, kept
        key, seed = method_key(r), r['method'].get('seed')
        if key[0] == 'baseline':
            baselines[(run_where(r), key[1])] = r
        elif key[0] == 'model' and seed is not None:
            methods[(key, run_where(r))][seed] = r
    lines = ['| method | seeds | against | scenarios | SR | SR against | change [95% CI] | '
             'scenarios ahead | scenarios behind | p (scenarios) | run at |', '|' + '---|' * 11]
    for (key, where), by_seed in sorted(methods.items(), key=lambda kv: str(kv[0])):
        if len(by_seed) < 2:
            continue
        mine = [successes(r) for _, r in sorted(by_seed.items())]
        for (b_where, b_name), b in sorted(baselines.items(), key=lambda kv: kv[0][1]):
            if b_where != where:
                continue
            theirs = successes(b)
            common = sorted(set.intersection(set(theirs), *(set(m) for m in mine)))
            if not common:
                continue
            a = np.array([[m[k] for k in common] for m in mine], float)
            tiled = np.tile([theirs[k] for k in common], (len(mine), 1)).astype(float)
            d = paired_sr_difference(a, tiled)
            ahead, behind, p = scenario_flip_test(a, tiled)
            lines.append(f'| {method_label(key)} | {d.seeds} | {b_name} | {d.scenarios} | '
                         f'{a.mean():.3f} | {tiled[0].mean():.3f} | {change_cell(d)} | '
                         f'{ahead} | {behind} | {p:.3f} | {where_label(b)} |')
    return '\n'.join(lines) if len(lines) > 2 else ''


def change_cell(d: PairedDifference) -> str:
    """'+0.033 [-0.020, +0.083]': a paired SR difference with its 95% interval."""
    return f'{d.diff:+.3f} [{d.low:+.3f}, {d.high:+.3f}]'


@dataclass(frozen=True)
class HrChange:
    """HR's change of one method's test-set SR, seeds paired (``hr_changes``)."""

    name: str            # the method (``method_key``'s name, without '+ HR')
    algorithm: str       # scripts/train.py's name of its algorithm
    sr_without: float
    sr_with: float
    diff: PairedDifference


def hr_changes(runs: list[dict]) -> list[HrChange]:
    """HR's change of the test-set SR per method (algorithm, warm start, acting), pooled over
    the seeds that both variants ran at one git revision on one host (``run_where``;
    ``statistics.paired_sr_difference``:
    the difference with its 95% BCa interval over scenarios, the discordant pairs and the exact
    McNemar p pooled over the seed pairs), on the scenarios every one of those runs played."""
    test = [r for r in runs if r['config']['set'] == 'test' and r['episodes']]
    variants: dict[str, dict[bool, dict[tuple, dict]]] = defaultdict(lambda: defaultdict(dict))
    for r in test:
        key = method_key(r)
        if key[0] == 'model' and not key[3]:
            variants[key[1]][key[2]][(*run_where(r), r['method'].get('seed'))] = r
    out = []
    for name, by_hr in sorted(variants.items()):
        common = sorted(by_hr[True].keys() & by_hr[False].keys(), key=str)
        if not common:
            continue
        with_hr = [successes(by_hr[True][c]) for c in common]
        without = [successes(by_hr[False][c]) for c in common]
        scenarios = sorted(set.intersection(*(set(x) for x in with_hr + without)))
        if not scenarios:
            continue
        a = np.array([[x[k] for k in scenarios] for x in with_hr], float)
        b = np.array([[x[k] for k in scenarios] for x in without], float)
        out.append(HrChange(name, by_hr[True][common[0]]['method']['algorithm'],
                            float(b.mean()), float(a.mean()), paired_sr_difference(a, b)))
    return out


def hr_change_table(runs: list[dict]) -> str:
    """HR's change per method (``hr_changes``) as Markdown; '' when no method has both
    variants."""
    lines = ['| method | seeds | scenarios | SR without HR | SR with HR | change [95% CI] | '
             'only with HR | only without | McNemar p (pooled) |', '|' + '---|' * 9]
    for c in hr_changes(runs):
        d = c.diff
        lines.append(f'| {c.name} | {d.seeds} | {d.scenarios} | {c.sr_without:.3f} | '
                     f'{c.sr_with:.3f} | {change_cell(d)} | {d.only_a} | {d.only_b} | {d.p:.3f} |')
    return '\n'.join(lines) if len(lines) > 2 else ''


PAPER_ENVS = ('env2', 'env3')


def load_paper_table(path: Path) -> dict[str, dict[str, dict[str, float]]]:
    """The paper's Table I (``data/paper/table_one.yaml``): per algorithm and test
    environment, the SR with HR (``sr``, in [0, 1]) and HR's change (``change``, in
    [-1, 1]). A missing or out-of-range value raises ValueError naming the key."""
    data = yaml.safe_load(Path(path).read_text()) or {}
    if not isinstance(data, dict) or not data:
        raise ValueError(f'{path}: expected a map of algorithms')
    for algo, envs in data.items():
        for env in PAPER_ENVS:
            for field, (lo, hi) in (('sr', (0.0, 1.0)), ('change', (-1.0, 1.0))):
                entry = envs.get(env) if isinstance(envs, dict) else None
                value = entry.get(field) if isinstance(entry, dict) else None
                check_number(path, f'{algo}.{env}.{field}', value, lo, hi)
    return data


def check_number(path: Path, key: str, value: Any, lo: float, hi: float) -> None:
    """ValueError naming ``key`` of the paper's table ``path`` unless ``value`` is a number
    in [lo, hi]."""
    if not isinstance(value, (int, float)) or not lo <= value <= hi:
        raise ValueError(f'{path}: {key} = {value!r}; expected a number in [{lo:g}, {hi:g}]')


def paper_table(paper: dict[str, dict[str, dict[str, float]]], runs: list[dict]) -> str:
    """The paper's Table I beside ours: per algorithm of ``paper`` (``load_paper_table``),
    its SR with HR and HR's change on Environments 2 and 3, and for each of our methods of
    that algorithm with both variants HR's change over both environments (``hr_changes``);
    an algorithm we have no such pair of says what of it ran: 'not run', 'with HR only' or
    'without HR only'."""
    changes = hr_changes(runs)
    ran: dict[str, set[bool]] = defaultdict(set)
    for r in runs:
        key = method_key(r)
        if r['config']['set'] == 'test' and key[0] == 'model' and not key[3]:
            ran[r['method']['algorithm']].add(key[2])
    lines = ["| algorithm | paper: Env 2 SR with HR (HR's change) | paper: Env 3 SR with HR "
             "(HR's change) | paper: HR's change, mean of both | our method | seeds | our SR "
             "without HR | our SR with HR | our change [95% CI] |", '|' + '---|' * 9]
    for algo, envs in paper.items():
        cells = [f'{envs[e]["sr"]:.2f} ({envs[e]["change"]:+.2f})' for e in PAPER_ENVS]
        cells.append(f'{np.mean([envs[e]["change"] for e in PAPER_ENVS]):+.3f}')
        mine = [c for c in changes if c.algorithm == algo]
        for c in mine:
            d = c.diff
            lines.append(f'| {algo} | ' + ' | '.join(cells) + f' | {c.name} | {d.seeds} | '
                         f'{c.sr_without:.3f} | {c.sr_with:.3f} | {change_cell(d)} |')
        if not mine:
            status = {frozenset(): 'not run', frozenset({True}): 'with HR only',
                      frozenset({False}): 'without HR only'}.get(frozenset(ran[algo]),
                                                                  'both, never paired')
            lines.append(f'| {algo} | ' + ' | '.join(cells) + f' | {status} | - | - | - | - |')
    return '\n'.join(lines)


def densities_of(runs: list[dict]) -> list[str]:
    """The densities of the runs' aggregates, in increasing order."""
    keys = {k for r in runs for k in r['aggregate'] if k.startswith('density=')}
    return sorted((k.split('=')[1] for k in keys), key=float)


#: the density sweeps (Fig. 6, Table II) and their field in the paper's Table II
SWEEP_FIELDS = {'density_train': 'train', 'density_test': 'test'}
SWEEPS = tuple(SWEEP_FIELDS)


def density_sweeps(runs: list[dict], keep: Callable[[dict], bool]) -> list[dict]:
    """The runs of the density sweeps that ``keep`` accepts, a model once per sweep (its
    newest, ``newest_per_model``: a model swept again on another host is not a second seed)."""
    return [r for s in SWEEPS for r in newest_per_model(
        [r for r in runs if r['config']['set'] == s and keep(r)])]


def load_paper_table_two(path: Path) -> dict[str, Any]:
    """The paper's Table II (``data/paper/table_two.yaml``): its ``densities`` and ``rows``,
    each the term switched off (``without``: one of ``TERMS`` or null) and the SR per density on
    the training and the test set (``train``, ``test``, in [0, 1]). A missing or
    out-of-range value raises ValueError naming the key."""
    data = yaml.safe_load(Path(path).read_text()) or {}
    dens = data.get('densities') if isinstance(data, dict) else None
    if not isinstance(dens, list) or not dens or not all(
            isinstance(d, (int, float)) for d in dens):
        raise ValueError(f'{path}: densities = {dens!r}; expected a list of numbers')
    rows = data.get('rows')
    if not isinstance(rows, list) or not rows:
        raise ValueError(f'{path}: rows = {rows!r}; expected a list of rows')
    for i, row in enumerate(rows):
        off = row.get('without', 'missing') if isinstance(row, dict) else 'missing'
        if off is not None and off not in TERMS:
            raise ValueError(f'{path}: rows[{i}].without = {off!r}; expected one of {TERMS} '
                             'or null')
        for field in SWEEP_FIELDS.values():
            values = row.get(field)
            if not isinstance(values, list) or len(values) != len(dens):
                raise ValueError(f'{path}: rows[{i}].{field} = {values!r}; expected '
                                 f'{len(dens)} numbers, one per density')
            for k, v in enumerate(values):
                check_number(path, f'rows[{i}].{field}[{k}]', v, 0.0, 1.0)
    return data


def table_two(runs: list[dict], paper: dict[str, Any] | None = None) -> str:
    """Table II: MaskablePPO + HR with terms switched off, SR per density sweep cell, and
    the paper's rows below ours when ``paper`` (``load_paper_table_two``) is given."""
    sweep = density_sweeps(runs, lambda r: method_key(r)[0] == 'model' and method_key(r)[2]
                           and r['method']['algorithm'] == 'maskable_ppo')
    if not sweep:
        return '(no MaskablePPO density-sweep results yet)'
    dens = densities_of(sweep)
    header = ['method', 'v_Trans', 'v_Deform', 'v_Rotate', 'posture']
    cols = [f'{SWEEP_FIELDS[s]} ρ={d}' for s in SWEEPS for d in dens]
    lines = ['| ' + ' | '.join(header + cols) + ' |', '|' + '---|' * (len(header) + len(cols))]
    # a warm-started model is its own method here too: its ablations are its own rows
    rows = sorted({(method_key(r)[1], method_key(r)[3]) for r in sweep},
                  key=lambda k: (k[0], len(k[1]), k[1]))
    for name, off in rows:
        row = [name, *('✗' if t in off else '✓' for t in TERMS)]
        for s in SWEEPS:
            rs = [r for r in sweep if r['config']['set'] == s
                  and method_key(r)[1::2] == (name, off)]
            for d in dens:
                row.append(cell([r['aggregate'].get(f'density={d}', {}).get('SR') for r in rs],
                                '{:.2f}') if rs else '-')
        lines.append('| ' + ' | '.join(row) + ' |')
    for entry in (paper or {}).get('rows', []):
        sr = {(s, float(d)): v for s, f in SWEEP_FIELDS.items()
              for d, v in zip(paper['densities'], entry[f])}
        cells = [f'{sr[s, float(d)]:.2f}' if (s, float(d)) in sr else '-'
                 for s in SWEEPS for d in dens]
        lines.append('| the paper (maskable_ppo) | '
                     + ' | '.join('✗' if t == entry['without'] else '✓' for t in TERMS) + ' | '
                     + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def figure_six(runs: list[dict], png: Path) -> bool:
    """Fig. 6 (PNG): SR against density per method; False (nothing written) without sweeps."""
    fig = density_figure(runs)
    if fig is None:
        return False
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=110)
    return True


def density_figure(runs: list[dict]) -> Figure | None:
    """Fig. 6's two panels (training and test sweeps), a method in one colour in both;
    None without sweeps."""
    sweep = density_sweeps(runs, lambda r: method_key(r)[0] != 'model' or not method_key(r)[3])
    if not sweep:
        return None
    fig = Figure(figsize=(11, 5))
    axes = fig.subplots(1, 2, sharey=True)
    legend: dict[str, object] = {}  # one legend below both panels, each method once
    # a method keeps its colour in both panels, whichever of them it was swept on
    colours = {k: f'C{i % 10}' for i, k in enumerate(sorted({method_key(r) for r in sweep},
                                                            key=str))}
    for ax, s in zip(axes, SWEEPS):
        by_method: dict[tuple, list[dict]] = defaultdict(list)
        for r in sweep:
            if r['config']['set'] == s:
                by_method[method_key(r)].append(r)
        for key, rs in sorted(by_method.items(), key=lambda kv: str(kv[0])):
            dens = densities_of(rs)
            stats = [mean_ci([r['aggregate'][f'density={d}']['SR'] for r in rs
                              if f'density={d}' in r['aggregate']]) for d in dens]
            label = method_label(key)
            legend.setdefault(label, ax.errorbar(
                [float(d) for d in dens], [m for m, _ in stats], yerr=[h for _, h in stats],
                marker='o', capsize=3, label=label, color=colours[key]))
        ax.set_title('training set (Env 1)' if s == 'density_train' else 'test set (Env 2, 3)')
        ax.set_xlabel('crowd density ρ [1/m²]')
        ax.set_ylim(0.0, 1.02)
        ax.grid(alpha=0.3)
        if not by_method:
            ax.text(0.5, 0.5, f'no {s} results', ha='center', transform=ax.transAxes)
    axes[0].set_ylabel('success rate')
    fig.legend(list(legend.values()), list(legend), loc='lower center', fontsize=8,
               ncol=min(2, len(legend)), frameon=False)
    rows = -(-len(legend) // 2)
    fig.tight_layout(rect=(0.0, min(0.4, 0.06 * rows + 0.02), 1.0, 1.0))
    return fig


CURVES = ('rollout/success_rate', 'rollout/ep_rew_mean')


def read_curves(run: Path) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """``tag -> (steps, values, wall times)`` of a training run's TensorBoard scalars of
    ``CURVES``, over all its event files (a resumed run writes more), sorted by step; runs
    without both are left out of the curves."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
    rows: dict[str, list[tuple[int, float, float]]] = defaultdict(list)
    for events in sorted(run.glob('tensorboard/**/events.out.tfevents.*')):
        acc = EventAccumulator(str(events), size_guidance={'scalars': 0})
        acc.Reload()
        for tag in set(CURVES) & set(acc.Tags()['scalars']):
            rows[tag] += [(e.step, e.value, e.wall_time) for e in acc.Scalars(tag)]
    return {tag: tuple(np.array(col) for col in zip(*sorted(r), strict=True))
            for tag, r in rows.items()}


def training_table(curves: dict[str, dict]) -> str:
    """Each run's last env step, rollout SR and mean return, and its wall-clock minutes."""
    lines = ['| run | env steps | last rollout SR | last mean return | wall-clock min |',
             '|---|---|---|---|---|']
    for name, c in curves.items():
        (steps, sr, wall), ret = c[CURVES[0]], c[CURVES[1]][1]
        lines.append(f'| {name} | {int(steps[-1])} | {sr[-1]:.2f} | {ret[-1]:.1f} | '
                     f'{(wall[-1] - wall[0]) / 60:.0f} |')
    return '\n'.join(lines)


def training_figure(curves: dict[str, dict], png: Path) -> None:
    """PNG: rollout SR and mean episode return against env steps, one line per run."""
    fig = Figure(figsize=(11, 4))
    axes = fig.subplots(1, 2)
    for ax, tag in zip(axes, CURVES, strict=True):
        for name, c in curves.items():
            ax.plot(c[tag][0], c[tag][1], label=name)
        ax.set_title(tag)
        ax.set_xlabel('env steps')
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(png, dpi=110)


#: the sets beyond the road worlds, and the aggregate key whose values are their cells
OTHER_SETS = {'circle': 'density', 'square': 'density', 'ethucy': 'env'}


def other_sets_table(runs: list[dict]) -> str:
    """SR of every method on CrowdNav's crossings (per number of people) and ETH/UCY (per
    recording), overall and per cell, with the episode count; a run whose crowd does not
    react to the agent is labelled "robot unseen" (CrowdNav's setting). '' when none."""
    lines = []
    for name, by in OTHER_SETS.items():
        rs = [r for r in runs if r['config']['set'] == name]
        if not rs:
            continue
        cells = sorted({k.split('=', 1)[1] for r in rs for k in r['aggregate']
                        if k.startswith(f'{by}=')}, key=lambda c: (len(c), c))
        heads = [c.rsplit('/', 1)[-1].removesuffix('.txt') if by == 'env' else f'{c} people'
                 for c in cells]
        lines += [f'**{name}**', '', '| method | SR | ' + ' | '.join(f'SR {h}' for h in heads)
                  + ' | episodes |', '|' + '---|' * (len(cells) + 3)]
        for r in sorted(rs, key=lambda r: r['path']):
            unseen = not r['config'].get('env', {}).get('react_to_agent', True)
            label = method_label(method_key(r)) + (' (robot unseen)' if unseen else '')
            agg = r['aggregate']
            row = [label, f'{agg["all"]["SR"]:.3f}',
                   *(f'{agg[f"{by}={c}"]["SR"]:.2f}' if f'{by}={c}' in agg else '-'
                     for c in cells), str(agg['all'].get('episodes', '-'))]
            lines.append('| ' + ' | '.join(row) + ' |')
        lines.append('')
    return '\n'.join(lines).strip()


def candidate_name(model: str, sample_seed: int | None = None) -> str:
    """A validation candidate's name: the model file, and ' sampled(N)' for one that acted by
    draws seeded with N (``PolicyAgent``): the mode and the draws are candidates of their own."""
    return model if sample_seed is None else f'{model} sampled({sample_seed})'


def validation_sets(chosen: dict) -> str:
    """' (val 0.633 of 60, val_layout 0.550 of 40)' for a candidate pooled over several
    validation sets, '' for one chosen on one set (older selection files)."""
    sets = chosen.get('sets') or {}
    if len(sets) < 2:
        return ''
    return ' (' + ', '.join(f'{name} {f["SR"]:.3f} of {int(f["episodes"])}'
                            for name, f in sets.items()) + ')'


def selection_table(runs: list[dict], root: Path) -> str:
    """Which model file each test-set model row was measured on and why: the run folder's
    ``selection.json`` (``scripts/select_checkpoint.py``: the validation-set rule, the
    candidates' count, how many of their files the repository holds, and the chosen one's
    validation SR), once per row and model file however often it was evaluated (on other
    hosts, at other revisions); '' when no row names a model."""
    lines = ['| method | seed | model file | chosen by | validation SR | candidates (kept) |',
             '|---|---|---|---|---|---|']
    test = [r for r in runs if r['config']['set'] == 'test' and 'model' in r['method']]
    seen = set()
    for r in sorted(test, key=lambda r: r['path']):
        model = Path(r['method']['model'])
        row = (method_key(r), r['method'].get('seed'), model)
        if row in seen:
            continue
        seen.add(row)
        found = next((d / 'selection.json' for d in model.parents
                      if (root / d / 'selection.json').is_file()), None)
        how, val, count = 'not chosen on the validation set', '-', '-'
        if found is not None:
            sel = json.loads((root / found).read_text())
            if sel.get('chosen') == candidate_name(str(model), r['method'].get('sample_seed')):
                chosen = sel['candidates'][sel['chosen']]
                how = f'{sel["rule"]} (`{found}`)'
                kept = sum((root / c.get('model', name)).is_file()
                           for name, c in sel['candidates'].items())
                val = f'{chosen["SR"]:.3f} of {chosen["episodes"]}' + validation_sets(chosen)
                count = f'{len(sel["candidates"])} ({kept})'
        lines.append(f'| {method_label(method_key(r))} | {r["method"].get("seed", "-")} | '
                     f'`{model}` | {how} | {val} | {count} |')
    return '\n'.join(lines) if len(lines) > 2 else ''


#: the classes a policy must see (issue 15's IoU target): what the encoder table reports
ENCODER_CLASSES: tuple[str, ...] = ('pedestrian', 'vehicle', 'obstacle', 'goal')


def encoder_table(results: Sequence[tuple[str, dict]], target: float = 0.6) -> str:
    """Held-out pixel accuracy, mean IoU and the IoU of ``ENCODER_CLASSES`` of each sensor in
    each (path, results file of ``scripts/pretrain_encoder.py``); a class missing from a
    sensor's held-out labels and predictions (the FPV draws no goal) is 'not drawn'; the last
    column says whether every drawn one reaches ``target``."""
    head = ' | '.join(ENCODER_CLASSES)
    lines = [f'| results file | sensor | pixel acc. | mean IoU | {head} | all >= {target} |',
             '|---' * (5 + len(ENCODER_CLASSES)) + '|']
    for path, data in results:
        for sensor, m in data['sensors'].items():
            ious = [m['iou'].get(c) for c in ENCODER_CLASSES]
            cells = ' | '.join('not drawn' if v is None else f'{v:.3f}' for v in ious)
            ok = all(v >= target for v in ious if v is not None)
            lines.append(f'| `{path}` | {sensor} | {m["pixel_accuracy"]:.3f} | '
                         f'{m["mean_iou"]:.3f} | {cells} | {"yes" if ok else "no"} |')
    commands = '\n'.join(f'- `{path}`: `{data["command"]}` (git {data["git_revision"][:12]})'
                          for path, data in results)
    return '\n'.join(lines) + '\n\n' + commands


def sources(runs: list[dict]) -> str:
    """One line per results file: its path, command and git revision."""
    return '\n'.join(f'- `{r["path"]}`: `{r["command"]}` (git {r["git_revision"][:12]})'
                     for r in runs)




def launch_table(results: Sequence[tuple[str, dict]]) -> str:
    """Each (path, results file) of a launched run, scored from its bag by
    ``scripts/evaluate_bag.py`` or played in-process by ``scripts/evaluate.py``: how its
    episodes ended, in order, and its SR; '' when none."""
    lines = ['| results file | scored from | episodes | successes | SR | outcomes, in order |',
             '|---|---|---|---|---|---|']
    for path, data in results:
        eps = data['episodes']
        how = 'the bag' if 'bag' in data.get('config', {}) else 'an in-process run'
        wins = sum(bool(e['success']) for e in eps)
        lines.append(f'| `{path}` | {how} | {len(eps)} | {wins} | {wins / len(eps):.2f} | '
                     + ', '.join(e['outcome'] for e in eps) + ' |')
    return '\n'.join(lines) if len(lines) > 2 else ''


def experiment_summaries(folders: Sequence[Path]) -> dict[str, str]:
    """The Markdown summary (``summary.md``) an experiment script wrote into each folder of
    ``folders`` that has one (``scripts/rbc_experiment.py``, ``measure_hydro_terms.py``), by
    the folder's name: README blocks of their own."""
    return {d.name: (d / 'summary.md').read_text().strip() for d in folders
            if (d / 'summary.md').is_file()}


def with_summaries(sections: dict[str, str], summaries: dict[str, str]) -> dict[str, str]:
    """``sections`` and the ``experiment_summaries`` together; ValueError when a summary's
    folder has a table's name (it would replace the table)."""
    clash = sorted(set(sections) & set(summaries))
    if clash:
        raise ValueError(f'results folder(s) {clash} have the name of a table; rename them')
    return sections | summaries


#: a README block that ``make_tables.py --readme`` fills: ``<!-- make_tables: NAME -->``, the
#: section NAME of ``Tables.sections``, then ``<!-- /make_tables -->``
BLOCK = re.compile(r'(<!-- make_tables: ([\w-]+) -->\n)(.*?)(<!-- /make_tables -->)', re.S)


def fill_blocks(text: str, sections: dict[str, str]) -> str:
    """``text`` with the body of each ``BLOCK`` replaced by its section (a README's numbers
    then come from the results files, never typed); ValueError naming an unknown block, or
    when a block has no end marker."""
    if text.count('<!-- make_tables: ') != len(BLOCK.findall(text)):
        raise ValueError('a make_tables block without its end marker <!-- /make_tables -->')
    unknown = sorted({m.group(2) for m in BLOCK.finditer(text)} - set(sections))
    if unknown:
        raise ValueError(f'unknown make_tables block(s) {unknown}; known: {sorted(sections)}')
    return BLOCK.sub(lambda m: m.group(1) + (sections[m.group(2)] or '(none yet)') + '\n'
                     + m.group(4), text)


@dataclass(frozen=True)
class Tables:
    """What ``write_tables`` made: the Markdown, the files written and the sections by name
    (the blocks ``fill_blocks`` fills)."""

    text: str
    written: list[Path]
    sections: dict[str, str]


def table_sections(runs: list[dict], root: Path, launch: Sequence[tuple[str, dict]] = (),
                   paper: dict | None = None,
                   paper_two: dict | None = None) -> dict[str, str]:
    """The tables that need no training logs, by name: ``table_one``, ``hr_change``,
    ``table_two`` (with the paper's rows: ``paper_two``, ``load_paper_table_two``),
    ``paired``, ``pooled_paired``, ``crossings``, ``chosen``, ``main_job`` (``launch``) and
    ``beside_paper`` (``paper``, ``load_paper_table``; '' without it)."""
    return {'table_one': table_one(runs), 'hr_change': hr_change_table(runs),
            'beside_paper': paper_table(paper, runs) if paper else '',
            'table_two': table_two(runs, paper_two), 'paired': paired_table(runs),
            'pooled_paired': pooled_against_baselines(runs),
            'crossings': other_sets_table(runs), 'chosen': selection_table(runs, root),
            'main_job': launch_table(launch)}


def write_tables(runs: list[dict], train_dirs: Sequence[Path], out: Path,
                 root: Path | None = None, encoders: Sequence[tuple[str, dict]] = (),
                 launch: Sequence[tuple[str, dict]] = (), paper: dict | None = None,
                 paper_two: dict | None = None) -> Tables:
    """Write ``out/tables.md`` (Tables I and II, the paired comparison, which model each row
    used, the training runs, the encoders' held-out IoU of each (path, results file) of
    ``encoders``, the launched runs of ``launch``, the paper's Table I beside ours when
    ``paper`` is given, and the sources), Fig. 6 when there are
    density sweeps and the training curves when a run folder of ``train_dirs`` has both of
    ``CURVES``; model paths are relative to ``root`` (default: the working directory)."""
    out.mkdir(parents=True, exist_ok=True)
    sections = table_sections(runs, root or Path.cwd(), launch, paper, paper_two)
    t1, t2, chosen = sections['table_one'], sections['table_two'], sections['chosen']
    others, pairs, change = sections['crossings'], sections['paired'], sections['hr_change']
    curves = {d.name: c for d in train_dirs if set(CURVES) <= set(c := read_curves(d))}
    text = (f'# Table I: test set (Environments 2 and 3)\n\n{t1}\n\n'
            + (f"# HR's change, pooled over seeds (test set, seeds paired)\n\n{change}\n\n"
               if change else '')
            + (f"# Beside the paper's Table I (HR's change of the SR)\n\n"
               f"{sections['beside_paper']}\n\n" if sections['beside_paper'] else '')
            + f'# Table II: MaskablePPO ablation, success rate per density\n\n{t2}\n\n'
            + (f'# Paired against the baselines (test set, same scenarios, same git '
               f'revision)\n\n{pairs}\n\n' if pairs else '')
            + ('# Pooled over seeds against the baselines (test set, same revision and host)'
               f"\n\n{sections['pooled_paired']}\n\n" if sections['pooled_paired'] else '')
            + (f'# Beyond the road worlds: crossings and ETH/UCY\n\n{others}\n\n'
               if others else '')
            + (f'# Which model each row used\n\n{chosen}\n\n' if chosen else '')
            + (f'# Training runs (TensorBoard logs)\n\n{training_table(curves)}\n\n'
               if curves else '')
            + (f'# Semantic encoders: held-out IoU\n\n{encoder_table(encoders)}\n\n'
               if encoders else '')
            + (f'# The main job and its in-process twin\n\n{sections["main_job"]}\n\n'
               if sections['main_job'] else '')
            + f'# Sources\n\n{sources(runs)}\n')
    (out / 'tables.md').write_text(text)
    written = [out / 'tables.md']
    if figure_six(runs, out / 'fig6_density.png'):
        written.append(out / 'fig6_density.png')
    if curves:
        training_figure(curves, out / 'fig_training.png')
        written.append(out / 'fig_training.png')
    return Tables(text, written, sections)
