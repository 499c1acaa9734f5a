"""scripts/make_tables.py, the command line over hydro_nav_policy.tables: exit codes and files
(the tables themselves are tested in src/hydro_nav_policy/test/test_tables.py)."""

from __future__ import annotations

import json
import subprocess
import sys

from conftest import REPO

SCRIPT = str(REPO / 'scripts' / 'make_tables.py')


def test_writes_the_tables_of_the_given_files_and_fails_without_any(tmp_path):
    (tmp_path / 'sf.json').write_text(json.dumps({
        'command': 'evaluate.py ...', 'git_revision': 'abc123', 'config': {'set': 'test'},
        'method': {'baseline': 'social_force'}, 'episodes': [],
        'aggregate': {'all': {'SR': 0.1}, 'env=2': {'SR': 0.1}}}))
    (tmp_path / 'bench.json').write_text(json.dumps({'bench': 1}))
    out = tmp_path / 'tables'
    proc = subprocess.run([sys.executable, SCRIPT, str(tmp_path / 'sf.json'),
                           str(tmp_path / 'bench.json'), '--train', '--out', str(out)],
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in out.iterdir()) == ['tables.md']
    assert '| social_force (baseline) |' in (out / 'tables.md').read_text()
    proc = subprocess.run([sys.executable, SCRIPT, str(tmp_path / 'bench.json'), '--train',
                           '--out', str(tmp_path / 'none')], capture_output=True, text=True,
                          check=False)
    assert proc.returncode == 1 and not (tmp_path / 'none').exists()
