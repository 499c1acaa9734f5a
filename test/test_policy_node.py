"""policy_node as a real process: watchdog, a killed policy, checkpoint reload (and its digest),
no simulator."""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys
import zipfile

import pytest
from node_helpers import (
    PROBE,
    executable,
    policy_args,
    sim_args,
    tiny_model,
    wait_decided,
    wait_for_text,
    wait_stopping,
)

from hydro_nav_policy.model_io import sidecar_path
from hydro_nav_policy.model_trust import sha256_of


@pytest.fixture(scope='module')
def model(tmp_path_factory):
    return tiny_model(tmp_path_factory.mktemp('tiny_model'))


def realtime_pair(nodes, python, model):
    sim = nodes.start(*sim_args('-p', 'real_time_factor:=2.0'))
    policy = nodes.start(*policy_args(model))
    wait_decided(nodes, python)
    return sim, policy


def test_killing_the_policy_leaves_the_sim_running(nodes, python, model):
    sim, policy = realtime_pair(nodes, python, model)
    policy.send_signal(signal.SIGKILL)
    policy.wait(timeout=10)
    listener = nodes.start(python, PROBE, 'listen', '/sim/step', '--count', '20')
    assert listener.wait(timeout=30) == 0, nodes.output(listener)
    assert sim.poll() is None, nodes.output(sim)


def test_the_watchdog_stops_the_robot_when_inputs_stall(nodes, python, model):
    sim, policy = realtime_pair(nodes, python, model)
    sim.send_signal(signal.SIGSTOP)  # every input stalls at once
    try:
        out = wait_for_text(nodes, policy, 'watchdog: no /crowd/pedestrians, /crowd/boxes')
        assert 'publishing zero velocity' in out
        listener = nodes.start(python, PROBE, 'listen', '/cmd_vel', '--count', '3')
        assert listener.wait(timeout=30) == 0, nodes.output(listener)
        commands = [json.loads(x)['command'] for x in nodes.output(listener).splitlines()]
        assert commands == [[0.0, 0.0, 0.0]] * 3
    finally:
        sim.send_signal(signal.SIGCONT)
    wait_decided(nodes, python)  # inputs back: it decides again


def test_a_new_checkpoint_is_loaded_when_announced_and_a_bad_one_is_not(nodes, python, model):
    policy = nodes.start(*policy_args(model, '-p', f'checkpoint_dir:={model.parent}'))
    assert wait_stopping(nodes, python) == [0.0, 0.0, 0.0]  # up, no inputs: the watchdog
    bad = nodes.start(python, PROBE, 'announce', str(model.parent / 'missing.zip'))
    assert bad.wait(timeout=30) == 0, nodes.output(bad)
    wait_for_text(nodes, policy, f'checkpoint {model.parent / "missing.zip"} not loaded')
    outside = nodes.start(python, PROBE, 'announce', f'{model.parent}/../elsewhere/model.zip')
    assert outside.wait(timeout=30) == 0, nodes.output(outside)
    wait_for_text(nodes, policy, f'checkpoint {model.parent}/../elsewhere/model.zip refused: '
                                 f'not inside checkpoint_dir ({model.parent})')
    plain = nodes.start(python, PROBE, 'announce', str(model))  # no digest: refused
    assert plain.wait(timeout=30) == 0, nodes.output(plain)
    wait_for_text(nodes, policy, f'checkpoint {model} refused: {model}: announced without a '
                                 'sha256')
    good = nodes.start(python, PROBE, 'announce', str(model),
                       '--sha256', sha256_of(model.read_bytes()))
    assert good.wait(timeout=30) == 0, nodes.output(good)
    wait_for_text(nodes, policy, f'switched to checkpoint {model}')
    assert policy.poll() is None


