#!/usr/bin/env python3
"""Time the README's two commands on a fresh clone of HEAD: from nothing and warm.

Clones the repository into a temporary folder (no .venv, no build), runs the test command
there (cold: it creates the venv, installs and builds), runs it again (warm), then the main
job (warm), and writes the wall-clock times to results/command_times.json. pip's download
cache and the local wheel folders of this machine are used as they are.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from results_io import REPO, write_results

COMMANDS = {'test': 'bash scripts/test.sh', 'main': 'bash scripts/main.sh'}


def timed(cmd: str, cwd: Path, log: Path) -> tuple[float, int]:
    """Run ``cmd`` in ``cwd`` with output to ``log``; (seconds, exit code)."""
    start = time.monotonic()
    with log.open('w') as out:
        code = subprocess.run(cmd, shell=True, cwd=cwd, stdout=out, stderr=subprocess.STDOUT,
                              check=False).returncode
    return time.monotonic() - start, code


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--out', type=Path, default=REPO / 'results' / 'command_times.json')
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory(prefix='hydro-nav-clone-') as tmp:
        clone = Path(tmp) / 'hydro-nav'
        subprocess.run(['git', 'clone', '--quiet', str(REPO), str(clone)], check=True)
        for label, name in [('from nothing', 'test'), ('warm', 'test'), ('warm', 'main')]:
            log = Path(tmp) / f'{name}-{label.replace(" ", "_")}.log'
            seconds, code = timed(COMMANDS[name], clone, log)
            tail = log.read_text().strip().splitlines()[-1:] or ['']
            rows.append({'command': COMMANDS[name], 'state': label, 'wall_s': round(seconds, 1),
                         'exit_code': code, 'last_line': tail[0]})
            print(f'{COMMANDS[name]:22s} {label:13s} {seconds:7.1f} s  exit {code}  {tail[0]}')
    write_results(args.out, {'clone': 'git clone of HEAD into a temporary folder'},
                  timings=rows)
    print(f'wrote {args.out}')
    return 0 if all(r['exit_code'] == 0 for r in rows) else 1


if __name__ == '__main__':
    sys.exit(main())
