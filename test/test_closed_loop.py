"""Closed loop over ROS: sim_node (lockstep) + policy_node + the bag recorder, real processes.

One run answers three questions of issue 7: the episode ends with the outcome the simulator
reports; lockstep reproduces the in-process Gymnasium episode of the same seed and policy step
for step (every command, every pose); the recorded bag evaluates (scripts/evaluate_bag.py) to
the metrics of the in-process episode.
"""

from __future__ import annotations

import dataclasses
import json
import math
import signal
import subprocess

import numpy as np
import pytest
import torch as th
from node_helpers import (
    SIM_ARGS,
    TRAIN_CONFIG,
    policy_args,
    sim_args,
    tiny_model,
    wait_decided,
)

from hydro_msgs_py import convert, topics
from hydro_msgs_py.bag import read_bag
from hydro_msgs_py.data import Outcome
from hydro_msgs_py.params import robot_box
from hydro_nav_policy.deployed_policy import DeployedPolicy
from hydro_nav_policy.env import HydroCrowdNavEnv
from hydro_nav_policy.frame_sync import SUBSCRIPTION_ORDER, FrameSync, PlanInput
from hydro_nav_policy.local_planner import LocalPlanner
from hydro_nav_policy.metrics import episode_metrics
from hydro_nav_policy.policy_node import configured_control_period
from hydro_nav_policy.splits import ScenarioSpec

from conftest import REPO

SPEC = ScenarioSpec('test', 'open', 'circle', 12, 3)
RECORDED = [t.name for t in topics.CONTRACT if t.name != topics.CMD_VEL] + [
    f'{topics.CMD_VEL}:geometry_msgs/msg/TwistStamped']


@pytest.fixture(scope='module')
def model(tmp_path_factory):
    return tiny_model(tmp_path_factory.mktemp('tiny_model'))


def in_process_episode(model_path):
    """The Gymnasium episode of SPEC under the model: commands, poses, trace."""
    policy = DeployedPolicy.load(model_path, np.array(robot_box()))
    env = HydroCrowdNavEnv(dataclasses.replace(TRAIN_CONFIG, record_trace=True),
                           encoders=policy.encoders)
    threads = th.get_num_threads()
    th.set_num_threads(1)
    try:
        obs, _ = env.reset(options={'spec': SPEC})
        commands, poses = [], [env.sim.agent.data.position.copy()]
        while True:
            action, _ = policy.model.predict(obs, deterministic=True)
            commands.append(env.command_of(action))
            obs, _, terminated, truncated, info = env.step(action)
            poses.append(env.sim.agent.data.position.copy())
            if terminated or truncated:
                return np.array(commands), np.array(poses), info
    finally:
        th.set_num_threads(threads)


def bag_run(bag):
    """/sim/step signals, /odom positions and /cmd_vel commands by stamp."""
    steps, poses, commands = [], {}, {}
    for m in read_bag(bag, [topics.SIM_STEP, topics.ODOM, topics.CMD_VEL]):
        if m.topic == topics.SIM_STEP:
            steps.append(convert.step_from_msg(m.msg))
        elif m.topic == topics.ODOM:
            o = convert.odometry_from_msg(m.msg)
            poses[o.stamp_ns] = o.position
        else:
            commands[convert.time_to_stamp(m.msg.header.stamp)] = \
                convert.command_from_msg(m.msg).as_array()
    return steps, poses, commands


def lockstep_episode(nodes, python, tmp_path, model):
    """One lockstep episode of SPEC through sim_node and policy_node, every contract topic
    and the stamped commands recorded: the bag."""
    bag = tmp_path / 'bag'
    recorder = nodes.start(python, str(REPO / 'scripts' / 'record_bag.py'), str(bag),
                           '--topics', *RECORDED)
    nodes.start(*policy_args(model, '-p', 'cmd_stamped:=true', '-p', 'reliable_inputs:=true',
                             '-p', 'wait_cmd_subscribers:=2'))  # the sim and the recorder
    sim = nodes.start(*sim_args('-p', 'timing:=lockstep', '-p', 'cmd_stamped:=true',
                                '-p', f'seed:={SPEC.seed}', '-p', 'episodes:=1',
                                '-p', 'wait_subscribers:=2', '-p', 'wait_step_subscribers:=1'))
    assert sim.wait(timeout=90) == 0, nodes.output(sim)
    recorder.send_signal(signal.SIGINT)
    assert recorder.wait(timeout=20) == 0, nodes.output(recorder)
    return bag


