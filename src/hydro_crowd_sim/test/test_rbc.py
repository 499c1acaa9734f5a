"""The Rigid Body Collision script at a tiny n_repeat: outputs, identical starts, resuming."""

import csv
import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from hydro_crowd_sim.core.scenario import build_scenario

SCRIPT = Path(__file__).resolve().parents[3] / 'scripts' / 'rbc_experiment.py'


@pytest.fixture(scope='module')
def rbc():
    spec = importlib.util.spec_from_file_location('rbc_experiment', SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def rows(path):
    with path.open() as fh:
        return list(csv.DictReader(fh))


ARGS = ['--envs', '2', '--densities', '0.5', '1.0', '--path-types', 'EOA', '--t-test', '1.5']


def test_runs_writes_results_and_resumes(rbc, tmp_path):
    out = tmp_path / 'rbc'
    summary = rbc.main([*ARGS, '--n-repeat', '2', '--out', str(out)])
    reps = rows(out / 'repeats.csv')
    assert len(reps) == 4 and {r['path_type'] for r in reps} == {'EOA'}
    for s in summary:
        sel = [r for r in reps if float(r['density']) == s['density']]
        free = np.mean([int(r['n_free']) for r in sel])
        rigid = np.mean([int(r['n_rigid']) for r in sel])
        assert s['n_rbc'] == pytest.approx(rigid - free)
        assert s['n_repeat'] == 2
    assert len(rows(out / 'summary.csv')) == 2
    assert (out / 'fig4_rbc.png').stat().st_size > 1000
    meta = json.loads((out / 'meta.json').read_text())
    assert meta['run']['t_test'] == 1.5 and len(meta['git_rev']) >= 7

    # resume: nothing to redo; extend: only the new repeats run
    rbc.main([*ARGS, '--n-repeat', '2', '--out', str(out)])
    assert rows(out / 'repeats.csv') == reps
    rbc.main([*ARGS, '--n-repeat', '3', '--out', str(out)])
    again = rows(out / 'repeats.csv')
    assert again[:4] == reps and len(again) == 6
    assert sorted(int(r['repeat']) for r in again[4:]) == [2, 2]

    with pytest.raises(SystemExit, match='t_test'):
        rbc.main([*ARGS[:-1], '3.0', '--n-repeat', '1', '--out', str(out)])


def test_a_pair_starts_identically_and_is_reproducible(rbc):
    sc = build_scenario(2, 'EOA')
    seed = rbc.pair_seed(0, 2, 1.0, 0)
    a = rbc.run_pair(sc, 1.0, seed, 15, 0.1, 8)
    assert a == rbc.run_pair(sc, 1.0, seed, 15, 0.1, 8)
    assert a[0] == round(1.0 * sc.walkable_area)
    assert rbc.pair_seed(0, 2, 1.0, 1) != seed
