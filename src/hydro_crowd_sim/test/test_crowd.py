"""The social-force model on body shapes, posture and gait, rigid mode, params, determinism."""

import dataclasses
import math

import numpy as np
import pytest

from hydro_crowd_sim.core.collision import obb_gap, segments_as_boxes
from hydro_crowd_sim.core.crowd import CrowdParams, body_boxes, step_crowd
from hydro_crowd_sim.core.state import CrowdData
from hydro_msgs_py.params import config_dir

P = CrowdParams.load()
REST = (0.3, 0.5, 1.7)


def make_crowd(positions, goals=None, speed=1.3, yaw=0.0):
    """Pedestrians at rest at ``positions``; a one-waypoint route to ``goals`` (None: none)."""
    pos = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    c = CrowdData.empty(len(pos), 2)
    c.position[:] = pos
    c.yaw[:] = yaw
    c.rest_box[:] = REST
    c.box[:] = REST
    c.desired_speed[:] = speed
    c.active[:] = True
    c.track_id[:] = np.arange(len(pos))
    if goals is not None:
        g = np.asarray(goals, dtype=np.float64).reshape(-1, 2)
        c.waypoints[:] = g[:, None, :]
        c.route_len[:] = 1
    return c


def test_driving_term_relaxes_to_desired_velocity():
    c = make_crowd([[0, 0]], [[100, 0]])
    step_crowd(c, P, 0.1)
    assert c.velocity[0] == pytest.approx([1.3 * 0.1 / P.relaxation_time, 0.0])
    for _ in range(100):
        step_crowd(c, P, 0.1)
    assert c.velocity[0] == pytest.approx([1.3, 0.0], abs=1e-6)


def _push(yaw_j):
    """Acceleration of a pedestrian at rest from a fixed one 1 m ahead, turned by yaw_j."""
    c = make_crowd([[0, 0], [1, 0]])
    c.yaw[1] = yaw_j
    c.reactive[1] = False
    dt = 0.01
    step_crowd(c, P, dt)
    return c.velocity[0] / dt


def test_repulsion_acts_on_body_shapes_not_centres():
    # same centre distance; the neighbour turned broadside is 0.1 m closer (b_y - b_x)/2
    facing = _push(0.0)
    broadside = _push(math.pi / 2)
    gap0 = 1.0 - 0.15 - 0.15
    gap90 = 1.0 - 0.15 - 0.25
    assert facing == pytest.approx([-P.ped_strength * math.exp(-gap0 / P.ped_range), 0.0])
    assert broadside == pytest.approx([-P.ped_strength * math.exp(-gap90 / P.ped_range), 0.0])


def test_anisotropy_weakens_interactions_from_behind():
    ahead = _push(0.0)
    c = make_crowd([[0, 0], [1, 0]], yaw=math.pi)  # now facing away from the neighbour
    c.reactive[1] = False
    step_crowd(c, P, 0.01)
    behind = c.velocity[0] / 0.01
    assert behind[0] == pytest.approx(P.anisotropy * ahead[0])


def test_wall_repulsion_on_the_box_gap():
    walls = segments_as_boxes(np.array([[[-5.0, 0.5], [5.0, 0.5]]]))
    c = make_crowd([[0, 0]])
    step_crowd(c, P, 0.01, walls)
    gap = 0.5 - 0.25  # half width to the wall (body y is world y at yaw 0)
    want = -P.wall_strength * math.exp(-gap / P.wall_range)
    assert c.velocity[0] / 0.01 == pytest.approx([0.0, want])


def test_walls_keep_a_walker_in_a_corridor():
    walls = segments_as_boxes(np.array([[[-1, 0.6], [30, 0.6]], [[-1, -0.6], [30, -0.6]]], float))
    c = make_crowd([[0, 0.2]], [[20, 0.55]])  # goal hugging the wall
    for _ in range(150):
        step_crowd(c, P, 0.1, walls)
        gap, _, _ = obb_gap(body_boxes(c)[0], walls[0])
        assert gap > 0.0
    assert c.position[0, 0] > 10.0


def test_waypoints_are_followed_and_the_route_finishes():
    c = make_crowd([[0, 0]])
    c.waypoints[0] = [[3, 0], [3, 3]]
    c.route_len[0] = 2
    seen = set()
    for _ in range(200):
        step_crowd(c, P, 0.1)
        seen.add(int(c.route_index[0]))
    assert seen == {0, 1, 2}
    assert np.hypot(*(c.position[0] - [3, 3])) < P.waypoint_radius + 0.1
    assert np.hypot(*c.velocity[0]) < 0.05  # finished: stops, waiting for a respawn


def _pass(mode):
    """Walk past a standing neighbour whose body is 0.3 m off the line of walking."""
    c = make_crowd([[0, 0], [4, 0.55]], [[10, 0], [4, 0.55]])
    c.reactive[1] = False
    c.route_len[1] = 0
    c.velocity[0] = [1.3, 0.0]
    out = []
    for _ in range(60):
        step_crowd(c, P, 0.1, mode=mode)
        heading = math.atan2(c.velocity[0, 1], c.velocity[0, 0])
        out.append((c.position[0, 0], c.yaw[0], heading, *c.box[0]))
    return np.array(out)


