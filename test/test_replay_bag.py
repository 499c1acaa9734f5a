"""replay_bag.py republishes a bag byte for byte, in order, after its subscribers match."""

from __future__ import annotations

import shutil

from hydro_msgs_py import convert, topics
from hydro_msgs_py.backend import RosbagsBackend
from hydro_msgs_py.bag import BagWriter, read_raw
from hydro_msgs_py.contract_demo import PERIOD_NS, demo_frame, encode_frame

from conftest import REPO

REPLAYED = ['/camera/semantic', '/odom', '/goal_pose', '/sim/step']
FRAMES = 40


def write_demo_bag(path) -> None:
    """A bag of FRAMES demo frames written without ROS (rosbags backend)."""
    backend = RosbagsBackend()
    with BagWriter(path) as bag:
        for name in REPLAYED:
            bag.add_topic(name, topics.BY_NAME[name].type)
        for k in range(FRAMES):
            frame = demo_frame(1, k)
            msgs = {
                '/camera/semantic': convert.image_to_msg(frame[topics.CAMERA_SEMANTIC], backend),
                '/odom': convert.odometry_to_msg(frame[topics.ODOM], backend),
                '/goal_pose': convert.goal_to_msg(frame[topics.GOAL_POSE], backend),
                '/sim/step': convert.step_to_msg(frame[topics.SIM_STEP], backend),
            }
            for name in REPLAYED:
                bag.write_message(name, k * PERIOD_NS, msgs[name])
    assert set(encode_frame(demo_frame(1, 0))) >= set(REPLAYED)


def test_replay_reproduces_the_bag(nodes, python, tmp_path):
    source, copy = tmp_path / 'source', tmp_path / 'copy'
    write_demo_bag(source)
    recorder = nodes.start(python, str(REPO / 'scripts' / 'record_bag.py'), str(copy),
                           '--topics', *REPLAYED,
                           '--max-messages', str(FRAMES * len(REPLAYED)))
    # the replayer waits for the recorder's subscriptions, then two seconds for the recorder's
    # side of discovery (best-effort /camera/semantic and /odom)
    replayer = nodes.start(python, str(REPO / 'scripts' / 'replay_bag.py'), str(source),
                           '--topics', *REPLAYED, '--rate', '4', '--delay', '2')
    assert replayer.wait(timeout=60) == 0, nodes.output(replayer)
    # the recorder stops at --max-messages: it got them all (and below, byte for byte)
    assert recorder.wait(timeout=20) == 0, nodes.output(recorder)
    for name in REPLAYED:
        original = [m.data for m in read_raw(source, [name])]
        replayed = [m.data for m in read_raw(copy, [name])]
        assert replayed == original, f'{name}: {len(replayed)} of {len(original)} replayed'


def test_replay_of_a_missing_bag_fails_clearly(nodes, python, tmp_path):
    proc = nodes.start(python, str(REPO / 'scripts' / 'replay_bag.py'), str(tmp_path / 'none'))
    assert proc.wait(timeout=30) == 1
    assert 'bag_replayer:' in nodes.output(proc)
    assert shutil.which('bag_replayer'), 'the bag_replayer node executable is installed'


def test_replay_refuses_a_delay_out_of_range(nodes, python, tmp_path):
    write_demo_bag(tmp_path / 'source')
    proc = nodes.start(python, str(REPO / 'scripts' / 'replay_bag.py'), str(tmp_path / 'source'),
                       '--delay', '-1')
    assert proc.wait(timeout=30) == 1
    assert 'bag_replayer: delay must be in [0, 60] s' in nodes.output(proc)
