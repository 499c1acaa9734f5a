"""Both semantic sensors of one scenario: the first-person image g^t and the BEV map m^t.

``SemanticSensors(scenario, config)`` extrudes the scenario's static prisms once; then
``render(agent, crowd, obstacles, t)`` returns the two uint8 class-id images of instant t
(the goal is the scenario's ``agent_goal`` unless given). The Simulator's state plugs in
directly: ``sensors.render(sim.agent.data, sim.crowd, sim.obstacles, sim.t)``.

The walk signal is part of the picture: both sensors see the label map of instant t, in
which the crosswalks pedestrians may not enter (``traffic.crossing_allowed``) are
'crosswalk_closed' instead of 'crosswalk' (one copy of the label map per phase
combination, made on first use).
"""

from __future__ import annotations

import numpy as np

from hydro_crowd_sim.core.bev import BevRenderer
from hydro_crowd_sim.core.camera import SemanticCamera, scene_boxes, static_prisms
from hydro_crowd_sim.core.scenario import Scenario
from hydro_crowd_sim.core.sensors_config import SensorsConfig
from hydro_crowd_sim.core.state import AgentData, CrowdData, DynamicObstacles
from hydro_crowd_sim.core.traffic import crossing_allowed
from hydro_crowd_sim.core.world import LabelMap
from hydro_msgs_py.classes import CLASS_ID

CROSSWALK_ID = CLASS_ID['crosswalk']
CROSSWALK_CLOSED_ID = CLASS_ID['crosswalk_closed']


def crosswalk_cells(scenario: Scenario) -> tuple[np.ndarray, ...]:
    """Per crosswalk, the flat indices of the label map's 'crosswalk' cells whose centres lie
    in its polygon."""
    lm = scenario.label_map
    mask = lm.labels == CROSSWALK_ID
    flat = np.flatnonzero(mask)
    owner = scenario.on_crosswalk(lm.cell_centers(mask)) if scenario.crosswalks else \
        np.full(len(flat), -1)
    return tuple(flat[owner == k] for k in range(len(scenario.crosswalks)))


class SemanticSensors:
    """FPV camera + BEV renderer bound to one scenario's static world."""

    def __init__(self, scenario: Scenario, config: SensorsConfig | None = None) -> None:
        self.scenario = scenario
        self.config = config or SensorsConfig.load()
        self.prisms = static_prisms(scenario.label_map, self.config.prisms)
        self.camera = SemanticCamera(self.config.camera)
        self.bev_renderer = BevRenderer(self.config.bev)
        self._crosswalk_cells = crosswalk_cells(scenario)
        self._phase_maps: dict[bytes, LabelMap] = {}

    def label_map_at(self, t: float) -> LabelMap:
        """The label map as the sensors see it at time t: crosswalks closed to pedestrians
        (red pedestrian signal) painted 'crosswalk_closed'."""
        allowed = crossing_allowed(self.scenario, t)
        if allowed.all():
            return self.scenario.label_map
        key = allowed.tobytes()
        if key not in self._phase_maps:
            lm = self.scenario.label_map
            labels = lm.labels.copy()
            for cells, ok in zip(self._crosswalk_cells, allowed, strict=True):
                if not ok:
                    labels.flat[cells] = CROSSWALK_CLOSED_ID
            self._phase_maps[key] = LabelMap(labels, lm.origin, lm.resolution)
        return self._phase_maps[key]

    def fpv(self, agent: AgentData, boxes: np.ndarray, t: float) -> np.ndarray:
        """First-person class-id image (H, W) uint8 of the scene ``boxes`` (N, 7) at t."""
        pose = np.array([agent.position[0], agent.position[1], agent.yaw])
        return self.camera.render(pose, self.label_map_at(t), self.prisms, boxes)

    def bev(self, agent: AgentData, boxes: np.ndarray, t: float,
            goal: np.ndarray | None = None) -> np.ndarray:  # fmt: skip
        """BEV class-id map (H, W) uint8 at t with the agent's box and the goal marked."""
        pose = np.array([agent.position[0], agent.position[1], agent.yaw])
        goal = self.scenario.agent_goal if goal is None else goal
        return self.bev_renderer.render(pose, self.label_map_at(t), boxes, goal,
                                        0.5 * np.asarray(agent.box[:2]))  # fmt: skip

    def render(
        self,
        agent: AgentData,
        crowd: CrowdData | None,
        obstacles: DynamicObstacles | None,
        t: float,
        goal: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """(fpv, bev) of instant t (simulation time, s: the signal phase)."""
        boxes = scene_boxes(crowd, obstacles)
        return self.fpv(agent, boxes, t), self.bev(agent, boxes, t, goal)
