"""hydro_crowd_sim.core.route_walk: a seeded walk along the agent's route."""

from __future__ import annotations

import pytest

from hydro_crowd_sim.core.route_walk import route_command, walk_episode
from hydro_crowd_sim.core.scenario import build_scenario
from hydro_crowd_sim.core.sim import SimConfig, Simulator


def test_route_command_heads_for_the_next_route_point():
    sim = Simulator(build_scenario(1, 'SI'), SimConfig(density=0.0))
    sim.reset(0)
    v_forward, v_lateral, yaw_rate = route_command(sim, speed=1.0)
    assert 0.0 <= v_forward <= 1.0 and v_lateral == 0.0
    assert abs(yaw_rate) < 2.0  # it starts facing along its route
    _, _, biased = route_command(sim, speed=1.0, yaw_bias=0.3)
    assert biased - yaw_rate == pytest.approx(2.0 * 0.3)  # yaw rate = 2 x heading error


def test_a_walk_yields_every_few_steps_and_repeats_from_its_seed():
    sim = Simulator(build_scenario(1, 'SI'), SimConfig(density=0.5))

    def poses(seed):
        return [(s.t, *s.agent.data.position) for s in walk_episode(sim, seed, 30, 5, 0.8)]

    first = poses(3)
    dt = sim.config.dt
    assert 0 < len(first) <= 6 and first == poses(3)
    assert all(round(t / dt) % 5 == 0 for t, *_ in first)  # every 5th step
    assert first != poses(4)
