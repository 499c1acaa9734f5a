"""Vehicle action masks (``masks``): a move into an approaching car is rejected, waiting is
kept, bad vehicle values neither crash nor give NaN; the env and the deployed policy use it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hydro_msgs_py.classes import CLASS_ID
from hydro_msgs_py.data import AgentOdometry, SemanticImage, VehicleSet
from hydro_msgs_py.params import project_path
from hydro_nav_policy.actions import ActionMap
from hydro_nav_policy.costmap import footprint_outline, signed_static_distance
from hydro_nav_policy.masks import (
    FrameMasks,
    VehicleMask,
    bev_move_mask,
    boxes_overlap,
    combine_masks,
    nearest_allowed,
    vehicle_contact_times,
    vehicle_move_mask,
)

GRID = ActionMap().grid
AGENT = np.array([0.0, 0.0, 0.0, 0.15, 0.25])  # at the origin, facing +x, 0.3 x 0.5 m
#: a car 2 m ahead on the left, heading -y at 8 m/s: it crosses the agent's path within 0.5 s
CAR = np.array([[2.0, 4.5, -math.pi / 2, 2.25, 0.9]])
CAR_VELOCITY = np.array([[0.0, -8.0]])
STOP = int(np.flatnonzero((GRID == 0).all(axis=1))[0])
FULL_AHEAD = (GRID[:, 0] == GRID[:, 0].max()) & (GRID[:, 1] == 0) & (GRID[:, 2] == 0)
#: a trained MaskablePPO that walks off at the start of the scenario below (the run the
#: shipped policy continued; the shipped one stands there for its first decision)
WALKER = project_path('results/train/mppo_dagger4_es_lp_hr_sfpv_s0/model.zip')
OUTLINE = footprint_outline(0.3, 0.5, 0.0625)  # the robot's box at half a 0.125 m pixel


def test_boxes_overlap_is_the_separating_axis_test():
    a = np.array([0.0, 0.0, 0.0, 1.0, 0.5])
    assert boxes_overlap(a, np.array([1.9, 0.0, 0.0, 1.0, 0.5]))
    assert not boxes_overlap(a, np.array([2.1, 0.0, 0.0, 1.0, 0.5]))
    # rotated 45 degrees: its corner reaches 0.5 * sqrt(2) ~ 0.707 towards a
    assert boxes_overlap(a, np.array([1.6, 0.0, math.pi / 4, 0.5, 0.5]))
    assert not boxes_overlap(a, np.array([1.8, 0.0, math.pi / 4, 0.5, 0.5]))
    # the same test both ways round, broadcast over leading axes
    rng = np.random.default_rng(0)
    b = np.column_stack([rng.uniform(-3, 3, (200, 2)), rng.uniform(-3, 3, 200),
                         rng.uniform(0.1, 1.5, (200, 2))])
    np.testing.assert_array_equal(boxes_overlap(a, b), boxes_overlap(b, a[None]))


def test_a_move_into_an_approaching_car_is_rejected_and_waiting_kept():
    mask = vehicle_move_mask(AGENT, GRID, 0.5, CAR, CAR_VELOCITY, 0.3, 8.0)
    assert mask[STOP]  # the car passes in front of a waiting agent
    assert not mask[FULL_AHEAD].any()  # full speed ahead meets it
    assert mask[GRID[:, 0] <= 0].all()  # standing or backing away never does
    # the same car standing still, or driving away, blocks nothing
    assert vehicle_move_mask(AGENT, GRID, 0.5, CAR, np.zeros((1, 2)), 0.3, 8.0).all()
    assert vehicle_move_mask(AGENT, GRID, 0.5, CAR, -CAR_VELOCITY, 0.3, 8.0).all()
    # out of range, or no look-ahead: nothing masked
    assert vehicle_move_mask(AGENT, GRID, 0.5, CAR, CAR_VELOCITY, 0.3, 1.0).all()
    assert vehicle_move_mask(AGENT, GRID, 0.0, CAR, CAR_VELOCITY, 0.3, 8.0).all()


def test_a_fast_car_cannot_pass_between_two_samples():
    """A car at 30 m/s across the agent's path: sampled finely enough to be caught."""
    car = np.array([[0.0, 8.0, -math.pi / 2, 2.25, 0.9]])
    times = vehicle_contact_times(AGENT, GRID, 0.5, car, np.array([[0.0, -30.0]]), 0.0, 20.0)
    assert 0.15 < times[STOP] < 0.25  # it runs the standing agent over at (8 - 2.5) / 30 s


