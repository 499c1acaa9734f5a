"""Metrics against hand-worked episodes."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from hydro_msgs_py.data import Outcome
from hydro_nav_policy.metrics import EpisodeTrace, aggregate, clearances, episode_metrics


def straight_trace(steps: int, outcome: Outcome, speed: float = 1.0, dt: float = 0.1,
                   ped_at: tuple[float, float] | None = None) -> EpisodeTrace:
    xy = np.stack([np.arange(steps + 1) * speed * dt, np.zeros(steps + 1)], axis=1)
    peds = [np.array([ped_at]) if ped_at else np.zeros((0, 2))] * (steps + 1)
    halves = [np.array([0.25]) if ped_at else np.zeros(0)] * (steps + 1)
    return EpisodeTrace(dt=dt, agent_xy=xy, agent_half_width=0.25,
                        rewards=np.full(steps, -0.1), outcome=outcome,
                        ped_xy=peds, ped_half_width=halves)


def test_straight_episode_by_hand():
    m = episode_metrics(straight_trace(10, Outcome.SUCCESS))
    assert m.success and m.steps == 10
    assert m.ret == pytest.approx(-1.0)
    assert m.path_length == pytest.approx(1.0)
    assert m.mean_jerk == pytest.approx(0.0, abs=1e-9)
    assert m.min_clearance == math.inf and m.intrusion_ratio == 0.0


def test_clearance_and_intrusion_by_hand():
    # agent walks x = 0 .. 1.0 along y = 0; a pedestrian stands at (0.5, 0.8):
    # clearance = distance - 0.25 - 0.25; min at x = 0.5: 0.8 - 0.5 = 0.3 < 0.45
    trace = straight_trace(10, Outcome.TIMEOUT, ped_at=(0.5, 0.8))
    clear = clearances(trace)
    assert clear.min() == pytest.approx(0.3)
    expected = np.hypot(np.arange(11) * 0.1 - 0.5, 0.8) - 0.5
    np.testing.assert_allclose(clear, expected)
    m = episode_metrics(trace)
    assert m.min_clearance == pytest.approx(0.3)
    assert m.intrusion_ratio == pytest.approx(np.mean(expected[1:] < 0.45))
    assert m.outcome == 'timeout' and not m.success


def test_jerk_of_a_cubic_path():
    dt = 0.2
    t = np.arange(8) * dt
    xy = np.stack([t**3, np.zeros_like(t)], axis=1)  # x''' = 6 everywhere
    trace = EpisodeTrace(dt=dt, agent_xy=xy, agent_half_width=0.2, rewards=np.zeros(7),
                         outcome=Outcome.SUCCESS, ped_xy=[np.zeros((0, 2))] * 8,
                         ped_half_width=[np.zeros(0)] * 8)
    assert episode_metrics(trace).mean_jerk == pytest.approx(6.0)


def test_seconds_of_an_episode_whose_last_period_ended_early():
    trace = straight_trace(4, Outcome.COLLISION_OTHER, dt=0.3)
    assert episode_metrics(trace).seconds == pytest.approx(1.2)  # T x the period
    early = dataclasses.replace(trace, duration=1.0)  # the last decision ended after 0.1 s
    assert episode_metrics(early).seconds == 1.0 and episode_metrics(early).steps == 4
    with pytest.raises(ValueError, match='duration'):
        dataclasses.replace(trace, duration=1.5)


def test_aggregate_by_hand():
    eps = [episode_metrics(straight_trace(10, Outcome.SUCCESS)),
           episode_metrics(straight_trace(4, Outcome.COLLISION_PEDESTRIAN)),
           episode_metrics(straight_trace(2, Outcome.COLLISION_OTHER)),
           episode_metrics(straight_trace(20, Outcome.TIMEOUT))]
    agg = aggregate(eps)
    assert agg['SR'] == 0.25 and agg['episodes'] == 4
    assert agg['TS'] == pytest.approx(9.0)
    assert agg['TS_success'] == 10
    assert agg['TS_s'] == pytest.approx(0.9) and agg['TS_success_s'] == pytest.approx(1.0)
    assert agg['AR'] == pytest.approx(-0.1 * 36 / 4)
    assert agg['collision_pedestrian_rate'] == agg['collision_other_rate'] == 0.25
    assert agg['timeout_rate'] == 0.25
    assert agg['path_length_success'] == pytest.approx(1.0)
    assert math.isnan(agg['min_clearance'])  # no pedestrian anywhere: no finite clearance


def test_bad_traces_are_rejected():
    with pytest.raises(ValueError, match='dt: must be'):
        EpisodeTrace(dt=0.0, agent_xy=np.zeros((2, 2)), agent_half_width=0.2,
                     rewards=np.zeros(1), outcome=Outcome.SUCCESS,
                     ped_xy=[np.zeros((0, 2))] * 2, ped_half_width=[np.zeros(0)] * 2)
    with pytest.raises(ValueError, match=r'agent_xy: expected shape \(3, 2\)'):
        EpisodeTrace(dt=0.1, agent_xy=np.zeros((2, 2)), agent_half_width=0.2,
                     rewards=np.zeros(2), outcome=Outcome.SUCCESS,
                     ped_xy=[np.zeros((0, 2))] * 3, ped_half_width=[np.zeros(0)] * 3)
    with pytest.raises(ValueError, match='must have ended'):
        straight_trace(3, Outcome.RUNNING)
    with pytest.raises(ValueError, match='no episodes'):
        aggregate([])


def test_a_checkpoint_is_chosen_by_validation_sr_then_return():
    from hydro_nav_policy.evaluation import choose_checkpoint

    candidates = {'a': {'SR': 0.3, 'AR': 14.0}, 'b': {'SR': 0.3, 'AR': 9.0},
                  'c': {'SR': 0.25, 'AR': 40.0}}
    assert choose_checkpoint(candidates) == 'a'
    assert choose_checkpoint({**candidates, 'd': {'SR': 0.35, 'AR': -5.0}}) == 'd'
    with pytest.raises(ValueError, match='no finite SR'):
        choose_checkpoint({'e': {'SR': float('nan'), 'AR': 0.0}})
    with pytest.raises(ValueError, match='no candidates'):
        choose_checkpoint({})


def test_hit_counts_tally_what_episodes_ended_against():
    from hydro_nav_policy.evaluation import hit_counts

    rows = [{'hit': 'vehicle'}, {'hit': None}, {'hit': 'road'}, {'hit': 'vehicle'}, {}]
    assert hit_counts(rows) == {'vehicle': 2, 'road': 1}
    assert list(hit_counts(rows)) == ['vehicle', 'road'] and hit_counts([]) == {}


def test_validation_pools_a_models_sets_by_episodes_and_refuses_unequal_sets():
    from hydro_nav_policy.evaluation import pool_validation

    pooled = pool_validation([
        ('a', 'val', {'SR': 0.5, 'AR': 10.0, 'episodes': 60}),
        ('a', 'val_layout', {'SR': 0.25, 'AR': -10.0, 'episodes': 40}),
        ('b', 'val_layout', {'SR': 0.5, 'AR': 0.0, 'episodes': 40}),
        ('b', 'val', {'SR': 0.5, 'AR': 0.0, 'episodes': 60})])
    assert pooled['a']['SR'] == pytest.approx(0.4) and pooled['a']['AR'] == pytest.approx(2.0)
    assert pooled['a']['episodes'] == 100 and pooled['b']['SR'] == pytest.approx(0.5)
    assert pooled['a']['sets']['val_layout']['SR'] == 0.25
    with pytest.raises(ValueError, match=r"b was evaluated on sets \['val'\], another "
                                         r"candidate on \['val', 'val_layout'\]"):
        pool_validation([('a', 'val', {'SR': 0.5, 'AR': 1.0, 'episodes': 6}),
                         ('a', 'val_layout', {'SR': 0.5, 'AR': 1.0, 'episodes': 4}),
                         ('b', 'val', {'SR': 0.5, 'AR': 1.0, 'episodes': 6})])
    with pytest.raises(ValueError, match="a has two results on set 'val'"):
        pool_validation([('a', 'val', {'SR': 0.5, 'AR': 1.0, 'episodes': 6})] * 2)
