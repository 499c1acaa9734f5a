"""Bags written with rosbags decode to the values that went in, in both storage formats; a
killed writer's bag is read from its complete chunks; unreadable files are one-line errors."""

from __future__ import annotations

import re
import subprocess
import sys

import numpy as np
import pytest
from rosbags.typesys.stores.ros2_jazzy import std_msgs__msg__String as String

from hydro_msgs_py import convert, topics
from hydro_msgs_py.bag import (
    CHUNK_BYTES,
    BagError,
    BagWriter,
    bag_topics,
    check_bag,
    read_bag,
    read_raw,
)
from hydro_msgs_py.data import Outcome, SemanticImage, StepSignal


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_written_values_read_back(tmp_path, rosbags, storage):
    path = tmp_path / 'bag'
    images = [np.full((4, 5), k % 3, np.uint8) for k in range(5)]
    with BagWriter(path, storage) as bag:
        bag.add_topic(topics.BEV_SEMANTIC, 'sensor_msgs/msg/Image')
        bag.add_topic(topics.SIM_STEP, 'std_msgs/msg/Float64MultiArray')
        for k, labels in enumerate(images):
            stamp = 1_000 + k
            bag.write_message(topics.BEV_SEMANTIC, stamp, convert.image_to_msg(
                SemanticImage(stamp_ns=stamp, labels=labels), rosbags))
            bag.write_message(topics.SIM_STEP, stamp, convert.step_to_msg(StepSignal(
                episode=0, step=k, stamp_ns=stamp, reward=-0.1 * k, terminated=k == 4,
                truncated=False, outcome=Outcome.SUCCESS if k == 4 else Outcome.RUNNING),
                rosbags))
    assert bag_topics(path) == {topics.BEV_SEMANTIC: ('sensor_msgs/msg/Image', 5),
                                topics.SIM_STEP: ('std_msgs/msg/Float64MultiArray', 5)}
    steps = [convert.step_from_msg(m.msg) for m in read_bag(path, [topics.SIM_STEP])]
    assert [s.step for s in steps] == list(range(5))
    assert steps[-1].outcome == Outcome.SUCCESS and steps[-1].terminated
    labels = [convert.image_from_msg(m.msg).labels for m in read_bag(path, [topics.BEV_SEMANTIC])]
    for got, want in zip(labels, images, strict=True):
        np.testing.assert_array_equal(got, want)
    assert list(read_bag(path, [topics.PLAN])) == []  # a topic the bag lacks: nothing


def test_bad_bag_input_is_reported(tmp_path):
    with pytest.raises(ValueError, match='not a rosbag2 folder'):
        list(read_bag(tmp_path))
    with pytest.raises(ValueError, match="storage: 'zip' is not one of"):
        BagWriter(tmp_path / 'b', 'zip')
    with BagWriter(tmp_path / 'c') as bag, pytest.raises(ValueError, match='not a ROS 2 Jazzy'):
        bag.add_topic('/x', 'nope_msgs/msg/Nope')


KILLED_WRITER = '''
import os, signal, sys
from hydro_msgs_py.bag import BagWriter
from rosbags.typesys.stores.ros2_jazzy import std_msgs__msg__String as String
bag = BagWriter(sys.argv[1])
bag.add_topic('/text', 'std_msgs/msg/String')
for k in range(int(sys.argv[2])):
    bag.write_message('/text', k, String(data=f'{k:08d}' + 'x' * 992))
    if k == int(sys.argv[3]):
        bag.flush()
os.kill(os.getpid(), signal.SIGKILL)
'''


def killed_bag(path, count: int, flush_at: int = -1):
    """A bag whose writer process wrote ``count`` 1 kB messages and was SIGKILLed."""
    proc = subprocess.run([sys.executable, '-c', KILLED_WRITER, str(path), str(count),
                           str(flush_at)], capture_output=True, text=True, check=False)
    assert proc.returncode == -9, proc.stderr
    assert not (path / 'metadata.yaml').exists()
    return path


def test_a_killed_writer_loses_at_most_its_last_chunk(tmp_path):
    count = 1000  # ~1 MB: three full chunks and one being filled
    bag = killed_bag(tmp_path / 'bag', count)
    recovery = check_bag(bag)
    texts = [bytes(m.data) for m in read_raw(bag, ['/text'])]
    assert recovery.messages == len(texts) == bag_topics(bag)['/text'][1]
    assert count - CHUNK_BYTES // 1000 - 1 <= len(texts) < count
    # a prefix of what was written, nothing skipped inside it
    assert [int(t[8:16]) for t in texts] == list(range(len(texts)))
    line = recovery.line()
    assert 'no metadata.yaml' in line and 'no footer' in line
    assert f'recovered {len(texts)} messages' in line and 'at most one chunk' in line
    # flush() hands the chunk being filled to the file: a small bag keeps what came before it
    early = check_bag(killed_bag(tmp_path / 'flushed', 20, flush_at=9))
    assert early.messages == 10 and early.topics == {'/text': ('std_msgs/msg/String', 10)}


def test_a_cut_copy_of_a_finished_bag_says_how_many_messages_are_lost(tmp_path):
    path = tmp_path / 'bag'
    with BagWriter(path) as bag:
        bag.add_topic('/text', 'std_msgs/msg/String')
        for k in range(1000):
            bag.write_message('/text', k, String(data='y' * 1000))
    assert check_bag(path) is None
    mcap = path / 'bag.mcap'
    mcap.write_bytes(mcap.read_bytes()[:mcap.stat().st_size // 2])
    recovery = check_bag(path)
    kept = len(list(read_raw(path)))
    assert 0 < kept == recovery.messages < 1000
    line = recovery.line()
    assert 'rosbags cannot open it' in line and 'trailing bytes' in line
    assert f'{1000 - kept} of the 1000 messages metadata.yaml counts' in line


@pytest.mark.parametrize(('content', 'reason'), [
    (b'', 'empty file (0 bytes)'),
    (bytes(range(256)) * 8, 'not an MCAP file'),
    (b'\x89MCAP0\r\n' + bytes(40), 'no message to recover'),
])
def test_unreadable_bag_files_are_one_line_errors(tmp_path, content, reason):
    (tmp_path / 'b.mcap').write_bytes(content)
    for read in (check_bag, bag_topics, lambda p: list(read_bag(p))):
        with pytest.raises(BagError, match=re.escape(reason)) as err:
            read(tmp_path)
        assert '\n' not in str(err.value) and 'b.mcap' in str(err.value)
