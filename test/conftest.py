"""Fixtures for the integration tests: an isolated ROS 2 graph and real node processes."""

from __future__ import annotations

import fcntl
import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def pytest_configure(config: pytest.Config) -> None:
    if not os.environ.get('AMENT_PREFIX_PATH') or not os.environ.get('COLCON_PREFIX_PATH'):
        raise pytest.UsageError(
            'the integration tests need the workspace environment: '
            'run scripts/test.sh, or `source scripts/env.sh` first')


DOMAIN_LOCKS = Path('/tmp/hydro-nav-domains')


@pytest.fixture(scope='session')
def ros_domain() -> Iterator[int]:
    """A ROS domain id no other hydro-nav run on this machine holds (see scripts/env.sh)."""
    DOMAIN_LOCKS.mkdir(exist_ok=True)
    for attempt in range(101):
        domain = (attempt + os.getpid()) % 101 + 1
        lock = open(DOMAIN_LOCKS / f'{domain}.lock', 'w')  # noqa: SIM115
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            lock.close()
            continue
        yield domain
        lock.close()
        return
    raise RuntimeError('all ROS domain ids 1..101 are held by other hydro-nav runs')


@pytest.fixture
def ros_env(tmp_path: Path, ros_domain: int) -> dict[str, str]:
    """The environment for node processes: this test run's ROS domain, local only (the
    loopback DDS profile of scripts/env.sh)."""
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(ros_domain)
    env['ROS_LOG_DIR'] = str(tmp_path / 'ros_log')
    env['PYTHONUNBUFFERED'] = '1'
    return env


class NodeProcesses:
    """Starts node executables as real processes and stops them all at teardown."""

    def __init__(self, env: dict[str, str], log_dir: Path) -> None:
        self.env, self.log_dir = env, log_dir
        self.procs: list[subprocess.Popen] = []

    def start(self, *argv: str) -> subprocess.Popen:
        log = open(self.log_dir / f'{Path(argv[0]).name}-{len(self.procs)}.log', 'w+b')  # noqa: SIM115
        proc = subprocess.Popen(argv, env=self.env, stdout=log, stderr=subprocess.STDOUT,
                                start_new_session=True)
        proc.log = log  # type: ignore[attr-defined]
        self.procs.append(proc)
        return proc

    @staticmethod
    def output(proc: subprocess.Popen) -> str:
        proc.log.flush()  # type: ignore[attr-defined]
        proc.log.seek(0)  # type: ignore[attr-defined]
        return proc.log.read().decode(errors='replace')  # type: ignore[attr-defined]

    def stop_all(self) -> None:
        for proc in self.procs:
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        for proc in self.procs:
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
            proc.log.close()  # type: ignore[attr-defined]


@pytest.fixture
def nodes(ros_env: dict[str, str], tmp_path: Path) -> Iterator[NodeProcesses]:
    procs = NodeProcesses(ros_env, tmp_path)
    yield procs
    procs.stop_all()


@pytest.fixture(scope='session')
def python() -> str:
    return sys.executable
