#!/usr/bin/env python3
"""Choose a run's model from its checkpoint series on the validation set.

Reads the ``scripts/evaluate.py --set val`` results of each candidate, picks the highest
success rate (ties: the highest average return; ``evaluation.choose_checkpoint``) and writes
a selection file naming every candidate's figures, the rule and the choice. The test set is
never read.

Example:
  python scripts/select_checkpoint.py results/train/RUN/val/*.json \\
      --out results/train/RUN/selection.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from hydro_msgs_py.provenance import provenance
from hydro_nav_policy.evaluation import choose_checkpoint


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__.split('\n\n', 1)[1])
    ap.add_argument('results', nargs='+', type=Path, help='evaluate.py JSON files (--set val)')
    ap.add_argument('--out', type=Path, required=True, help='selection JSON')
    args = ap.parse_args(argv)
    candidates, models = {}, {}
    for path in args.results:
        data = json.loads(path.read_text())
        if data['config'].get('set') != 'val':
            sys.exit(f'select_checkpoint: {path} is on set {data["config"].get("set")!r}, '
                     'not the validation set')
        model = data['method'].get('model') if isinstance(data.get('method'), dict) else None
        name = str(model or path)
        candidates[name] = {k: data['aggregate']['all'][k] for k in ('SR', 'AR', 'episodes')}
        models[name] = str(path)
    best = choose_checkpoint(candidates)
    out = {**provenance(), 'rule': 'highest validation SR, ties: highest AR',
           'chosen': best, 'candidates': {n: {**c, 'results': models[n]}
                                          for n, c in candidates.items()}}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=2) + '\n')
    for name, c in candidates.items():
        print(f'[select] {name}: SR {c["SR"]:.3f}  AR {c["AR"]:.2f}'
              + ('  <- chosen' if name == best else ''))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