def test_when_every_move_meets_a_car_the_latest_contacts_are_kept():
    """A car coming head on at 8 m/s, 6 m away: no move is clear within 2 s; backing away
    meets it latest, so only those moves are kept."""
    car = np.array([[6.0, 0.0, math.pi, 2.25, 0.9]])
    args = (AGENT, GRID, 2.0, car, np.array([[-8.0, 0.0]]), 0.3, 30.0)
    times = vehicle_contact_times(*args)
    mask = vehicle_move_mask(*args)
    assert np.isfinite(times).all() and mask.any() and not mask[STOP]
    assert np.all(times[mask] == times.max()) and (GRID[mask, 0] < 0).all()


def test_the_margin_grows_the_car():
    car = np.array([[2.0, 0.0, 0.0, 0.5, 0.5]])  # 2 m ahead, standing
    tight = vehicle_move_mask(AGENT, GRID, 0.5, car, np.zeros((1, 2)), 0.0, 8.0)
    wide = vehicle_move_mask(AGENT, GRID, 0.5, car, np.zeros((1, 2)), 0.7, 8.0)
    assert tight[FULL_AHEAD].all() and not wide[FULL_AHEAD].any()


def test_non_finite_vehicles_give_no_nan_and_no_crash():
    bad = np.vstack([CAR, [np.nan, 1.0, 0.0, 2.0, 1.0], [1.0, 1.0, np.inf, 2.0, 1.0]])
    velocities = np.vstack([CAR_VELOCITY, [[0.0, -8.0], [np.nan, np.nan]]])
    mask = vehicle_move_mask(AGENT, GRID, 0.5, bad, velocities, 0.3, 8.0)
    np.testing.assert_array_equal(mask, vehicle_move_mask(AGENT, GRID, 0.5, CAR, CAR_VELOCITY,
                                                          0.3, 8.0))
    # a NaN velocity: the car counts as standing where it is
    mask = vehicle_move_mask(AGENT, GRID, 0.5, CAR, np.full((1, 2), np.nan), 0.3, 8.0)
    assert mask.dtype == bool and mask.all()
    assert vehicle_move_mask(AGENT, GRID, 0.5, np.empty((0, 5)), np.empty((0, 2)), 0.3,
                             8.0).all()


def test_combined_masks_are_never_all_false():
    static = np.array([True, False, False, True])
    vehicle = np.array([False, True, False, True])
    np.testing.assert_array_equal(combine_masks(static, vehicle), [False, False, False, True])
    no_both = np.array([False, True, False, False])
    np.testing.assert_array_equal(combine_masks(static, no_both), no_both)  # vehicles first
    np.testing.assert_array_equal(combine_masks(static, np.zeros(4, bool)), np.ones(4, bool))


def vehicles_at(stamp_ns: int, position: np.ndarray, track_id: int = 7) -> VehicleSet:
    return VehicleSet(stamp_ns=stamp_ns, track_id=np.array([track_id]),
                      position=np.asarray(position, float)[None], yaw=np.array([-math.pi / 2]),
                      box=np.array([[4.5, 1.8, 1.5]]))


def odometry(stamp_ns: int) -> AgentOdometry:
    return AgentOdometry(stamp_ns=stamp_ns, position=np.zeros(2), yaw=0.0,
                         velocity=np.zeros(2), yaw_rate=0.0)


