"""The simulator state as contract values: what sim_node publishes and the env observes."""

from __future__ import annotations

import numpy as np

from hydro_crowd_sim.core.frames import agent_odometry, goal_pose, pedestrian_set, stamp_of
from hydro_crowd_sim.core.scenario import build_scenario
from hydro_crowd_sim.core.sim import SimConfig, Simulator


def test_frames_mirror_the_simulator_state():
    sim = Simulator(build_scenario('open', 'circle', n_pedestrians=6), SimConfig(density=None))
    sim.reset(seed=3)
    sim.step(np.array([0.8, 0.0, 0.3]))
    stamp = stamp_of(sim, episode_start_ns=5_000_000_000)
    assert stamp == 5_000_000_000 + 100_000_000
    peds = pedestrian_set(sim, stamp)
    act = sim.crowd.active
    assert len(peds) == int(act.sum()) == 6
    np.testing.assert_array_equal(peds.position, sim.crowd.position[act])
    np.testing.assert_array_equal(peds.box, sim.crowd.box[act])
    odom = agent_odometry(sim, stamp)
    np.testing.assert_array_equal(odom.position, sim.agent.data.position)
    assert odom.yaw_rate == sim.agent.data.yaw_rate
    np.testing.assert_allclose(np.hypot(*odom.velocity), np.hypot(*sim.agent.data.velocity))
    np.testing.assert_array_equal(goal_pose(sim, stamp).position, sim.scenario.agent_goal)
