#!/usr/bin/env python3
"""Sum JUnit XML results and print one 'N passed, N failed, N skipped' line.

Exits 1 if any suite has failures or errors, or collected no test at all (colcon treats a
package with 0 tests as a pass; we don't).
"""

from __future__ import annotations

import argparse
import sys
import xml.etree.ElementTree as ET
from pathlib import Path


def suite_counts(path: Path) -> tuple[int, int, int]:
    """(passed, failed, skipped) of one JUnit XML file (failures and errors both count)."""
    root = ET.parse(path).getroot()
    suites = [root] if root.tag == 'testsuite' else list(root.iter('testsuite'))
    tests = sum(int(s.get('tests', 0)) for s in suites)
    failed = sum(int(s.get('failures', 0)) + int(s.get('errors', 0)) for s in suites)
    skipped = sum(int(s.get('skipped', 0)) for s in suites)
    return tests - failed - skipped, failed, skipped


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('xml', nargs='+', type=Path, help='JUnit XML files')
    args = parser.parse_args()
    total = [0, 0, 0]
    ok = True
    for path in args.xml:
        if not path.is_file():
            print(f'[summary] {path}: missing (the suite did not run)')
            ok = False
            continue
        passed, failed, skipped = suite_counts(path)
        print(f'[summary] {path}: {passed} passed, {failed} failed, {skipped} skipped')
        if passed + failed == 0:
            print(f'[summary] {path}: no test was collected')
            ok = False
        ok = ok and failed == 0
        total = [t + c for t, c in zip(total, (passed, failed, skipped))]
    print(f'{total[0]} passed, {total[1]} failed, {total[2]} skipped')
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
