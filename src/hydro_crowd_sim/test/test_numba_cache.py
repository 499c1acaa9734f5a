"""The compiled-kernel cache follows every core source, not only each kernel's own file."""

import os
from pathlib import Path

import numba

from hydro_crowd_sim import core
from hydro_crowd_sim.core import numba_cache_dir, source_digest


def test_digest_changes_with_any_source_file(tmp_path):
    (tmp_path / 'a.py').write_text('X = 1\n')
    (tmp_path / 'b.py').write_text('Y = 2\n')
    before = source_digest(tmp_path)
    assert source_digest(tmp_path) == before
    (tmp_path / 'b.py').write_text('Y = 3\n')  # a callee's module changes, the caller's not
    changed = source_digest(tmp_path)
    assert changed != before
    (tmp_path / 'notes.txt').write_text('not a source')
    assert source_digest(tmp_path) == changed


def test_the_core_caches_kernels_per_source_version(tmp_path, monkeypatch):
    monkeypatch.setenv('XDG_CACHE_HOME', str(tmp_path))
    folder = tmp_path / 'src'
    folder.mkdir()
    (folder / 'k.py').write_text('Z = 0\n')
    first = numba_cache_dir(folder)
    (folder / 'k.py').write_text('Z = 1\n')
    assert numba_cache_dir(folder) != first
    assert first.parent == tmp_path / 'hydro_crowd_sim'
    if not os.environ.get('NUMBA_CACHE_DIR'):  # as imported in this process
            assert numba.config.CACHE_DIR.endswith(source_digest(Path(core.__file__).parent))
