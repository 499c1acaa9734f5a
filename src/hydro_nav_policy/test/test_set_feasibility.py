"""Every cell of every named scenario set is feasible (core.feasibility), none skipped but
a set whose data is missing."""

from __future__ import annotations

from hydro_msgs_py.params import project_path
from hydro_nav_policy import set_feasibility, splits
from hydro_nav_policy.splits import SPLIT_NAMES


def test_every_cell_of_every_set_is_feasible():
    report = set_feasibility.check_sets()
    ethucy_data = any(project_path(splits.ETHUCY_DIR).glob('*.txt'))
    for name in SPLIT_NAMES:
        s = report['sets'][name]
        if name == 'ethucy' and not ethucy_data:
            assert s['status'] == 'skipped' and s['infeasible'] is None
            continue
        assert s['status'] == 'checked', name
        assert len(s['cells']) == len({spec.cell for spec in splits.split(name, 1)})
        bad = [(c['cell'], c['reasons']) for c in s['cells'] if not c['ok']]
        assert not bad, bad
    assert report['summary']['infeasible'] == 0
    assert report['summary']['cells'] == sum(
        len(s['cells']) for s in report['sets'].values() if s['status'] == 'checked')
    assert 'ethucy' in set_feasibility.table(report)


def test_a_set_without_its_data_is_skipped_not_passed(monkeypatch, tmp_path):
    monkeypatch.setattr(splits, 'ETHUCY_DIR', tmp_path)
    report = set_feasibility.check_sets(('ethucy', 'circle'))
    assert report['sets']['ethucy']['status'] == 'skipped'
    assert report['summary']['skipped_sets'] == ['ethucy']
    assert report['summary']['cells'] == 3  # circle's n5, n10, n20 only
    assert 'SKIPPED' in set_feasibility.table(report)


def test_an_infeasible_cell_is_counted():
    report = set_feasibility.check_sets(('circle',), v_star=0.1)  # 8 m route, L 25 s < 240 s
    assert report['summary']['infeasible'] == 3
    assert all('time limit' in c['reasons'][0] for c in report['sets']['circle']['cells'])
