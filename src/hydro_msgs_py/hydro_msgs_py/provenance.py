"""Where a result came from: the command, the git revision, the machine (no ROS import).

Every results file and every saved model records these (see ``scripts/results_io.py`` and
``hydro_nav_policy.model_io``).
"""

from __future__ import annotations

import functools
import os
import platform
import shlex
import subprocess
import sys
import time
from pathlib import Path
from typing import Any


def git_revision(where: Path | str | None = None) -> str:
    """HEAD's hash of the repository holding ``where`` (default: this file), plus ``-dirty``
    when tracked files differ from it; 'unknown' outside git."""
    cwd = Path(where or __file__).resolve()
    cwd = cwd if cwd.is_dir() else cwd.parent
    try:
        rev = subprocess.run(['git', 'rev-parse', 'HEAD'], cwd=cwd, check=True,
                             capture_output=True, text=True).stdout.strip()
        dirty = subprocess.run(['git', 'diff', '--quiet', 'HEAD', '--'], cwd=cwd,
                               capture_output=True).returncode
    except (OSError, subprocess.CalledProcessError):
        return 'unknown'
    return rev + ('-dirty' if dirty else '')


def cpu_model() -> str:
    """The CPU's model name (Linux ``/proc/cpuinfo``), else ``platform.processor()``."""
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or 'unknown'


def numpy_simd() -> list[str]:
    """The SIMD targets NumPy dispatches to on this CPU (beyond its build's baseline).
    They change results: NumPy's ``exp``, ``log1p`` and ``tanh`` give other last bits on a
    CPU with AVX-512 than on one without (or with ``NPY_DISABLE_CPU_FEATURES``), so the same
    seeded crowd can move differently on another host."""
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    return [name for name in __cpu_dispatch__ if __cpu_features__.get(name)]


#: the NumPy functions ``ufunc_digests`` hashes (the crowd model's elementwise math)
UFUNCS = ('exp', 'log1p', 'tanh', 'sin', 'cos', 'sqrt', 'arctan2', 'hypot')


def ufunc_digests(names: tuple[str, ...] = UFUNCS, size: int = 1_000_000) -> dict[str, str]:
    """SHA-256 (16 hex digits) of each NumPy function of ``names`` applied to ``size``
    seeded values in [0.01, 20] (binary ones to the values and their reverse): equal digests
    under two SIMD settings mean equal last bits."""
    import hashlib

    import numpy as np
    x = np.random.default_rng(0).uniform(0.01, 20.0, size)
    out = {}
    for name in names:
        f = getattr(np, name)
        y = f(x, x[::-1]) if f.nin == 2 else f(x)
        out[name] = hashlib.sha256(y.tobytes()).hexdigest()[:16]
    return out


def machine() -> dict[str, Any]:
    """The platform, Python, CPU model and NumPy's SIMD targets of this machine."""
    return {'platform': platform.platform(), 'python': platform.python_version(),
            'cpu': cpu_model(), 'numpy_simd': numpy_simd()}


@functools.cache
def revision_at_start(where: str) -> str:
    """``git_revision(where)`` the first time this process asks (a command asks as it
    starts): the revision its results describe, whatever tracked files it writes as it goes
    (a plot before its JSON, a second results file after a first)."""
    return git_revision(where)


def provenance(config: dict[str, Any] | None = None, where: Path | str | None = None,
               revision: str | None = None) -> dict[str, Any]:
    """Command line, git revision (``revision``, else that of the repository holding
    ``where``, default this code's), UTC time, machine and (optionally) the configuration."""
    out: dict[str, Any] = {
        'command': shlex.join([Path(sys.executable).name, *sys.argv]),
        'git_revision': revision or git_revision(where),
        'created_utc': time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime()),
        'machine': machine(),
    }
    if config is not None:
        out['config'] = config
    return out


def repo_relative(value: Any, root: Path) -> Any:
    """``value`` (nested dicts, lists, strings) with every absolute path inside ``root``
    written relative to it (a whole-string path normalised, a path inside a command line
    stripped of the root), so a results file's paths (models, encoders, bags) hold on any
    machine; other values unchanged."""
    if isinstance(value, dict):
        return {k: repo_relative(v, root) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [repo_relative(v, root) for v in value]
    if not isinstance(value, str):
        return value
    base = os.path.normpath(str(root))
    if os.path.isabs(value):
        path = os.path.normpath(value)
        if path == base or path.startswith(base + os.sep):
            return os.path.relpath(path, base)
    return value.replace(base + os.sep, '')

