"""The bag recorder: real processes, a readable bag after a signal, no lost messages; after
SIGKILL, a bag that inspect_bag and evaluate_bag read from its complete chunks."""

from __future__ import annotations

import shutil
import signal
import time

import pytest
from node_helpers import wait_subscribed

from hydro_msgs_py import convert, topics
from hydro_msgs_py.bag import BagError, bag_topics, check_bag, read_bag

from conftest import REPO


@pytest.mark.parametrize(('storage', 'sig'), [('mcap', signal.SIGINT),
                                              ('sqlite3', signal.SIGTERM)])
def test_recording_survives_a_signal_and_loses_nothing(nodes, python, tmp_path, storage, sig):
    bag = tmp_path / 'bag'
    publisher = nodes.start(shutil.which('contract_demo_publisher'), '--ros-args',
                            '-p', 'rate_hz:=50.0', '-p', 'seed:=3')
    recorder = nodes.start(python, str(REPO / 'scripts' / 'record_bag.py'), str(bag),
                           '--storage', storage)
    wait_subscribed(nodes, python, topics.SIM_STEP, recorder)
    # wait until the recorder has matched the publisher (the checker sees the same graph)
    checker = nodes.start(shutil.which('contract_check'), '--topics', topics.SIM_STEP,
                          '--count', '50', '--timeout', '40')
    assert checker.wait(timeout=60) == 0, nodes.output(checker)
    recorder.send_signal(sig)
    assert recorder.wait(timeout=20) == 0, nodes.output(recorder)
    assert (bag / 'metadata.yaml').is_file()  # closed: rosbag2 writes it on close
    assert publisher.poll() is None

    counts = bag_topics(bag)
    assert set(counts) == {t.name for t in topics.CONTRACT}
    steps = [convert.step_from_msg(m.msg).step for m in read_bag(bag, [topics.SIM_STEP])]
    assert len(steps) >= 50
    assert steps == list(range(steps[0], steps[0] + len(steps))), 'a /sim/step was lost'
    stamps = [convert.image_from_msg(m.msg).stamp_ns
              for m in read_bag(bag, [topics.CAMERA_SEMANTIC])]
    assert len(stamps) >= 40 and stamps == sorted(stamps)


def test_recorder_rejects_unknown_topic_without_type(nodes, python, tmp_path):
    recorder = nodes.start(python, str(REPO / 'scripts' / 'record_bag.py'),
                           str(tmp_path / 'bag'), '--topics', '/not_contract')
    assert recorder.wait(timeout=30) == 1
    assert 'give it as NAME:pkg/msg/Type' in nodes.output(recorder)


def test_a_sigkilled_recorder_leaves_a_bag_both_tools_read(nodes, python, tmp_path):
    bag = tmp_path / 'bag'
    nodes.start(shutil.which('contract_demo_publisher'), '--ros-args', '-p', 'rate_hz:=50.0',
                '-p', 'seed:=4')
    recorder = nodes.start(python, str(REPO / 'scripts' / 'record_bag.py'), str(bag),
                           '--flush-period', '0.2')
    wait_subscribed(nodes, python, topics.SIM_STEP, recorder)
    checker = nodes.start(shutil.which('contract_check'), '--topics', topics.SIM_STEP,
                          '--count', '50', '--timeout', '40')
    assert checker.wait(timeout=60) == 0, nodes.output(checker)
    deadline = time.monotonic() + 30.0
    while True:  # until a flushed chunk holds /sim/step messages
        try:
            if check_bag(bag).topics.get(topics.SIM_STEP, ('', 0))[1] >= 10:
                break
        except BagError:
            pass
        assert time.monotonic() < deadline and recorder.poll() is None, nodes.output(recorder)
        time.sleep(0.1)
    recorder.send_signal(signal.SIGKILL)
    assert recorder.wait(timeout=20) == -signal.SIGKILL
    assert not (bag / 'metadata.yaml').exists()
    steps = [convert.step_from_msg(m.msg).step for m in read_bag(bag, [topics.SIM_STEP])]
    assert len(steps) >= 10 and steps == list(range(steps[0], steps[0] + len(steps)))

    inspect = nodes.start(python, str(REPO / 'scripts' / 'inspect_bag.py'), str(bag))
    assert inspect.wait(timeout=120) == 0, nodes.output(inspect)
    report = nodes.output(inspect)
    assert 'recovered: ' in report and 'the MCAP has no footer' in report and 'lost: ' in report
    assert f'recovered {check_bag(bag).messages} messages' in report
    # the demo's episode never ends: the recovered bag is read, and holds no complete episode
    evaluate = nodes.start(python, str(REPO / 'scripts' / 'evaluate_bag.py'), str(bag),
                           '--out', str(tmp_path / 'eval.json'))
    assert evaluate.wait(timeout=120) == 1, nodes.output(evaluate)
    report = nodes.output(evaluate)
    assert 'recovered: ' in report and 'no complete episode in the bag' in report
    assert 'Traceback' not in report
