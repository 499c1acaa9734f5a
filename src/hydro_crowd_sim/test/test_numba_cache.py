"""The compiled-kernel cache follows every core source, not only each kernel's own file, and
choosing it leaves numba's process-wide cache setting as it was."""

from __future__ import annotations

import os

import numba

from hydro_crowd_sim.core import collision
from hydro_crowd_sim.core.jit import core_cache_dir, kernel, numba_cache_dir, source_digest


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


def twice(x: float) -> float:
    return 2.0 * x


def test_a_kernel_is_cached_in_the_core_folder_and_numbas_setting_is_left_alone(monkeypatch):
    # the core's own kernels, decorated at import, went to its folder (or the user's)
    at_import = os.environ.get('NUMBA_CACHE_DIR') or core_cache_dir()
    assert collision.obb_overlap._cache._cache_path.startswith(at_import)
    monkeypatch.delenv('NUMBA_CACHE_DIR', raising=False)
    monkeypatch.setattr(numba.config, 'CACHE_DIR', '')
    compiled = kernel(twice)
    assert numba.config.CACHE_DIR == ''  # other packages' kernels keep numba's default
    assert compiled._cache._cache_path.startswith(core_cache_dir())


def test_numba_cache_dir_set_by_the_user_wins(tmp_path, monkeypatch):
    monkeypatch.setenv('NUMBA_CACHE_DIR', str(tmp_path))
    monkeypatch.setattr(numba.config, 'CACHE_DIR', str(tmp_path))
    compiled = kernel(twice)
    assert compiled._cache._cache_path.startswith(str(tmp_path))
    assert str(tmp_path) == numba.config.CACHE_DIR
