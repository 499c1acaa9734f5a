"""The plain-Python launcher: graph readiness, prefixes, signals, required nodes, remaps.

What happened is read from the launcher's ``--events`` JSON lines and exit codes, not from the
wording of its log; only the one-line errors of bad launch files are read as text (that the
message names the key is what those tests check).
"""

from __future__ import annotations

import json
import os
import signal
import sys
import time
from pathlib import Path

from hydro_msgs_py import topics
from hydro_msgs_py.bag import bag_topics

from conftest import REPO

LAUNCH = str(REPO / 'scripts' / 'launch_stack.py')


def launch(nodes, python, *args: str, run_dir=None, events: Path | None = None):
    if run_dir is not None:
        nodes.env['HYDRO_RUN_DIR'] = str(run_dir)
    if events is not None:
        args = (args[0], '--events', str(events), *args[1:])
    return nodes.start(python, LAUNCH, *args)


def events(path: Path) -> list[dict]:
    """The launcher's events so far (a line still being written is left for the next read)."""
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines(keepends=True)
            if line.endswith('\n')]


def named(path: Path, event: str) -> list[dict]:
    return [e for e in events(path) if e['event'] == event]


def wait_for_event(nodes, proc, path: Path, event: str, timeout: float = 60.0) -> dict:
    """The first ``event`` of the launcher, waiting for it while the launcher runs."""
    deadline = time.monotonic() + timeout
    while not (found := named(path, event)):
        assert proc.poll() is None, nodes.output(proc)
        assert time.monotonic() < deadline, f'no {event!r} event in {events(path)}'
        time.sleep(0.05)
    return found[0]


def exits(path: Path) -> dict[str, int]:
    """node -> exit code, from the launcher's ``exited`` events."""
    return {e['node']: e['code'] for e in named(path, 'exited')}


def write(tmp_path, text: str):
    path = tmp_path / 'stack.yaml'
    path.write_text(text)
    return str(path)


def test_contract_demo_stack_runs_until_the_checker_ends(nodes, python, tmp_path):
    log = tmp_path / 'events.jsonl'
    proc = launch(nodes, python, str(REPO / 'config' / 'launch' / 'contract_demo.yaml'),
                  '--set', 'seed=2', '--until', 'check', run_dir=tmp_path, events=log)
    # the checker's exit code is the launcher's: 0, the contract check passed
    assert proc.wait(timeout=90) == 0, nodes.output(proc)
    # on a loaded machine the checker can be done before the launcher's probe sees the graph
    assert named(log, 'connected') or named(log, 'done_before_connected') == [
        {'event': 'done_before_connected', 'node': 'check'}]
    assert named(log, 'stopping') == [{'event': 'stopping', 'reason': 'until', 'node': 'check',
                                       'code': 0}]
    assert exits(log)['recorder'] == 0
    # each node's output lines carry its name (the demo publisher prints none)
    lines = nodes.output(proc).splitlines()
    assert any(line.startswith('[check] ') for line in lines)
    assert not any(line.startswith('[demo] ') for line in lines)
    assert set(bag_topics(tmp_path / 'bag')) == {t.name for t in topics.CONTRACT}


def test_an_until_node_done_before_the_graph_connects_ends_the_run(nodes, python, tmp_path):
    """The job of the --until node can be over before the launcher's probe sees the graph:
    its exit code ends the run then, not the connect timeout."""
    path = write(tmp_path, f"""
nodes:
  - name: quick
    cmd: [{sys.executable}, -c, "import sys; sys.exit(0)"]
connected:
  - {{topic: /nobody/publishes/this, publishers: 1, subscribers: 0}}
connect_timeout: 60
""")
    log = tmp_path / 'events.jsonl'
    proc = launch(nodes, python, path, '--until', 'quick', events=log)
    # the connect timeout would end the run with 1 and a not_connected event
    assert proc.wait(timeout=90) == 0, nodes.output(proc)
    assert [e['event'] for e in events(log)] == ['started', 'done_before_connected', 'stopping',
                                                 'exited']
    assert named(log, 'stopping')[0] == {'event': 'stopping', 'reason': 'until', 'node': 'quick',
                                         'code': 0}


