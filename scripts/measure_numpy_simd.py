#!/usr/bin/env python3
"""Which NumPy functions give other last bits when NumPy's SIMD targets change.

Runs ``provenance.ufunc_digests`` in a fresh Python under each setting: NumPy's default
dispatch on this CPU, then with each SIMD target it found switched off in turn
(``NPY_DISABLE_CPU_FEATURES``, from the highest down, cumulatively), and writes which
functions' digests differ from the default's. A function that differs here computes
differently on a host whose CPU lacks that target, so a seeded crowd can move otherwise.

Example:
  python scripts/measure_numpy_simd.py --out results/numpy_simd.json
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

from results_io import write_results

from hydro_msgs_py.provenance import numpy_simd

CODE = ('import json; from hydro_msgs_py.provenance import ufunc_digests; '
        'print(json.dumps(ufunc_digests()))')


def digests(disabled: list[str]) -> dict[str, str]:
    """``ufunc_digests`` in a fresh process with ``disabled`` targets switched off."""
    env = {**os.environ, 'NPY_DISABLE_CPU_FEATURES': ' '.join(disabled)}
    out = subprocess.run([sys.executable, '-c', CODE], env=env, check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--out', type=Path, required=True, help='results JSON')
    args = parser.parse_args()
    found = numpy_simd()
    default = digests([])
    settings = []
    for k in range(1, len(found) + 1):
        off = found[-k:]
        d = digests(off)
        settings.append({'disabled': off, 'differ': sorted(n for n in d if d[n] != default[n])})
        print(f'[numpy_simd] without {" ".join(off)}: differ {settings[-1]["differ"] or "none"}')
    write_results(args.out, {'found': found}, default=default, settings=settings)
    print(f'[numpy_simd] results: {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
