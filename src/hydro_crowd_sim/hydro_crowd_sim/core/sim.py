"""The simulator: a Scenario + its crowd + the humanoid agent, stepped by body-frame commands.

``Simulator(scenario, config)`` owns the state (``crowd``, ``agent``, ``obstacles``, ``t``);
``reset(seed)`` spawns the crowd and the vehicles from one seed (a seed fixes everything:
same seed, same trajectories, bit for bit); ``step(command)`` advances one ``dt``:

1. the agent moves under the command (``agent.HumanoidAgent``);
2. vehicles / the EOA obstacle at the new time (``scenario.obstacles_at``);
3. the reactive pedestrians take one social-force step (``crowd.step_crowd``) against walls,
   obstacles, the gates of crosswalks closed by a red signal (for people not already on
   them) and, when ``react_to_agent``, the agent; replayed pedestrians (``reactive=False``)
   are set from the replay source instead;
4. collisions, swept over the step so nothing tunnels (``collision``): the agent against
   pedestrians ('pedestrian') and against walls, buildings, obstacles and vehicles
   ('other'), the earliest contact in the step deciding; pedestrian-pedestrian contacts are
   counted as new contact onsets (a lasting contact counts once);
5. success (goal reached without collision), timeout (t >= time_limit), respawn of the
   pedestrians that finished their routes (density held).

The Gymnasium env and the ROS node wrap this class; sensors read ``crowd``, ``agent``,
``obstacles`` and ``scenario.geometry``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hydro_crowd_sim.core import scenario as world
from hydro_crowd_sim.core.agent import HumanoidAgent, RobotParams
from hydro_crowd_sim.core.collision import (
    boxes_from_arrays,
    contact_keys,
    count_new_contacts,
    crowd_contacts,
    first_contact,
    segments_as_boxes,
)
from hydro_crowd_sim.core.crowd import MODE_LOCKS, CrowdParams, body_boxes, step_crowd
from hydro_crowd_sim.core.spawn import KEEP_CLEAR_RADIUS
from hydro_crowd_sim.core.state import CrowdData, DynamicObstacles
from hydro_msgs_py.classes import CLASS_ID
from hydro_msgs_py.params import bounded, check_ranges, config_dir, load_params

MODES: tuple[str, ...] = tuple(MODE_LOCKS)
COLLISION_KINDS: tuple[str, ...] = ('pedestrian', 'other')


@dataclass(frozen=True)
class SimConfig:
    """How the simulation runs (``config/sim.yaml``)."""

    dt: float = bounded(0.1, 1e-3, 1.0)  # s
    mode: str = 'free'  # 'free' (deformable pedestrians), 'rigid' or a split (MODE_LOCKS)
    react_to_agent: bool = True  # pedestrians avoid the agent
    with_agent: bool = True  # False: crowd only (the RBC experiment)
    density: float | None = 1.0  # rho per m^2 of S_ped, [0, 10]; None: scenario's default N
    max_waypoints: int = bounded(8, 2, 64)
    respawn: bool = True  # finished pedestrians get a new route (density held)
    count_crowd_contacts: bool = False  # pedestrian-pedestrian contact statistics (RBC)

    def __post_init__(self) -> None:
        check_ranges(self, 'SimConfig.')
        d = self.density
        if d is not None and (isinstance(d, bool) or not isinstance(d, int | float)
                              or not 0.0 <= d <= 10.0):  # fmt: skip
            raise ValueError(f'SimConfig.density: {d!r} is outside the allowed range [0, 10] '
                             '(or null for the scenario default)')  # fmt: skip
        if self.mode not in MODES:
            raise ValueError(f'SimConfig.mode: {self.mode!r} is not one of {list(MODES)}')
        if not isinstance(self.max_waypoints, int) or isinstance(self.max_waypoints, bool):
            raise ValueError(f'SimConfig.max_waypoints: expected an integer, got '
                             f'{self.max_waypoints!r}')  # fmt: skip

    @classmethod
    def load(cls, path: str | Path | None = None) -> SimConfig:
        """Load from YAML (default ``config/sim.yaml``)."""
        return load_params(cls, path or config_dir() / 'sim.yaml')


@dataclass(frozen=True)
class StepResult:
    """What happened in one step."""

    t: float  # sim time after the step, s
    step: int  # steps taken since reset
    collision: str | None  # 'pedestrian', 'other' or None
    collision_class: int | None  # semantic class id of what the agent hit
    collision_index: int  # crowd slot, wall or obstacle index hit; -1 when none
    success: bool  # goal reached (and no collision)
    timeout: bool  # t >= time_limit without success or collision
    new_crowd_contacts: int  # pedestrian-pedestrian contact onsets in this step

    @property
    def terminated(self) -> bool:
        """The episode ends by its outcome (collision or success)."""
        return self.collision is not None or self.success

    @property
    def truncated(self) -> bool:
        """The episode ends by the time limit."""
        return self.timeout and not self.terminated


_PED_CLASS = CLASS_ID['pedestrian']
#: m in one step: farther, an obstacle jumped (a vehicle leaving the map for its approach)
JUMP = 5.0


class Simulator:
    """A Scenario, its crowd and the agent, stepped by body-frame commands (module doc)."""

    def __init__(
        self,
        scenario: world.Scenario,
        config: SimConfig | None = None,
        crowd_params: CrowdParams | None = None,
        robot_params: RobotParams | None = None,
    ) -> None:
        self.scenario = scenario
        self.config = config or SimConfig()
        self.crowd_params = crowd_params or CrowdParams.load()
        self._kernel_params = self.crowd_params.kernel()
        self.agent = HumanoidAgent(robot_params or RobotParams.load())
        self._walls = segments_as_boxes(scenario.geometry.walls)
        self._wall_class = np.asarray(scenario.geometry.wall_semantic, dtype=np.int64)
        self._wall_active = np.ones(len(self._walls), dtype=bool)
        self.crowd = CrowdData.empty(0, self.config.max_waypoints)
        self.obstacles = DynamicObstacles.empty(0)
        self.t = 0.0
        self.steps = 0
        self.crowd_contact_total = 0
        self._contacts = np.zeros(0, dtype=np.int64)
        self._rng = np.random.default_rng(0)
        self.episode: world.Episode | None = None
        self._eoa_pending = False  # the EOA obstacle still has to be placed ahead of the agent

    @property
    def crowd_contact_keys(self) -> np.ndarray:
        """Sorted keys i * N + j of the pedestrian pairs in contact during the last step."""
        return self._contacts

    # -- episode -------------------------------------------------------------------------

    def reset(self, seed: int, crowd: CrowdData | None = None) -> None:
        """Start an episode: crowd spawned at ``config.density`` (or the given ``crowd``,
        copied), vehicles and the EOA obstacle from ``seed``, the agent at its start."""
        self._rng = np.random.default_rng(seed)
        sc = self.scenario
        if crowd is None:
            crowd = world.spawn_crowd(sc, self.config.density, self._rng,
                                      max_waypoints=self.config.max_waypoints)  # fmt: skip
            if self.config.with_agent and sc.crowd_layout != 'replay':
                self._clear_agent_start(crowd)
        else:
            crowd = crowd.copy()
        self.crowd = crowd
        self.episode = world.start_episode(sc, seed)
        self._eoa_pending = self.config.with_agent and np.isfinite(self.episode.eoa_time)
        self.t = 0.0
        self.steps = 0
        self.crowd_contact_total = 0
        self.obstacles = world.obstacles_at(self.episode, 0.0)
        self._apply_replay()
        x, y, yaw = (float(v) for v in sc.agent_start)
        self.agent.reset(x, y, yaw)
        self._contacts = self._crowd_contact_keys(body_boxes(self.crowd), body_boxes(self.crowd))

    def _clear_agent_start(self, crowd: CrowdData) -> None:
        """Move the pedestrians spawned within KEEP_CLEAR_RADIUS of the agent's start
        elsewhere (the density holds): an episode must not begin in a collision."""
        start = np.asarray(self.scenario.agent_start[:2], dtype=np.float64)
        near = crowd.active & (np.hypot(*(crowd.position - start).T) <= KEEP_CLEAR_RADIUS)
        if near.any():
            crowd.active[near] = False
            world.respawn(self.scenario, crowd, self._rng, 0.0, keep_clear=start[None])

    def _apply_replay(self) -> None:
        """Set the replayed (non-reactive) pedestrians from the scenario's replay at ``t``."""
        replay = getattr(self.scenario, 'replay', None)
        if replay is not None:
            replay.apply(self.crowd, self.t)

    # -- one step ------------------------------------------------------------------------

    def step(self, command: np.ndarray | None = None) -> StepResult:
        """Advance one ``dt`` under ``command`` = (v_forward, v_lateral, yaw_rate)."""
        cfg, sc = self.config, self.scenario
        dt = cfg.dt
        a0 = self.agent.box_row()
        if cfg.with_agent:
            self.agent.step(np.zeros(3) if command is None else command, dt)
        a1 = self.agent.box_row()
        obs0 = self._obstacle_boxes()
        obs_was_active = self.obstacles.active
        self.t = (self.steps + 1) * dt
        self.steps += 1
        if self._eoa_pending and self.t >= self.episode.eoa_time:
            self._eoa_pending = False  # it appears ahead of wherever the agent is now
            self.episode = world.place_eoa(self.episode, self.agent.data.position)
        self.obstacles = world.obstacles_at(self.episode, self.t)
        obs1 = self._obstacle_boxes()
        # a vehicle entering the map (or the EOA obstacle appearing) has no sweep, nor one
        # leaving it (it jumps to its lane's approach, ``traffic.OFF_MAP`` m off the map)
        jumped = np.hypot(*(obs1[:, :2] - obs0[:, :2]).T) > JUMP
        obs_appeared = self.obstacles.active & (~obs_was_active | jumped)
        obs0[obs_appeared] = obs1[obs_appeared]

        prev = body_boxes(self.crowd)
        was_active = self.crowd.active.copy()
        statics = np.concatenate([self._walls, obs1[self.obstacles.active]])
        gates = segments_as_boxes(world.closed_crosswalk_walls(sc, self.t))
        # people already on a crosswalk finish crossing; the others stop at its gate
        gated = sc.on_crosswalk(self.crowd.position) < 0 if len(gates) else None
        step_crowd(self.crowd, self.crowd_params, dt, statics, self._agent_for_crowd(a1),
                   mode=cfg.mode, kernel_params=self._kernel_params, gates=gates,
                   gated=gated)  # fmt: skip
        self._apply_replay()
        now = body_boxes(self.crowd)
        appeared = self.crowd.active & ~was_active  # replayed people entering: no sweep
        prev[appeared] = now[appeared]

        hit_kind, hit_class, hit_index = None, None, -1
        if cfg.with_agent:
            hit_kind, hit_class, hit_index = self._agent_collision(a0, a1, prev, now, obs0, obs1)

        new_contacts = 0
        if cfg.count_crowd_contacts:
            keys = self._crowd_contact_keys(prev, now)
            new_contacts = count_new_contacts(self._contacts, keys)
            self._contacts = keys
            self.crowd_contact_total += new_contacts

        success = bool(
            cfg.with_agent
            and hit_kind is None
            and np.hypot(*(self.agent.data.position - sc.agent_goal)) <= sc.goal_radius
        )
        timeout = bool(self.t >= sc.time_limit - 1e-9)
        if cfg.respawn:
            clear = self.agent.data.position[None] if cfg.with_agent else None
            world.respawn(sc, self.crowd, self._rng, self.t, keep_clear=clear)
        return StepResult(
            t=self.t,
            step=self.steps,
            collision=hit_kind,
            collision_class=hit_class,
            collision_index=hit_index,
            success=success,
            timeout=timeout and not success and hit_kind is None,
            new_crowd_contacts=new_contacts,
        )

    def _agent_for_crowd(self, a1: np.ndarray) -> np.ndarray | None:
        return a1 if self.config.with_agent and self.config.react_to_agent else None

    def _obstacle_boxes(self) -> np.ndarray:
        o = self.obstacles
        return boxes_from_arrays(o.center, o.yaw, o.half_extent)

    def _agent_collision(self, a0, a1, prev, now, obs0, obs1):
        """The agent's earliest contact in the step: (kind, class id, index) or Nones."""
        best = (None, None, -1, 2.0)
        k, t = first_contact(a0, a1, prev, now, self.crowd.active)
        if k >= 0:
            best = ('pedestrian', _PED_CLASS, int(k), t)
        k, t = first_contact(a0, a1, self._walls, self._walls, self._wall_active)
        if k >= 0 and t < best[3]:
            best = ('other', int(self._wall_class[k]), int(k), t)
        k, t = first_contact(a0, a1, obs0, obs1, self.obstacles.active)
        if k >= 0 and t < best[3]:
            best = ('other', int(self.obstacles.semantic[k]), int(k), t)
        return best[:3]

    def _crowd_contact_keys(self, prev: np.ndarray, now: np.ndarray) -> np.ndarray:
        if not self.config.count_crowd_contacts:
            return np.zeros(0, dtype=np.int64)
        moved = np.hypot(*(now[:, :2] - prev[:, :2]).T)[self.crowd.active]
        max_step = float(np.max(moved, initial=0.0))
        pairs = crowd_contacts(prev, now, self.crowd.active, max_step)
        return contact_keys(pairs, self.crowd.n)