def test_a_dead_required_node_stops_the_stack(nodes, python, tmp_path):
    path = write(tmp_path, f"""
nodes:
  - name: demo
    cmd: [contract_demo_publisher]
  - name: crasher
    cmd: [{sys.executable}, -c, "import time, sys; time.sleep(1.0); sys.exit(3)"]
""")
    log = tmp_path / 'events.jsonl'
    proc = launch(nodes, python, path, events=log)
    assert proc.wait(timeout=60) == 3, nodes.output(proc)
    assert named(log, 'stopping') == [{'event': 'stopping', 'reason': 'required',
                                       'node': 'crasher', 'code': 3}]
    assert exits(log) == {'demo': 0, 'crasher': 3}


def test_signals_are_forwarded_and_everything_stops_cleanly(nodes, python, tmp_path):
    path = write(tmp_path, """
nodes:
  - name: demo
    cmd: [contract_demo_publisher]
  - name: check
    cmd: [contract_check, --topics, /clock, --count, "100000", --timeout, "600"]
connected:
  - {topic: /clock, publishers: 1, subscribers: 1}
""")
    log = tmp_path / 'events.jsonl'
    proc = launch(nodes, python, path, events=log)
    wait_for_event(nodes, proc, log, 'connected')
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=30) == 0, nodes.output(proc)
    assert named(log, 'stopping') == [{'event': 'stopping', 'reason': 'signal'}]
    assert exits(log)['demo'] == 0


def test_ros_args_pass_through_to_every_node(nodes, python, tmp_path):
    path = write(tmp_path, """
nodes:
  - name: demo
    cmd: [contract_demo_publisher]
  - name: check
    cmd: [contract_check, --topics, /clock, --timeout, "30"]
    required: false
connected:
  - {topic: /remapped_clock, publishers: 1, subscribers: 1}
connect_timeout: 30
""")
    proc = launch(nodes, python, path, '--until', 'check', '--ros-args', '-r',
                  '/clock:=/remapped_clock')
    # the check's exit status (the launcher's, with --until check) says it saw /clock on the
    # remapped name: the remap reached it
    assert proc.wait(timeout=60) == 0, nodes.output(proc)


def test_bad_launch_files_fail_with_the_key(nodes, python, tmp_path):
    proc = launch(nodes, python, write(tmp_path, 'nodes: []\nnodez: 1\n'))
    assert proc.wait(timeout=30) == 1
    assert "unknown key(s) ['nodez']" in nodes.output(proc)
    proc = launch(nodes, python, write(tmp_path, 'nodes:\n  - {name: a, cmd: x}\n'))
    assert proc.wait(timeout=30) == 1
    assert 'nodes[0].cmd: expected a non-empty list of strings' in nodes.output(proc)
    proc = launch(nodes, python, write(tmp_path, 'nodes:\n  - {name: a, cmd: ["${nope}"]}\n'))
    assert proc.wait(timeout=30) == 1
    assert 'unknown variable ${nope}' in nodes.output(proc)


def test_malformed_launch_files_get_one_line_not_a_traceback(nodes, python, tmp_path):
    node = '  - {name: a, cmd: [contract_demo_publisher]'
    cases = {'nodes: [\n': 'not valid YAML: ',
             f'nodes:\n{node}}}\nconnected:\n  - {{topic: /a, publishers: many}}\n':
             "connected[0]: publishers and subscribers must be integers >= 0, got 'many'",
             f'nodes:\n{node}, required: "false"}}\n':
             "nodes[0].required: expected true or false, got 'false'",
             '- just\n- a list\n': 'expected a map of nodes, connected'}
    for text, message in cases.items():
        proc = launch(nodes, python, write(tmp_path, text))
        assert proc.wait(timeout=30) == 1
        out = nodes.output(proc)
        assert message in out and 'Traceback' not in out, out
        assert len(out.strip().splitlines()) == 1, out


def alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie no parent reaps yet counts as dead)."""
    try:
        return Path(f'/proc/{pid}/stat').read_text().split(')')[-1].split()[0] != 'Z'
    except OSError:
        return False


def test_a_sigkilled_launcher_takes_its_nodes_with_it(nodes, python, tmp_path):
    path = write(tmp_path, """
nodes:
  - name: demo
    cmd: [contract_demo_publisher]
connected:
  - {topic: /clock, publishers: 1, subscribers: 0}
""")
    log = tmp_path / 'events.jsonl'
    proc = launch(nodes, python, path, events=log)
    wait_for_event(nodes, proc, log, 'connected')
    pid = named(log, 'started')[0]['pid']
    assert alive(pid)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    deadline = time.monotonic() + 30
    while alive(pid):
        assert time.monotonic() < deadline, f'node {pid} outlived its SIGKILLed launcher'
        time.sleep(0.05)
