"""Each package declares what it really uses: package.xml against the imports, setup.py sanity.

A third-party import that is not an ``<exec_depend>`` (or a declared dependency that no module
imports) fails here, so a broken manifest turns the test command red before a user's
``rosdep install`` or ``colcon build`` ordering does.
"""

from __future__ import annotations

import ast
import importlib
import re
import sys
import xml.etree.ElementTree as ET

import pytest

from conftest import REPO

PACKAGES = sorted(p.parent.name for p in (REPO / 'src').glob('*/package.xml'))

#: top-level import name -> rosdep key, for imports that are not ROS packages themselves
ROSDEP_KEYS = {
    'numpy': 'python3-numpy',
    'numba': 'python3-numba',
    'yaml': 'python3-yaml',
    'cv2': 'python3-opencv',
    'torch': 'python3-torch',
    'tqdm': 'python3-tqdm',
    'matplotlib': 'python3-matplotlib',
    'scipy': 'python3-scipy',
    'tensorboard': 'python3-tensorboard-pip',
    'stable_baselines3': 'python3-stable-baselines3-pip',
    'sb3_contrib': 'python3-sb3-contrib-pip',
    'gymnasium': 'python3-gymnasium-pip',
    'rosbags': 'python3-rosbags-pip',
    'mcap': 'python3-mcap-pip',
    'pyrvo': 'python3-pyrvo-pip',
}
INTERFACE_NAME = re.compile(r'^(\w+)/(?:msg|srv|action)/\w+$')
ROS_PACKAGE = re.compile(r'^(rclpy|rcl_interfaces|builtin_interfaces|hydro_\w+|\w+_msgs|\w+_srvs)$')


def imported_modules(package: str) -> set[str]:
    """Top-level names imported by the package's modules (tests excluded).

    Message types named as strings ('pkg/msg/Type', resolved at run time) count as imports.
    """
    names: set[str] = set()
    for path in (REPO / 'src' / package / package).rglob('*.py'):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Constant) and isinstance(node.value, str):
                if match := INTERFACE_NAME.match(node.value):
                    names.add(match.group(1))
            elif isinstance(node, ast.Import):
                names.update(a.name.split('.')[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split('.')[0])
    return names - set(sys.stdlib_module_names) - {package, '__future__'}


def manifest(package: str) -> ET.Element:
    return ET.parse(REPO / 'src' / package / 'package.xml').getroot()


def declared(package: str, *tags: str) -> set[str]:
    root = manifest(package)
    return {e.text.strip() for tag in tags for e in root.iter(tag)}


def test_there_are_three_packages():
    assert PACKAGES == ['hydro_crowd_sim', 'hydro_msgs_py', 'hydro_nav_policy']


@pytest.mark.parametrize('package', PACKAGES)
def test_every_import_is_declared_and_every_declaration_used(package):
    needed = set()
    for name in imported_modules(package):
        if ROS_PACKAGE.match(name):
            needed.add(name)
        else:
            assert name in ROSDEP_KEYS, (
                f'{package} imports {name!r}: add its rosdep key to ROSDEP_KEYS in this test, '
                f'an <exec_depend> to package.xml and a pin to requirements.txt')
            needed.add(ROSDEP_KEYS[name])
    have = declared(package, 'depend', 'exec_depend')
    assert needed - have == set(), f'{package}/package.xml lacks <exec_depend> for these'
    assert have - needed == set(), f'{package}/package.xml declares dependencies nothing imports'


@pytest.mark.parametrize('package', PACKAGES)
def test_manifest_identity_and_build_type(package):
    root = manifest(package)
    assert root.get('format') == '3'
    assert root.findtext('name') == package
    assert root.findtext('export/build_type') == 'ament_python'
    assert 'python3-pytest' in declared(package, 'test_depend')
    assert (REPO / 'src' / package / 'resource' / package).is_file()


@pytest.mark.parametrize('package', PACKAGES)
def test_setup_py_matches_the_manifest(package):
    text = (REPO / 'src' / package / 'setup.py').read_text()
    assert f"package_name = '{package}'" in text
    assert "extras_require={'test': ['pytest']}" in text, 'colcon needs extras_require test'
    assert 'tests_require' not in text, 'with tests_require colcon silently runs 0 tests'
    version = re.search(r"version='([^']+)'", text).group(1)
    assert version == manifest(package).findtext('version')


@pytest.mark.parametrize('package', PACKAGES)
def test_console_scripts_resolve_to_callables(package):
    text = (REPO / 'src' / package / 'setup.py').read_text()
    for name, target in re.findall(r"'([\w-]+) = ([\w.:]+)'", text):
        module, func = target.split(':')
        assert callable(getattr(importlib.import_module(module), func)), name


@pytest.mark.parametrize('package', PACKAGES)
def test_package_has_unit_tests(package):
    assert list((REPO / 'src' / package / 'test').glob('test_*.py')), (
        f'{package} has no tests: colcon test would collect 0')
