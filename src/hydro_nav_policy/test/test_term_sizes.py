"""hydro_nav_policy.term_sizes: the speeds of the Helmholtz terms and of v_hat's ablations."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
import torch as th

from hydro_msgs_py.params import project_path
from hydro_nav_policy.actions import ActionMap
from hydro_nav_policy.env import EnvConfig
from hydro_nav_policy.evaluation import BaselineAgent, evaluate
from hydro_nav_policy.feature_extractor import EncoderSpec, SemanticEncoder, save_encoder
from hydro_nav_policy.hydro_obs import HydroObsLayout
from hydro_nav_policy.regularization import HydroRegConfig, HydroRegularizer
from hydro_nav_policy.splits import split
from hydro_nav_policy.term_sizes import (
    VARIANTS,
    RecordingAgent,
    measure_term_speeds,
    speed_summary,
    summary_table,
    term_speeds,
)

from tiny_model import make_tiny_model

LAYOUT = HydroObsLayout(2)


def test_each_term_and_each_ablated_sum_is_a_speed():
    # v_Trans (3, 4, 0), v_Deform (0, 0, 1), v_Rotate (0, -8, 0): sizes 5, 1 and 8
    speeds = term_speeds(np.array([[3, 4, 0, 0, 0, 1, 0, -8, 0]]))
    assert set(speeds) == {'v_trans', 'v_deform', 'v_rotate', *VARIANTS}
    expected = {'v_trans': 5.0, 'v_deform': 1.0, 'v_rotate': 8.0, 'v_hat': np.sqrt(26.0),
                'v_hat without trans': np.sqrt(65.0), 'v_hat without deform': 5.0,
                'v_hat without rotate': np.sqrt(26.0)}
    for name, value in expected.items():
        assert speeds[name] == pytest.approx([value]), name


def test_the_ablated_sums_are_the_regularizers_v_hat():
    rng = np.random.default_rng(0)
    hydro = rng.normal(size=(16, LAYOUT.size))
    speeds = term_speeds(hydro[:, LAYOUT.terms])
    for name, off in (('v_hat', None), ('v_hat without trans', 'use_trans'),
                      ('v_hat without deform', 'use_deform'),
                      ('v_hat without rotate', 'use_rotate')):
        config = HydroRegConfig(k_pedestrians=LAYOUT.k, **({off: False} if off else {}))
        reg = HydroRegularizer(config, ActionMap())
        v_hat = reg.v_hat(th.as_tensor(hydro)).norm(dim=-1).numpy()
        assert speeds[name] == pytest.approx(v_hat), name


def test_the_summary_is_over_the_steps_and_a_bad_shape_is_refused():
    terms = np.zeros((100, 9))
    terms[:, 0] = np.arange(1, 101)
    summary = speed_summary(term_speeds(terms))
    assert summary['v_trans'] == pytest.approx({'mean': 50.5, 'median': 50.5, 'p95': 95.05})
    assert summary['v_hat without trans']['p95'] == 0.0
    assert '| v_trans | 50.500 | 50.500 | 95.050 |' in summary_table(summary)
    with pytest.raises(ValueError, match=r'terms must be \(steps, 9\), got \(3, 26\)'):
        term_speeds(np.zeros((3, LAYOUT.size)))


def test_a_recorded_model_agent_keeps_its_model_for_evaluates_space_check():
    class Fake:
        name, model = 'fake', object()

        def reset(self, spec):
            self.spec = spec

        def act(self, obs, env):
            return 7

    recorder = RecordingAgent(Fake(), LAYOUT)
    assert recorder.model is Fake.model
    hydro = np.arange(LAYOUT.size, dtype=np.float32)
    assert recorder.act({'hydro': hydro, 'obs': np.zeros(3)}, None) == 7
    assert recorder.terms[0].tolist() == list(range(9))


def test_the_terms_are_recorded_along_the_episodes_evaluate_plays(tmp_path):
    th.manual_seed(0)
    for sensor in ('fpv', 'bev'):
        save_encoder(tmp_path / f'{sensor}.pt', SemanticEncoder(EncoderSpec(sensor=sensor)), {})
    env_cfg = replace(EnvConfig.load(), fpv_encoder=str(tmp_path / 'fpv.pt'),
                      bev_encoder=str(tmp_path / 'bev.pt'), action_space='continuous')
    specs = split('circle', per_cell=1)[:1]
    speeds, rows = measure_term_speeds(BaselineAgent('straight_to_goal'), env_cfg, specs,
                                       progress=False)
    assert rows == evaluate(BaselineAgent('straight_to_goal'), env_cfg, specs, progress=False)
    assert set(speeds) == {'v_trans', 'v_deform', 'v_rotate', *VARIANTS}
    assert 0.0 < speeds['v_trans']['mean'] <= 2.0  # the robot walks to its goal
    assert speeds['v_hat']['mean'] > speeds['v_hat without trans']['mean']


def test_the_script_writes_the_speeds_its_summary_and_what_ran(tmp_path):
    threads = th.get_num_threads()
    th.set_num_threads(1)
    config = EnvConfig(scenario_set=None, env='open', path_type='circle', density=5,
                       action_space='continuous')
    model = make_tiny_model(tmp_path / 'tiny', config, steps=64)
    th.set_num_threads(threads)
    out = tmp_path / 'terms'
    script = project_path('scripts') / 'measure_hydro_terms.py'
    done = subprocess.run([sys.executable, str(script), '--model', str(model), '--set', 'circle',
                           '--sample-seed', '0', '--out', str(out), '--no-progress'],
                          capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    result = json.loads((out / 'terms.json').read_text())
    assert result['episodes'] == 3 and result['config']['set'] == 'circle'
    assert result['config']['sample_seed'] == 0 and 'git_revision' in result
    assert set(result['speeds']) == {'v_trans', 'v_deform', 'v_rotate', *VARIANTS}
    summary = (out / 'summary.md').read_text()
    assert summary.startswith('| speed, m/s | mean | median | 95th percentile |')
    assert 'acting by draws (sample seed 0)' in summary
    bad = subprocess.run([sys.executable, str(script), '--model', str(model), '--per-cell', '0',
                          '--out', str(out)], capture_output=True, text=True, check=False)
    assert bad.returncode == 2 and '--per-cell must be >= 1, got 0' in bad.stderr
