"""sim_node as a real process: bad commands are rejected, the reset service, the latched
/plan, bad parameters."""

from __future__ import annotations

import json

from node_helpers import PROBE, sim_args


def probe(nodes, python, *args: str):
    return nodes.start(python, PROBE, *args)


def lines(nodes, proc) -> list[dict]:
    return [json.loads(x) for x in nodes.output(proc).splitlines() if x.startswith('{')]


def wait_started(nodes, python) -> dict:
    """Wait for the simulator's first /sim/step message (its episode has started); that step."""
    listener = probe(nodes, python, 'listen', '/sim/step', '--count', '1')
    assert listener.wait(timeout=60) == 0, nodes.output(listener)
    return lines(nodes, listener)[0]


def test_nan_and_out_of_limit_commands_are_rejected_and_the_sim_runs_on(nodes, python):
    sim = nodes.start(*sim_args('-p', 'wait_subscribers:=0', '-p', 'publish_images:=false'))
    assert wait_started(nodes, python)['episode'] == 0
    for command in (['nan', '0', '0'], ['0', 'inf', '0'], ['9.0', '0', '0']):
        sender = probe(nodes, python, 'command', *command, '--count', '3')
        assert sender.wait(timeout=30) == 0, nodes.output(sender)
    out = nodes.output(sim)
    assert '/cmd_vel rejected (' in out and 'non-finite' in out, out
    assert 'out of limits: v_forward=9 outside [-0.5, 1.5]' in out, out
    assert 'Traceback' not in out
    listener = probe(nodes, python, 'listen', '/odom', '--count', '3')
    assert listener.wait(timeout=30) == 0, nodes.output(listener)
    assert all(m['velocity'] == [0.0, 0.0] for m in lines(nodes, listener))  # never moved
    assert sim.poll() is None


def test_reset_service_starts_the_next_episode(nodes, python):
    sim = nodes.start(*sim_args('-p', 'wait_subscribers:=0', '-p', 'publish_images:=false'))
    assert wait_started(nodes, python)['episode'] == 0
    caller = probe(nodes, python, 'reset')
    assert caller.wait(timeout=30) == 0, nodes.output(caller)
    assert lines(nodes, caller) == [{'success': True, 'message': 'episode 1 started'}]
    listener = probe(nodes, python, 'listen', '/sim/step', '--count', '2')
    assert listener.wait(timeout=30) == 0, nodes.output(listener)
    assert {m['episode'] for m in lines(nodes, listener)} == {1}
    assert sim.poll() is None


def test_each_episodes_route_is_latched_on_plan(nodes, python):
    """A late subscriber gets the route of the running episode (latched), in odom, from the
    start to the goal."""
    from hydro_crowd_sim.core.session import scenario_for

    sim = nodes.start(*sim_args('-p', 'wait_subscribers:=0', '-p', 'publish_images:=false'))
    assert wait_started(nodes, python)['episode'] == 0
    listener = probe(nodes, python, 'listen', '/plan', '--count', '1')
    assert listener.wait(timeout=30) == 0, nodes.output(listener)
    [plan] = lines(nodes, listener)
    assert plan['frame_id'] == 'odom'
    route = scenario_for('open', 'circle', 12.0, 0.1, 0)[0].agent_route  # SIM_ARGS' scenario
    assert plan['poses'] == route.tolist()
    assert sim.poll() is None


def test_bad_parameters_fail_at_start_naming_them(nodes):
    # all started at once (each start is mostly imports), then each checked
    bad = nodes.start(*sim_args('-p', 'timing:=sideways'))
    unstamped = nodes.start(*sim_args('-p', 'timing:=lockstep'))
    typed = nodes.start(*sim_args('-p', 'seed:=1.5'))
    period = nodes.start(*sim_args('-p', 'control_period:=0.15'))
    world = nodes.start(*sim_args('-p', 'path_type:=ZIGZAG'))
    assert bad.wait(timeout=60) == 1
    assert "timing must be one of ['realtime', 'lockstep']" in nodes.output(bad)
    assert unstamped.wait(timeout=60) == 1
    assert 'lockstep needs cmd_stamped:=true' in nodes.output(unstamped)
    assert typed.wait(timeout=60) == 1
    assert 'parameter seed:' in nodes.output(typed) and 'Traceback' not in nodes.output(typed)
    assert period.wait(timeout=60) == 1
    assert ('control_period: 0.15 must be an integer multiple of dt (0.1 s) within [0.1, 2] s'
            in nodes.output(period)) and 'Traceback' not in nodes.output(period)
    assert world.wait(timeout=60) == 1
    assert 'ZIGZAG' in nodes.output(world)
