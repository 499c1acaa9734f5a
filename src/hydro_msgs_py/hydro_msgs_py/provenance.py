"""Where a result came from: the command, the git revision, the machine (no ROS import).

Every results file and every saved model records these (see ``scripts/results_io.py`` and
``hydro_nav_policy.model_io``).
"""

from __future__ import annotations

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


def provenance(config: dict[str, Any] | None = None) -> dict[str, Any]:
    """Command line, git revision, UTC time, machine and (optionally) the configuration."""
    out: dict[str, Any] = {
        'command': shlex.join([Path(sys.executable).name, *sys.argv]),
        'git_revision': git_revision(),
        'created_utc': time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime()),
        'machine': {'platform': platform.platform(), 'python': platform.python_version()},
    }
    if config is not None:
        out['config'] = config
    return out
