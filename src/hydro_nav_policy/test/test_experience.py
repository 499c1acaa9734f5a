"""StepAligner: transitions from three streams in any order, each exactly once."""

from __future__ import annotations

import numpy as np
import pytest

from hydro_msgs_py.data import Outcome, StepSignal
from hydro_nav_policy.actions import ActionMap
from hydro_nav_policy.experience import StepAligner, action_of

DT = 100_000_000


def episode(episode: int, start: int, n: int, outcome: Outcome):
    """Signals, observations and commands of an episode of n steps from stamp ``start``."""
    signals, obs, cmds = [], {}, {}
    for k in range(n + 1):
        stamp = start + k * DT
        last = k == n
        signals.append(StepSignal(episode, k, stamp, 0.0 if k == 0 else -0.1 * k,
                                  last and outcome != Outcome.TIMEOUT,
                                  last and outcome == Outcome.TIMEOUT,
                                  outcome if last else Outcome.RUNNING))
        obs[stamp] = {'obs': np.full(3, float(stamp)), 'hydro': np.zeros(2)}
        cmds[stamp] = np.array([0.1 * k, 0.0, float(episode)])
    return signals, obs, cmds


def feed(aligner, events):
    out = []
    for kind, *args in events:
        out += getattr(aligner, f'add_{kind}')(*args)
    return out


@pytest.mark.parametrize('seed', range(10))
def test_transitions_in_any_arrival_order_each_once(seed):
    events = []
    for ep, start, n, outcome in ((0, 0, 4, Outcome.SUCCESS), (1, 5 * DT, 3, Outcome.TIMEOUT)):
        signals, obs, cmds = episode(ep, start, n, outcome)
        events += [('signal', s) for s in signals]
        events += [('observation', t, o) for t, o in obs.items()]
        events += [('command', t, c) for t, c in cmds.items()]
    order = np.random.default_rng(seed).permutation(len(events))
    out = feed(StepAligner(), [events[i] for i in order])
    assert len(out) == 4 + 3
    by_obs = {float(t.obs['obs'][0]): t for t in out}
    assert sorted(by_obs) == [k * DT for k in (0, 1, 2, 3, 5, 6, 7)]
    t = by_obs[2 * DT]  # episode 0, step 2 -> 3
    assert t.next_obs['obs'][0] == 3 * DT and t.reward == -0.1 * 3
    np.testing.assert_array_equal(t.command, [0.2, 0.0, 0.0])
    assert by_obs[3 * DT].terminated and not by_obs[3 * DT].truncated
    assert by_obs[7 * DT].truncated and not by_obs[7 * DT].terminated
    assert not any(x.terminated or x.truncated for k, x in by_obs.items() if k not in
                   (3 * DT, 7 * DT))


def test_the_first_command_of_a_stamp_counts_and_strays_are_bounded():
    signals, obs, _ = episode(0, 0, 1, Outcome.SUCCESS)
    aligner = StepAligner(horizon=4)
    for k in range(100):  # wall-stamped watchdog stops, never matched
        aligner.add_command(10**18 + k, np.zeros(3))
    assert len(aligner.commands) <= 12
    aligner.add_command(0, np.array([1.0, 0.0, 0.0]))
    aligner.add_command(0, np.array([9.0, 0.0, 0.0]))
    out = feed(aligner, [('signal', s) for s in signals] +
               [('observation', t, o) for t, o in obs.items()])
    assert len(out) == 1 and out[0].command[0] == 1.0


def test_action_of_inverts_the_action_maps():
    amap = ActionMap()
    for index in (0, 7, amap.n_discrete - 1):
        assert int(action_of(amap.discrete_to_velocity(index), 'discrete', amap)) == index
    box = np.array([0.25, -0.5, 1.0])
    np.testing.assert_allclose(action_of(amap.box_to_velocity(box), 'continuous', amap), box,
                               atol=1e-6)


def test_old_parts_are_forgotten_and_incomplete_steps_counted():
    signals, obs, cmds = episode(0, 0, 30, Outcome.SUCCESS)
    del cmds[5 * DT]  # that command was lost: step 5 -> 6 can never complete
    aligner = StepAligner(horizon=4)
    out = feed(aligner, [e for k, s in enumerate(signals) for e in (
        ('signal', s), ('observation', s.stamp_ns, obs[s.stamp_ns]),
        *([('command', s.stamp_ns, cmds[s.stamp_ns])] if s.stamp_ns in cmds else []))])
    assert len(out) == 29
    assert aligner.dropped == 1
    assert len(aligner.signals) <= 4 and len(aligner.observations) <= 4
