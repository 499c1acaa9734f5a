"""Results files hold repo-relative paths (hydro_msgs_py.provenance.repo_relative) and the
revision of the checkout they describe."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from hydro_msgs_py.provenance import provenance, repo_relative, revision_at_start, ufunc_digests


def test_paths_inside_the_repository_become_relative_and_others_stay():
    root = Path('/home/u/hydro-nav')
    value = {
        'model': '/home/u/hydro-nav/results/train/run/checkpoints/../encoders/fpv.pt',
        'command': 'python scripts/evaluate.py --model /home/u/hydro-nav/runs/a/model.zip',
        'outside': '/data/eth_ucy/zara.txt',
        'sibling': '/home/u/hydro-navigation/x',
        'list': ['/home/u/hydro-nav', 3, None],
        'number': 1.5,
    }
    assert repo_relative(value, root) == {
        'model': 'results/train/run/encoders/fpv.pt',
        'command': 'python scripts/evaluate.py --model runs/a/model.zip',
        'outside': '/data/eth_ucy/zara.txt',
        'sibling': '/home/u/hydro-navigation/x',
        'list': ['.', 3, None],
        'number': 1.5,
    }


def test_the_revision_is_of_the_checkout_named(tmp_path):
    repo = tmp_path / 'clone'
    repo.mkdir()
    git = ['git', '-C', str(repo), '-c', 'user.email=t@t', '-c', 'user.name=t']
    subprocess.run([*git, 'init', '-q'], check=True)
    (repo / 'a.txt').write_text('a\n')
    subprocess.run([*git, 'add', 'a.txt'], check=True)
    subprocess.run([*git, 'commit', '-qm', 'a'], check=True)
    head = subprocess.run([*git, 'rev-parse', 'HEAD'], check=True, capture_output=True,
                          text=True).stdout.strip()
    assert provenance({}, where=repo)['git_revision'] == head
    assert revision_at_start(str(repo)) == head  # a command starting on the clean tree
    (repo / 'a.txt').write_text('b\n')
    assert provenance({}, where=repo)['git_revision'] == head + '-dirty'
    # what it writes into the tree later does not change the revision it started at
    assert revision_at_start(str(repo)) == head
    assert provenance({}, where=tmp_path)['git_revision'] == 'unknown'


def test_the_machine_names_its_cpu_and_the_simd_targets_numpy_dispatches_to():
    machine = provenance()['machine']
    assert machine['cpu'] and machine['cpu'] != 'unknown'
    found = machine['numpy_simd']
    if not found:
        pytest.skip("a CPU at NumPy's build baseline: no SIMD target to switch off")
    # a target switched off (NPY_DISABLE_CPU_FEATURES) is not recorded: the record is NumPy's
    # dispatch, which is what changes the last bits of exp, log1p and tanh
    code = ('from hydro_msgs_py.provenance import numpy_simd; '
            'print(" ".join(numpy_simd()))')
    env = {**os.environ, 'NPY_DISABLE_CPU_FEATURES': found[-1]}
    out = subprocess.run([sys.executable, '-c', code], env=env, check=True,
                         capture_output=True, text=True).stdout.split()
    assert found[-1] not in out and set(out) < set(found)


def test_ufunc_digests_are_reproducible_and_tell_functions_apart():
    first = ufunc_digests(('exp', 'arctan2'), size=1000)
    assert first == ufunc_digests(('exp', 'arctan2'), size=1000)
    assert first['exp'] != first['arctan2'] and len(first['exp']) == 16
