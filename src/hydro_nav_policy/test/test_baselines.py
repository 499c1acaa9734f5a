"""The ORCA baseline (pyrvo): finite commands within limits, avoidance, determinism."""

from __future__ import annotations

import numpy as np

from hydro_crowd_sim.core.scenario import build_scenario
from hydro_crowd_sim.core.sim import SimConfig, Simulator
from hydro_msgs_py.route import locate
from hydro_nav_policy.actions import ActionMap
from hydro_nav_policy.baselines import BASELINES, OrcaRobot, StraightToGoal, _box_polygons


def open_sim(n: int = 5, seed: int = 3) -> Simulator:
    sim = Simulator(build_scenario('open', 'circle', n_pedestrians=n), SimConfig(density=None))
    sim.reset(seed=seed)
    return sim


def test_orca_is_registered_and_commands_within_limits():
    assert BASELINES['orca'] is OrcaRobot
    limits = ActionMap()
    sim = open_sim()
    robot = OrcaRobot()
    for _ in range(30):
        cmd = robot.command(sim)
        assert cmd.shape == (3,) and np.all(np.isfinite(cmd))
        assert np.all(cmd >= limits.low) and np.all(cmd <= limits.high)
        sim.step(cmd)


def test_orca_without_people_follows_the_route_and_is_nan_free():
    sim = open_sim()
    sim.crowd.active[:] = False
    cmd = OrcaRobot().command(sim)
    assert np.all(np.isfinite(cmd))
    np.testing.assert_allclose(cmd, StraightToGoal().command(sim), atol=0.05)


def stand_on_route(sim: Simulator, ahead: float) -> None:
    """One pedestrian standing still on the route ``ahead`` m in front of the robot."""
    a = sim.agent.data
    c = sim.crowd
    c.active[:] = False
    c.active[0] = True
    c.position[0] = locate(sim.scenario.agent_route, a.position, ahead).subgoal
    c.velocity[0] = 0.0


def test_orca_steers_around_a_pedestrian_standing_on_the_route():
    sim = open_sim()
    stand_on_route(sim, 1.2)
    a = sim.agent.data
    a.velocity[:] = 1.0 * np.array([np.cos(a.yaw), np.sin(a.yaw)])
    cmd = OrcaRobot().command(sim)
    free = StraightToGoal().command(sim)
    assert free[0] > 0.9 and abs(free[1]) < 1e-9  # straight at the person
    # ORCA slows down and/or sidesteps/turns away instead of walking into them
    assert cmd[0] < free[0] - 0.05 or abs(cmd[1]) > 0.05 or abs(cmd[2]) > 0.05
    # and over an episode stretch passes them without contact
    robot, still = OrcaRobot(), sim.crowd.position[0].copy()
    start = sim.agent.data.position.copy()
    for _ in range(40):
        sim.crowd.position[0], sim.crowd.velocity[0] = still, 0.0  # keeps standing
        result = sim.step(robot.command(sim))
        assert result.collision is None
        if result.success:
            break
    assert np.hypot(*(sim.agent.data.position - start)) > 2.5  # got past, not stuck


def test_orca_is_deterministic():
    runs = []
    for _ in range(2):
        sim = open_sim(n=10, seed=5)
        robot = OrcaRobot()
        cmds = []
        for _ in range(20):
            cmds.append(robot.command(sim))
            sim.step(cmds[-1])
        runs.append(np.array(cmds))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_obstacle_boxes_are_counter_clockwise_polygons():
    poly = _box_polygons(np.array([[2.0, 1.0]]), np.array([0.5]), np.array([[1.0, 0.4]]))[0]
    x, y = poly[:, 0], poly[:, 1]
    area = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
    np.testing.assert_allclose(area, 4 * 1.0 * 0.4)  # positive: counter-clockwise (RVO2)
    np.testing.assert_allclose(poly.mean(axis=0), [2.0, 1.0])
    np.testing.assert_allclose(np.hypot(*(poly[0] - poly[1])), 2.0)  # length along the yaw
