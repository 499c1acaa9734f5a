"""Results files: JSON with the command, the configuration and the git revision.

Imported by the scripts in this folder (``python scripts/<name>.py`` puts it on sys.path).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from hydro_msgs_py.provenance import provenance, repo_relative, revision_at_start

REPO = Path(__file__).resolve().parents[1]
revision_at_start(str(REPO))  # as the command starts (scripts import this module first)


def write_results(path: Path | str, config: dict[str, Any], where: Path | None = None,
                  header: dict[str, Any] | None = None, **sections: Any) -> Path:
    """Write ``{provenance..., config, **sections}`` as JSON, atomically (temp, then rename);
    absolute paths inside the repository are written repo-relative. ``where``: the checkout
    whose revision the results describe (default this repository's code, its revision when
    the command started: ``revision_at_start``). ``header``: the provenance taken when the run
    began (with its config), for a run that rewrites tracked files (the shipped encoders)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + '.tmp')
    head = header if header is not None else provenance(
        config, where, revision=None if where is not None else revision_at_start(str(REPO)))
    tmp.write_text(json.dumps(repo_relative({**head, **sections}, REPO),
                              indent=2,
                              default=float)
                   + '\n')
    tmp.replace(path)
    return path
