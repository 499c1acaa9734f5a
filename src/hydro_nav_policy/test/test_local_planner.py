"""The sampling-based local planner: configuration, closed-loop behaviour on synthetic contract
frames (stops for a person, passes an obstacle, waits for a car) and bad input."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import yaml

from hydro_crowd_sim.core.agent import HumanoidAgent, RobotParams
from hydro_msgs_py.classes import CLASS_ID
from hydro_msgs_py.data import (
    AgentOdometry,
    GoalPose,
    PedestrianSet,
    Plan,
    SemanticImage,
    VehicleSet,
)
from hydro_nav_policy.costmap import footprint_outline
from hydro_nav_policy.deployed_policy import Frames
from hydro_nav_policy.local_planner import (
    LocalPlanner,
    PlannerConfig,
    box_distance,
    predicted_clearance,
)

RES, SIZE, DT = 0.125, 64, 0.1
LIMITS = (np.array([-0.5, -0.5, -1.0]), np.array([1.5, 0.5, 1.0]))
GOAL = np.array([6.0, 0.0])
NS = 10**8  # 0.1 s


def world_bev(agent: HumanoidAgent, lethal) -> SemanticImage:
    """A BEV around the agent (``core/bev.py``'s pixel placement): sidewalk, lethal where
    ``lethal(x, y)`` (world points) says so."""
    i, j = np.meshgrid(np.arange(SIZE), np.arange(SIZE), indexing='ij')
    bx, by = (0.5 * SIZE - (i + 0.5)) * RES, (0.5 * SIZE - (j + 0.5)) * RES
    c, s = np.cos(agent.data.yaw), np.sin(agent.data.yaw)
    x, y = agent.data.position[0] + c * bx - s * by, agent.data.position[1] + s * bx + c * by
    labels = np.where(lethal(x, y), CLASS_ID['building'], CLASS_ID['sidewalk'])
    return SemanticImage(0, labels.astype(np.uint8))


def frames_of(agent: HumanoidAgent, step: int, bev: SemanticImage, peds=None, vehicles=None,
              plan: Plan | str | None = 'straight') -> Frames:
    a = agent.data
    c, s = np.cos(a.yaw), np.sin(a.yaw)
    body_v = np.array([[c, s], [-s, c]]) @ a.velocity
    stamp = step * NS
    if isinstance(plan, str):
        plan = Plan(0, np.array([[0.0, 0.0], GOAL]))
    empty = PedestrianSet(stamp, np.zeros(0, np.int64), np.zeros((0, 2)), np.zeros(0),
                          np.zeros((0, 3)))
    return Frames(pedestrians=peds or empty,
                  odometry=AgentOdometry(stamp, a.position.copy(), a.yaw, body_v, a.yaw_rate),
                  goal=GoalPose(0, GOAL), fpv=bev, bev=bev, vehicles=vehicles, plan=plan)


def people(stamp: int, xy, ids=None, cls=PedestrianSet, box=(0.3, 0.5, 1.7)) -> PedestrianSet:
    xy = np.atleast_2d(np.asarray(xy, dtype=np.float64))
    n = len(xy)
    return cls(stamp, np.arange(n) if ids is None else np.asarray(ids), xy, np.zeros(n),
               np.tile(box, (n, 1)))


def agent_at(x: float = 0.0, y: float = 0.0) -> HumanoidAgent:
    agent = HumanoidAgent(RobotParams())
    agent.reset(x, y, 0.0)
    return agent


def run(planner: LocalPlanner, agent: HumanoidAgent, seconds: float, lethal, peds_at=None,
        cars_at=None) -> list[dict]:
    """Closed loop: the planner commands the simulator's humanoid agent every 0.1 s."""
    log = []
    for k in range(round(seconds / DT)):
        peds = None if peds_at is None else peds_at(k)
        cars = None if cars_at is None else cars_at(k)
        d = planner.decide(frames_of(agent, k, world_bev(agent, lethal), peds, cars))
        assert np.isfinite(d.command).all()
        log.append({'xy': agent.data.position.copy(), 'yaw': agent.data.yaw, 'cmd': d.command,
                    'peds': peds, 'cars': cars})
        agent.step(d.command, DT)
    return log


def reached(log: list[dict], radius: float = 0.3) -> bool:
    """The run came within ``radius`` of the goal (where an episode ends)."""
    return min(float(np.hypot(*(e['xy'] - GOAL))) for e in log) < radius


def clearance(xy: np.ndarray, objects: PedestrianSet) -> float:
    rows = np.column_stack([objects.position, objects.yaw, 0.5 * objects.box[:, :2]])
    return float(box_distance(xy[None], rows).min())


@pytest.fixture
def planner() -> LocalPlanner:
    return LocalPlanner(LIMITS, RES)


def test_the_shipped_config_loads_and_bad_keys_fail_naming_them(tmp_path):
    cfg = PlannerConfig.load()
    data = dataclasses.asdict(cfg)
    path = tmp_path / 'p.yaml'
    path.write_text(yaml.safe_dump({**data, 'horizn': 2.0}))
    with pytest.raises(ValueError, match='horizn'):
        PlannerConfig.load(path)
    path.write_text(yaml.safe_dump({**data, 'robot_radius': 7.0}))
    with pytest.raises(ValueError, match=r'robot_radius.*\[0.05, 2'):
        PlannerConfig.load(path)
    path.write_text(yaml.safe_dump({**data, 'steps': 2.5}))
    with pytest.raises(ValueError, match='steps'):
        PlannerConfig.load(path)


def test_box_distance_is_signed():
    box = np.array([[0.0, 0.0, np.pi / 2, 1.0, 0.5]])  # 2 m long along world y
    pts = np.array([[0.0, 0.0], [0.0, 1.5], [1.5, 0.0]])
    np.testing.assert_allclose(box_distance(pts[:, None], box[None])[:, 0], [-0.5, 0.5, 1.0])


def test_it_walks_an_open_sidewalk_to_the_goal(planner):
    agent = agent_at()
    log = run(planner, agent, 6.0, lambda x, y: np.zeros_like(x, bool))
    assert reached(log)
    assert max(entry['cmd'][0] for entry in log) > 1.0


def test_it_stops_before_a_pedestrian_standing_in_its_way(planner):
    corridor = lambda x, y: np.abs(y) > 0.55  # noqa: E731  a 1.1 m wide corridor
    person = [2.5, 0.0]
    log = run(planner, agent_at(), 5.0, corridor, peds_at=lambda k: people(k * NS, person))
    gaps = [clearance(e['xy'], e['peds']) for e in log]
    assert min(gaps) > RobotParams().rest_depth / 2  # never touched
    assert log[-1]['xy'][0] < person[0] - 0.4  # stayed in front
    assert abs(log[-1]['cmd'][0]) < 0.1  # and stopped there


def test_it_passes_a_static_obstacle(planner):
    block = lambda x, y: (np.abs(x - 3.0) < 0.5) & (np.abs(y) < 0.5)  # noqa: E731
    agent = agent_at()
    log = run(planner, agent, 12.0, block)
    xy = np.array([e['xy'] for e in log])
    box = np.array([[3.0, 0.0, 0.0, 0.5, 0.5]])
    assert box_distance(xy[:, None], box[None]).min() > RobotParams().rest_width / 2
    assert reached(log)


def test_it_waits_for_a_car_crossing_ahead(planner):
    def car(k: int) -> VehicleSet:  # 4.5 x 1.8 m, driving along +y across x = 2.5 at 4 m/s
        return people(k * NS, [2.5, -12.0 + 4.0 * k * DT], [7], VehicleSet, (4.5, 1.8, 1.5))

    def cars(k: int) -> VehicleSet:
        v = car(k)
        return VehicleSet(v.stamp_ns, v.track_id, v.position, np.full(1, np.pi / 2), v.box)

    agent = agent_at()
    log = run(planner, agent, 9.0, lambda x, y: np.zeros_like(x, bool), cars_at=cars)
    gaps = [clearance(e['xy'], e['cars']) for e in log]
    assert min(gaps) > 0.3  # kept clear of the car
    crossing = 30  # s * 10: the car's rear passes x-axis (y = 0) at 3.56 s
    assert max(e['xy'][0] for e in log[:crossing]) < 2.5 - 0.9 - 0.15  # waited short of it
    assert agent.data.position[0] > 4.0  # and went on after it had passed


def test_bad_input_falls_back_says_why_once_and_stays_finite():
    said: list[str] = []
    planner = LocalPlanner(LIMITS, RES, log=said.append)
    agent = agent_at()
    open_bev = world_bev(agent, lambda x, y: np.zeros_like(x, bool))
    # no plan: the straight segment to the goal, said once over repeated decisions
    for k in range(3):
        d = planner.decide(frames_of(agent, k, open_bev, plan=None))
        assert d.command[0] > 0 and 'no plan' in d.reason
    assert sum('no plan' in s for s in said) == 1
    # a stale plan (it ends elsewhere)
    d = planner.decide(frames_of(agent, 3, open_bev, plan=Plan(0, np.array([[0, 0], [0, 9.0]]))))
    assert 'stale plan' in d.reason and d.command[0] > 0
    # no perceived objects with a plan: plain best safe command
    d = planner.decide(frames_of(agent, 4, open_bev))
    assert d.reason is None and d.safe
    # NaN among the pedestrians' poses (a tracker bypassing validation) are dropped
    peds = people(5 * NS, [[1.0, 0.0], [3.0, 3.0]])
    object.__setattr__(peds, 'position', np.array([[np.nan, 0.0], [3.0, 3.0]]))
    d = planner.decide(frames_of(agent, 5, open_bev, peds))
    assert 'non-finite pose dropped' in d.reason and np.isfinite(d.command).all()
    # a NaN velocity (the previous frame had a NaN position for the track) is held still
    peds = people(6 * NS, [[1.0, 0.0], [3.0, 3.0]])
    d = planner.decide(frames_of(agent, 6, open_bev, peds))
    assert 'non-finite velocity held still' in d.reason and np.isfinite(d.command).all()
    # an empty BEV (no free pixel): stop
    blind = SemanticImage(0, np.zeros((SIZE, SIZE), np.uint8))
    d = planner.decide(frames_of(agent, 7, blind))
    assert 'empty BEV' in d.reason
    np.testing.assert_array_equal(d.command, 0.0)
    # non-finite odometry: stop
    f = frames_of(agent, 8, open_bev)
    object.__setattr__(f.odometry, 'yaw', float('nan'))
    d = planner.decide(f)
    assert 'odometry' in d.reason
    np.testing.assert_array_equal(d.command, 0.0)
    assert len(said) == len(set(said))  # each reason once


def test_the_predicted_clearance_kernel_is_box_distance_at_the_predicted_poses():
    rng = np.random.default_rng(0)
    pos = rng.uniform(-3, 3, (6, 4, 2))
    rows = np.column_stack([rng.uniform(-3, 3, (5, 2)), rng.uniform(-3, 3, 5),
                            rng.uniform(0.1, 1, (5, 2)), rng.uniform(-1, 1, (5, 2)),
                            np.zeros(5)])
    times = np.array([0.2, 0.4, 0.6, 0.8])
    boxes = np.repeat(rows[None, :, :5], 4, 0)
    boxes[..., :2] += times[:, None, None] * rows[None, :, 5:7]
    want = box_distance(pos[:, :, None, :], boxes[None]).min(2)
    np.testing.assert_allclose(predicted_clearance(pos, rows, times), want, atol=1e-12)
    assert np.isinf(predicted_clearance(pos, np.zeros((0, 8)), times)).all()
    # turning at a constant yaw rate: the box follows the arc (Euler-integrated here) and
    # turns with it
    rows[:, 7] = rng.uniform(-1, 1, 5)
    h = 1e-4
    steps = np.arange(round(times[-1] / h)) * h
    boxes = np.repeat(rows[None, :, :5], 4, 0)
    for t, tau in enumerate(times):
        s_ = steps[steps < tau - 1e-12]
        angle = rows[None, :, 7] * s_[:, None]  # (S, N)
        vx = np.cos(angle) * rows[:, 5] - np.sin(angle) * rows[:, 6]
        vy = np.sin(angle) * rows[:, 5] + np.cos(angle) * rows[:, 6]
        boxes[t, :, 0] += vx.sum(0) * h
        boxes[t, :, 1] += vy.sum(0) * h
        boxes[t, :, 2] += rows[:, 7] * tau
    want = box_distance(pos[:, :, None, :], boxes[None]).min(2)
    np.testing.assert_allclose(predicted_clearance(pos, rows, times), want, atol=1e-3)


def test_the_env_runs_it_on_its_contract_frames_one_instance_per_episode():
    from hydro_nav_policy.env import EnvConfig, HydroCrowdNavEnv

    env = HydroCrowdNavEnv(EnvConfig(env='open', path_type='circle', density=5,
                                     scenario_set=None, action_space='continuous'))
    env.reset(seed=3)
    first = env.baseline_command('local_planner')
    planner = env._frame_controllers['local_planner']
    assert np.isfinite(first).all() and first[0] > 0  # it walks towards the goal
    env.step(env.config.actions.velocity_to_box(first))
    env.baseline_command('local_planner')
    assert env._frame_controllers['local_planner'] is planner  # kept its previous frame
    env.reset(seed=4)
    env.baseline_command('local_planner')
    assert env._frame_controllers['local_planner'] is not planner


def test_a_closed_crosswalk_is_lethal_unless_the_robot_stands_on_it():
    from hydro_nav_policy.costmap import on_closed_crosswalk, static_distance

    closed, agent = CLASS_ID['crosswalk_closed'], CLASS_ID['agent']
    labels = np.full((SIZE, SIZE), CLASS_ID['sidewalk'], np.uint8)
    labels[:20] = closed  # a red crossing ahead, the robot waits on the sidewalk
    labels[30:34, 30:34] = agent
    bev = SemanticImage(0, labels, 'base_link')
    assert not on_closed_crosswalk(labels)
    dist = static_distance(bev, RES)
    assert (dist[:20] == 0).all() and dist[30, 32] > 1.0
    labels[:40] = closed  # the robot on the crossing when it turned red
    labels[30:34, 30:34] = agent
    assert on_closed_crosswalk(labels)
    assert (static_distance(SemanticImage(0, labels, 'base_link'), RES) > 0).all()


def test_gap_acceptance_keeps_it_off_a_lane_a_fast_car_reaches_first():
    """A car at 10 m/s, 28 m up a lane that crosses the path 2 m ahead, reaches the crossing
    in about 2.8 s: beyond the 2 s rollouts, within the 4 s vehicle check. With the check the
    robot waits short of the lane, well clear of the car; checked over the rollouts alone, it
    walks on towards the lane and the car passes within half a metre."""
    def cars(k: int) -> VehicleSet:
        v = people(k * NS, [2.0, -28.0 + 10.0 * k * DT], [7], VehicleSet, (4.5, 1.8, 1.5))
        return VehicleSet(v.stamp_ns, v.track_id, v.position, np.full(1, np.pi / 2), v.box)

    free = lambda x, y: np.zeros_like(x, bool)  # noqa: E731
    cfg = PlannerConfig.load()
    assert cfg.vehicle_horizon > cfg.horizon
    careful = run(LocalPlanner(LIMITS, RES, cfg), agent_at(), 3.0, free, cars_at=cars)
    assert max(e['xy'][0] for e in careful) < 2.0 - 0.9 - 0.5
    assert min(clearance(e['xy'], e['cars']) for e in careful) > 0.6
    rash = run(LocalPlanner(LIMITS, RES, dataclasses.replace(cfg, vehicle_horizon=cfg.horizon)),
               agent_at(), 3.0, free, cars_at=cars)
    assert min(clearance(e['xy'], e['cars']) for e in rash) < 0.5


def test_a_person_coming_later_than_the_pedestrian_horizon_does_not_hold_it_back():
    """In a 1.1 m corridor someone walks at the robot from 6 m at 1 m/s. A contact predicted
    beyond the 1 s pedestrian horizon costs, it does not veto: the robot walks on until the
    contact is imminent and never touches; vetoing over the whole 2 s horizon (the old rule)
    stops it a metre further back."""
    corridor = lambda x, y: np.abs(y) > 0.55  # noqa: E731

    def person(k: int) -> PedestrianSet:
        return people(k * NS, [6.0 - 1.0 * k * DT, 0.0])

    cfg = PlannerConfig.load()
    logs = [run(LocalPlanner(LIMITS, RES, dataclasses.replace(cfg, pedestrian_horizon=h)),
                agent_at(), 3.0, corridor, peds_at=person)
            for h in (cfg.pedestrian_horizon, cfg.horizon)]
    ahead = [max(e['xy'][0] for e in log) for log in logs]
    assert ahead[0] > ahead[1] + 0.5
    for log in logs:
        assert min(clearance(e['xy'], e['peds']) for e in log) > RobotParams().rest_depth / 2


def test_the_footprint_outline_holds_the_corners_at_the_spacing_asked():
    pts = footprint_outline(0.3, 0.5, 0.0625)
    for corner in ([0.15, 0.25], [-0.15, 0.25], [-0.15, -0.25], [0.15, -0.25]):
        assert np.hypot(*(pts - corner).T).min() < 1e-12
    ring = np.vstack([pts, pts[:1]])
    assert np.hypot(*np.diff(ring, axis=0).T).max() <= 0.0625 + 1e-12
    np.testing.assert_allclose(np.abs(pts).max(0), [0.15, 0.25])


def test_the_signed_distance_read_between_pixel_centres_finds_a_wall_between_them():
    """A wall from x = 1 m up (pixel edges at multiples of 0.125 m): read bilinearly, the
    signed distance is the distance to the wall's edge on both sides of it, between centres
    too, where the nearest-pixel map is off by up to half a pixel."""
    from hydro_nav_policy.costmap import bilinear, signed_static_distance

    labels = np.full((SIZE, SIZE), CLASS_ID['sidewalk'], np.uint8)
    labels[:SIZE // 2 - 8] = CLASS_ID['building']  # rows whose centres lie beyond x = 1 m
    sdf = signed_static_distance(SemanticImage(0, labels), RES)
    x = np.array([0.0, 0.5, 0.8, 0.95, 1.05, 1.3])
    rows = 0.5 * SIZE - 0.5 - x / RES
    got = bilinear(sdf, rows, np.full_like(rows, SIZE / 2))
    np.testing.assert_allclose(got, 1.0 - x, atol=1e-9)
    free = signed_static_distance(SemanticImage(0, np.full((SIZE, SIZE), CLASS_ID['sidewalk'],
                                                              np.uint8)), RES)
    assert np.isfinite(bilinear(free, rows, rows)).all()


def gap_world(width: float):
    """A wall across x = 2.6-3.2 m with one opening of ``width`` m centred on the path."""
    return lambda x, y: (np.abs(x - 2.9) < 0.3) & (np.abs(y) > 0.5 * width)


def body_gap(log: list[dict], lethal) -> float:
    """The least distance from the robot's rest box to a lethal point, over the run (points
    sampled every 2 cm over the wall's faces near the path)."""
    xs, ys = np.meshgrid(np.arange(2.0, 3.8, 0.02), np.arange(-1.0, 1.0, 0.02))
    wall = np.column_stack([xs.ravel(), ys.ravel()])[lethal(xs.ravel(), ys.ravel())]
    half = np.array([RobotParams().rest_depth, RobotParams().rest_width]) / 2
    rows = np.array([[*e['xy'], e['yaw'], *half] for e in log])
    return float(box_distance(wall[:, None], rows[None]).min())


def test_its_box_passes_a_gap_narrower_than_its_disc_and_no_gap_narrower_than_its_body():
    """A 0.75 m opening (Environment 1's EOA gaps; 0.5 m body, 0.6 m disc + margins): the
    robot's box goes through without touching. A 0.4 m opening: it never goes through, never
    touches, and says so by stopping in front."""
    for width, passes in ((0.75, True), (0.4, False)):
        log = run(LocalPlanner(LIMITS, RES), agent_at(), 12.0, gap_world(width))
        assert body_gap(log, gap_world(width)) > 0.0
        assert reached(log) is passes
        if not passes:
            assert max(e['xy'][0] for e in log) < 2.6


def test_a_stuck_robot_pushes_through_with_the_comfort_costs_scaled():
    """A strong comfort cost (w_static 6) holds the robot in front of a 0.75 m opening;
    after ``patience`` s without progress it is stuck, scales the comfort costs down and goes
    through (never touching); with the scale at 1 it stays."""
    said: list[str] = []
    cfg = dataclasses.replace(PlannerConfig.load(), w_static=6.0)
    pushed = run(LocalPlanner(LIMITS, RES, cfg, log=said.append), agent_at(), 20.0,
                 gap_world(0.75))
    held = run(LocalPlanner(LIMITS, RES, dataclasses.replace(cfg, stuck_comfort_scale=1.0)),
               agent_at(), 20.0, gap_world(0.75))
    assert not reached(held)
    assert reached(pushed) and body_gap(pushed, gap_world(0.75)) > 0.0
    assert any(s.startswith('local_planner: stuck') for s in said)
