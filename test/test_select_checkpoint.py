"""scripts/select_checkpoint.py, the command line over evaluation.pool_validation and
choose_checkpoint: the validation sets pooled per candidate, the test set refused."""

from __future__ import annotations

import json
import subprocess
import sys

from conftest import REPO

SCRIPT = str(REPO / 'scripts' / 'select_checkpoint.py')


def results(path, model: str, set_name: str, sr: float, ar: float, episodes: int,
            sample_seed: int | None = None):
    path.write_text(json.dumps({
        'config': {'set': set_name}, 'method': {'model': model, 'sample_seed': sample_seed},
        'aggregate': {'all': {'SR': sr, 'AR': ar, 'episodes': episodes}}}))
    return str(path)


def select(*files: str, out) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, SCRIPT, *files, '--out', str(out)],
                          capture_output=True, text=True, check=False)


def test_pools_each_candidates_validation_sets_and_refuses_the_test_set(tmp_path):
    files = [results(tmp_path / 'a_val.json', 'a.zip', 'val', 0.7, 10.0, 60),
             results(tmp_path / 'a_layout.json', 'a.zip', 'val_layout', 0.3, 0.0, 40),
             results(tmp_path / 'b_val.json', 'b.zip', 'val', 0.6, 5.0, 60),
             results(tmp_path / 'b_layout.json', 'b.zip', 'val_layout', 0.5, 5.0, 40)]
    proc = select(*files, out=tmp_path / 'sel.json')
    assert proc.returncode == 0, proc.stderr
    sel = json.loads((tmp_path / 'sel.json').read_text())
    # a is better on val alone (0.70 > 0.60); pooled, b is (0.56 > 0.54)
    assert sel['chosen'] == 'b.zip'
    assert abs(sel['candidates']['a.zip']['SR'] - 0.54) < 1e-12
    assert sel['candidates']['b.zip']['sets']['val_layout']['results'] == files[3]
    test = results(tmp_path / 'test.json', 'a.zip', 'test', 0.9, 50.0, 200)
    proc = select(files[0], test, out=tmp_path / 'bad.json')
    assert proc.returncode != 0 and "is on set 'test', not a validation set" in proc.stderr
    proc = select(*files[:3], out=tmp_path / 'bad.json')
    assert proc.returncode != 0 and 'compare candidates on the same sets' in proc.stderr
    assert not (tmp_path / 'bad.json').exists()


def test_a_model_by_its_mode_and_by_seeded_draws_is_two_candidates(tmp_path):
    files = [results(tmp_path / f'{kind}_{s}.json', 'a.zip', s, sr, 1.0, 50, seed)
             for kind, seed, sr in (('mode', None, 0.4), ('drawn', 3, 0.6))
             for s in ('val', 'val_layout')]
    proc = select(*files, out=tmp_path / 'sel.json')
    assert proc.returncode == 0, proc.stderr
    sel = json.loads((tmp_path / 'sel.json').read_text())
    assert sel['chosen'] == 'a.zip sampled(3)'
    assert sel['candidates']['a.zip sampled(3)']['model'] == 'a.zip'
    assert sel['candidates']['a.zip sampled(3)']['sample_seed'] == 3
    assert sel['candidates']['a.zip']['sample_seed'] is None


def test_an_open_space_policy_is_chosen_on_val_open_never_on_the_crossings_it_is_tested_on(
        tmp_path):
    files = [results(tmp_path / f'{m}_open.json', f'{m}.zip', 'val_open', sr, 1.0, 60)
             for m, sr in (('a', 0.8), ('b', 0.6))]
    proc = select(*files, out=tmp_path / 'sel.json')
    assert proc.returncode == 0, proc.stderr
    assert json.loads((tmp_path / 'sel.json').read_text())['chosen'] == 'a.zip'
    circle = results(tmp_path / 'circle.json', 'a.zip', 'circle', 1.0, 1.0, 60)
    proc = select(circle, out=tmp_path / 'bad.json')
    assert proc.returncode != 0 and "is on set 'circle', not a validation set" in proc.stderr