def test_free_mode_turns_shoulders_to_pass_and_rigid_does_not():
    free, rigid = _pass('free'), _pass('rigid')
    near = (free[:, 0] > 2.5) & (free[:, 0] < 4.5)
    twist_free = np.abs(np.sin(free[:, 1] - free[:, 2]))
    assert twist_free[near].max() > math.sin(0.8)  # shoulders turned more than ~45 deg
    assert np.abs(np.sin(rigid[:, 1] - rigid[:, 2])).max() < 1e-9  # yaw == heading
    assert np.all(rigid[:, 3:] == REST)  # rest box, always
    assert free[near, 4].min() < REST[1] * (1 - 0.5 * P.shoulder_narrow)  # width narrows


def test_the_split_modes_lock_one_part_of_the_deformation_each():
    free, turn, gait = _pass('free'), _pass('turn_only'), _pass('gait_only')
    near = (turn[:, 0] > 2.5) & (turn[:, 0] < 4.5)
    # turn_only: the torso turns as in the free mode, the box stays at rest
    assert np.abs(np.sin(turn[:, 1] - turn[:, 2]))[near].max() > math.sin(0.8)
    assert np.all(turn[:, 3:] == REST)
    # gait_only: the yaw is the heading (no twist, no narrowing), the stride changes the box
    assert np.abs(np.sin(gait[:, 1] - gait[:, 2])).max() < 1e-9
    assert gait[:, 3].max() > REST[0] * 1.05 and gait[:, 4].min() == pytest.approx(REST[1])
    assert not np.array_equal(free, turn) and not np.array_equal(free, gait)
    with pytest.raises(ValueError, match=r"mode: 'stiff' is not one of \['free', 'rigid'"):
        step_crowd(make_crowd([[0, 0]]), P, 0.1, mode='stiff')


def test_side_step_faces_forward_while_pushed_sideways():
    c = make_crowd([[0, 0], [0.2, 0.6]], [[10, 0], [0.2, 0.6]])  # 0.1 m gap on the left
    c.reactive[1] = False
    c.route_len[1] = 0
    c.velocity[0] = [0.5, 0.0]
    step_crowd(c, P, 0.1)
    assert c.velocity[0, 1] < -0.05  # pushed to the right
    turn = abs(c.yaw[0])  # torso turns towards the neighbour, not along the velocity
    assert turn > 0.0 and np.sign(c.yaw[0]) != np.sign(c.velocity[0, 1])


def test_gait_changes_the_box_with_speed_and_phase():
    c = make_crowd([[0, 0]], [[1000, 0]])
    bx, bz = [], []
    for _ in range(200):
        step_crowd(c, P, 0.05)
        bx.append(c.box[0, 0])
        bz.append(c.box[0, 2])
    bx, bz = np.array(bx[100:]), np.array(bz[100:])
    assert bx.max() > REST[0] * (1 + 0.8 * P.stride_depth_gain)  # stride at full speed
    assert bx.min() < REST[0] * 1.05  # feet together twice a cycle
    assert bz.max() <= REST[2] and bz.min() < REST[2] * (1 - 0.5 * P.gait_bob)
    s = make_crowd([[0, 0]])  # standing still: rest box
    step_crowd(s, P, 0.1)
    assert s.box[0] == pytest.approx(REST)


def test_pedestrians_react_to_the_agent_when_asked():
    agent = np.array([3.0, 0.0, math.pi, 0.15, 0.25])
    ys = {}
    for react in (True, False):
        c = make_crowd([[0, 0]], [[8, 0]])
        c.velocity[0] = [1.3, 0]
        min_gap = 1e9
        for _ in range(50):
            step_crowd(c, P, 0.1, agent_box=agent if react else None)
            min_gap = min(min_gap, obb_gap(body_boxes(c)[0], agent)[0])
        ys[react] = min_gap
    assert ys[False] < 0.0  # walks through the robot
    assert ys[True] > -0.05  # goes round it (contact at most grazes)


def test_replayed_slots_are_not_integrated():
    c = make_crowd([[0, 0], [0.5, 0]], [[5, 0], [5, 0]])
    c.reactive[1] = False
    before = c.copy()
    step_crowd(c, P, 0.1)
    assert np.array_equal(c.position[1], before.position[1])
    assert np.array_equal(c.yaw[1], before.yaw[1])


def test_gates_act_only_on_gated_pedestrians():
    gate = segments_as_boxes(np.array([[[1.0, -3.0], [1.0, 3.0]]]))
    c = make_crowd([[0.5, 0], [0.5, 2.0]], [[5, 0], [5, 2.0]])
    step_crowd(c, P, 0.1, gates=gate, gated=np.array([True, False]))
    assert c.velocity[0, 0] < 0.0 < c.velocity[1, 0]


