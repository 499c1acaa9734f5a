"""scripts/make_tables.py, the command line over hydro_nav_policy.tables: exit codes and files
(the tables themselves are tested in src/hydro_nav_policy/test/test_tables.py)."""

from __future__ import annotations

import json
import subprocess
import sys

from conftest import REPO

SCRIPT = str(REPO / 'scripts' / 'make_tables.py')


def write_baseline(path):
    """A test-set results file of the social-force baseline, SR 0.1."""
    path.write_text(json.dumps({
        'command': 'evaluate.py ...', 'git_revision': 'abc123', 'config': {'set': 'test'},
        'method': {'baseline': 'social_force'}, 'episodes': [],
        'aggregate': {'all': {'SR': 0.1}, 'env=2': {'SR': 0.1}}}))


def test_writes_the_tables_of_the_given_files_and_fails_without_any(tmp_path):
    write_baseline(tmp_path / 'sf.json')
    (tmp_path / 'bench.json').write_text(json.dumps({'bench': 1}))
    out = tmp_path / 'tables'
    proc = subprocess.run([sys.executable, SCRIPT, str(tmp_path / 'sf.json'),
                           str(tmp_path / 'bench.json'), '--train', '--out', str(out)],
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in out.iterdir()) == ['tables.md']  # and no README touched
    assert '| social_force (baseline) |' in (out / 'tables.md').read_text()
    proc = subprocess.run([sys.executable, SCRIPT, str(tmp_path / 'bench.json'), '--train',
                           '--out', str(tmp_path / 'none')], capture_output=True, text=True,
                          check=False)
    assert proc.returncode == 1 and not (tmp_path / 'none').exists()


def test_fills_the_blocks_of_a_named_markdown_file_and_checks_them(tmp_path):
    write_baseline(tmp_path / 'sf.json')
    doc = tmp_path / 'doc.md'
    doc.write_text('# x\n<!-- make_tables: table_one -->\nstale\n<!-- /make_tables -->\n')
    args = [sys.executable, SCRIPT, str(tmp_path / 'sf.json'), '--train', '--launch',
            '--readme', str(doc), '--out', str(tmp_path / 'tables')]
    check = subprocess.run([*args, '--check'], capture_output=True, text=True, check=False)
    assert check.returncode == 1 and 'NOT current' in check.stdout
    assert subprocess.run(args, capture_output=True, text=True, check=False).returncode == 0
    assert '| social_force (baseline) |' in doc.read_text() and 'stale' not in doc.read_text()
    check = subprocess.run([*args, '--check'], capture_output=True, text=True, check=False)
    assert check.returncode == 0, check.stdout + check.stderr


def test_the_readmes_result_tables_are_the_ones_the_results_files_give():
    """No number in the README's result tables is typed by hand: make_tables --check over
    the repository's results files."""
    proc = subprocess.run([sys.executable, SCRIPT, '--check'], capture_output=True, text=True,
                          check=False, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_the_papers_table_one_stands_beside_ours_and_a_bad_copy_fails_naming_the_key(tmp_path):
    write_baseline(tmp_path / 'sf.json')
    out = tmp_path / 'tables'
    proc = subprocess.run([sys.executable, SCRIPT, str(tmp_path / 'sf.json'), '--train',
                           '--out', str(out)], capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    text = (out / 'tables.md').read_text()
    beside = text.split("# Beside the paper's Table I")[1].split('\n# ')[0]
    rows = [line for line in beside.splitlines() if line.startswith('| ') and 'paper' not in line]
    assert len(rows) == 11 and all('| not run |' in row for row in rows)  # only a baseline ran
    assert '| maskable_ppo | 0.60 (+0.05) | 0.56 (+0.07) | +0.060 |' in beside
    bad = tmp_path / 'paper.yaml'
    bad.write_text('dqn: {env2: {sr: 0.42}, env3: {sr: 0.55, change: 0.01}}\n')
    proc = subprocess.run([sys.executable, SCRIPT, str(tmp_path / 'sf.json'), '--train',
                           '--out', str(tmp_path / 'bad'), '--paper', str(bad)],
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 1 and 'dqn.env2.change = None' in proc.stderr
    bad.write_text('densities: []\n')  # and a bad copy of its Table II, naming the flag
    proc = subprocess.run([sys.executable, SCRIPT, str(tmp_path / 'sf.json'), '--train',
                           '--out', str(tmp_path / 'bad'), '--paper-two', str(bad)],
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 1 and 'make_tables: --paper-two:' in proc.stderr
    assert 'densities = []' in proc.stderr
