"""Bags written with rosbags decode to the values that went in, in both storage formats."""

from __future__ import annotations

import numpy as np
import pytest

from hydro_msgs_py import convert, topics
from hydro_msgs_py.bag import BagWriter, bag_topics, read_bag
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
