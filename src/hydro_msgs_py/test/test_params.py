"""hydro_msgs_py.params: the project root from HYDRO_ROOT (no other way), and robot_box: the
robot's rest box from robot.yaml, bad values named."""

from __future__ import annotations

from pathlib import Path

import pytest

from hydro_msgs_py.params import config_dir, project_path, robot_box


def test_the_root_is_hydro_root_and_nothing_else(tmp_path, monkeypatch):
    (tmp_path / 'config').mkdir()
    monkeypatch.setenv('HYDRO_ROOT', str(tmp_path))
    assert config_dir() == tmp_path / 'config'
    assert project_path('data/eth_ucy') == tmp_path / 'data/eth_ucy'
    assert project_path('/abs/file') == Path('/abs/file')
    monkeypatch.setenv('HYDRO_ROOT', str(tmp_path / 'elsewhere'))
    with pytest.raises(RuntimeError, match='no config/ folder there'):
        config_dir()
    monkeypatch.delenv('HYDRO_ROOT')
    with pytest.raises(RuntimeError, match=r'HYDRO_ROOT is not set: source scripts/env\.sh'):
        config_dir()


def write(tmp_path, text: str):
    path = tmp_path / 'robot.yaml'
    path.write_text(text)
    return path


def test_robot_box_reads_the_three_rest_extents(tmp_path):
    path = write(tmp_path, 'max_yaw_rate: 1.5\nrest_depth: 0.4\nrest_width: 0.6\nrest_height: 2\n')
    assert robot_box(path) == (0.4, 0.6, 2.0)


def test_the_shipped_robot_yaml_gives_positive_extents():
    assert len(robot_box()) == 3 and min(robot_box()) > 0


@pytest.mark.parametrize(('text', 'message'), [
    ('rest_depth: 0.3\nrest_width: 0.5\n', r"robot.yaml: missing key\(s\) \['rest_height'\]"),
    ('rest_depth: 0.3\nrest_width: 0\nrest_height: 1.6\n',
     'robot.yaml: rest_width: expected a length > 0 in m, got 0'),
    ('rest_depth: yes\nrest_width: 0.5\nrest_height: 1.6\n',
     'robot.yaml: rest_depth: expected a length > 0 in m, got True'),
])
def test_a_bad_robot_yaml_names_the_key(tmp_path, text, message):
    with pytest.raises(ValueError, match=message):
        robot_box(write(tmp_path, text))