def test_same_inputs_same_trajectories_bit_for_bit():
    rng = np.random.default_rng(11)
    pos = rng.uniform(0, 10, (60, 2))
    goals = rng.uniform(0, 10, (60, 2))
    runs = []
    for _ in range(2):
        c = make_crowd(pos, goals)
        for _ in range(50):
            step_crowd(c, P, 0.1)
        runs.append(c)
    for f in dataclasses.fields(CrowdData):
        assert np.array_equal(getattr(runs[0], f.name), getattr(runs[1], f.name))


def test_params_reject_bad_values_naming_key_and_range(tmp_path):
    text = (config_dir() / 'crowd.yaml').read_text()
    bad = tmp_path / 'crowd.yaml'
    bad.write_text(text.replace('relaxation_time: 0.5', 'relaxation_time: -1'))
    with pytest.raises(ValueError, match=r'relaxation_time.*\[0\.05, 10\.0\]'):
        CrowdParams.load(bad)
    bad.write_text(text.replace('ped_range: 0.3', ''))
    with pytest.raises(ValueError, match=r'missing key.*ped_range'):
        CrowdParams.load(bad)
    bad.write_text(text + '\nbogus: 1\n')
    with pytest.raises(ValueError, match=r'unknown key.*bogus'):
        CrowdParams.load(bad)
    with pytest.raises(ValueError, match='dt'):
        step_crowd(make_crowd([[0, 0]]), P, -0.1)


def test_posture_box_hand_worked():
    from hydro_crowd_sim.core.posture import advance_gait, posture_box, twist_of

    full = posture_box(0.3, 0.5, 1.7, 1.3, math.pi / 2, 0.0, 1.3, 0.3, 0.15, 0.03)
    assert full == pytest.approx((0.39, 0.5, 1.7 * 0.97))  # mid stride, facing the motion
    turned = posture_box(0.3, 0.5, 1.7, 1.3, math.pi / 2, 1.0, 1.3, 0.3, 0.15, 0.03)
    assert turned == pytest.approx((0.3, 0.425, 1.7 * 0.97))  # sideways: no stride depth
    assert posture_box(0.3, 0.5, 1.7, 0.0, 1.0, 0.0, 1.3, 0.3, 0.15, 0.03) == (0.3, 0.5, 1.7)
    assert twist_of(0.0, 0.0, 1.3, 1.3) == pytest.approx(1.0)
    assert twist_of(0.0, -1.3, 0.0, 1.3) == pytest.approx(0.0, abs=1e-12)  # walking backwards
    assert advance_gait(0.0, 1.4, 1.4, 0.5) == pytest.approx(math.pi)  # half a stride



def _head_on(params):
    """Two walkers meeting head-on on one line in a 3 m wide corridor, for 20 s: (final x,
    how far each went to its right at most, the smallest box gap between them)."""
    c = make_crowd([[-5, 0], [5, 0]], [[50, 0], [-50, 0]], yaw=0.0)
    c.yaw[1] = math.pi
    walls = segments_as_boxes(np.array([[[-60, 1.5], [60, 1.5]], [[-60, -1.5], [60, -1.5]]]))
    right, gap = np.zeros(2), np.inf
    for _ in range(200):
        step_crowd(c, params, 0.1, walls)
        b = body_boxes(c)
        gap = min(gap, obb_gap(b[0], b[1])[0])
        right = np.maximum(right, [-c.position[0, 1], c.position[1, 1]])
    return c.position[:, 0], right, gap


def test_opposing_walkers_step_aside_to_pass():
    x, right, gap = _head_on(P)
    assert x[0] > 10 and x[1] < -10  # both walked on past each other
    assert np.all(right > 0.3) and gap > 0.1  # each stepped to its right, with room to spare
    x, right, gap = _head_on(dataclasses.replace(P, evasion=0.0))  # no side preference
    assert np.all(right < 0.05) and gap < 0.02  # they squeeze past on the line, touching


def test_no_sideways_push_among_people_walking_along_together():
    """Evasion is for closing in on someone: a walker behind another who walks ahead at the
    same velocity is not pushed to its right (waiting or following crowds do not spread
    sideways into their neighbours); the same walker closing in on a standing one is."""
    along = make_crowd([[0, 0], [0.9, 0]], [[50, 0], [51, 0]])
    along.velocity[:] = [1.3, 0.0]
    step_crowd(along, P, 0.1, np.zeros((0, 5)))
    assert along.velocity[0, 1] == pytest.approx(0.0, abs=1e-12)
    closing = make_crowd([[0, 0], [0.9, 0]], [[50, 0], [0.9, 0]])
    closing.velocity[0] = [1.3, 0.0]
    step_crowd(closing, P, 0.1, np.zeros((0, 5)))
    assert closing.velocity[0, 1] < -0.01  # to its right (walking +x: right is -y)
