"""SimSession: the episodes the simulator node runs (stamps, /sim/step signals, Eq. 2 and the
default reward along the route, limits)."""

from __future__ import annotations

import numpy as np
import pytest

from hydro_crowd_sim.core.agent import RobotParams
from hydro_crowd_sim.core.reward import EpisodeBounds, RewardConfig, terminal_rewards
from hydro_crowd_sim.core.sensors import SemanticSensors
from hydro_crowd_sim.core.sensors_config import SensorsConfig
from hydro_crowd_sim.core.session import (
    SimSession,
    command_violation,
    parse_env,
    scenario_for,
    substeps_of,
)
from hydro_crowd_sim.core.sim import SimConfig
from hydro_msgs_py.data import Outcome
from hydro_msgs_py.route import project, route_length


def session(images: bool = False, seed: int = 3, reward: RewardConfig | None = None,
            period: float | None = None) -> SimSession:
    scenario, density = scenario_for(1, 'SI', 1.0, 0.1, seed)
    sensors = SemanticSensors(scenario, SensorsConfig.load()) if images else None
    return SimSession(scenario, SimConfig(dt=0.1, density=density), reward or RewardConfig(),
                      sensors, control_period=period)


def run_episode(s: SimSession, seed: int, command) -> list:
    snaps = [s.reset(seed)]
    while not snaps[-1].done:
        snaps.append(s.step(np.asarray(command, dtype=float)))
    return snaps


def test_signals_follow_the_sim_step_convention_and_time_is_monotonic():
    s = session()
    first = run_episode(s, 3, [1.0, 0.0, 0.1])
    second = run_episode(s, 4, [1.0, 0.0, 0.1])
    for episode, snaps in enumerate((first, second)):
        assert [x.signal.step for x in snaps] == list(range(len(snaps)))
        assert {x.signal.episode for x in snaps} == {episode}
        assert snaps[0].signal.reward == 0.0 and snaps[0].signal.outcome == Outcome.RUNNING
        assert snaps[-1].signal.outcome != Outcome.RUNNING
        assert all(x.signal.outcome == Outcome.RUNNING for x in snaps[:-1])
        for x in snaps:  # every frame carries the step's stamp
            stamps = {x.signal.stamp_ns, x.pedestrians.stamp_ns, x.odometry.stamp_ns}
            assert stamps == {x.signal.stamp_ns}
    stamps = [x.signal.stamp_ns for x in first + second]
    assert np.all(np.diff(stamps) == 100_000_000)  # dt, also across the reset


def test_a_seed_fixes_the_episode_and_images_are_stamped():
    a, b = session(images=True), session(images=True)
    sa, sb = run_episode(a, 7, [0.8, 0.1, 0.0]), run_episode(b, 7, [0.8, 0.1, 0.0])
    assert [x.signal for x in sa] == [x.signal for x in sb]
    for x, y in zip(sa, sb):
        np.testing.assert_array_equal(x.odometry.position, y.odometry.position)
        np.testing.assert_array_equal(x.fpv.labels, y.fpv.labels)
        assert x.fpv.stamp_ns == x.bev.stamp_ns == x.signal.stamp_ns
    assert session().reset(7).fpv is None


def test_a_collision_step_reports_eq2s_penalty():
    snaps = run_episode(session(reward=RewardConfig(profile='paper')), 3, [1.5, 0.0, 0.0])
    last = snaps[-1].signal
    if last.outcome == Outcome.COLLISION_PEDESTRIAN:
        assert last.reward == -2.0 and last.terminated
    elif last.outcome == Outcome.COLLISION_OTHER:
        assert last.reward == -0.5 and last.terminated
    else:
        pytest.fail(f'expected a collision driving straight at full speed, got {last.outcome}')


def test_the_default_reward_is_progress_along_the_route():
    """Each step: w (s_t - s_{t-1}) with s the arc length of the projection onto the route,
    the speed term per second, and the terminal reward of the scenario's bounds."""
    cfg = RewardConfig(progress_weight=2.0)
    s = session(reward=cfg)
    snaps = run_episode(s, 3, [1.5, 0.0, 0.05])
    route = s.sim.scenario.agent_route
    bounds = EpisodeBounds(s.sim.scenario.time_limit, route_length(route), 0.1)
    assert s.bounds == bounds
    win, ped, other = terminal_rewards(cfg, bounds)
    progress = [project(route, x.odometry.position)[0] for x in snaps]
    for k in range(1, len(snaps)):
        x = snaps[k]
        speed = float(np.hypot(*x.odometry.velocity))
        expected = 2.0 * (progress[k] - progress[k - 1])
        if abs(speed - 1.0) > 0.2:
            expected += -0.1 * min(abs(speed - 1.0), 1.0) * 0.1
        expected += {Outcome.COLLISION_PEDESTRIAN: ped, Outcome.COLLISION_OTHER: other,
                     Outcome.SUCCESS: win}.get(x.signal.outcome, 0.0)
        assert x.signal.reward == pytest.approx(expected, abs=1e-9), k
    assert progress[-1] > progress[0] + 1.0  # it went some way along the route


