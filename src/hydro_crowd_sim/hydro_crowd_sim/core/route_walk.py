"""Scene states for the sensors: a Simulator episode walked along the agent's route.

The images the encoders are pre-trained on (``hydro_nav_policy.encoder_training``), the
sensor benchmark and the sensor strip picture come from these walks.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np

from hydro_crowd_sim.core.sim import Simulator


def route_command(sim: Simulator, speed: float = 1.0, yaw_bias: float = 0.0) -> np.ndarray:
    """Body-frame command (v_forward, v_lateral, yaw_rate) towards the next route point,
    with ``yaw_bias`` rad added to the heading error (to look around)."""
    ag = sim.agent.data
    route = sim.scenario.agent_route
    k = min(int(np.argmin(np.linalg.norm(route - ag.position, axis=1))) + 1, len(route) - 1)
    dx, dy = route[k] - ag.position
    err = math.atan2(dy, dx) - ag.yaw + yaw_bias
    err = math.atan2(math.sin(err), math.cos(err))
    return np.array([speed * max(0.0, math.cos(err)), 0.0, 2.0 * err])


def walk_episode(
    sim: Simulator,
    seed: int,
    steps: int,
    every: int,
    look_around: float = 0.0,
    restart_on_end: bool = False,
) -> Iterator[Simulator]:
    """Reset ``sim`` from ``seed`` and yield it every ``every`` steps of a ``steps``-step walk
    along the route. ``look_around`` (rad) is the spread of a slowly varying heading bias
    drawn from the episode's seed. By default the walk goes on after a collision (the
    simulator does not stop the agent) and only the colliding steps are skipped, so an agent
    that walked into a building keeps rendering from inside it; ``restart_on_end`` instead
    restarts an ended episode (collision or goal) from a seed derived from ``seed``."""
    rng = np.random.default_rng(seed)
    sim.reset(seed)
    restarts = 0
    bias = 0.0
    for k in range(1, steps + 1):
        if look_around > 0 and k % 20 == 1:
            bias = float(rng.uniform(-look_around, look_around))
        result = sim.step(route_command(sim, speed=float(rng.uniform(0.6, 1.4)), yaw_bias=bias))
        if restart_on_end and result.terminated:
            restarts += 1
            sim.reset(seed + 1_000_003 * restarts)
        elif k % every == 0 and result.collision is None:
            yield sim
