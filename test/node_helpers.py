"""Shared pieces of the node tests: executables, a tiny trained model, log waits, the probe."""

from __future__ import annotations

import json
import shutil
import subprocess
import time
from pathlib import Path

import torch as th

from hydro_nav_policy.env import EnvConfig

from conftest import REPO

PROBE = str(REPO / 'test' / 'ros_probe.py')
#: the tiny model's training env; the node tests run it in a small open space (fast steps)
TRAIN_CONFIG = EnvConfig(scenario_set=None, env='open', path_type='circle', density=12,
                         action_space='continuous', control_period=0.3)
SIM_ARGS = ('-p', 'env:=open', '-p', 'path_type:=circle', '-p', 'density:=12',
            '-p', f'control_period:={TRAIN_CONFIG.control_period}')
_MODELS: dict[str, Path] = {}


def executable(name: str) -> str:
    path = shutil.which(name)
    assert path, f'{name} is not on PATH: is the workspace built and scripts/env.sh sourced?'
    return path


def tiny_model(folder: Path) -> Path:
    """A tiny PPO trained for a few hundred steps, built once per test session."""
    from tiny_model import make_tiny_model

    if 'model' not in _MODELS:
        threads = th.get_num_threads()
        th.set_num_threads(1)  # small convolutions: threads only contend on a shared machine
        try:
            _MODELS['model'] = make_tiny_model(folder, TRAIN_CONFIG, steps=256)
        finally:
            th.set_num_threads(threads)
    return _MODELS['model']


def wait_for_text(nodes, proc: subprocess.Popen, text: str, timeout: float = 30.0) -> str:
    """Wait until ``text`` is in the process's output (polling its log file); the output."""
    deadline = time.monotonic() + timeout
    while True:
        out = nodes.output(proc)
        if text in out:
            return out
        assert proc.poll() is None or text in nodes.output(proc), out
        assert time.monotonic() < deadline, f'{text!r} not seen in:\n{out}'
        time.sleep(0.05)


def wait_decided(nodes, python: str) -> None:
    """Wait until the policy node has decided: its first /hydro/prediction (published after
    each decision of a learned policy), a topic rather than the words of its log."""
    listener = nodes.start(python, PROBE, 'listen', '/hydro/prediction', '--count', '1')
    assert listener.wait(timeout=90) == 0, nodes.output(listener)


def wait_subscribed(nodes, python: str, topic: str, proc: subprocess.Popen) -> None:
    """Wait until the graph shows a subscription on ``topic`` (``proc``'s, whose output an
    assertion shows), not the words of its log."""
    probe = nodes.start(python, PROBE, 'subscribed', topic, '--count', '1')
    assert probe.wait(timeout=60) == 0, nodes.output(proc)


def wait_stopping(nodes, python: str) -> list[float]:
    """Wait for the policy node's first /cmd_vel (with no simulator, its watchdog's stop);
    that command."""
    listener = nodes.start(python, PROBE, 'listen', '/cmd_vel', '--count', '1')
    assert listener.wait(timeout=90) == 0, nodes.output(listener)
    return next(json.loads(x) for x in nodes.output(listener).splitlines()
            if x.startswith('{'))['command']


def policy_args(model: Path, *extra: str) -> list[str]:
    return [executable('policy_node'), '--ros-args', '-p', f'model:={model}', *extra]


def sim_args(*extra: str) -> list[str]:
    return [executable('sim_node'), '--ros-args', *SIM_ARGS, *extra]
