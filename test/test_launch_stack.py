"""The plain-Python launcher: graph readiness, prefixes, signals, required nodes, remaps."""

from __future__ import annotations

import os
import re
import signal
import sys
import time
from pathlib import Path

from hydro_msgs_py import topics
from hydro_msgs_py.bag import bag_topics

from conftest import REPO

LAUNCH = str(REPO / 'scripts' / 'launch_stack.py')


def launch(nodes, python, *args: str, run_dir=None):
    if run_dir is not None:
        nodes.env['HYDRO_RUN_DIR'] = str(run_dir)
    return nodes.start(python, LAUNCH, *args)


def wait_for(nodes, proc, text: str, timeout: float = 40.0) -> None:
    deadline = time.monotonic() + timeout
    while text not in nodes.output(proc):
        assert proc.poll() is None, nodes.output(proc)
        assert time.monotonic() < deadline, nodes.output(proc)
        time.sleep(0.05)


def write(tmp_path, text: str):
    path = tmp_path / 'stack.yaml'
    path.write_text(text)
    return str(path)


def test_contract_demo_stack_runs_until_the_checker_ends(nodes, python, tmp_path):
    proc = launch(nodes, python, str(REPO / 'config' / 'launch' / 'contract_demo.yaml'),
                  '--set', 'seed=2', '--until', 'check', run_dir=tmp_path)
    assert proc.wait(timeout=90) == 0, nodes.output(proc)
    out = nodes.output(proc)
    # on a loaded machine the checker can be done before the launcher's probe sees the graph
    assert 'graph connected after' in out or 'check finished before the graph' in out
    assert '[check] ' in out and '[demo] ' not in out.replace('started demo', '')
    assert 'contract check passed' in out
    assert '[launch] recorder exited with 0' in out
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
    start = time.monotonic()
    proc = launch(nodes, python, path, '--until', 'quick')
    assert proc.wait(timeout=50) == 0, nodes.output(proc)
    assert time.monotonic() - start < 45
    assert 'quick finished before the graph was seen connected' in nodes.output(proc)


def test_a_dead_required_node_stops_the_stack(nodes, python, tmp_path):
    path = write(tmp_path, f"""
nodes:
  - name: demo
    cmd: [contract_demo_publisher]
  - name: crasher
    cmd: [{sys.executable}, -c, "import time, sys; time.sleep(1.0); sys.exit(3)"]
""")
    proc = launch(nodes, python, path)
    assert proc.wait(timeout=60) == 3, nodes.output(proc)
    out = nodes.output(proc)
    assert 'required node crasher exited with 3: stopping the stack' in out
    assert '[launch] demo exited with 0' in out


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
    proc = launch(nodes, python, path)
    wait_for(nodes, proc, 'graph connected after')
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=30) == 0, nodes.output(proc)
    out = nodes.output(proc)
    assert 'signal received: stopping the stack' in out
    assert '[launch] demo exited with 0' in out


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
    proc = launch(nodes, python, path)
    wait_for(nodes, proc, 'graph connected after')
    pid = int(re.search(r'started demo \(pid (\d+)\)', nodes.output(proc)).group(1))
    assert alive(pid)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    deadline = time.monotonic() + 30
    while alive(pid):
        assert time.monotonic() < deadline, f'node {pid} outlived its SIGKILLed launcher'
        time.sleep(0.05)
