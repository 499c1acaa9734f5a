"""The simulator core: numpy only, no ROS import (MuJoCo-style model/data split)."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numba


def source_digest(folder: Path) -> str:
    """A short hash of every ``*.py`` file in ``folder`` (names and contents)."""
    h = hashlib.sha256()
    for path in sorted(folder.glob('*.py')):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def numba_cache_dir(folder: Path) -> Path:
    """Where the core's compiled kernels are cached: one folder per version of its sources.

    numba keys a cached function by its own file's timestamp only, so a kernel that calls
    into another module (the crowd step into the collision geometry) would keep running a
    stale copy of that module after an edit; a folder per source digest cannot.
    """
    base = Path(os.environ.get('XDG_CACHE_HOME') or Path.home() / '.cache')
    return base / 'hydro_crowd_sim' / f'numba-{numba.__version__}-{source_digest(folder)}'


if not os.environ.get('NUMBA_CACHE_DIR'):  # the user's choice wins
    numba.config.CACHE_DIR = str(numba_cache_dir(Path(__file__).parent))
