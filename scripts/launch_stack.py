#!/usr/bin/env python3
"""Start a hydro-nav stack from a YAML launch file (there is no ``launch`` package here).

Each node runs as its own process; its output lines are prefixed with its name. The launcher
waits until the graph is connected (the matched publishers/subscribers the file asks for,
never a sleep), forwards SIGINT/SIGTERM to every node, and stops everything when a required
node dies, when the ``--until`` node exits (its exit code becomes ours) or after
``--duration`` seconds. Arguments after ``--ros-args`` are passed to every node (remaps,
parameters). ``${run_dir}`` in the file is the run folder (HYDRO_RUN_DIR), ``${repo}`` the
repository root, and ``${name}`` any value given with ``--set name=value``.

``--events PATH`` writes what happens as JSON lines, one object a line with its ``event``:
``started`` (node, pid), ``connected`` (after_s), ``done_before_connected`` (node),
``not_connected`` (missing topics), ``stopping`` (reason: until, required, duration, signal
or not_connected; node and code where a node's exit is the reason) and ``exited`` (node,
code) for every node at the end. Tests and tools read these instead of the log's wording.

Launch file keys: ``nodes`` (list of: name, cmd (list), ros_args (list), required (bool),
env (map)), ``connected`` (list of: topic, publishers, subscribers), ``connect_timeout`` (s).
"""

from __future__ import annotations

import argparse
import ctypes
import json
import os
import signal
import string
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import rclpy
import yaml
from rclpy.signals import SignalHandlerOptions

REPO = Path(__file__).resolve().parents[1]
STOP_GRACE_S = 10.0
PR_SET_DEATHSIG = 1  # <linux/prctl.h>


@dataclass(frozen=True)
class NodeSpec:
    """One process of the stack."""

    name: str
    cmd: list[str]
    ros_args: list[str] = field(default_factory=list)
    required: bool = True
    env: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class Connection:
    """A topic that must have at least this many publishers and subscribers."""

    topic: str
    publishers: int = 1
    subscribers: int = 1


@dataclass(frozen=True)
class LaunchFile:
    """A parsed, validated launch file."""

    nodes: list[NodeSpec]
    connected: list[Connection]
    connect_timeout: float = 60.0


def die_with_parent() -> None:
    """In a child before exec: SIGTERM it when the launcher dies, however it dies (SIGKILL
    included: Linux ``prctl(PR_SET_DEATHSIG)``); its own session keeps it out of the
    terminal's Ctrl-C, which the launcher forwards."""
    if ctypes.CDLL(None, use_errno=True).prctl(PR_SET_DEATHSIG, signal.SIGTERM) != 0:
        os._exit(127)


def fail(path: Path, message: str) -> None:
    raise SystemExit(f'launch_stack: {path}: {message}')


def load_launch_file(path: Path, variables: dict[str, str]) -> LaunchFile:
    """Read ``path``, substitute ``${var}``, validate every key (errors name the key)."""
    try:
        text = string.Template(path.read_text()).substitute(variables)
    except KeyError as err:
        fail(path, f'unknown variable ${{{err.args[0]}}}; give it with --set {err.args[0]}=...')
    except OSError as err:
        fail(path, str(err))
    try:
        data = yaml.safe_load(text) or {}
    except yaml.YAMLError as err:
        fail(path, f'not valid YAML: {" ".join(str(err).split())}')
    if not isinstance(data, dict):
        fail(path, f'expected a map of nodes, connected, ...; got {data!r}')
    unknown = set(data) - {'nodes', 'connected', 'connect_timeout', 'description'}
    if unknown:
        fail(path, f'unknown key(s) {sorted(unknown)}; allowed: nodes, connected, '
                   'connect_timeout, description')
    nodes = []
    for i, entry in enumerate(data.get('nodes') or []):
        allowed = {'name', 'cmd', 'ros_args', 'required', 'env'}
        if not isinstance(entry, dict) or set(entry) - allowed or 'name' not in entry:
            fail(path, f'nodes[{i}]: expected a map with name, cmd and optional '
                       f'ros_args/required/env, got {entry!r}')
        cmd = entry.get('cmd')
        if not isinstance(cmd, list) or not cmd or not all(isinstance(c, str) for c in cmd):
            fail(path, f'nodes[{i}].cmd: expected a non-empty list of strings, got {cmd!r}')
        required = entry.get('required', True)
        if not isinstance(required, bool):
            fail(path, f'nodes[{i}].required: expected true or false, got {required!r}')
        nodes.append(NodeSpec(name=str(entry['name']), cmd=cmd,
                              ros_args=[str(a) for a in entry.get('ros_args') or []],
                              required=required,
                              env={str(k): str(v) for k, v in (entry.get('env') or {}).items()}))
    if not nodes:
        fail(path, 'nodes: at least one node is needed')
    if len({n.name for n in nodes}) != len(nodes):
        fail(path, 'nodes: names must be unique')
    connected = []
    for i, entry in enumerate(data.get('connected') or []):
        try:
            conn = Connection(**entry)
        except TypeError:
            fail(path, f'connected[{i}]: expected topic, publishers, subscribers; got {entry!r}')
        if not all(isinstance(n, int) and not isinstance(n, bool) and n >= 0
                   for n in (conn.publishers, conn.subscribers)):
            fail(path, f'connected[{i}]: publishers and subscribers must be integers >= 0, '
                       f'got {conn.publishers!r} and {conn.subscribers!r}')
        connected.append(conn)
    timeout = data.get('connect_timeout', 60.0)
    if not isinstance(timeout, int | float) or not 0.0 < timeout <= 600.0:
        fail(path, f'connect_timeout: must be in (0, 600], got {timeout}')
    return LaunchFile(nodes=nodes, connected=connected, connect_timeout=float(timeout))


