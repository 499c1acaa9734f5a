"""Eq. 2 by hand, the default reward profile's property over random and adversarial
episodes, perception from two frames by hand, and the fixed scenario sets."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hydro_crowd_sim.core.reward import EpisodeBounds, RewardConfig, step_reward, terminal_rewards
from hydro_msgs_py.data import AgentOdometry, PedestrianSet
from hydro_nav_policy.perception import perception_from_frames, track_yaw_rates
from hydro_nav_policy.splits import ScenarioSpec, seeded_run, split

CFG = RewardConfig(profile='paper')
BOUNDS = EpisodeBounds(time_limit=60.0, route_length=40.0, dt=0.1)


@pytest.mark.parametrize(('collision', 'success', 'speed', 'expected'), [
    ('pedestrian', False, 1.0, -2.0),
    ('other', False, 1.0, -0.5),
    (None, True, 1.0, 100.0),
    (None, False, 1.0, 0.0),  # at v*
    (None, False, 1.15, 0.0),  # inside the tolerance
    (None, False, 0.4, -0.1 * 0.6),  # too slow
    (None, False, 1.5, -0.1 * 0.5),  # too fast
])
def test_eq2_by_hand(collision, success, speed, expected):
    assert step_reward(CFG, collision, success, speed, 4.9, 5.0, BOUNDS) == pytest.approx(expected)


def test_progress_term_is_potential_based_and_off_by_default():
    cfg = RewardConfig(profile='paper', progress_weight=2.0)
    assert step_reward(cfg, None, False, 1.0, 4.9, 5.0, BOUNDS) == pytest.approx(0.2)
    assert step_reward(CFG, None, False, 1.0, 4.9, 5.0, BOUNDS) == 0.0


def episode_return(cfg: RewardConfig, bounds: EpisodeBounds, speeds: np.ndarray,
                   progress: np.ndarray, end: str) -> float:
    """The return of an episode of len(speeds) steps, progress (len + 1) along the route,
    ending in ``end`` ('success', 'pedestrian', 'other', 'timeout')."""
    n = len(speeds)
    total = 0.0
    for k in range(n):
        last = k == n - 1
        collision = end if last and end in ('pedestrian', 'other') else None
        total += step_reward(cfg, collision, last and end == 'success', float(speeds[k]),
                             float(progress[k]), float(progress[k + 1]), bounds)
    return total


def random_episodes(rng: np.random.Generator, bounds: EpisodeBounds, count: int):
    """(speeds, progress, end) of random and adversarial episodes within ``bounds``: the
    adversarial ones take every per-step term to its bound (no speed penalty, all progress in
    one step, or every step at the worst speed and all progress lost)."""
    steps = int(np.ceil(bounds.time_limit / bounds.dt))
    r = bounds.route_length
    for k in range(count):
        n = int(rng.integers(1, steps + 1))
        end = ('success', 'pedestrian', 'other', 'timeout')[k % 4]
        if end == 'timeout':
            n = steps
        kind = k % 3
        if kind == 0:  # random
            speeds = rng.uniform(0.0, 3.0, n)
            progress = rng.uniform(0.0, r, n + 1)
        elif kind == 1:  # best per-step terms: at v*, all of the route gained at once
            speeds = np.full(n, 1.0)
            progress = np.full(n + 1, r)
            progress[0] = 0.0
        else:  # worst: every step far too fast, the whole route lost
            speeds = np.full(n, 10.0)
            progress = np.zeros(n + 1)
            progress[0] = r
        yield speeds, progress, end


@pytest.mark.parametrize('dt', [0.1, 0.3])
@pytest.mark.parametrize(('time_limit', 'route_length', 'weight'),
                         [(60.0, 40.0, 1.0), (20.0, 63.0, 3.0), (100.0, 5.0, 0.0)])
def test_default_profile_never_prefers_a_crash(dt, time_limit, route_length, weight):
    """Any collision returns less than standing still until the time limit; any success more
    than any failure (random and adversarial episodes)."""
    cfg = RewardConfig(progress_weight=weight)
    bounds = EpisodeBounds(time_limit, route_length, dt)
    steps = int(np.ceil(time_limit / dt))
    stand = episode_return(cfg, bounds, np.zeros(steps), np.zeros(steps + 1), 'timeout')
    returns = {'success': [], 'failure': []}
    for speeds, progress, end in random_episodes(np.random.default_rng(0), bounds, 240):
        g = episode_return(cfg, bounds, speeds, progress, end)
        if end in ('pedestrian', 'other'):
            assert g < stand, (end, g, stand)
        returns['success' if end == 'success' else 'failure'].append(g)
    assert min(returns['success']) > max(returns['failure'])


def test_the_paper_profile_prefers_a_crash_to_waiting():
    """Why the default exists: under Eq. 2 waiting at a kerb for 10 s costs more than walking
    into a wall (the property the default profile's test proves fails here)."""
    bounds = EpisodeBounds(60.0, 40.0, 0.1)
    stand = episode_return(CFG, bounds, np.zeros(600), np.zeros(601), 'timeout')
    crash = episode_return(CFG, bounds, np.ones(5), np.zeros(6), 'other')
    assert crash > stand


def test_default_totals_do_not_depend_on_the_step_duration():
    """The same motion at dt 0.1 and 0.3: the same speed and progress totals."""
    cfg = RewardConfig(progress_weight=1.0)
    totals = []
    for dt in (0.1, 0.3):
        n = round(6.0 / dt)
        bounds = EpisodeBounds(60.0, 40.0, dt)
        totals.append(episode_return(cfg, bounds, np.full(n, 0.5),
                                     np.linspace(0.0, 3.0, n + 1), 'timeout'))
    assert totals[0] == pytest.approx(totals[1])
    assert totals[0] == pytest.approx(-0.1 * 0.5 * 6.0 + 3.0)


def test_default_terminal_rewards_by_hand():
    cfg = RewardConfig(progress_weight=1.0, margin=1.0)
    win, ped, other = terminal_rewards(cfg, EpisodeBounds(60.0, 40.0, 0.1))
    p = 0.1 * 1.0 * 60.1
    assert (win, ped, other) == pytest.approx((p + 80.0 + 1.0, -(p + 40.0 + 2.0),
                                               -(p + 40.0 + 1.0)))


def test_bad_reward_config_names_the_key():
    with pytest.raises(ValueError, match=r'reward.alpha: 0.5 is outside the allowed range'):
        RewardConfig(alpha=0.5)
    with pytest.raises(ValueError, match=r'reward.v_star'):
        RewardConfig(v_star=0.0)
    with pytest.raises(ValueError, match=r"reward.profile: 'fancy' is not one of"):
        RewardConfig(profile='fancy')
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['beta'\]"):
        RewardConfig.from_dict({'beta': 1})


def peds(stamp, ids, xy, yaw):
    n = len(ids)
    return PedestrianSet(stamp_ns=stamp, track_id=np.array(ids), position=np.array(xy, float),
                         yaw=np.array(yaw, float), box=np.tile([0.3, 0.5, 1.7], (n, 1)))


def test_perception_from_two_frames_by_hand():
    # agent at (1, 1) facing +y (yaw 90 deg); pedestrian 7 walks from (1, 2.9) to (1, 3) in 0.1 s
    odom = AgentOdometry(stamp_ns=0, position=np.array([1.0, 1.0]), yaw=math.pi / 2,
                         velocity=np.array([0.5, 0.0]), yaw_rate=0.2)
    prev = peds(0, [7, 9], [[1.0, 2.9], [50.0, 50.0]], [0.0, 0.0])
    cur = peds(1, [3, 7], [[-5.0, 1.0], [1.0, 3.0]], [0.0, math.pi / 2])
    p = perception_from_frames(prev, cur, odom, np.array([0.3, 0.5, 1.6]),
                               np.array([0.32, 0.48, 1.6]), dt=0.1, max_range=8.0)
    # pedestrian 7 is 2 m straight ahead, moving ahead at 1 m/s, facing like the agent
    np.testing.assert_allclose(p.ped_position[1], [2.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(p.ped_velocity[1], [1.0, 0.0], atol=1e-9)
    assert p.ped_rel_yaw[1] == pytest.approx(0.0, abs=1e-12)
    # pedestrian 3 is new (no velocity) and 6 m to the agent's right, facing 90 deg to its right
    np.testing.assert_allclose(p.ped_position[0], [0.0, 6.0], atol=1e-12)
    np.testing.assert_allclose(p.ped_velocity[0], [0.0, 0.0])
    assert p.ped_rel_yaw[0] == pytest.approx(-math.pi / 2)
    assert p.ped_mask.tolist() == [True, True]
    np.testing.assert_array_equal(p.agent_velocity, [0.5, 0.0, 0.0])
    far = perception_from_frames(None, cur, odom, p.agent_box_prev, p.agent_box, 0.1, 3.0)
    assert far.ped_mask.tolist() == [False, True]
    with pytest.raises(ValueError, match='dt: must be > 0'):
        perception_from_frames(None, cur, odom, p.agent_box_prev, p.agent_box, 0.0)


def test_perception_of_the_same_people_in_the_same_rows_equals_matching_by_id():
    rng = np.random.default_rng(1)
    odom = AgentOdometry(stamp_ns=0, position=np.array([1.0, 1.0]), yaw=0.3,
                         velocity=np.array([0.5, 0.0]), yaw_rate=0.2)
    ids = [4, 2, 9, 7]
    prev = peds(0, ids, rng.uniform(-5, 5, (4, 2)), [0.0] * 4)
    cur = peds(1, ids, prev.position + rng.normal(0, 0.1, (4, 2)), [0.1] * 4)
    same = perception_from_frames(prev, cur, odom, np.ones(3), np.ones(3), 0.1)
    # the same frames with one row swapped: velocities found through the track ids
    order = [1, 0, 2, 3]
    swapped = peds(0, np.array(ids)[order], prev.position[order], [0.0] * 4)
    matched = perception_from_frames(swapped, cur, odom, np.ones(3), np.ones(3), 0.1)
    np.testing.assert_array_equal(same.ped_velocity, matched.ped_velocity)
    assert np.abs(same.ped_velocity).max() > 0


def test_yaw_rates_of_tracks_matched_by_id_wrap_across_pi():
    prev = peds(0, [3, 5], [[0.0, 0.0], [1.0, 0.0]], [3.1, 0.0])
    cur = peds(1, [5, 8, 3], [[1.0, 0.0], [2.0, 0.0], [0.0, 0.0]], [0.05, 1.0, -3.1])
    # 5 turned 0.05 rad in 0.1 s; 3 turned from 3.1 to -3.1 rad, 0.083 rad through pi; 8 new
    np.testing.assert_allclose(track_yaw_rates(prev, cur, 0.1),
                               [0.5, 0.0, (2 * math.pi - 6.2) / 0.1], atol=1e-9)
    assert (track_yaw_rates(None, cur, 0.1) == 0).all()
    with pytest.raises(ValueError, match='dt: must be > 0'):
        track_yaw_rates(prev, cur, 0.0)


def test_the_mixed_training_set_is_train_and_open_crossings_none_of_them_tested_on():
    mix, road = split('train_mix'), split('train')
    assert mix[:len(road)] == road  # the road entries are train's, the same seeds
    crossings = mix[len(road):]
    assert len(crossings) == 2 * 3 * 100
    assert {s.cell for s in crossings} == {s.cell for s in split('circle') + split('square')}
    val = split('val_open')
    assert {s.cell for s in val} == {s.cell for s in crossings}
    seeds = [{s.seed for s in specs} for specs in
             (crossings, val, split('circle') + split('square'))]
    assert [len(x) for x in seeds] == [600, 600, 600]
    assert not (seeds[0] & seeds[1] or seeds[0] & seeds[2] or seeds[1] & seeds[2])
    assert len(split('train_mix', per_cell=2)) == (5 * 4 + 2 * 3) * 2


def test_the_paper_splits_have_the_paper_sizes_and_fixed_unique_seeds():
    assert len(split('train')) == 1 * 5 * 4 * 100
    assert len(split('test')) == 2 * 5 * 1 * 100
    assert len(split('density_test', per_cell=3)) == 2 * 5 * 5 * 3
    assert len(split('val_layout')) == 1 * 5 * 1 * 100
    for name in ('train', 'val', 'val_layout', 'test'):
        seeds = [s.seed for s in split(name)]
        assert len(set(seeds)) == len(seeds)
        assert seeds == [s.seed for s in split(name)]
    # the validation set: the training cells, none of the training entries
    assert {s.cell for s in split('val')} == {s.cell for s in split('train')}
    assert not {s.seed for s in split('val')} & {s.seed for s in split('train')}
    # the layout validation set: a world of its own, at the test density
    assert {s.cell for s in split('val_layout', per_cell=1)} == {
        f'env4/{p}/rho1.5' for p in ('SI', 'USI', 'RAB', 'LANE', 'EOA')}
    assert {s.cell for s in split('test', per_cell=1)} == {
        f'env{e}/{p}/rho1.5' for e in (2, 3) for p in ('SI', 'USI', 'RAB', 'LANE', 'EOA')}
    assert len(split('ethucy', per_cell=2)) == 6
    with pytest.raises(ValueError, match='unknown scenario set'):
        split('valid')
    with pytest.raises(ValueError, match=r'per_cell: must be an integer in \[1, 100\]'):
        split('test', per_cell=0)


def test_a_seeded_run_holds_the_episodes_sim_node_runs_from_its_seed():
    """Episode k of a launch from seed N is the scenario from seed N + k (sim_node's
    ``seed + episode``); a named set's seeds still come from each entry's identity."""
    run = seeded_run(2, 'SI', 1.5, 1000, 5)
    assert [s.seed for s in run] == [1000, 1001, 1002, 1003, 1004]
    assert {s.cell for s in run} == {'env2/SI/rho1.5'}
    entry = split('test', per_cell=1)[0]
    assert entry.seed == ScenarioSpec(entry.split, entry.env, entry.path_type, entry.density,
                                      entry.index).seed != entry.index
    for bad in ((1000, 0), (-1, 5), (2**31 - 3, 5)):
        with pytest.raises(ValueError, match='episodes >= 1'):
            seeded_run(2, 'SI', 1.5, *bad)