def test_lockstep_episode_matches_the_gym_episode_and_its_bag(nodes, python, tmp_path, model):
    bag = lockstep_episode(nodes, python, tmp_path, model)
    commands, poses, info = in_process_episode(model)
    steps, bag_poses, bag_commands = bag_run(bag)
    # the outcome the simulator reports on /sim/step, after as many decisions and as much
    # simulated time, is the Gym episode's
    assert [s.step for s in steps] == list(range(len(commands) + 1))
    assert steps[-1].outcome.name.lower() == info['outcome']
    assert steps[-1].stamp_ns - steps[0].stamp_ns == round(info['t'] * 1e9)
    # one command advances one control period (3 sub-steps of dt; the last may end early)
    gaps = np.diff([s.stamp_ns for s in steps])
    assert np.all(gaps[:-1] == 300_000_000) and 0 < gaps[-1] <= 300_000_000, gaps
    # step for step: every command (stamped with the observation it answers) and every pose
    stamps = [s.stamp_ns for s in steps]
    for k, stamp in enumerate(stamps[:-1]):
        np.testing.assert_array_equal(bag_commands[stamp], commands[k], err_msg=f'step {k}')
    np.testing.assert_array_equal(np.array([bag_poses[s] for s in stamps]), poses)

    out = tmp_path / 'evaluation.json'
    done = nodes.start(python, str(REPO / 'scripts' / 'evaluate_bag.py'), str(bag),
                       '--out', str(out))
    assert done.wait(timeout=60) == 0, nodes.output(done)
    row = json.loads(out.read_text())['episodes'][0]
    live = dataclasses.asdict(episode_metrics(info['trace']))
    assert row.keys() >= live.keys()
    for key, value in live.items():
        if isinstance(value, float):
            assert math.isclose(row[key], value, rel_tol=1e-9, abs_tol=1e-9) or (
                math.isnan(value) and math.isnan(row[key])), key
        else:
            assert row[key] == value, key


LAUNCH = str(REPO / 'scripts' / 'launch_stack.py')
SIM_SCENARIO = [a for a in SIM_ARGS]  # -p env:=open ... reach every node of the stack


def test_the_record_launch_file_runs_episodes_into_an_evaluable_bag(nodes, python, tmp_path,
                                                                     model):
    nodes.env['HYDRO_RUN_DIR'] = str(tmp_path)
    stack = nodes.start(python, LAUNCH, str(REPO / 'config' / 'launch' / 'sim_policy_record.yaml'),
                        '--set', f'model={model}', '--set', 'seed=11', '--set', 'episodes=2',
                        '--set', f'control_period={TRAIN_CONFIG.control_period}',
                        '--until', 'sim', '--ros-args', *SIM_SCENARIO)
    assert stack.wait(timeout=90) == 0, nodes.output(stack)
    # the outcomes the simulator published on /sim/step (the last step of each episode)
    ended = [s.outcome.name.lower() for s in bag_run(tmp_path / 'bag')[0]
             if s.outcome is not Outcome.RUNNING]
    assert len(ended) == 2, nodes.output(stack)
    evaluation = tmp_path / 'evaluation.json'
    done = nodes.start(python, str(REPO / 'scripts' / 'evaluate_bag.py'), str(tmp_path / 'bag'),
                       '--out', str(evaluation))
    assert done.wait(timeout=60) == 0, nodes.output(done)
    rows = json.loads(evaluation.read_text())['episodes']
    assert [r['outcome'] for r in rows] == ended


def test_the_robot_profile_drives_the_policy_from_remapped_topics(nodes, python, model):
    remaps = ['-r', '/odom:=/robot/odom', '-r', '/crowd/pedestrians:=/tracker/people/poses',
              '-r', '/crowd/boxes:=/tracker/people/boxes',
              '-r', '/camera/semantic:=/front_camera/semantic',
              '-r', '/bev/semantic:=/mapping/semantic_bev', '-r', '/goal_pose:=/navigation/goal',
              '-r', '/cmd_vel:=/robot/cmd_vel']
    sim = nodes.start(*sim_args(*remaps))
    stack = nodes.start(python, LAUNCH, str(REPO / 'config' / 'robot_profile.yaml'),
                        '--set', f'model={model}')
    wait_decided(nodes, python)
    assert sim.poll() is None and stack.poll() is None


def test_the_realtime_launch_file_closes_the_loop(nodes, python, tmp_path, model):
    nodes.env['HYDRO_RUN_DIR'] = str(tmp_path)
    events = tmp_path / 'events.jsonl'
    stack = nodes.start(python, LAUNCH, str(REPO / 'config' / 'launch' / 'sim_policy.yaml'),
                        '--events', str(events),
                        '--set', f'model={model}', '--set', 'seed=4', '--until', 'sim',
                        '--set', f'control_period={TRAIN_CONFIG.control_period}',
                        '--ros-args',
                        *SIM_SCENARIO, '-p', 'real_time_factor:=4.0', '-p', 'episodes:=1')
    assert stack.wait(timeout=90) == 0, nodes.output(stack)
    # the graph connected, then the simulator ended after its one episode with 0
    happened = [e for e in map(json.loads, events.read_text().splitlines())
                if e['event'] in ('connected', 'stopping')]
    assert [e['event'] for e in happened] == ['connected', 'stopping']
    assert happened[1] == {'event': 'stopping', 'reason': 'until', 'node': 'sim', 'code': 0}
    # the policy node says nothing else that it decided (a watchdog's zero is a command too)
    assert 'first decision' in nodes.output(stack)


