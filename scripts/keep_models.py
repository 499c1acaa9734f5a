#!/usr/bin/env python3
"""Copy trained models into the repository without their optimizer state.

Each model (SB3 zip + sidecar) is copied into the folder ``--into`` under its own name, with
each optimizer's per-parameter state emptied (``model_io.save_without_optimizer_state``): the
copy loads and acts exactly as the original at about a third of its size, which is what a
committed, evaluated candidate needs (only resuming training reads that state).

Example (a run's evaluated checkpoints, kept with the run's results):
  python scripts/keep_models.py runs/RUN/checkpoints/step_*.zip \\
      --into results/train/RUN/checkpoints
"""

from __future__ import annotations

import argparse
from pathlib import Path

from hydro_nav_policy.model_io import save_without_optimizer_state


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__.split('\n\n', 1)[1])
    ap.add_argument('models', nargs='+', type=Path, help='model zips (sidecar beside each)')
    ap.add_argument('--into', type=Path, required=True, help='folder of the copies')
    args = ap.parse_args(argv)
    for model in args.models:
        try:
            copy = save_without_optimizer_state(model, args.into / model.with_suffix('.zip').name)
        except (FileNotFoundError, ValueError) as err:
            ap.error(str(err))
        print(f'{model}: {model.with_suffix(".zip").stat().st_size / 1e6:.2f} MB -> {copy}: '
              f'{copy.stat().st_size / 1e6:.2f} MB')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
