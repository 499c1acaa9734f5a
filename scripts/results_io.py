"""What every results file records: the command, the configuration and the git revision.

Imported by the scripts in this folder (``python scripts/<name>.py`` puts it on sys.path).
"""

from __future__ import annotations

import json
import platform
import shlex
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]


def git_revision() -> str:
    """``git rev-parse HEAD`` plus ``-dirty`` when tracked files differ; 'unknown' outside git."""
    try:
        rev = subprocess.run(['git', 'rev-parse', 'HEAD'], cwd=REPO, check=True,
                             capture_output=True, text=True).stdout.strip()
        dirty = subprocess.run(['git', 'diff', '--quiet', 'HEAD', '--'], cwd=REPO).returncode
    except (OSError, subprocess.CalledProcessError):
        return 'unknown'
    return rev + ('-dirty' if dirty else '')


def run_metadata(config: dict[str, Any]) -> dict[str, Any]:
    """The header of a results file."""
    return {
        'command': shlex.join([Path(sys.executable).name, *sys.argv]),
        'git_revision': git_revision(),
        'created_utc': time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime()),
        'machine': {'platform': platform.platform(), 'python': platform.python_version()},
        'config': config,
    }


def write_results(path: Path | str, config: dict[str, Any], **sections: Any) -> Path:
    """Write ``{meta..., **sections}`` as JSON (atomically: temp file, then rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + '.tmp')
    tmp.write_text(json.dumps({**run_metadata(config), **sections}, indent=2, default=float)
                   + '\n')
    tmp.replace(path)
    return path