def test_a_checkpoint_altered_after_its_digest_is_refused_and_the_robot_drives_on(
        nodes, python, model, tmp_path):
    checkpoint = tmp_path / 'out' / 'checkpoint.zip'
    checkpoint.parent.mkdir()
    shutil.copy(model, checkpoint)
    shutil.copy(sidecar_path(model), sidecar_path(checkpoint))
    digest = sha256_of(checkpoint.read_bytes())  # as the trainer announces it
    nodes.start(*sim_args('-p', 'real_time_factor:=2.0'))
    policy = nodes.start(*policy_args(checkpoint, '-p',
                                      f'checkpoint_dir:={checkpoint.parent}'))
    wait_decided(nodes, python)
    with zipfile.ZipFile(checkpoint, 'a') as archive:  # still a loadable model, other bytes
        archive.writestr('extra.txt', 'tampered')
    announce = nodes.start(python, PROBE, 'announce', str(checkpoint), '--sha256', digest)
    assert announce.wait(timeout=30) == 0, nodes.output(announce)
    wait_for_text(nodes, policy, f'checkpoint {checkpoint} refused: {checkpoint}: sha256 '
                                 f'{sha256_of(checkpoint.read_bytes())}, announced {digest}: '
                                 'keeping the running model')
    listener = nodes.start(python, PROBE, 'listen', '/cmd_vel', '--count', '10')
    assert listener.wait(timeout=30) == 0, nodes.output(listener)
    commands = [json.loads(x)['command'] for x in nodes.output(listener).splitlines()]
    assert any(c != [0.0, 0.0, 0.0] for c in commands), commands  # decisions, not stops
    assert 'switched to checkpoint' not in nodes.output(policy)
    assert policy.poll() is None


def test_checkpoints_are_refused_without_a_checkpoint_dir(nodes, python, model):
    """Anyone on the graph can publish on the checkpoint topic: unset, nothing is loaded."""
    policy = nodes.start(*policy_args(model))
    assert wait_stopping(nodes, python) == [0.0, 0.0, 0.0]  # up, no inputs: the watchdog
    announce = nodes.start(python, PROBE, 'announce', str(model))
    assert announce.wait(timeout=30) == 0, nodes.output(announce)
    wait_for_text(nodes, policy, f'checkpoint {model} refused: not inside checkpoint_dir '
                                 '(unset: none are loaded)')
    assert 'switched to checkpoint' not in nodes.output(policy)