def test_the_planner_launch_file_decides_on_complete_observations_reproducibly(nodes, python,
                                                                              tmp_path):
    """``config/launch/sim_planner_record.yaml`` (policy_node with ``controller:=planner``, as
    the main job's policy, in lockstep) on a road scenario, two episodes: every command the
    node sent is the one a single in-process LocalPlanner gives on the recorded frames in
    order, the vehicles included, with each episode's own goal and plan, keeping the previous
    frame (the objects' velocities) and command from period to period. It fails if the node
    decides on an observation before its vehicles arrive, or on an episode's first
    observation before its goal and plan (the main job then differed run to run), or if it
    forgets its history each decision (its old 0.1 s frame period against the 0.3 s control
    period)."""
    nodes.env['HYDRO_RUN_DIR'] = str(tmp_path)
    stack = nodes.start(python, LAUNCH, str(REPO / 'config' / 'launch' / 'sim_planner_record.yaml'),
                        '--set', 'env=2', '--set', 'path_type=LANE', '--set', 'density=0.5',
                        '--set', 'seed=1000', '--set', 'episodes=2', '--until', 'sim')
    try:  # a stack that hangs says where (its nodes' output), not only that it timed out
        code = stack.wait(timeout=150)
    except subprocess.TimeoutExpired:
        pytest.fail(f'the stack did not finish in 150 s:\n{nodes.output(stack)}')
    assert code == 0, nodes.output(stack)

    env = HydroCrowdNavEnv(TRAIN_CONFIG)
    limits = (env.config.actions.low, env.config.actions.high)
    kept, forgetful = (LocalPlanner(limits, env.sensors_config.bev.resolution) for _ in 'ab')
    # each episode's goal and plan by stamp (the episode's first): the recorder may log the
    # next episode's goal before the command answering this episode's last observation
    bag = tmp_path / 'bag'
    goal_of = {g.stamp_ns: g for g in (convert.goal_from_msg(m.msg)
                                       for m in read_bag(bag, [topics.GOAL_POSE]))}
    plan_of = {}
    for m in read_bag(bag, [topics.PLAN]):
        plans = PlanInput()
        assert plans.receive(m.msg) is None
        plan_of[plans.plan.stamp_ns] = plans.plan
    sync = FrameSync()
    sent, mine, theirs, goals, seen_vehicles, answered = [], [], [], [], 0, {}
    for m in read_bag(bag, [t.name for t in topics.CONTRACT if t.name != topics.GOAL_POSE]):
        if m.topic == topics.CMD_VEL:
            stamp = convert.time_to_stamp(m.msg.header.stamp)
            if stamp not in sync.complete():  # the watchdog's zero commands (wall clock)
                continue
            if stamp in answered:  # a resent observation's answer, sent again
                np.testing.assert_array_equal(convert.command_from_msg(m.msg).as_array(),
                                              answered[stamp])
                continue
            answered[stamp] = convert.command_from_msg(m.msg).as_array()
            goal = goal_of[max(t for t in goal_of if t <= stamp)]
            plan = plan_of[max(t for t in plan_of if t <= stamp)]
            frames = sync.frames(stamp, goal, plan)
            assert frames.vehicles is not None, f'no vehicles at {stamp}'
            seen_vehicles += len(frames.vehicles.track_id)
            if not goals or goals[-1] != goal.stamp_ns:
                kept.reset_history()  # a new goal message: the node starts over, as here
                goals.append(goal.stamp_ns)
                assert plan.stamp_ns == goal.stamp_ns
            sent.append(answered[stamp])
            mine.append(kept.command(frames))
            forgetful.reset_history()
            theirs.append(forgetful.command(frames))
        elif m.topic in SUBSCRIPTION_ORDER:
            sync.add(m.topic, m.msg)
    assert len(goals) == 2 and seen_vehicles > 0 and len(sent) > 20
    # each episode's first observation (stamped as its goal) answered in the bag: the node
    # waited for the recorder to hear it (wait_cmd_subscribers) before its first decision
    assert set(goal_of) <= set(answered), (sorted(goal_of), min(answered))
    assert configured_control_period() == pytest.approx(0.3)
    np.testing.assert_array_equal(np.array(sent), np.array(mine))
    assert not np.array_equal(np.array(sent), np.array(theirs))
