"""The Rigid Body Collision experiment at a tiny n_repeat: outputs, identical starts, resuming."""

import csv
import json

import numpy as np
import pytest

from hydro_crowd_sim import rbc
from hydro_crowd_sim.core.scenario import build_scenario
from hydro_crowd_sim.rbc import RbcConfig, run_experiment


def rows(path):
    with path.open() as fh:
        return list(csv.DictReader(fh))


def config(n_repeat: int, t_test: float = 1.5, groups=rbc.PAPER_GROUPS) -> RbcConfig:
    return RbcConfig(n_repeat=n_repeat, envs=(2,), densities=(0.5, 1.0), path_types=('EOA',),
                     t_test=t_test, groups=groups)


def test_runs_writes_results_and_resumes(tmp_path):
    out = tmp_path / 'rbc'
    summary = run_experiment(config(2), out, 'rbc_experiment.py --n-repeat 2', progress=False)
    reps = rows(out / 'repeats.csv')
    assert len(reps) == 4 and {r['path_type'] for r in reps} == {'EOA'}
    for s in summary:
        sel = [r for r in reps if float(r['density']) == s['density']]
        free = np.mean([int(r['n_free']) for r in sel])
        rigid = np.mean([int(r['n_rigid']) for r in sel])
        assert s['n_rbc'] == pytest.approx(rigid - free)
        pairs = np.mean([int(r['pairs_rigid']) - int(r['pairs_free']) for r in sel])
        assert s['n_rbc_pairs'] == pytest.approx(pairs)
        assert s['n_repeat'] == 2
    assert len(rows(out / 'summary.csv')) == 2
    table = (out / 'summary.md').read_text().splitlines()
    assert len(table) == 2 + 2 + 2 and table[2].startswith('| 2 | 0.5 | 2 |')
    assert "`rbc_experiment.py --n-repeat 2` at" in table[-1]
    assert (out / 'fig4_rbc.png').stat().st_size > 1000
    meta = json.loads((out / 'meta.json').read_text())
    assert meta['run']['t_test'] == 1.5 and len(meta['git_rev']) >= 7
    assert meta['command'] == 'rbc_experiment.py --n-repeat 2'
    assert meta['crowd_config'] == 'config/crowd.yaml'  # repo-relative

    # resume: nothing to redo; extend: only the new repeats run
    run_experiment(config(2), out, 'again', progress=False)
    assert rows(out / 'repeats.csv') == reps
    run_experiment(config(3), out, 'extend', progress=False)
    again = rows(out / 'repeats.csv')
    assert again[:4] == reps and len(again) == 6
    assert sorted(int(r['repeat']) for r in again[4:]) == [2, 2]

    with pytest.raises(ValueError, match=r"existing results were made with .*'t_test': 1\.5"):
        run_experiment(config(1, t_test=3.0), out, 'other', progress=False)


def test_the_split_groups_run_from_the_same_starts_and_say_what_each_avoids(tmp_path):
    run_experiment(config(2), tmp_path / 'paper', 'paper', progress=False)
    split = ('free', 'rigid', 'turn_only', 'gait_only')
    summary = run_experiment(config(2, groups=split), tmp_path / 'split', 'split',
                             progress=False)
    paper, reps = rows(tmp_path / 'paper' / 'repeats.csv'), rows(tmp_path / 'split' / 'repeats.csv')
    assert list(reps[0]) == rbc.fields(split)
    assert [{k: r[k] for k in paper[0]} for r in reps] == paper  # free, rigid as before
    for s in summary:
        sel = [r for r in reps if float(r['density']) == s['density']]
        rigid = np.mean([int(r['n_rigid']) for r in sel])
        for g in split[2:]:
            assert s[f'avoided_{g}'] == pytest.approx(1 - np.mean([int(r[f'n_{g}'])
                                                                  for r in sel]) / rigid)
    table = (tmp_path / 'split' / 'summary.md').read_text().splitlines()
    assert table[0].endswith('n_turn_only | share avoided by turn_only | n_gait_only | '
                             'share avoided by gait_only |')
    assert table[1].count('|') == table[0].count('|') == table[2].count('|')
    # a folder of the paper's groups refuses the split: other run settings
    with pytest.raises(ValueError, match=r"existing results were made with .*'groups'"):
        run_experiment(config(2, groups=split), tmp_path / 'paper', 'again', progress=False)


@pytest.mark.parametrize(('key', 'value', 'message'), [
    ('groups', ('rigid', 'free'), r"groups: \['rigid', 'free'\] must be \['free', 'rigid'\]"),
    ('groups', ('free', 'rigid', 'stiff'), 'followed by distinct modes of'),
    ('n_repeat', 0, 'n_repeat: must be >= 1, got 0'),
    ('t_test', 0.0, 't_test: must be > 0, got 0.0'),
    ('path_types', ('circle',), r"path_types: \['circle'\] must be a non-empty subset"),
])
def test_the_configuration_names_a_bad_key(key, value, message):
    with pytest.raises(ValueError, match=message):
        RbcConfig(**{key: value})


def test_a_pair_starts_identically_and_is_reproducible():
    sc = build_scenario(2, 'EOA')
    seed = rbc.pair_seed(0, 2, 1.0, 0)
    a = rbc.run_pair(sc, 1.0, seed, 15, 0.1, 8)
    assert a == rbc.run_pair(sc, 1.0, seed, 15, 0.1, 8)
    assert a['n_ped'] == round(1.0 * sc.walkable_area)
    # every pair counted had an onset; a pair that touched again is one pair, two onsets
    assert a['n_rigid'] > 0
    for mode in ('free', 'rigid'):
        assert (a[f'n_{mode}'] > 0) == (a[f'pairs_{mode}'] > 0)
        assert a[f'pairs_{mode}'] <= a[f'n_{mode}']
    assert rbc.pair_seed(0, 2, 1.0, 1) != seed
