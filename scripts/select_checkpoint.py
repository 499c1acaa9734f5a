#!/usr/bin/env python3
"""Choose a run's model from its checkpoint series on the validation set.

Reads the ``scripts/evaluate.py`` results of each candidate on the validation sets (``val``,
Environment 1; ``val_layout``, Environment 4, a layout neither trained nor tested on;
``val_open``, open-space crossings for a policy trained on ``train_mix``; any of them, the
same for every candidate), pools each candidate's sets by episodes
(``evaluation.pool_validation``), picks the highest success rate (ties: the highest average
return; ``evaluation.choose_checkpoint``) and writes a selection file naming every
candidate's figures, per set and pooled, the rule and the choice. A model evaluated both by
its mode and by seeded draws (``evaluate.py --sample-seed N``) is two candidates, the second
named ``MODEL sampled(N)``. The test set is never read.

Example:
  python scripts/select_checkpoint.py results/train/RUN/val/*.json \\
      --out results/train/RUN/selection.json
  (val/ holding, per candidate, e.g. ``--set val --per-cell 3`` and
  ``--set val_layout --per-cell 8`` results)
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from hydro_msgs_py.provenance import provenance
from hydro_nav_policy.evaluation import choose_checkpoint, pool_validation
from hydro_nav_policy.splits import VALIDATION_SETS
from hydro_nav_policy.tables import candidate_name


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__.split('\n\n', 1)[1])
    ap.add_argument('results', nargs='+', type=Path,
                    help=f'evaluate.py JSON files (--set {" or ".join(VALIDATION_SETS)})')
    ap.add_argument('--out', type=Path, required=True, help='selection JSON')
    args = ap.parse_args(argv)
    rows, files, models = [], {}, {}
    for path in args.results:
        data = json.loads(path.read_text())
        set_name = data['config'].get('set')
        if set_name not in VALIDATION_SETS:
            sys.exit(f'select_checkpoint: {path} is on set {set_name!r}, not a validation '
                     f'set ({", ".join(VALIDATION_SETS)})')
        method = data['method'] if isinstance(data.get('method'), dict) else {}
        model = str(method.get('model') or path)
        name = candidate_name(model, method.get('sample_seed'))
        rows.append((name, set_name, data['aggregate']['all']))
        files.setdefault(name, {})[set_name] = str(path)
        models[name] = (model, method.get('sample_seed'))
    try:
        candidates = pool_validation(rows)
    except ValueError as err:
        sys.exit(f'select_checkpoint: {err}')
    for name, c in candidates.items():
        c['model'], c['sample_seed'] = models[name]
        for set_name, figures in c['sets'].items():
            figures['results'] = files[name][set_name]
    best = choose_checkpoint(candidates)
    out = {**provenance(), 'rule': 'highest validation SR, ties: highest AR',
           'chosen': best, 'candidates': candidates}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=2) + '\n')
    for name, c in candidates.items():
        per_set = ', '.join(f'{s} {f["SR"]:.3f}' for s, f in c['sets'].items())
        print(f'[select] {name}: SR {c["SR"]:.3f}  AR {c["AR"]:.2f} ({per_set})'
              + ('  <- chosen' if name == best else ''))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
