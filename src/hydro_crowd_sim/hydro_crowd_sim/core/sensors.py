"""Both semantic sensors of one scenario: the first-person image g^t and the BEV map m^t.

``SemanticSensors(scenario, config)`` extrudes the scenario's static prisms once; then
``render(agent, crowd, obstacles)`` returns the two uint8 class-id images of that instant
(the goal is the scenario's ``agent_goal`` unless given). The Simulator's state plugs in
directly: ``sensors.render(sim.agent.data, sim.crowd, sim.obstacles)``.
"""

from __future__ import annotations

import numpy as np

from hydro_crowd_sim.core.bev import BevRenderer
from hydro_crowd_sim.core.camera import SemanticCamera, scene_boxes, static_prisms
from hydro_crowd_sim.core.scenario import Scenario
from hydro_crowd_sim.core.sensors_config import SensorsConfig
from hydro_crowd_sim.core.state import AgentData, CrowdData, DynamicObstacles


class SemanticSensors:
    """FPV camera + BEV renderer bound to one scenario's static world."""

    def __init__(self, scenario: Scenario, config: SensorsConfig | None = None) -> None:
        self.scenario = scenario
        self.config = config or SensorsConfig.load()
        self.prisms = static_prisms(scenario.label_map, self.config.prisms)
        self.camera = SemanticCamera(self.config.camera)
        self.bev_renderer = BevRenderer(self.config.bev)

    def fpv(self, agent: AgentData, boxes: np.ndarray) -> np.ndarray:
        """First-person class-id image (H, W) uint8 of the scene ``boxes`` (N, 7)."""
        pose = np.array([agent.position[0], agent.position[1], agent.yaw])
        return self.camera.render(pose, self.scenario.label_map, self.prisms, boxes)

    def bev(self, agent: AgentData, boxes: np.ndarray,
            goal: np.ndarray | None = None) -> np.ndarray:  # fmt: skip
        """BEV class-id map (H, W) uint8 with the agent's box and the goal marked."""
        pose = np.array([agent.position[0], agent.position[1], agent.yaw])
        goal = self.scenario.agent_goal if goal is None else goal
        return self.bev_renderer.render(pose, self.scenario.label_map, boxes, goal,
                                        0.5 * np.asarray(agent.box[:2]))  # fmt: skip

    def render(
        self,
        agent: AgentData,
        crowd: CrowdData | None,
        obstacles: DynamicObstacles | None,
        goal: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """(fpv, bev) of one instant."""
        boxes = scene_boxes(crowd, obstacles)
        return self.fpv(agent, boxes), self.bev(agent, boxes, goal)