class Stack:
    """The running processes and their output pumps."""

    def __init__(self, spec: LaunchFile, extra_ros_args: list[str],
                 events: TextIO | None = None) -> None:
        self.spec = spec
        self.extra_ros_args = extra_ros_args
        self.procs: dict[str, subprocess.Popen] = {}
        self.pumps: list[threading.Thread] = []
        self.events = events

    def log(self, message: str, event: str | None = None, **fields: Any) -> None:
        """Print ``message``; with ``event``, also write it and ``fields`` as a JSON line."""
        print(f'[launch] {message}', flush=True)
        if event is not None and self.events is not None:
            self.events.write(json.dumps({'event': event, **fields}) + '\n')
            self.events.flush()

    def start(self) -> None:
        for node in self.spec.nodes:
            ros_args = node.ros_args + [a for a in self.extra_ros_args if a != '--ros-args']
            argv = node.cmd + (['--ros-args', *ros_args] if ros_args else [])
            env = {**os.environ, **node.env}
            try:
                proc = subprocess.Popen(argv, env=env, stdout=subprocess.PIPE,
                                        stderr=subprocess.STDOUT, start_new_session=True,
                                        preexec_fn=die_with_parent)
            except OSError as err:
                self.log(f'cannot start {node.name} ({argv[0]}): {err}')
                self.stop()
                raise SystemExit(1) from None
            self.procs[node.name] = proc
            pump = threading.Thread(target=self._pump, args=(node.name, proc), daemon=True)
            pump.start()
            self.pumps.append(pump)
            self.log(f'started {node.name} (pid {proc.pid}): {" ".join(argv)}', 'started',
                     node=node.name, pid=proc.pid)

    @staticmethod
    def _pump(name: str, proc: subprocess.Popen) -> None:
        for line in iter(proc.stdout.readline, b''):
            sys.stdout.write(f'[{name}] {line.decode(errors="replace")}')
            sys.stdout.flush()

    def dead_required(self) -> tuple[str, int] | None:
        for node in self.spec.nodes:
            code = self.procs[node.name].poll()
            if node.required and code is not None:
                return node.name, code
        return None

    def stop(self) -> None:
        """SIGINT every live node, then SIGTERM, then SIGKILL after the grace period each."""
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            live = [(n, p) for n, p in self.procs.items() if p.poll() is None]
            if not live:
                break
            for name, proc in live:
                if sig != signal.SIGINT:
                    self.log(f'{name} did not stop, sending {sig.name}')
                os.killpg(proc.pid, sig)
            deadline = time.monotonic() + STOP_GRACE_S
            while time.monotonic() < deadline and any(p.poll() is None for _, p in live):
                time.sleep(0.05)
        for pump in self.pumps:
            pump.join(timeout=2.0)
        for name, proc in self.procs.items():
            self.log(f'{name} exited with {proc.returncode}', 'exited', node=name,
                     code=proc.returncode)


