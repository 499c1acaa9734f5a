"""The contract tables: class ids, topics, QoS, and that the pure modules stay ROS-free."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

from hydro_msgs_py import classes, topics
from hydro_msgs_py.backend import RclpyBackend, RosbagsBackend
from hydro_msgs_py.qos import qos_for


def test_class_ids_are_contiguous_and_named_uniquely():
    assert [c.id for c in classes.CLASSES] == list(range(classes.NUM_CLASSES))
    assert len(classes.CLASS_ID) == classes.NUM_CLASSES
    assert classes.class_id('pedestrian') == classes.CLASS_ID['pedestrian']
    with pytest.raises(ValueError, match="unknown semantic class 'tree'"):
        classes.class_id('tree')


def test_colorize_uses_the_palette():
    labels = np.array([[classes.CLASS_ID['road'], classes.CLASS_ID['pedestrian']]], np.uint8)
    rgb = classes.colorize(labels)
    assert rgb.shape == (1, 2, 3)
    assert tuple(rgb[0, 1]) == classes.CLASSES[classes.CLASS_ID['pedestrian']].rgb


def test_every_contract_topic_has_a_qos_and_a_known_type():
    rosbags = RosbagsBackend()
    for spec in topics.CONTRACT:
        assert spec.qos in topics.QOS_CLASSES
        qos_for(spec.name)
        RclpyBackend.message_class(spec.type)
        assert spec.type in rosbags.typestore.types
    with pytest.raises(ValueError, match='not a contract topic'):
        qos_for('/nope')


def test_qos_table_matches_the_design():
    assert qos_for(topics.CAMERA_SEMANTIC).reliability == ReliabilityPolicy.BEST_EFFORT
    assert qos_for(topics.CMD_VEL).reliability == ReliabilityPolicy.RELIABLE
    assert qos_for(topics.CMD_VEL).depth == 1
    assert qos_for(topics.GOAL_POSE).durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert qos_for(topics.PLAN).durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert topics.BY_NAME[topics.PLAN].type == 'nav_msgs/msg/Path'
    assert qos_for(topics.SIM_STEP).reliability == ReliabilityPolicy.RELIABLE


def test_pure_modules_import_nothing_from_ros():
    code = ('import sys; import hydro_msgs_py.classes, hydro_msgs_py.topics, '
            'hydro_msgs_py.frames, hydro_msgs_py.data, hydro_msgs_py.backend; '
            'bad = [m for m in sys.modules if m.split(".")[0] in '
            '("rclpy", "rosbags", "geometry_msgs", "std_msgs")]; '
            'assert not bad, bad')
    subprocess.run([sys.executable, '-c', code], check=True)


def test_newer_classes_read_as_their_fallback_under_a_shorter_table():
    import numpy as np

    from hydro_msgs_py.classes import CLASS_ID, NUM_CLASSES, within_classes

    closed, crosswalk = CLASS_ID['crosswalk_closed'], CLASS_ID['crosswalk']
    labels = np.array([[closed, crosswalk, CLASS_ID['road']]], np.uint8)
    assert closed == NUM_CLASSES - 1  # appended: the older ids are unchanged
    assert within_classes(labels, NUM_CLASSES) is labels
    np.testing.assert_array_equal(within_classes(labels, closed), [[crosswalk, crosswalk,
                                                                    CLASS_ID['road']]])
    with pytest.raises(ValueError, match=r"\['crosswalk', 'crosswalk_closed'\] have no "
                                         r'fallback within the first 3'):
        within_classes(labels, 3)
