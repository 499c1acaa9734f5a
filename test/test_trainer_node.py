"""trainer_node as a real process: experience from a lockstep pair, checkpoints the policy
loads, and a trainer killed at any moment leaves its last checkpoint loadable."""

from __future__ import annotations

import json
import signal
import time

import pytest
import torch as th
from node_helpers import TRAIN_CONFIG, executable, policy_args, sim_args, wait_for_text

from hydro_nav_policy.model_io import load_model

from tiny_model import make_tiny_model


@pytest.fixture(scope='module')
def sac_model(tmp_path_factory):
    threads = th.get_num_threads()
    th.set_num_threads(1)
    try:
        return make_tiny_model(tmp_path_factory.mktemp('tiny_sac'), TRAIN_CONFIG, steps=128,
                               algorithm='sac')
    finally:
        th.set_num_threads(threads)


def trainer_args(model, out, *extra: str) -> list[str]:
    return [executable('trainer_node'), '--ros-args', '-p', f'model:={model}',
            '-p', f'out:={out}', *extra]


def test_trainer_learns_from_the_topics_and_the_policy_switches(nodes, tmp_path, sac_model):
    out = tmp_path / 'run'
    trainer = nodes.start(*trainer_args(sac_model, out, '-p', 'reliable_inputs:=true',
                                        '-p', 'learning_starts:=40',
                                        '-p', 'checkpoint_every:=20'))
    policy = nodes.start(*policy_args(sac_model, '-p', 'cmd_stamped:=true',
                                      '-p', 'reliable_inputs:=true',
                                      '-p', 'deterministic:=false',
                                      '-p', f'checkpoint_dir:={out}',
                                      '-p', 'wait_cmd_subscribers:=2'))  # the sim, the trainer
    sim = nodes.start(*sim_args('-p', 'timing:=lockstep', '-p', 'cmd_stamped:=true',
                                '-p', 'wait_subscribers:=2', '-p', 'wait_step_subscribers:=1'))
    wait_for_text(nodes, trainer, 'checkpoint 2 (', timeout=60)
    wait_for_text(nodes, policy, f'switched to checkpoint {out / "checkpoint.zip"}')
    trainer.send_signal(signal.SIGKILL)  # at whatever point of a save it is
    trainer.wait(timeout=10)
    model, meta = load_model(out / 'checkpoint.zip')
    assert meta['algorithm'] == 'sac' and meta['trainer_updates'] >= 40
    assert model.num_timesteps > TRAIN_CONFIG_STEPS
    assert json.loads((out / 'checkpoint.json').read_text())['trained_from'] == str(sac_model)
    assert sim.poll() is None and policy.poll() is None


TRAIN_CONFIG_STEPS = 128  # the tiny model's own training steps


def test_an_on_policy_model_is_refused(nodes, tmp_path):
    from node_helpers import tiny_model

    model = tiny_model(tmp_path / 'ppo')
    trainer = nodes.start(*trainer_args(model, tmp_path / 'run'))
    assert trainer.wait(timeout=60) == 1
    assert 'ppo is on-policy' in nodes.output(trainer)


def test_two_namespaced_pairs_feed_one_trainer(nodes, tmp_path, sac_model):
    out = tmp_path / 'run'
    trainer = nodes.start(*trainer_args(sac_model, out, '-p', 'reliable_inputs:=true',
                                        '-p', "namespaces:=['/a', '/b']",
                                        '-p', 'learning_starts:=30',
                                        '-p', 'checkpoint_every:=10'))
    for ns, seed in (('/a', 1), ('/b', 2)):
        nodes.start(*policy_args(sac_model, '-r', f'__ns:={ns}', '-p', 'cmd_stamped:=true',
                                 '-p', 'reliable_inputs:=true',
                                 '-p', 'wait_cmd_subscribers:=2'))
        nodes.start(*sim_args('-r', f'__ns:={ns}', '-p', 'timing:=lockstep',
                              '-p', 'cmd_stamped:=true', '-p', f'seed:={seed}',
                              '-p', 'wait_subscribers:=2', '-p', 'wait_step_subscribers:=1'))
    text = wait_for_text(nodes, trainer, 'checkpoint 1 (', timeout=60)
    assert "2 namespace(s) ['/a', '/b']" in text
    deadline = time.monotonic() + 60
    while not any(min(counts.values()) > 0 for counts in checkpoint_counts(text)):
        assert time.monotonic() < deadline and trainer.poll() is None, text
        time.sleep(0.1)
        text = nodes.output(trainer)
    assert all(set(counts) == {'/a', '/b'} for counts in checkpoint_counts(text))
    load_model(out / 'checkpoint.zip')


def checkpoint_counts(log: str) -> list[dict[str, int]]:
    """The per-namespace transition counts of the trainer's checkpoint lines."""
    return [json.loads(x.split('transitions ')[1].split(')')[0].replace("'", '"'))
            for x in log.splitlines() if '] checkpoint ' in x or ']: checkpoint ' in x]