def wait_connected(stack: Stack, stop: threading.Event, until: str | None = None) -> bool:
    """Poll the ROS graph until every ``connected`` entry holds; False on timeout or death.
    True as well when the ``until`` node has already finished (its job may be done before
    this probe discovers everyone; its exit then ends the run as usual)."""
    if not stack.spec.connected:
        return True
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('launch_stack_graph_probe')
    try:
        start = time.monotonic()
        while not stop.is_set():
            missing = [c for c in stack.spec.connected
                       if node.count_publishers(c.topic) < c.publishers
                       or node.count_subscribers(c.topic) < c.subscribers]
            if not missing:
                after = time.monotonic() - start
                stack.log(f'graph connected after {after:.2f} s', 'connected',
                          after_s=round(after, 3))
                return True
            if until is not None and stack.procs[until].poll() is not None:
                stack.log(f'{until} finished before the graph was seen connected',
                          'done_before_connected', node=until)
                return True
            if (dead := stack.dead_required()) is not None:
                stack.log(f'required node {dead[0]} exited with {dead[1]} before the graph '
                          'connected')
                return False
            if time.monotonic() - start > stack.spec.connect_timeout:
                stack.log('graph not connected after '
                          f'{stack.spec.connect_timeout:.0f} s; missing: '
                          + ', '.join(f'{c.topic} ({node.count_publishers(c.topic)} pub, '
                                      f'{node.count_subscribers(c.topic)} sub)' for c in missing),
                          'not_connected', missing=[c.topic for c in missing])
                return False
            time.sleep(0.05)
        return False
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def main() -> int:
    argv = sys.argv[1:]
    ros_args = argv[argv.index('--ros-args'):] if '--ros-args' in argv else []
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('launch_file', type=Path)
    parser.add_argument('--until', metavar='NODE',
                        help='stop the stack when this node exits, with its exit code')
    parser.add_argument('--duration', type=float, default=0.0,
                        help='stop the stack after this many seconds (0 = run until stopped)')
    parser.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                        help='a ${NAME} variable of the launch file')
    parser.add_argument('--events', type=Path, metavar='PATH',
                        help='write what happens as JSON lines to PATH (module docstring)')
    opts = parser.parse_args(argv[:len(argv) - len(ros_args)])
    variables = {'run_dir': os.environ.get('HYDRO_RUN_DIR', str(REPO / 'runs' / 'launch')),
                 'repo': str(REPO)}
    for item in opts.set:
        name, sep, value = item.partition('=')
        if not sep:
            parser.error(f'--set expects NAME=VALUE, got {item!r}')
        variables[name] = value
    spec = load_launch_file(opts.launch_file, variables)
    if opts.until and opts.until not in {n.name for n in spec.nodes}:
        parser.error(f'--until {opts.until}: no such node in {opts.launch_file}')

    events = None
    if opts.events is not None:
        opts.events.parent.mkdir(parents=True, exist_ok=True)
        events = opts.events.open('w')
    try:
        return run(spec, ros_args, opts.until, opts.duration, events)
    finally:
        if events is not None:
            events.close()


def run(spec: LaunchFile, ros_args: list[str], until: str | None, duration: float,
        events: TextIO | None) -> int:
    """Start the stack, wait for its graph, run until a stop condition, stop it; the exit code
    (the ``until`` node's, a dead required node's, 1 when the graph never connected)."""
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    stack = Stack(spec, ros_args, events)
    stack.start()
    code, done = 0, False
    if not wait_connected(stack, stop, until) and not stop.is_set():
        stack.log('the graph did not connect: stopping the stack', 'stopping',
                  reason='not_connected')
        code, done = 1, True
    deadline = time.monotonic() + duration if duration > 0 else None
    while not done:
        if stop.is_set():
            stack.log('signal received: stopping the stack', 'stopping', reason='signal')
            break
        if until and (until_code := stack.procs[until].poll()) is not None:
            stack.log(f'{until} finished with {until_code}', 'stopping', reason='until',
                      node=until, code=until_code)
            code = until_code
            break
        if (dead := stack.dead_required()) is not None:
            stack.log(f'required node {dead[0]} exited with {dead[1]}: stopping the stack',
                      'stopping', reason='required', node=dead[0], code=dead[1])
            code = dead[1] or 1
            break
        if deadline is not None and time.monotonic() > deadline:
            stack.log(f'duration of {duration:g} s reached', 'stopping', reason='duration')
            break
        time.sleep(0.05)
    stack.stop()
    return code


if __name__ == '__main__':
    sys.exit(main())
