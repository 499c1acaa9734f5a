"""The core's numba kernels: ``kernel`` is ``numba.njit(cache=True)`` with the compiled code
cached in one folder per version of the core's sources.

numba keys a cached function by its own file's timestamp only, so a kernel that calls into
another module (the crowd step into the collision geometry) would keep running a stale copy
of that module after an edit; a folder per source digest cannot. numba fixes a function's
cache folder when the function is decorated, from the process-wide
``numba.config.CACHE_DIR``; ``kernel`` sets that only for that moment, so the numba kernels
of other packages in the same process keep their own cache. ``$NUMBA_CACHE_DIR``, when set,
is the user's choice and wins.
"""

from __future__ import annotations

import functools
import hashlib
import os
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import numba

F = TypeVar('F', bound=Callable)


def source_digest(folder: Path) -> str:
    """A short hash of every ``*.py`` file in ``folder`` (names and contents)."""
    h = hashlib.sha256()
    for path in sorted(folder.glob('*.py')):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def numba_cache_dir(folder: Path) -> Path:
    """Where the kernels of ``folder`` are cached: ``$XDG_CACHE_HOME`` (default ``~/.cache``)
    ``/hydro_crowd_sim/numba-<numba version>-<source digest>``."""
    base = Path(os.environ.get('XDG_CACHE_HOME') or Path.home() / '.cache')
    return base / 'hydro_crowd_sim' / f'numba-{numba.__version__}-{source_digest(folder)}'


@functools.cache
def core_cache_dir() -> str:
    """The core's cache folder in this process (its sources are read once)."""
    return str(numba_cache_dir(Path(__file__).parent))


def kernel(fn: F) -> F:
    """``numba.njit(cache=True)(fn)``, cached in ``core_cache_dir()`` unless
    ``$NUMBA_CACHE_DIR`` is set; ``numba.config.CACHE_DIR`` is as before afterwards."""
    if os.environ.get('NUMBA_CACHE_DIR'):
        return numba.njit(cache=True)(fn)
    saved = numba.config.CACHE_DIR
    numba.config.CACHE_DIR = core_cache_dir()
    try:
        return numba.njit(cache=True)(fn)
    finally:
        numba.config.CACHE_DIR = saved