def test_vehicle_mask_tracks_velocities_by_id_across_frames():
    """The second frame's velocity (8 m/s towards the path, from the stamps' 0.1 s) makes the
    full-speed move unsafe; the first frame (no velocity yet), a new track id, a gap in time
    and no tracker mask nothing."""
    vm = VehicleMask(ActionMap(), 0.5, 8.0, 0.3)
    box = np.array([0.3, 0.5, 1.6])
    vm.update(vehicles_at(0, [2.0, 5.3]))
    assert vm.mask(odometry(0), box).all()
    vm.update(vehicles_at(100_000_000, [2.0, 4.5]))
    np.testing.assert_allclose(vm.velocities, CAR_VELOCITY)
    mask = vm.mask(odometry(100_000_000), box)
    assert mask[STOP] and not mask[FULL_AHEAD].any()
    vm.update(vehicles_at(200_000_000, [2.0, 3.7], track_id=8))  # another track: standing
    assert vm.mask(odometry(200_000_000), box).all()
    vm.update(None)
    assert vm.mask(odometry(300_000_000), box).all()
    vm.update(vehicles_at(0, [2.0, 4.5]))  # time went backwards: standing
    np.testing.assert_array_equal(vm.velocities, np.zeros((1, 2)))
    with pytest.raises(ValueError, match='vehicle mask'):
        VehicleMask(ActionMap(), -1.0, 8.0)


def test_the_deployed_maskable_policy_never_picks_a_move_into_a_car():
    """A deployed MaskablePPO: a car approaching across the move it picks unmasked makes it
    pick another, the one ``model.predict`` gives under the same mask; without vehicles
    nothing changes."""
    from hydro_crowd_sim.core.reward import RewardConfig
    from hydro_crowd_sim.core.sensors import SemanticSensors
    from hydro_crowd_sim.core.sensors_config import SensorsConfig
    from hydro_crowd_sim.core.session import SimSession, scenario_for
    from hydro_crowd_sim.core.sim import SimConfig
    from hydro_nav_policy.deployed_policy import OBS_KEY, DeployedPolicy, Frames

    box = np.array([0.3, 0.5, 1.6])
    policy = DeployedPolicy.load(WALKER, box)
    amap = policy.config.actions
    scenario, density = scenario_for(1, 'SI', 1.0, 0.1, 3)
    sim = SimSession(scenario, SimConfig(dt=0.1, density=density), RewardConfig(),
                     SemanticSensors(scenario, SensorsConfig.load()))
    snap = sim.reset(3)
    o = snap.odometry
    command, _ = policy.command(Frames(snap.pedestrians, o, snap.goal, snap.fpv, snap.bev))
    free = int(amap.velocity_to_discrete(command))
    v = amap.grid[free]
    assert np.hypot(v[0], v[1]) > 0  # the policy starts walking
    heading = o.yaw + math.atan2(v[1], v[0])
    # a car crossing the move's line 8 m/s from its left, its grown side where the move is
    # in 0.25 s: on the line until 0.57 s (a standing agent stays clear of it)
    ahead = 0.25 * np.hypot(v[0], v[1]) + 0.15 + 0.9 + policy.config.vehicle_margin
    target = o.position + ahead * np.array([math.cos(heading), math.sin(heading)])
    side = np.array([-math.sin(heading), math.cos(heading)])
    cars = [VehicleSet(stamp_ns=o.stamp_ns + k * 100_000_000, track_id=np.array([3]),
                       position=(target + side * (2.8 - 0.8 * k))[None],
                       yaw=np.array([heading - math.pi / 2]), box=np.array([[4.5, 1.8, 1.5]]))
            for k in range(2)]
    expected_mask = VehicleMask(amap, policy.config.vehicle_horizon,
                                policy.config.vehicle_range, policy.config.vehicle_margin)
    for car in cars:
        expected_mask.update(car)
    mask = expected_mask.mask(o, box)
    assert not mask[free] and mask.any()
    static = DeployedPolicy.load(WALKER, box).action_mask(
        Frames(snap.pedestrians, o, snap.goal, snap.fpv, snap.bev))  # the map's part alone
    policy.reset_history()
    for car in cars:
        masked, seen = policy.command(Frames(snap.pedestrians, o, snap.goal, snap.fpv, snap.bev,
                                             vehicles=car))
    chosen = int(amap.velocity_to_discrete(masked))
    # the same observation (the car is in its vehicle rows too) under the same mask
    expected, _ = policy.model.predict({OBS_KEY: seen}, deterministic=True,
                                       action_masks=mask & static)
    assert chosen != free and mask[chosen] and chosen == int(expected)


