#!/usr/bin/env python3
"""Tables I and II and Fig. 6 of the paper, from results files of scripts/evaluate.py.

- Table I: each algorithm with and without Hydrodynamics Regularization on Environments 2
  and 3 (the test set): SR, AR, TS, SR over both, and the change HR brings; baselines as
  extra rows; a model warm-started by imitation is its own method, named with its expert,
  and its policy before RL (``imitation.zip``) a row of its own.
- Table II: MaskablePPO's ablation of v_Trans, v_Deform, v_Rotate and posture: SR per density,
  with the paper's rows (``data/paper/table_two.yaml``) below ours.
- Fig. 6: SR against crowd density, with and without HR (PNG).
- Paired: each test-set model against each baseline evaluated at the same git revision, on
  the scenarios both ran: successes of one only, of the other only, and the exact two-sided
  McNemar p of that split; and pooled: each model method with two or more seeds against
  each baseline of their revision and host, its SR difference with a 95% interval and the
  paired permutation test over scenarios.
- Training: SB3's rollout success rate and mean episode return against env steps for each
  training run folder with TensorBoard logs (default ``results/train/*``), as a PNG and a
  table of each run's steps, last values and wall-clock time.
- Encoders: the held-out pixel accuracy, mean IoU and the IoU of pedestrian, vehicle,
  obstacle and goal of each results file of scripts/pretrain_encoder.py.
- Beside the paper: the paper's Table I (``data/paper/table_one.yaml``: each algorithm's SR
  with HR and HR's change, per test environment) beside HR's change of each of our methods
  that ran both variants, or what of that algorithm ran ('not run' where nothing did).
- The main job: how each episode of each launched run ended (results/launch/*.json, scored
  from the bag or played in-process).

The README's result tables are blocks this command fills (``<!-- make_tables: NAME -->`` ...
``<!-- /make_tables -->``, NAME one of table_one, hr_change, beside_paper, table_two, paired,
pooled_paired, crossings, chosen, main_job, or the name of a results/ folder for the
summary.md an experiment wrote there: scripts/rbc_experiment.py, measure_hydro_terms.py):
run over all the results files (no files given), the command rewrites README.md's blocks
(``--readme`` names another file);
``--check`` only says whether they are current (exit 1 if not; a test runs it).

Where several training seeds of a method exist, cells show mean +- the 95% confidence
half-width (Student t over seeds). Reads every *.json given (or under results/eval/), writes
Markdown to results/tables/ and prints it. No number is typed in: everything comes from the
files, whose command and git revision are listed under each table.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hydro_nav_policy.tables import (
    experiment_summaries,
    fill_blocks,
    load,
    load_named,
    load_paper_table,
    load_paper_table_two,
    table_sections,
    with_summaries,
    write_tables,
)

REPO = Path(__file__).resolve().parents[1]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('results', nargs='*', type=Path,
                        help='evaluate.py JSON files (default: results/eval/**/*.json)')
    parser.add_argument('--train', nargs='*', type=Path, default=None,
                        help='training run folders for the training curves '
                             '(default: results/train/*)')
    parser.add_argument('--encoders', nargs='*', type=Path, default=None,
                        help='results files of pretrain_encoder.py for the encoder IoU table '
                             '(default: results/encoder/*.json)')
    parser.add_argument('--launch', nargs='*', type=Path, default=None,
                        help='results files of launched runs for the main-job table '
                             '(default: results/launch/*.json)')
    parser.add_argument('--paper', type=Path, default=REPO / 'data' / 'paper' / 'table_one.yaml',
                        help="the paper's Table I, for the table beside it (default: "
                             'data/paper/table_one.yaml)')
    parser.add_argument('--paper-two', type=Path,
                        default=REPO / 'data' / 'paper' / 'table_two.yaml',
                        help="the paper's Table II, for its rows below ours (default: "
                             'data/paper/table_two.yaml)')
    parser.add_argument('--out', type=Path, default=REPO / 'results' / 'tables')
    parser.add_argument('--readme', type=Path, default=None,
                        help='the Markdown file whose make_tables blocks are filled (default: '
                             'README.md when no results files are given, else none)')
    parser.add_argument('--check', action='store_true',
                        help='write nothing; exit 1 if a block of --readme is not current')
    args = parser.parse_args()
    paths = args.results or sorted((REPO / 'results' / 'eval').rglob('*.json'))
    runs, skipped = load([p.resolve() for p in paths], REPO)
    for path in skipped:
        print(f'[make_tables] skipping {path}: not an evaluate.py results file')
    if not runs:
        print('make_tables: no evaluate.py results files found', file=sys.stderr)
        return 1
    train_dirs = (args.train if args.train is not None
                  else sorted(p for p in (REPO / 'results' / 'train').glob('*') if p.is_dir()))
    encoder_files = (args.encoders if args.encoders is not None
                     else sorted((REPO / 'results' / 'encoder').glob('*.json')))
    launch = load_named(args.launch if args.launch is not None
                        else sorted((REPO / 'results' / 'launch').glob('*.json')), REPO)
    readme_path = args.readme or (None if args.results else REPO / 'README.md')
    if args.check and readme_path is None:
        parser.error('--check needs --readme when results files are given')
    readme = readme_path.read_text() if readme_path else ''
    papers = []  # the paper's Tables I and II
    for flag, loader, path in (('--paper', load_paper_table, args.paper),
                               ('--paper-two', load_paper_table_two, args.paper_two)):
        try:
            papers.append(loader(path))
        except (OSError, ValueError) as err:
            print(f'make_tables: {flag}: {err}', file=sys.stderr)
            return 1
    paper, paper_two = papers
    experiments = sorted(p.parent for p in (REPO / 'results').glob('*/summary.md'))
    summaries = experiment_summaries(experiments)
    if args.check:
        try:
            sections = with_summaries(table_sections(runs, REPO, launch, paper, paper_two),
                                      summaries)
            current = fill_blocks(readme, sections) == readme
        except ValueError as err:
            print(f'make_tables: {readme_path}: {err}', file=sys.stderr)
            return 1
        print(f'[make_tables] {readme_path}: blocks '
              + ('current' if current else 'NOT current: run scripts/make_tables.py'))
        return 0 if current else 1
    tables = write_tables(runs, train_dirs, args.out, root=REPO,
                          encoders=load_named(encoder_files, REPO), launch=launch, paper=paper,
                          paper_two=paper_two)
    try:
        filled = fill_blocks(readme, with_summaries(tables.sections, summaries))
    except ValueError as err:
        print(f'make_tables: {readme_path}: {err}', file=sys.stderr)
        return 1
    if readme_path and filled != readme:
        readme_path.write_text(filled)
        tables.written.append(readme_path)
    print(tables.text)
    print(f'[make_tables] wrote {", ".join(map(str, tables.written))}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
