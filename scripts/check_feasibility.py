#!/usr/bin/env python3
"""Check that every cell of every named scenario set is feasible, write results/feasibility.json.

A cell is feasible when a disc of the agent's width (config/robot.yaml rest_width) + 0.1 m
fits along its route at every static obstacle, the EOA obstacle at its worst placement
included, and its time limit L >= 3 x route length / v* (config/env.yaml); definitions in
``hydro_crowd_sim/core/feasibility.py``. Sets without their data are reported as skipped.
Exits 1 when a cell is infeasible.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from results_io import REPO, write_results

from hydro_nav_policy.set_feasibility import check_sets, table
from hydro_nav_policy.splits import SPLIT_NAMES


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--sets', nargs='+', default=list(SPLIT_NAMES), choices=SPLIT_NAMES,
                    help='named sets of hydro_nav_policy/splits.py (default: all)')
    ap.add_argument('--out', type=Path, default=REPO / 'results' / 'feasibility.json')
    args = ap.parse_args()
    report = check_sets(tuple(args.sets))
    print(table(report))
    write_results(args.out, report.pop('config'), **report)
    print(f'wrote {args.out}')
    return 1 if report['summary']['infeasible'] else 0


if __name__ == '__main__':
    sys.exit(main())
