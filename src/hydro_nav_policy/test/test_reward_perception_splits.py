"""Eq. 2 by hand, perception from two frames by hand, and the fixed scenario sets."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hydro_msgs_py.data import AgentOdometry, PedestrianSet
from hydro_nav_policy.perception import perception_from_frames
from hydro_nav_policy.reward import RewardConfig, step_reward
from hydro_nav_policy.splits import split

CFG = RewardConfig()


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
    assert step_reward(CFG, collision, success, speed, 5.0, 4.9) == pytest.approx(expected)


def test_progress_term_is_potential_based_and_off_by_default():
    cfg = RewardConfig(progress_weight=2.0)
    assert step_reward(cfg, None, False, 1.0, 5.0, 4.9) == pytest.approx(0.2)
    assert step_reward(CFG, None, False, 1.0, 5.0, 4.9) == 0.0


def test_bad_reward_config_names_the_key():
    with pytest.raises(ValueError, match=r'reward.alpha: 0.5 is outside the allowed range'):
        RewardConfig(alpha=0.5)
    with pytest.raises(ValueError, match=r'reward.v_star'):
        RewardConfig(v_star=0.0)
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


def test_the_paper_splits_have_the_paper_sizes_and_fixed_unique_seeds():
    assert len(split('train')) == 1 * 5 * 4 * 100
    assert len(split('test')) == 2 * 5 * 1 * 100
    assert len(split('density_test', per_cell=3)) == 2 * 5 * 5 * 3
    for name in ('train', 'test'):
        seeds = [s.seed for s in split(name)]
        assert len(set(seeds)) == len(seeds)
        assert seeds == [s.seed for s in split(name)]
    assert {s.cell for s in split('test', per_cell=1)} == {
        f'env{e}/{p}/rho1.5' for e in (2, 3) for p in ('SI', 'USI', 'RAB', 'LANE', 'EOA')}
    assert len(split('ethucy', per_cell=2)) == 6
    with pytest.raises(ValueError, match='unknown scenario set'):
        split('valid')
    with pytest.raises(ValueError, match=r'per_cell: must be an integer in \[1, 100\]'):
        split('test', per_cell=0)