def test_nearest_allowed_move_of_a_command():
    amap = ActionMap()
    command = np.array([1.4, 0.0, 0.1])
    everything = np.ones(amap.n_discrete, bool)
    best = nearest_allowed(amap, command, everything)
    assert best == int(amap.velocity_to_discrete(command))
    mask = vehicle_move_mask(AGENT, amap.grid, 0.5, CAR, CAR_VELOCITY, 0.3, 8.0)
    chosen = nearest_allowed(amap, command, mask)
    assert mask[chosen] and not mask[best] and amap.grid[chosen, 0] == 1.0


def test_the_bev_static_mask_keeps_moves_off_what_the_robot_cannot_stand_on():
    """A kerb (road) 0.375 m to the left of the robot's centre on a 64 x 64 px, 0.125 m BEV:
    sidestepping left for 0.5 s at 0.5 m/s (0.25 m: its 0.5 m-wide box's side onto the road)
    is masked, standing, walking ahead and stepping right are not; a map with no lethal pixel
    masks nothing."""
    labels = np.full((64, 64), CLASS_ID['sidewalk'], np.uint8)
    labels[:, :29] = CLASS_ID['road']  # columns more than 0.375 m left of the centre
    labels[30:34, 30:34] = CLASS_ID['agent']
    sdf = signed_static_distance(SemanticImage(0, labels), 0.125)
    grid = np.array([[1.5, 0.0, 0.0], [0.0, 0.5, 0.0], [0.0, -0.5, 0.0], [0.0, 0.0, 0.0]])
    np.testing.assert_array_equal(bev_move_mask(sdf, 0.125, grid, 0.5, OUTLINE),
                                  [True, False, True, True])
    free = signed_static_distance(
        SemanticImage(0, np.full((64, 64), CLASS_ID['sidewalk'], np.uint8)), 0.125)
    assert bev_move_mask(free, 0.125, grid, 0.5, OUTLINE).all()


def test_the_bev_static_mask_lets_the_box_through_a_gap_narrower_than_a_disc_needs():
    """Two posts 0.5-1.0 m ahead leave a 0.75 m gap (Environment 2's EOA gaps): the robot's
    0.3 x 0.5 m box walks straight into it (0.125 m each side), but not drifting sideways
    into a post, and not with a margin wider than its clearance (the old disc test needed
    its 0.29 m half-diagonal, not the half-width, clear of the posts when turning)."""
    labels = np.full((64, 64), CLASS_ID['sidewalk'], np.uint8)
    labels[24:28, :29] = labels[24:28, 35:] = CLASS_ID['obstacle']  # free: cols 29-34
    sdf = signed_static_distance(SemanticImage(0, labels), 0.125)
    grid = np.array([[1.0, 0.0, 0.0], [1.0, 0.5, 0.0], [1.0, -0.5, 0.0]])
    np.testing.assert_array_equal(bev_move_mask(sdf, 0.125, grid, 0.5, OUTLINE),
                                  [True, False, False])
    assert not bev_move_mask(sdf, 0.125, grid[:1], 0.5, OUTLINE, margin=0.2).any()


def test_frame_masks_combine_the_bev_and_the_vehicles_and_match_the_functions():
    """``FrameMasks`` (the env's and the policy node's mask) is ``bev_move_mask`` on the
    frame's BEV with the robot box's outline, combined with the vehicle mask."""
    amap = ActionMap()
    masks = FrameMasks(amap, 0.5, 0.125, margin=0.0)
    labels = np.full((64, 64), CLASS_ID['sidewalk'], np.uint8)
    labels[:, :29] = CLASS_ID['road']
    bev = SemanticImage(0, labels)
    masks.update(None)
    odometry = AgentOdometry(0, np.zeros(2), 0.0, np.zeros(2), 0.0)
    want = bev_move_mask(signed_static_distance(bev, 0.125), 0.125, amap.grid, 0.5,
                         footprint_outline(0.3, 0.5, 0.0625))
    assert not want.all() and want.any()
    np.testing.assert_array_equal(masks.mask(odometry, bev, np.array([0.3, 0.5, 1.6])), want)
    assert masks.mask(odometry, None, np.array([0.3, 0.5, 1.6])).all()
    with pytest.raises(ValueError, match='mask_horizon >= 0, margin >= 0 and bev_resolution'):
        FrameMasks(amap, 0.5, 0.0)
