"""hydro_nav_policy.tables: Table I / II cells are the mean +- 95% CI of the results files'
numbers; the paired comparison and the training curves."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from hydro_msgs_py.params import project_path
from hydro_nav_policy.tables import (
    Tables,
    density_figure,
    encoder_table,
    experiment_summaries,
    fill_blocks,
    launch_table,
    load,
    load_paper_table,
    load_paper_table_two,
    method_key,
    paper_table,
    table_two,
    with_summaries,
    write_tables,
)


def write(path, scenario_set, method, aggregate):
    path.write_text(json.dumps({'command': 'evaluate.py ...', 'git_revision': 'abc123',
                                'config': {'set': scenario_set}, 'method': method,
                                'aggregate': aggregate, 'episodes': []}))


def agg(sr, ar=10.0, ts=50.0):
    return {'SR': sr, 'AR': ar, 'TS': ts}


def make(paths: list[Path], train: list[Path], out: Path) -> Tables:
    runs, skipped = load(paths, out.parent)
    assert not skipped
    return write_tables(runs, train, out)


def test_tables_from_results_files(tmp_path):
    terms = {'trans': True, 'deform': True, 'rotate': True, 'posture': True}
    for seed, (sr_plain, sr_hr) in enumerate([(0.4, 0.5), (0.5, 0.7)]):
        for hr, sr in ((False, sr_plain), (True, sr_hr)):
            write(tmp_path / f'mppo_{hr}_{seed}.json', 'test',
                  {'algorithm': 'maskable_ppo', 'hydro_regularization': hr, 'seed': seed,
                   'terms': terms}, {'all': agg(sr), 'env=2': agg(sr), 'env=3': agg(sr / 2)})
    write(tmp_path / 'mppo_bc.json', 'test',
          {'algorithm': 'maskable_ppo', 'hydro_regularization': True, 'seed': 0, 'terms': terms,
           'warm_start': 'straight_to_goal', 'rl_timesteps': 5000},
          {'all': agg(0.33), 'env=2': agg(0.3), 'env=3': agg(0.36)})
    write(tmp_path / 'mppo_bc_only.json', 'test',
          {'algorithm': 'maskable_ppo', 'hydro_regularization': True, 'seed': 0, 'terms': terms,
           'warm_start': 'straight_to_goal', 'rl_timesteps': 0},
          {'all': agg(0.21), 'env=2': agg(0.2), 'env=3': agg(0.22)})
    write(tmp_path / 'sf.json', 'test', {'baseline': 'social_force'},
          {'all': agg(0.1), 'env=2': agg(0.1), 'env=3': agg(0.2)})
    no_deform = {**terms, 'deform': False}
    for name, t, srs in (('full', terms, (0.9, 0.6)), ('nodeform', no_deform, (0.8, 0.4))):
        write(tmp_path / f'sweep_{name}.json', 'density_train',
              {'algorithm': 'maskable_ppo', 'hydro_regularization': True, 'seed': 0,
               'terms': t}, {'all': agg(0.7), 'density=0.5': agg(srs[0]),
                             'density=2': agg(srs[1])})
    write(tmp_path / 'sweep_bc.json', 'density_train',
          {'algorithm': 'maskable_ppo', 'hydro_regularization': True, 'seed': 0, 'terms': terms,
           'warm_start': 'straight_to_goal', 'rl_timesteps': 5000},
          {'all': agg(0.4), 'density=0.5': agg(0.5), 'density=2': agg(0.3)})
    out = tmp_path / 'tables'
    text = make(sorted(tmp_path.glob('*.json')), [], out).text
    assert text == (out / 'tables.md').read_text()
    # two seeds: mean 0.45, half-width t(1) * sd / sqrt(2) = 12.706 * 0.0707 / 1.414 = 0.635
    assert '| maskable_ppo | no | 0.45 ± 0.64 |' in text
    assert '| maskable_ppo | yes | 0.60 ± 1.27 |' in text
    assert '| maskable_ppo | change | +0.15 | +0.0 | +0.0 | +0.07 |' in text
    assert ('| social_force (baseline) | - | 0.10 | 10.0 | 50.0 | 0.20 | 10.0 | 50.0 | 0.100 | 1 |'
            in text)  # the last SR is over both environments
    # a warm-started model is its own method, not a third seed of maskable_ppo
    assert '| maskable_ppo + BC(straight_to_goal) | yes | 0.30 |' in text
    assert '| 0.36 | 10.0 | 50.0 | 0.330 | 1 |' in text
    # its policy before RL is a row of its own
    assert ('| maskable_ppo BC(straight_to_goal) (imitation only, no RL) | - | 0.20 | 10.0 | 50.0 '
            '| 0.22 | 10.0 | 50.0 | 0.210 | 1 |') in text
    assert '| maskable_ppo | ✓ | ✓ | ✓ | ✓ | 0.90 | 0.60 |' in text
    assert '| maskable_ppo | ✓ | ✗ | ✓ | ✓ | 0.80 | 0.40 |' in text
    # a warm-started model's sweep is a row of its own, not a second seed of maskable_ppo
    assert '| maskable_ppo + BC(straight_to_goal) | ✓ | ✓ | ✓ | ✓ | 0.50 | 0.30 |' in text
    assert (out / 'fig6_density.png').stat().st_size > 1000


def test_training_curves_from_tensorboard_logs(tmp_path):
    from torch.utils.tensorboard import SummaryWriter

    run = tmp_path / 'train' / 'mppo_x'
    # a resumed run writes a second event file; both are read, in step order
    for sub, points in (('maskable_ppo_1', [(2048, 0.1, 5.0), (4096, 0.3, 12.5)]),
                        ('maskable_ppo_2', [(6144, 0.45, 20.0)])):
        writer = SummaryWriter(str(run / 'tensorboard' / sub))
        for step, sr, ret in points:
            writer.add_scalar('rollout/success_rate', sr, step)
            writer.add_scalar('rollout/ep_rew_mean', ret, step)
        writer.close()
    write(tmp_path / 'sf.json', 'test', {'baseline': 'social_force'},
          {'all': agg(0.1), 'env=2': agg(0.1), 'env=3': agg(0.2)})
    out = tmp_path / 'tables'
    tables = make([tmp_path / 'sf.json'], [run], out)
    assert tables.written == [out / 'tables.md', out / 'fig_training.png']
    text = tables.text
    assert '| mppo_x | 6144 | 0.45 | 20.0 | 0 |' in text
    assert (out / 'fig_training.png').stat().st_size > 1000
    # no training logs: no training section and no figure
    tables = make([tmp_path / 'sf.json'], [], tmp_path / 't2')
    assert tables.written == [tmp_path / 't2' / 'tables.md']
    assert 'Training runs' not in tables.text
    assert not (tmp_path / 't2' / 'fig_training.png').exists()


def test_paired_comparison_against_the_baselines(tmp_path):
    def episodes(wins):
        return [{'env': 2, 'path_type': 'SI', 'density': 1.5, 'seed': s, 'success': w}
                for s, w in enumerate(wins)]

    model = [True] * 5 + [False] * 5 + [True] * 2  # 12 scenarios, 7 successes
    base = [True] * 3 + [False] * 9  # 3 successes, all shared with the model
    for name, method, wins in (('m.json', {'algorithm': 'maskable_ppo', 'seed': 0,
                                           'hydro_regularization': True, 'terms': {}}, model),
                               ('b.json', {'baseline': 'straight_to_goal'}, base)):
        (tmp_path / name).write_text(json.dumps({
            'command': 'evaluate.py ...', 'git_revision': 'abc123', 'config': {'set': 'test'},
            'method': method, 'aggregate': {'all': agg(0.5), 'env=2': agg(0.5)},
            'episodes': episodes(wins)}))
    out = tmp_path / 'tables'
    pair = [tmp_path / 'm.json', tmp_path / 'b.json']
    make(pair, [], out)
    # 4 successes of the model only, 0 of the baseline only: p = 2 * (1/2)^4 = 0.125
    assert ('| maskable_ppo + HR | 0 | straight_to_goal | 12 | 0.583 | 0.250 | 4 | 0 | 0.125 |'
            in (out / 'tables.md').read_text())
    # a baseline evaluated at another revision is not paired (other code, other crowds)
    data = json.loads((tmp_path / 'b.json').read_text())
    (tmp_path / 'b.json').write_text(json.dumps(dict(data, git_revision='def456')))
    assert 'Paired against' not in make(pair, [], out).text
    # nor one at the same revision on another host (its CPU's numerics, other crowds)
    host = {'platform': 'Linux-6.18.44-fc-v5725', 'python': '3.11.7', 'cpu': 'AMD EPYC'}
    (tmp_path / 'b.json').write_text(json.dumps(dict(data, machine=host)))
    assert 'Paired against' not in make(pair, [], out).text
    for name in ('m.json', 'b.json'):  # both on that host: paired again
        data = json.loads((tmp_path / name).read_text())
        (tmp_path / name).write_text(json.dumps(dict(data, machine=host)))
    assert ('| straight_to_goal | 12 | 0.583 | 0.250 | 4 | 0 | 0.125 | abc123 on 6.18.44-fc-v5725 '
            '(AMD EPYC) |' in make(pair, [], out).text)


def test_a_methods_seeds_are_pooled_against_a_baseline_of_their_revision_and_host(tmp_path):
    def episodes(wins):
        return [{'env': 2, 'path_type': 'SI', 'density': 1.5, 'seed': s, 'success': w}
                for s, w in enumerate(wins)]

    files = {'m0.json': ({'seed': 0}, [True] * 8 + [False] * 2, '2026-01-02'),
             'm1.json': ({'seed': 1}, [True] * 6 + [False] * 4, '2026-01-02'),
             'm1_old.json': ({'seed': 1}, [False] * 10, '2026-01-01'),  # superseded
             'b.json': ({'baseline': 'local_planner'}, [True] * 5 + [False] * 5, '2026-01-02'),
             'b_old.json': ({'baseline': 'orca'}, [False] * 10, '2026-01-02')}
    for name, (method, wins, when) in files.items():
        if 'seed' in method:
            method = {**method, 'algorithm': 'maskable_ppo', 'hydro_regularization': True,
                      'terms': {}, 'model': name}
        (tmp_path / name).write_text(json.dumps({
            'command': 'evaluate.py ...', 'config': {'set': 'test'}, 'method': method,
            'git_revision': 'old' if name == 'b_old.json' else 'abc123', 'created_utc': when,
            'aggregate': {'all': agg(0.5), 'env=2': agg(0.5)}, 'episodes': episodes(wins)}))
    text = make(sorted(tmp_path.glob('*.json')), [], tmp_path / 'tables').text
    pooled = text.split('# Pooled over seeds against the baselines')[1]
    row = next(x for x in pooled.splitlines() if x.startswith('| maskable_ppo + HR | 2 |'))
    cells = [c.strip() for c in row.strip('|').split('|')]
    # 14 of 20 against 5 of 10 in each seed's row (seed 1's newest file); per scenario the
    # method is ahead at the 6th (by 1), 7th and 8th (by 1/2), behind nowhere: p = 2 / 2^3
    assert cells[2:6] == ['local_planner', '10', '0.700', '0.500']
    assert cells[6].startswith('+0.200 [') and cells[7:] == ['3', '0', '0.250', 'abc123 on ?']
    assert 'orca' not in pooled  # another revision: other crowds, not paired
    # one seed only: the per-seed paired table has it, the pooled one does not
    text = make([tmp_path / 'm0.json', tmp_path / 'b.json'], [], tmp_path / 'tables').text
    assert 'Pooled over seeds' not in text and '| maskable_ppo + HR | 0 | local_planner |' in text


def test_a_model_evaluated_again_at_another_revision_is_one_row_not_two_seeds(tmp_path):
    def episodes(wins):
        return [{'env': 2, 'path_type': 'SI', 'density': 1.5, 'seed': s, 'success': w}
                for s, w in enumerate(wins)]

    files = (('b_old.json', 'rev1', '2026-01-01T00:00:00Z', {'baseline': 'orca'}, [True, False]),
             ('b_new.json', 'rev2', '2026-02-01T00:00:00Z', {'baseline': 'orca'}, [True, False]),
             ('m_new.json', 'rev2', '2026-02-01T00:00:00Z',
              {'algorithm': 'ppo', 'seed': 0, 'model': 'm.zip', 'hydro_regularization': True,
               'terms': {}}, [True, True]))
    for name, rev, when, method, wins in files:
        sr = 0.5 if rev == 'rev1' else sum(wins) / 2 - 0.25 * (method.get('baseline') == 'orca')
        (tmp_path / name).write_text(json.dumps({
            'command': 'evaluate.py ...', 'git_revision': rev, 'created_utc': when,
            'config': {'set': 'test'}, 'method': method,
            'aggregate': {'all': agg(sr), 'env=2': agg(sr)}, 'episodes': episodes(wins)}))
    text = make(sorted(tmp_path.glob('*.json')), [], tmp_path / 'tables').text
    assert '| orca (baseline) | - | 0.25 | 10.0 | 50.0 | - | - | - | 0.250 | 1 | - |' in text
    # the paired table still pairs the model with the baseline file of its own revision
    assert '| ppo + HR | 0 | orca | 2 |' in text


def test_hrs_change_is_pooled_over_the_seeds_both_variants_ran(tmp_path):
    def episodes(wins):
        return [{'env': 2, 'path_type': 'SI', 'density': 1.5, 'seed': s, 'success': w}
                for s, w in enumerate(wins)]

    runs = {(True, 0): [True] * 8 + [False] * 2, (False, 0): [True] * 5 + [False] * 5,
            (True, 1): [True] * 7 + [False] * 3, (False, 1): [True] * 6 + [False] * 4,
            (True, 2): [False] * 10}  # seed 2 has no run without HR: not paired
    for (hr, seed), wins in runs.items():
        (tmp_path / f'm_{hr}_{seed}.json').write_text(json.dumps({
            'command': 'evaluate.py ...', 'git_revision': 'abc123', 'config': {'set': 'test'},
            'method': {'algorithm': 'maskable_ppo', 'seed': seed, 'hydro_regularization': hr,
                       'terms': {}},
            'aggregate': {'all': agg(0.5), 'env=2': agg(0.5)}, 'episodes': episodes(wins)}))
    text = make(sorted(tmp_path.glob('m_*.json')), [], tmp_path / 'tables').text
    # 15 of 20 with HR, 11 of 20 without; discordant: 3 + 1 with HR only, none without
    row = next(x for x in text.splitlines() if x.startswith('| maskable_ppo | 2 | 10 |'))
    cells = [c.strip() for c in row.strip('|').split('|')]
    assert cells[3:5] == ['0.550', '0.750'] and cells[5].startswith('+0.200 [')
    low, high = (float(v) for v in cells[5].split('[')[1].rstrip(']').split(','))
    assert 0.0 <= low < 0.2 < high <= 1.0  # per scenario: 0 x 7, 0.5, 1, 0.5 (BCa: skewed)
    assert cells[6:] == ['4', '0', '0.125']  # 2 * (1/2)^4
    # Table I's change row carries the same paired change and interval, over its 2 seed pairs
    change = next(x for x in text.splitlines() if x.startswith('| maskable_ppo | change |'))
    cells = [c.strip() for c in change.strip('|').split('|')]
    assert cells[8] == row.split('|')[6].strip() and cells[9] == '2'


PAPER = {algo: {'env2': {'sr': 0.6, 'change': 0.05}, 'env3': {'sr': 0.56, 'change': 0.07}}
         for algo in ('dqn', 'ppo', 'maskable_ppo')}


def test_beside_the_paper_each_algorithm_shows_hrs_change_or_what_of_it_ran(tmp_path):
    def episodes(wins):
        return [{'env': 3, 'path_type': 'RA', 'density': 1.0, 'seed': s, 'success': w}
                for s, w in enumerate(wins)]

    def write_run(name, algo, hr, wins):
        (tmp_path / f'{name}.json').write_text(json.dumps({
            'command': 'evaluate.py ...', 'git_revision': 'abc123', 'config': {'set': 'test'},
            'method': {'algorithm': algo, 'seed': 0, 'hydro_regularization': hr, 'terms': {}},
            'aggregate': {'all': agg(0.5)}, 'episodes': episodes(wins)}))

    write_run('m_hr', 'maskable_ppo', True, [True] * 6 + [False] * 4)
    write_run('m_plain', 'maskable_ppo', False, [True] * 4 + [False] * 6)
    write_run('p_hr', 'ppo', True, [True] * 5 + [False] * 5)  # no run without HR
    runs, _ = load(sorted(tmp_path.glob('*.json')), tmp_path)
    rows = {line.split('|')[1].strip(): [c.strip() for c in line.strip('|').split('|')]
            for line in paper_table(PAPER, runs).splitlines()[2:]}
    assert rows['dqn'][1:4] == ['0.60 (+0.05)', '0.56 (+0.07)', '+0.060']
    assert rows['dqn'][4:] == ['not run', '-', '-', '-', '-']  # never a zero
    assert rows['ppo'][4] == 'with HR only'
    assert rows['maskable_ppo'][4:8] == ['maskable_ppo', '1', '0.400', '0.600']
    assert rows['maskable_ppo'][8].startswith('+0.200 [')


def test_the_papers_table_is_validated_naming_the_key(tmp_path):
    good = tmp_path / 'good.yaml'
    good.write_text('dqn: {env2: {sr: 0.42, change: 0.07}, env3: {sr: 0.55, change: 0.01}}\n')
    assert load_paper_table(good)['dqn']['env3']['sr'] == 0.55
    bad = tmp_path / 'bad.yaml'
    bad.write_text('dqn: {env2: {sr: 42, change: 0.07}, env3: {sr: 0.55, change: 0.01}}\n')
    with pytest.raises(ValueError, match=r'dqn\.env2\.sr = 42; expected a number in \[0, 1\]'):
        load_paper_table(bad)
    bad.write_text('dqn: {env2: {sr: 0.4, change: 0.07}}\n')
    with pytest.raises(ValueError, match=r'dqn\.env3\.sr = None'):
        load_paper_table(bad)


def test_the_papers_table_two_is_validated_and_its_rows_go_below_ours(tmp_path):
    shipped = load_paper_table_two(project_path('data/paper/table_two.yaml'))
    assert [r['without'] for r in shipped['rows']] == ['trans', 'deform', 'rotate', 'posture', None]
    good = tmp_path / 'good.yaml'
    good.write_text('densities: [0.5, 2.0]\nrows:\n'
                    '  - {without: rotate, train: [0.9, 0.6], test: [0.7, 0.4]}\n')
    paper = load_paper_table_two(good)
    terms = {'trans': True, 'deform': True, 'rotate': True, 'posture': True}
    run = {'path': 'a.json', 'config': {'set': 'density_test'}, 'episodes': [],
           'method': {'algorithm': 'maskable_ppo', 'hydro_regularization': True, 'seed': 0,
                      'terms': terms},
           'aggregate': {'all': agg(0.5), 'density=0.5': agg(0.8), 'density=1.0': agg(0.6)}}
    table = table_two([run], paper)
    assert '| maskable_ppo | ✓ | ✓ | ✓ | ✓ | - | - | 0.80 | 0.60 |' in table
    # the paper's densities matched by value; ours without a paper value say '-'
    assert table.endswith('| the paper (maskable_ppo) | ✓ | ✓ | ✗ | ✓ | 0.90 | - | 0.70 | - |')
    for text, message in (
            ('densities: [0.5]\nrows:\n  - {without: spin, train: [0.9], test: [0.7]}\n',
             r"rows\[0\]\.without = 'spin'; expected one of"),
            ('densities: [0.5]\nrows:\n  - {without: null, train: [0.9, 1], test: [0.7]}\n',
             r'rows\[0\]\.train = \[0\.9, 1\]; expected 1 numbers, one per density'),
            ('densities: [0.5]\nrows:\n  - {without: null, train: [0.9], test: [87]}\n',
             r'rows\[0\]\.test\[0\] = 87; expected a number in \[0, 1\]'),
            ('rows: []\n', r'densities = None; expected a list of numbers')):
        bad = tmp_path / 'bad.yaml'
        bad.write_text(text)
        with pytest.raises(ValueError, match=message):
            load_paper_table_two(bad)


def test_load_names_runs_by_their_path_under_the_root_and_skips_other_json(tmp_path):
    write(tmp_path / 'sf.json', 'test', {'baseline': 'social_force'}, {'all': agg(0.1)})
    (tmp_path / 'other.json').write_text(json.dumps({'bench': 1}))
    runs, skipped = load([tmp_path / 'sf.json', tmp_path / 'other.json'], tmp_path)
    assert [r['path'] for r in runs] == ['sf.json'] and skipped == [tmp_path / 'other.json']
    runs, _ = load([tmp_path / 'sf.json'], tmp_path / 'elsewhere')
    assert runs[0]['path'] == str(tmp_path / 'sf.json')


def test_each_model_row_says_which_checkpoint_it_used_and_why(tmp_path):
    run = tmp_path / 'results' / 'train' / 'r0'
    (run / 'checkpoints').mkdir(parents=True)
    chosen = 'results/train/r0/checkpoints/step_0000040000.zip'
    (tmp_path / chosen).write_bytes(b'kept')  # the other candidate's file is not kept
    (run / 'selection.json').write_text(json.dumps({
        'rule': 'highest validation SR, ties: highest AR', 'chosen': chosen,
        'candidates': {chosen: {'SR': 0.45, 'AR': 3.0, 'episodes': 20},
                       'results/train/r0/model.zip': {'SR': 0.3, 'AR': 1.0, 'episodes': 20}}}))
    method = {'algorithm': 'maskable_ppo', 'seed': 0, 'hydro_regularization': True,
              'terms': {}, 'model': chosen}
    other = dict(method, model='results/train/r0/model.zip', seed=1)
    for name, m, rev in (('a.json', method, 'abc'), ('b.json', other, 'abc'),
                         ('a_again.json', method, 'def')):  # re-evaluated elsewhere
        (tmp_path / name).write_text(json.dumps({
            'command': 'evaluate.py ...', 'git_revision': rev, 'config': {'set': 'test'},
            'method': m, 'aggregate': {'all': agg(0.5), 'env=2': agg(0.5)}, 'episodes': []}))
    runs, _ = load(sorted(tmp_path.glob('*.json')), tmp_path)
    text = write_tables(runs, [], tmp_path / 'tables', root=tmp_path).text
    row = (f'| maskable_ppo + HR | 0 | `{chosen}` | highest validation SR, ties: highest AR '
           '(`results/train/r0/selection.json`) | 0.450 of 20 | 2 (1) |')
    assert text.count(row) == 1
    # a model the selection did not choose is said to be so
    assert ('| maskable_ppo + HR | 1 | `results/train/r0/model.zip` | not chosen on the '
            'validation set | - | - |') in text


def test_a_choice_pooled_over_validation_sets_shows_each_set():
    from hydro_nav_policy.tables import validation_sets

    assert validation_sets({'SR': 0.6, 'episodes': 100}) == ''
    assert validation_sets({'SR': 0.6, 'episodes': 100, 'sets': {
        'val': {'SR': 0.65, 'episodes': 60}, 'val_layout': {'SR': 0.525, 'episodes': 40}}}) == (
        ' (val 0.650 of 60, val_layout 0.525 of 40)')


def test_table_one_says_how_many_episodes_each_row_is_over(tmp_path):
    (tmp_path / 'b.json').write_text(json.dumps({
        'command': 'evaluate.py ...', 'git_revision': 'abc', 'config': {'set': 'test'},
        'method': {'baseline': 'orca'},
        'aggregate': {'all': {**agg(0.5), 'episodes': 200}, 'env=2': agg(0.5)},
        'episodes': []}))
    runs, _ = load([tmp_path / 'b.json'], tmp_path)
    assert '| 0.500 | 1 | 200 |' in write_tables(runs, [], tmp_path / 't').text


def test_a_model_cloned_with_dagger_is_labelled_so(tmp_path):
    for name, warm in (('m', {}), ('e', {'holdout': 0.15, 'patience': 5})):
        (tmp_path / name).mkdir()
        (tmp_path / name / 'model.json').write_text(json.dumps({'warm_start': {
            'expert': 'local_planner', 'dagger_rounds': 2, **warm}}))
        (tmp_path / f'{name}.json').write_text(json.dumps({
            'command': 'evaluate.py ...', 'git_revision': 'abc', 'config': {'set': 'test'},
            'method': {'algorithm': 'maskable_ppo', 'seed': 0, 'hydro_regularization': True,
                       'terms': {}, 'warm_start': 'local_planner', 'rl_timesteps': 10,
                       'model': f'{name}/model.zip'},
            'aggregate': {'all': agg(0.5), 'env=2': agg(0.5)}, 'episodes': []}))
    runs, _ = load([tmp_path / 'm.json', tmp_path / 'e.json'], tmp_path)
    text = write_tables(runs, [], tmp_path / 't', root=tmp_path).text
    # the early-stopped cloning is a row of its own, not a second seed of the other
    assert '| maskable_ppo + BC(local_planner) + DAgger | yes |' in text
    assert '| maskable_ppo + BC(local_planner) + DAgger early-stopped | yes |' in text


def test_a_model_acting_by_seeded_draws_is_a_row_of_its_own_and_its_choice_is_found(tmp_path):
    model = 'results/train/r0/model.zip'
    (tmp_path / 'results/train/r0').mkdir(parents=True)
    (tmp_path / model).write_text('zip')
    (tmp_path / 'results/train/r0/selection.json').write_text(json.dumps({
        'rule': 'highest validation SR, ties: highest AR', 'chosen': f'{model} sampled(0)',
        'candidates': {model: {'SR': 0.4, 'AR': 1.0, 'episodes': 20, 'model': model},
                       f'{model} sampled(0)': {'SR': 0.6, 'AR': 2.0, 'episodes': 20,
                                               'model': model, 'sample_seed': 0}}}))
    method = {'algorithm': 'maskable_ppo', 'seed': 0, 'hydro_regularization': True,
              'terms': {}, 'model': model}
    for name, m in (('mode.json', method), ('drawn.json', dict(method, sample_seed=0))):
        (tmp_path / name).write_text(json.dumps({
            'command': 'evaluate.py ...', 'git_revision': 'abc', 'config': {'set': 'test'},
            'method': m, 'aggregate': {'all': agg(0.5), 'env=2': agg(0.5)}, 'episodes': []}))
    runs, _ = load([tmp_path / 'mode.json', tmp_path / 'drawn.json'], tmp_path)
    text = write_tables(runs, [], tmp_path / 't', root=tmp_path).text
    assert '| maskable_ppo | yes |' in text and '| maskable_ppo, sampled(0) | yes |' in text
    assert (f'| maskable_ppo, sampled(0) + HR | 0 | `{model}` | highest validation SR, ties: '
            'highest AR (`results/train/r0/selection.json`) | 0.600 of 20 | 2 (2) |') in text
    assert ('| maskable_ppo + HR | 0 | `results/train/r0/model.zip` | not chosen on the '
            'validation set | - | - |') in text


def test_crossings_and_ethucy_get_a_table_of_their_own(tmp_path):
    for name, env, sr in (('a.json', {'react_to_agent': True}, 1.0),
                          ('b.json', {'react_to_agent': False}, 0.5)):
        (tmp_path / name).write_text(json.dumps({
            'command': 'evaluate.py ...', 'git_revision': 'abc',
            'config': {'set': 'circle', 'env': env}, 'method': {'baseline': 'orca'},
            'aggregate': {'all': {**agg(sr), 'episodes': 40}, 'density=5': agg(sr),
                          'density=20': agg(sr / 2)}, 'episodes': []}))
    runs, _ = load([tmp_path / 'a.json', tmp_path / 'b.json'], tmp_path)
    text = write_tables(runs, [], tmp_path / 't').text
    assert '| method | SR | SR 5 people | SR 20 people | episodes |' in text
    assert '| orca | 1.000 | 1.00 | 0.50 | 40 |' in text
    assert '| orca (robot unseen) | 0.500 | 0.50 | 0.25 | 40 |' in text


def test_the_encoder_table_reports_the_classes_a_policy_must_see(tmp_path):
    def metrics(**iou):
        return {'pixel_accuracy': 0.9, 'mean_iou': 0.8, 'iou': {'road': 0.99, **iou}}

    pretrain = {'command': 'python scripts/pretrain_encoder.py', 'git_revision': 'abcdef1234567',
                'sensors': {'fpv': metrics(pedestrian=0.9, vehicle=0.8, obstacle=0.61),
                            'bev': metrics(pedestrian=0.59, vehicle=0.8, obstacle=0.7, goal=0.7)}}
    text = encoder_table([('results/encoder/pretrain.json', pretrain)])
    rows = [line for line in text.splitlines() if line.startswith('| `')]
    assert rows == [
        '| `results/encoder/pretrain.json` | fpv | 0.900 | 0.800 | 0.900 | 0.800 | 0.610 | '
        'not drawn | yes |',
        '| `results/encoder/pretrain.json` | bev | 0.900 | 0.800 | 0.590 | 0.800 | 0.700 | '
        '0.700 | no |']
    assert '(git abcdef123456)' in text
    tables = write_tables([], [], tmp_path, encoders=[('p.json', pretrain)])
    assert '# Semantic encoders: held-out IoU' in tables.text
    assert '# Semantic encoders' not in write_tables([], [], tmp_path / 'none').text


def test_models_on_another_encoder_set_are_a_method_of_their_own(tmp_path):
    """Two runs of one recipe, one on the shipped encoders and one on an older set (their
    run folders link to the files), are two rows, not two seeds of one."""
    models = tmp_path / 'models'
    models.mkdir()
    for name in ('encoder_bev.pt', 'encoder_bev_12class_r64.pt'):
        (models / name).write_bytes(b'')
    paths = []
    for run, target in (('new', 'encoder_bev.pt'), ('old', 'encoder_bev_12class_r64.pt')):
        (tmp_path / run / 'encoders').mkdir(parents=True)
        (tmp_path / run / 'encoders' / 'bev.pt').symlink_to(models / target)
        path = tmp_path / f'{run}.json'
        path.write_text(json.dumps({
            'command': 'evaluate.py ...', 'git_revision': 'abc123',
            'config': {'set': 'test', 'env': {'bev_encoder': f'{run}/encoders/bev.pt'}},
            'method': {'model': f'{run}/model.zip', 'algorithm': 'ppo',
                       'hydro_regularization': True, 'seed': 0},
            'aggregate': {'all': agg(0.5), 'env=2': agg(0.5)}, 'episodes': []}))
        paths.append(path)
    runs, _ = load(paths, tmp_path)
    text = write_tables(runs, [], tmp_path / 'tables').text
    assert '| ppo | yes | 0.50 |' in text and '| ppo [12class_r64 encoders] | yes | 0.50 |' in text
    assert '| ppo | yes | 0.50 | 10.0 | 50.0 | - | - | - | 0.500 | 1 |' in text  # one seed each


def test_an_algorithm_of_either_action_space_is_a_method_per_space(tmp_path):
    """PPO in the discrete action space (its results file says which) and in the continuous
    one are two rows; an algorithm of one space only (no ``action_space``) is unlabelled."""
    paths = []
    for k, (algo, space) in enumerate((('ppo', 'discrete'), ('ppo', 'continuous'),
                                       ('maskable_ppo', None))):
        method = {'model': f'm{k}/model.zip', 'algorithm': algo, 'hydro_regularization': True,
                  'seed': 0, **({'action_space': space} if space else {})}
        paths.append(tmp_path / f'{k}.json')
        write(paths[-1], 'test', method, {'all': agg(0.2 + 0.1 * k)})
    text = make(paths, [], tmp_path / 'tables').text
    assert '| ppo [discrete actions] | yes |' in text and '| maskable_ppo | yes |' in text
    assert '| ppo [continuous actions] | yes |' in text


def test_a_model_trained_on_another_scenario_set_or_longer_is_a_method_of_its_own(tmp_path):
    """A run trained on ``train_mix`` (its sidecar's env says) is labelled so, a row beside
    the run of the paper's training set; a sidecar that names no set is the training set. A
    run that trained another's final model on (``continue_from``) is a row of its own."""
    paths = []
    for name, scenario_set, source in (('road', 'train', None), ('mix', 'train_mix', None),
                                       ('old', None, None), ('on', 'train', 'road/model.zip')):
        (tmp_path / name).mkdir()
        env = {} if scenario_set is None else {'scenario_set': scenario_set}
        (tmp_path / name / 'model.json').write_text(json.dumps(
            {'algorithm': 'maskable_ppo', 'env': env, 'continue_from': source}))
        paths.append(tmp_path / f'{name}.json')
        write(paths[-1], 'test', {'model': f'{name}/model.zip', 'algorithm': 'maskable_ppo',
                                  'hydro_regularization': True, 'seed': 0}, {'all': agg(0.5)})
    loaded, _ = load(paths, tmp_path)
    names = {Path(r['method']['model']).parent.name: method_key(r)[1] for r in loaded}
    assert names == {'road': 'maskable_ppo', 'mix': 'maskable_ppo [trained on train_mix]',
                     'old': 'maskable_ppo', 'on': 'maskable_ppo, RL continued'}


def test_a_run_adopting_its_own_recipes_weights_is_rl_again_not_another_seed(tmp_path):
    """A run that adopted (``--warm-from``) a run of its algorithm and regularizer is the
    recipe's RL again (a row of its own); one with a term off, or another algorithm, is not."""
    full = {'enabled': True, 'use_trans': True}
    (tmp_path / 'src').mkdir()
    (tmp_path / 'src' / 'imitation.json').write_text(json.dumps(
        {'algorithm': 'maskable_ppo', 'regularization': full}))
    runs = {'own': ('maskable_ppo', None, full), 'again': ('maskable_ppo', 'src', full),
            'ablated': ('maskable_ppo', 'src', {**full, 'use_trans': False}),
            'ppo': ('ppo', 'src', full), 'gone': ('maskable_ppo', 'nowhere', full)}
    paths = []
    for name, (algo, source, reg) in runs.items():
        (tmp_path / name).mkdir()
        (tmp_path / name / 'model.json').write_text(json.dumps(
            {'algorithm': algo, 'warm_from': source, 'regularization': reg,
             'warm_start': {'expert': 'local_planner'}}))
        paths.append(tmp_path / f'{name}.json')
        write(paths[-1], 'test', {'model': f'{name}/model.zip', 'algorithm': algo,
                                  'hydro_regularization': True, 'seed': 0}, {'all': agg(0.5)})
    loaded, _ = load(paths, tmp_path)
    names = {Path(r['method']['model']).parent.name: method_key(r)[1] for r in loaded}
    assert names == {'own': 'maskable_ppo', 'again': 'maskable_ppo, RL again',
                     'ablated': 'maskable_ppo', 'ppo': 'ppo', 'gone': 'maskable_ppo'}
    # the adopted weights themselves, before any RL, are the source's imitation, not RL again
    before = tmp_path / 'again_imitation.json'
    write(before, 'test', {'model': 'again/model.zip', 'algorithm': 'maskable_ppo',
                           'hydro_regularization': True, 'seed': 0, 'warm_start': 'local_planner',
                           'rl_timesteps': 0}, {'all': agg(0.5)})
    (key,), _ = load([before], tmp_path)
    assert method_key(key) == ('imitation', 'maskable_ppo BC(local_planner)', None, None)


def test_readme_blocks_are_filled_from_the_sections_and_an_unknown_one_is_refused():
    text = ('intro\n<!-- make_tables: paired -->\n| old | 0.99 |\n<!-- /make_tables -->\nmid\n'
            '<!-- make_tables: hr_change -->\n<!-- /make_tables -->\nend\n')
    filled = fill_blocks(text, {'paired': '| new | 0.50 |', 'hr_change': ''})
    assert filled == ('intro\n<!-- make_tables: paired -->\n| new | 0.50 |\n<!-- /make_tables -->'
                      '\nmid\n<!-- make_tables: hr_change -->\n(none yet)\n<!-- /make_tables -->'
                      '\nend\n')
    assert fill_blocks(filled, {'paired': '| new | 0.50 |', 'hr_change': ''}) == filled
    with pytest.raises(ValueError, match=r"unknown make_tables block\(s\) \['table_9'\]"):
        fill_blocks('<!-- make_tables: table_9 -->\n<!-- /make_tables -->', {'paired': ''})
    with pytest.raises(ValueError, match='without its end marker'):
        fill_blocks('<!-- make_tables: paired -->\n| old |\n', {'paired': ''})


def test_an_experiments_summary_is_a_block_named_by_its_folder(tmp_path):
    (tmp_path / 'rbc').mkdir()
    (tmp_path / 'rbc' / 'summary.md').write_text('| env | share |\n|---|---|\n| 1 | 50% |\n')
    (tmp_path / 'rbc_empty').mkdir()
    assert experiment_summaries([tmp_path / 'rbc', tmp_path / 'rbc_empty']) == {
        'rbc': '| env | share |\n|---|---|\n| 1 | 50% |'}
    assert with_summaries({'table_two': 't2'}, {'rbc': 's'}) == {'table_two': 't2', 'rbc': 's'}
    with pytest.raises(ValueError, match=r"results folder\(s\) \['table_two'\] have the name"):
        with_summaries({'table_two': 't2'}, {'table_two': 'a summary'})


def test_the_main_job_table_says_how_each_episode_ended():
    bag = {'config': {'bag': 'runs/x/bag'}, 'episodes': [
        {'outcome': 'success', 'success': True}, {'outcome': 'timeout', 'success': False}]}
    inproc = {'config': {'set': 'scenario'}, 'episodes': [{'outcome': 'success', 'success': True}]}
    table = launch_table([('results/launch/a.json', bag), ('results/launch/b.json', inproc)])
    assert table.splitlines()[2:] == [
        '| `results/launch/a.json` | the bag | 2 | 1 | 0.50 | success, timeout |',
        '| `results/launch/b.json` | an in-process run | 1 | 1 | 1.00 | success |']
    assert launch_table([]) == ''



def test_a_model_swept_again_on_another_host_is_one_table_two_row_not_two_seeds(tmp_path):
    terms = {'trans': True, 'deform': True, 'rotate': True, 'posture': True}
    method = {'algorithm': 'maskable_ppo', 'hydro_regularization': True, 'seed': 0,
              'terms': terms, 'model': 'results/train/run/model.zip'}
    for name, when, sr in (('old_host', '2026-01-01T00:00:00Z', 0.2),
                           ('new_host', '2026-02-01T00:00:00Z', 0.6)):
        (tmp_path / f'{name}.json').write_text(json.dumps({
            'command': 'evaluate.py ...', 'git_revision': 'abc123', 'created_utc': when,
            'config': {'set': 'density_test'}, 'method': method,
            'aggregate': {'all': agg(sr), 'density=1.0': agg(sr)}, 'episodes': []}))
    ablated = {**method, 'terms': {**terms, 'rotate': False}, 'model': 'other/model.zip'}
    write(tmp_path / 'no_rotate.json', 'density_test', ablated,
          {'all': agg(0.4), 'density=1.0': agg(0.4)})
    text = make(sorted(tmp_path.glob('*.json')), [], tmp_path / 'tables').text
    assert '| maskable_ppo | ✓ | ✓ | ✓ | ✓ | - | 0.60 |' in text  # the newest, no ± of two
    assert '| maskable_ppo | ✓ | ✓ | ✗ | ✓ | - | 0.40 |' in text


def test_fig_six_draws_a_method_in_one_colour_in_both_panels():
    def sweep(name, scenario_set, method):
        return {'path': name, 'config': {'set': scenario_set}, 'episodes': [], 'method': method,
                'aggregate': {'all': agg(0.5), 'density=0.5': agg(0.5), 'density=1.0': agg(0.6)}}

    model = {'algorithm': 'maskable_ppo', 'hydro_regularization': True, 'seed': 0, 'terms': {}}
    runs = [sweep('a', 'density_train', model), sweep('b', 'density_test', model),
            sweep('c', 'density_test', {'baseline': 'aaa_first_by_name'})]  # only on one panel
    fig = density_figure(runs)
    colour = {ax.get_title(): {c.get_label(): c.lines[0].get_color() for c in ax.containers}
              for ax in fig.axes}
    train, test = colour['training set (Env 1)'], colour['test set (Env 2, 3)']
    assert train['maskable_ppo + HR'] == test['maskable_ppo + HR'] != test['aaa_first_by_name']
    assert density_figure([sweep('d', 'test', model)]) is None