def test_the_policy_never_imports_the_simulator(model, ros_env):
    code = ('import sys, numpy as np\n'
            'from hydro_nav_policy.policy_node import PolicyNode\n'
            'from hydro_msgs_py.params import robot_box\n'
            'from hydro_nav_policy.deployed_policy import DeployedPolicy\n'
            f'DeployedPolicy.load({str(model)!r}, np.array(robot_box()))\n'
            'print(sorted(m for m in sys.modules if m.startswith("hydro_crowd_sim")))\n')
    out = subprocess.run([sys.executable, '-c', code], env=ros_env, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == '[]'


#: a robot's tracker: ordinary rclpy messages (the policy subscribes to the pedestrian topics
#: raw and decodes the bytes with numpy), markers labelled so no two share a layout
TRACKER = """
import time, numpy as np, rclpy
from rclpy.node import Node
from hydro_msgs_py import convert, topics
from hydro_msgs_py.backend import RclpyBackend
from hydro_msgs_py.data import AgentOdometry, GoalPose, PedestrianSet, SemanticImage
from hydro_msgs_py.qos import qos_for
STAMP = 1_000_000_000
rclpy.init()
node = Node('tracker')
pubs = {t.name: node.create_publisher(RclpyBackend.message_class(t.type), t.name, qos_for(t.name))
        for t in topics.CONTRACT if t.name in (topics.PEDESTRIANS, topics.BOXES, topics.ODOM,
        topics.CAMERA_SEMANTIC, topics.BEV_SEMANTIC, topics.GOAL_POSE, topics.PLAN)}
answers, every = {}, []  # the first command for each stamp; every command's stamp and value
def on_answer(m):
    stamp, command = convert.time_to_stamp(m.header.stamp), convert.command_from_msg(m)
    answers.setdefault(stamp, command)
    every.append((stamp, command.as_array().tolist()))
node.create_subscription(RclpyBackend.message_class('geometry_msgs/msg/TwistStamped'),
                         topics.CMD_VEL, on_answer, qos_for(topics.CMD_VEL))
peds = PedestrianSet(stamp_ns=STAMP, track_id=np.array([3, 8, 11, 20]),
                     position=np.array([[1.0, 0.5], [2.0, -1.0], [4.0, 0.0], [0.5, 3.0]]),
                     yaw=np.array([0.1, 3.0, -1.5, 0.7]), box=np.full((4, 3), [0.4, 0.6, 1.7]))
markers = convert.pedestrians_to_markers(peds)
for i, m in enumerate(markers.markers[1:]):
    m.text = 'person' * i
# the markers as they are
image = convert.image_to_msg(SemanticImage(STAMP, np.zeros((64, 64), np.uint8)))
msgs = {topics.PEDESTRIANS: convert.pedestrians_to_pose_array(peds), topics.BOXES: markers,
        topics.CAMERA_SEMANTIC: image, topics.BEV_SEMANTIC: image,
        topics.ODOM: convert.odometry_to_msg(AgentOdometry(STAMP, np.zeros(2), 0.0, np.zeros(2),
                                                           0.0))}
pubs[topics.GOAL_POSE].publish(convert.goal_to_msg(GoalPose(0, np.array([10.0, 0.0]), 0.0)))
# the plan
deadline = time.monotonic() + 60
while STAMP not in answers and time.monotonic() < deadline:
    for topic, msg in msgs.items():
        pubs[topic].publish(msg)
    end = time.monotonic() + 0.2
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
print('answer', answers[STAMP].as_array().tolist() if STAMP in answers else None, flush=True)
raise SystemExit(0 if STAMP in answers else 'no answer')
"""


RESEND = """
deadline = time.monotonic() + 30  # the set published again: a lockstep simulator's resend
while sum(stamp == STAMP for stamp, _ in every) < 2 and time.monotonic() < deadline:
    for topic, msg in msgs.items():
        pubs[topic].publish(msg)
    end = time.monotonic() + 0.5
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
print('every', json.dumps([c for stamp, c in every if stamp == STAMP]), flush=True)
"""


def test_an_observation_sent_again_is_answered_again_with_the_same_command(nodes, python,
                                                                           model):
    """A lockstep simulator republishes an observation whose answer it did not get: the node
    sends the same command again (it used to stay silent, and the run hung)."""
    policy = nodes.start(*policy_args(model, '-p', 'cmd_stamped:=true'))
    code = 'import json\n' + TRACKER.replace("print('answer'", RESEND + "print('answer'")
    tracker = nodes.start(python, '-c', code)
    assert tracker.wait(timeout=90) == 0, nodes.output(tracker) + nodes.output(policy)
    line = next(x for x in nodes.output(tracker).splitlines() if 'every [' in x)
    sent = json.loads(line.split('every ', 1)[1])
    assert len(sent) >= 2 and all(c == sent[0] for c in sent), sent


def test_a_trackers_ordinary_messages_are_decoded(nodes, python, model):
    policy = nodes.start(*policy_args(model, '-p', 'cmd_stamped:=true'))
    tracker = nodes.start(python, '-c', TRACKER)
    assert tracker.wait(timeout=90) == 0, nodes.output(tracker) + nodes.output(policy)
    out = nodes.output(policy)
    assert 'first decision, on the observation stamped 1000000000' in out
    assert 'rejected' not in out
    # no /plan: the straight segment to the goal, said once
    assert out.count('no /plan received: following the straight segment') == 1, out


@pytest.mark.parametrize(('plan', 'said'), [
    ("dataclasses.replace(PLAN, frame_id='map')", "/plan in frame 'map', not 'odom'"),
    ('PLAN_NAN', '/plan rejected: /plan.poses[1].position: non-finite value (NaN or inf)'),
    ('PLAN_EMPTY', '/plan rejected: /plan.poses: empty path (a plan needs at least one pose)'),
])
def test_a_bad_plan_is_said_once_and_the_straight_segment_followed(nodes, python, model, plan,
                                                                    said):
    """A /plan in another frame, with a NaN pose or empty: the policy still decides (on the
    straight segment to the goal) and says why once."""
    code = TRACKER.replace('# the plan\n', f'''import dataclasses
from hydro_msgs_py.data import Plan
PLAN = Plan(0, np.array([[0.0, 0.0], [5.0, 0.0], [5.0, 5.0]]))
PLAN_NAN = convert.plan_to_msg(PLAN)
PLAN_NAN.poses[1].pose.position.x = float('nan')
PLAN_EMPTY = convert.plan_to_msg(PLAN)
PLAN_EMPTY.poses = []
bad = {plan}
pubs[topics.PLAN].publish(bad if not isinstance(bad, Plan) else convert.plan_to_msg(bad))
''')
    policy = nodes.start(*policy_args(model, '-p', 'cmd_stamped:=true'))
    tracker = nodes.start(python, '-c', code)
    assert tracker.wait(timeout=90) == 0, nodes.output(tracker) + nodes.output(policy)
    out = nodes.output(policy)
    assert 'first decision, on the observation stamped 1000000000' in out
    assert out.count(said + ': following the straight segment') == 1, out


def test_a_mismatched_pedestrian_pair_stops_the_robot_naming_it(nodes, python, model):
    """The observation holds the nearest pedestrians: a bad pair costs its observation (a
    zero command), not the node."""
    policy = nodes.start(*policy_args(model, '-p', 'cmd_stamped:=true'))
    tracker = nodes.start(python, '-c', TRACKER.replace('# the markers as they are\n',
                                                        'markers.markers.pop()\n'))
    assert tracker.wait(timeout=90) == 0, nodes.output(tracker) + nodes.output(policy)
    out = nodes.output(policy)
    assert ('observation 1000000000 rejected: /crowd/pedestrians has 4 poses but /crowd/boxes '
            'has 3 boxes: stopping') in out, out
    assert 'first decision' not in out


def test_an_invalid_image_stops_the_robot_naming_it(nodes, python, model):
    """A bad image costs its observation (a zero command), not the node."""
    policy = nodes.start(*policy_args(model, '-p', 'cmd_stamped:=true'))
    tracker = nodes.start(python, '-c', TRACKER.replace(
        'topics.CAMERA_SEMANTIC: image,',
        'topics.CAMERA_SEMANTIC: convert.image_to_msg(SemanticImage(STAMP, '
        'np.zeros((32, 64), np.uint8))),'))
    assert tracker.wait(timeout=90) == 0, nodes.output(tracker) + nodes.output(policy)
    out = nodes.output(policy)
    assert ('observation 1000000000 rejected: fpv image: expected shape (B, 64, 64) uint8 '
            'class ids, got (1, 32, 64): stopping') in out, out
    assert 'first decision' not in out


ODOM_LINE = ('AgentOdometry(STAMP, np.zeros(2), 0.0, np.zeros(2),\n'
             '                                                           0.0)')


@pytest.mark.parametrize('odometry, message', [
    ('AgentOdometry(STAMP, np.zeros(2), 0.0, np.array([1e300, 0.0]), 0.0)',
     '/odom velocity [1e+300, 0.0] is beyond 10 m/s'),
    ('AgentOdometry(STAMP, np.array([1e300, 0.0]), 0.0, np.zeros(2), 0.0)',
     '/odom position [1e+300, 0.0] is beyond 10000 m'),
    ('AgentOdometry(STAMP, np.zeros(2), 0.0, np.zeros(2), 1e300)',
     '/odom yaw rate 1e+300 is beyond 10 rad/s')])
def test_odometry_beyond_physical_bounds_stops_the_robot_not_the_node(nodes, python, model,
                                                                       odometry, message):
    """Finite but impossible odometry (it used to kill the node through a non-finite v_hat,
    or be answered with full reverse) costs its observation: a zero command."""
    policy = nodes.start(*policy_args(model, '-p', 'cmd_stamped:=true'))
    assert ODOM_LINE in TRACKER
    tracker = nodes.start(python, '-c', TRACKER.replace(ODOM_LINE, odometry))
    assert tracker.wait(timeout=90) == 0, nodes.output(tracker) + nodes.output(policy)
    assert 'answer [0.0, 0.0, 0.0]' in nodes.output(tracker)
    out = nodes.output(policy)
    assert f'observation 1000000000 rejected: {message}: stopping' in out, out
    assert policy.poll() is None and 'Traceback' not in out, out


@pytest.mark.parametrize('how', [signal.SIGTERM, signal.SIGINT])
def test_a_stopped_policy_publishes_zero_velocity_last(nodes, python, model, how):
    """The launcher stops the stack with SIGINT then SIGTERM: the last /cmd_vel is a stop."""
    _, policy = realtime_pair(nodes, python, model)
    listener = nodes.start(python, PROBE, '--timeout', '120', 'listen', '/cmd_vel', '--count',
                           '1000000')
    wait_for_text(nodes, listener, '{"command"', timeout=60)
    policy.send_signal(how)
    assert policy.wait(timeout=30) == 0, nodes.output(policy)
    assert 'stopping: published zero velocity' in nodes.output(policy)
    listener.send_signal(signal.SIGINT)
    listener.wait(timeout=30)
    commands = [json.loads(x)['command'] for x in nodes.output(listener).splitlines()
                if x.startswith('{')]
    assert commands and commands[-1] == [0.0, 0.0, 0.0], nodes.output(listener)[-2000:]


def test_the_watchdog_names_publishers_whose_qos_does_not_match(nodes, model):
    """The sensor subscriptions carry no QoS event handlers (latency): the watchdog says
    instead why a publisher that is there does not match."""
    nodes.start(*sim_args('-p', 'real_time_factor:=2.0'))  # best effort sensor topics
    policy = nodes.start(*policy_args(model, '-p', 'reliable_inputs:=true'))
    out = wait_for_text(nodes, policy, 'incompatible QoS: /odom from /sim')
    assert 'watchdog: no /crowd/pedestrians, /crowd/boxes' in out, out
    assert 'best effort publisher, reliable subscription' in out, out


def test_bad_parameters_fail_at_start_naming_them(nodes, model):
    # all started at once (each start is mostly imports), then each checked
    missing = nodes.start(executable('policy_node'))
    mode = nodes.start(*policy_args(model, '-p', 'mode:=sometimes'))
    bad = nodes.start(*policy_args(model, '-p', 'device:=tpu'))
    negative = nodes.start(*policy_args(model, '-p', 'wait_cmd_subscribers:=-1'))
    seed = nodes.start(*policy_args(model, '-p', 'sample_seed:=-3'))
    # an unknown parameter (a typo, or a launch file's keys for other nodes) is said, not fatal
    typo = nodes.start(*policy_args(model, '-p', 'max_forward_sped:=3.0'))
    assert missing.wait(timeout=90) == 1
    assert 'parameter model (a trained model file) is required' in nodes.output(missing)
    assert mode.wait(timeout=90) == 1
    assert "mode must be one of ['event', 'timer']" in nodes.output(mode)
    assert bad.wait(timeout=90) == 1
    out = nodes.output(bad)
    assert "device 'tpu': Expected one of" in out and 'Traceback' not in out, out
    assert negative.wait(timeout=90) == 1
    assert 'wait_cmd_subscribers must be >= 0' in nodes.output(negative)
    assert seed.wait(timeout=90) == 1
    assert 'sample_seed must be >= -2 and episode_seed >= 0' in nodes.output(seed)
    out = wait_for_text(nodes, typo, "ignoring unknown parameter(s) ['max_forward_sped']", 90)
    assert typo.poll() is None and 'Traceback' not in out, out
