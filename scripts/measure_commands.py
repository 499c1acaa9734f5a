#!/usr/bin/env python3
"""Time the README's two commands on a fresh clone of HEAD: from nothing and warm.

Clones the repository into a temporary folder (no .venv, no build, nothing beside it: a
user's bare clone), runs the test command there in a clean
environment (no venv, ROS or hydro-nav variables of the calling shell; a fresh numba cache)
— cold: it creates the venv, installs and builds — runs it again (warm), then the main job
(warm), then, with ``--loaded N``, the test command N more times while a CPU-bound process
holds one core (a busy loop, or ``--busy CMD``, started before the first of them and
terminated after the last, so that the load is real work), and writes the wall-clock times to
results/command_times.json. pip's download cache and the local wheel folders of this machine
are used as they are. Paths inside the clone in the commands' last lines are written
relative to it.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from results_io import REPO, write_results

COMMANDS = {'test': 'bash scripts/test.sh', 'main': 'bash scripts/main.sh'}
BUSY_LOOP = f'{Path(sys.executable).name} -c "while True: pass"'


DROPPED_PREFIXES = ('VIRTUAL_ENV', 'AMENT_', 'COLCON_', 'ROS_', 'RMW_', 'HYDRO_', 'PYTHON',
                    '_ROS_WHEELS',  # the ROS wheels' re-exec marker goes with LD_LIBRARY_PATH
                    'LD_LIBRARY_PATH', 'CMAKE_PREFIX_PATH', 'OMP_NUM_THREADS')


def clean_environment() -> dict[str, str]:
    """This process's environment without the venv, workspace, ROS and hydro-nav settings."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(DROPPED_PREFIXES)}
    env['PATH'] = os.pathsep.join(p for p in env.get('PATH', '').split(os.pathsep)
                                  if str(REPO) not in p)
    return env


def timed(cmd: str, cwd: Path, log: Path) -> tuple[float, int]:
    """Run ``cmd`` in ``cwd`` (clean environment) with output to ``log``; (seconds, code)."""
    start = time.monotonic()
    with log.open('w') as out:
        code = subprocess.run(cmd, shell=True, cwd=cwd, stdout=out, stderr=subprocess.STDOUT,
                              env=clean_environment(), check=False).returncode
    return time.monotonic() - start, code


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--out', type=Path, default=REPO / 'results' / 'command_times.json')
    parser.add_argument('--loaded', type=int, default=0, metavar='N',
                        help='then run the test command N times beside a busy loop on one core')
    parser.add_argument('--busy', default=BUSY_LOOP, metavar='CMD',
                        help='the one-core load of the --loaded runs, a shell command run in '
                             'this folder (default: a Python busy loop)')
    args = parser.parse_args()
    if args.loaded < 0:
        parser.error(f'--loaded: must be >= 0, got {args.loaded}')
    runs = [('from nothing', 'test', False), ('warm', 'test', False), ('warm', 'main', False)]
    runs += [(f'warm, other core busy ({k + 1}/{args.loaded})', 'test', True)
             for k in range(args.loaded)]
    rows = []
    with tempfile.TemporaryDirectory(prefix='hydro-nav-clone-') as tmp:
        clone = Path(tmp) / 'hydro-nav'
        subprocess.run(['git', 'clone', '--quiet', str(REPO), str(clone)], check=True)
        # the simulator's compiled kernels: a fresh cache, as on a new machine (the user-wide
        # one already holds these sources' kernels)
        os.environ['NUMBA_CACHE_DIR'] = str(Path(tmp) / 'numba-cache')
        busy = None
        try:
            for k, (label, name, loaded) in enumerate(runs):
                if loaded and busy is None:
                    busy = subprocess.Popen(args.busy, shell=True, start_new_session=True)
                log = Path(tmp) / f'{k}-{name}.log'
                seconds, code = timed(COMMANDS[name], clone, log)
                text = log.read_text()
                # paths inside the temporary clone are written relative to it (repo-relative)
                tail = [line.replace(f'{clone}/', '')
                        for line in text.strip().splitlines()[-1:]] or ['']
                failed = [line for line in text.splitlines() if line.startswith('FAILED ')]
                rows.append({'command': COMMANDS[name], 'state': label,
                             'wall_s': round(seconds, 1), 'exit_code': code,
                             'last_line': tail[0], 'failed_tests': failed})
                print(f'{COMMANDS[name]:22s} {label:36s} {seconds:7.1f} s  exit {code}  '
                      f'{tail[0]}', flush=True)
        finally:
            if busy is not None:  # its whole session: a shell's children too; SIGTERM, as
                # a command started from a background job ignores SIGINT (it hung here)
                os.killpg(busy.pid, signal.SIGTERM)
                busy.wait()
        # the revision is the clone's, the code that was timed (this checkout may have moved)
        write_results(args.out, {'clone': 'git clone of HEAD into a temporary folder',
                                 'loaded': args.loaded,
                                 'busy': args.busy if args.loaded else None},
                      where=clone, timings=rows)
    print(f'wrote {args.out}')
    return 0 if all(r['exit_code'] == 0 for r in rows) else 1


if __name__ == '__main__':
    sys.exit(main())
