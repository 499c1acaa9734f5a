"""ROS smoke test: two real processes exchange every contract message on an isolated domain."""

from __future__ import annotations

import shutil
import signal

import pytest

from hydro_msgs_py import topics


def executable(name: str) -> str:
    path = shutil.which(name)
    assert path, f'{name} is not on PATH: is the workspace built and scripts/env.sh sourced?'
    return path


def test_checker_receives_and_decodes_every_contract_topic(nodes):
    publisher = nodes.start(executable('contract_demo_publisher'), '--ros-args', '-p', 'seed:=7')
    checker = nodes.start(executable('contract_check'), '--expect-demo', '7', '--count', '20',
                          '--timeout', '40')
    assert checker.wait(timeout=60) == 0, nodes.output(checker)
    report = nodes.output(checker)
    assert 'contract check passed' in report
    assert report.count('valid  ok') == len(topics.CONTRACT)
    assert publisher.poll() is None, nodes.output(publisher)


def test_checker_detects_values_that_differ(nodes):
    nodes.start(executable('contract_demo_publisher'), '--ros-args', '-p', 'seed:=7')
    checker = nodes.start(executable('contract_check'), '--expect-demo', '8', '--timeout', '40')
    assert checker.wait(timeout=60) == 1
    assert 'INVALID: value differs from the demo frame' in nodes.output(checker)


def test_checker_reports_missing_topics(nodes):
    checker = nodes.start(executable('contract_check'), '--topics', '/odom', '--timeout', '2')
    assert checker.wait(timeout=30) == 1
    assert 'MISSING' in nodes.output(checker)


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_node_shuts_down_cleanly_on_signal(nodes, sig):
    publisher = nodes.start(executable('contract_demo_publisher'))
    checker = nodes.start(executable('contract_check'), '--topics', '/clock', '--timeout', '40')
    assert checker.wait(timeout=60) == 0, nodes.output(checker)  # the publisher is up
    publisher.send_signal(sig)
    assert publisher.wait(timeout=10) == 0
    assert 'Traceback' not in nodes.output(publisher)


def test_bad_parameter_fails_at_start_with_a_message(nodes):
    publisher = nodes.start(executable('contract_demo_publisher'), '--ros-args', '-p',
                            'rate_hz:=-1.0')
    assert publisher.wait(timeout=30) == 1
    assert 'rate_hz must be in (0, 1000]' in nodes.output(publisher)