def test_step_before_reset_fails():
    with pytest.raises(RuntimeError, match='reset'):
        session().step(np.zeros(3))


@pytest.mark.parametrize('command, words', [
    ([np.nan, 0.0, 0.0], 'non-finite'),
    ([0.0, np.inf, 0.0], 'non-finite'),
    ([9.0, 0.0, 0.0], 'v_forward=9 outside'),
    ([0.0, 0.0, -3.0], 'yaw_rate=-3 outside'),
    ([-0.6, 0.0, 0.0], 'v_forward=-0.6 outside'),
])
def test_bad_commands_are_named(command, words):
    assert words in command_violation(np.array(command), RobotParams.load())


def test_commands_at_the_limits_pass():
    p = RobotParams.load()
    for cmd in ([p.max_forward_speed, p.max_lateral_speed, p.max_yaw_rate],
                [-p.max_backward_speed, -p.max_lateral_speed, -p.max_yaw_rate], [0, 0, 0]):
        assert command_violation(np.array(cmd, dtype=float), p) is None


def test_pedestrian_range_reports_only_the_near_pedestrians():
    scenario, density = scenario_for(1, 'SI', 1.0, 0.1, 3)
    near = SimSession(scenario, SimConfig(dt=0.1, density=density), RewardConfig(),
                      pedestrian_range=6.0)
    everyone = session()
    a, b = near.reset(3), everyone.reset(3)
    dist = np.hypot(*(b.pedestrians.position - b.odometry.position).T)
    assert 0 < len(a.pedestrians) == int(np.sum(dist <= 6.0)) < len(b.pedestrians)
    np.testing.assert_array_equal(a.pedestrians.track_id, b.pedestrians.track_id[dist <= 6.0])
    with pytest.raises(ValueError, match='pedestrian_range'):
        SimSession(scenario, SimConfig(), RewardConfig(), pedestrian_range=0.0)


@pytest.mark.parametrize('command', [[1.5, 0.0, 0.0], [1.0, 0.0, 0.1]])
def test_a_control_period_is_its_sub_steps_at_dt_cut_at_the_end(command):
    coarse, fine = session(images=True, period=0.3), session()
    renders = []
    render = coarse.sensors.render
    coarse.sensors.render = lambda *a: renders.append(1) or render(*a)
    c, f = run_episode(coarse, 3, command), run_episode(fine, 3, command)
    end = len(f) - 1  # sub-steps of the episode at dt
    ends = [min(3 * k, end) for k in range(len(c))]  # the dt step each decision ends at
    assert coarse.substeps == 3 and coarse.control_period == pytest.approx(0.3)
    assert end % 3  # both episodes end inside a period (it is cut short)
    assert ends[-1] == end and ends[-2] < end  # the period that ends the episode is the last
    assert coarse.sim.steps == end  # cut at the ending sub-step, not run to the period's end
    assert len(renders) == len(c)  # sensors once per decision
    for k, (snap, stop) in enumerate(zip(c, ends)):
        assert snap.signal.step == k  # /sim/step counts decisions
        assert snap.signal.stamp_ns == f[stop].signal.stamp_ns == 100_000_000 * stop
        np.testing.assert_array_equal(snap.odometry.position, f[stop].odometry.position)
        np.testing.assert_array_equal(snap.pedestrians.position, f[stop].pedestrians.position)
        if k:
            assert snap.signal.reward == pytest.approx(
                sum(x.signal.reward for x in f[ends[k - 1] + 1:stop + 1]), abs=1e-12)
    last, ref = c[-1].signal, f[-1].signal
    assert (last.outcome, last.terminated, last.truncated) == (ref.outcome, ref.terminated,
                                                              ref.truncated)
    assert all(x.signal.outcome == Outcome.RUNNING for x in c[:-1])


def test_substeps_of_a_control_period():
    assert [substeps_of(p, 0.1) for p in (0.1, 0.2, 0.3, 0.4, 2.0)] == [1, 2, 3, 4, 20]
    assert session(period=None).substeps == 1


@pytest.mark.parametrize('period', [0.15, 0.25, 0.0, -0.1, 2.1, float('nan'), True, '0.3'])
def test_a_control_period_not_a_multiple_of_dt_or_out_of_range_fails_naming_it(period):
    with pytest.raises(ValueError, match=r'control_period: .* must be an integer multiple of '
                                         r'dt \(0.1 s\) within \[0.1, 2\] s'):
        session(period=period)


def test_an_env_from_a_command_line_is_a_road_world_number_or_stays_a_string():
    assert parse_env('2') == 2
    assert parse_env('open') == 'open'
    assert parse_env('data/eth_ucy/biwi_hotel.txt') == 'data/eth_ucy/biwi_hotel.txt'
