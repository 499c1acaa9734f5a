"""Encoder files are committed once: a trained policy's ``encoders/`` link to the package's
(``feature_extractor.MODELS_DIR``: the shipped defaults ``encoder_<sensor>.pt`` and the older
``encoder_<sensor>_12class_r64.pt`` that earlier policies were trained with), and the default
policy's are pinned by ``models/default_policy/encoders.sha256`` (re-training an encoder in
place would change what the shipped policy sees)."""

from __future__ import annotations

import hashlib

import pytest

from hydro_msgs_py.params import project_path
from hydro_nav_policy.feature_extractor import MODELS_DIR, SENSORS, load_encoder

POLICY = project_path('models/default_policy')
RUNS = sorted(project_path('results/train').glob('*/encoders'))


@pytest.mark.parametrize('folder', [POLICY / 'encoders', *RUNS],
                         ids=lambda p: p.parent.name)
def test_a_policys_encoders_link_to_the_packages(folder):
    for sensor in SENSORS:
        bundled = folder / f'{sensor}.pt'
        assert bundled.is_symlink(), f'{bundled} should link to the package, not be a second copy'
        target = bundled.resolve()
        assert target.parent == MODELS_DIR.resolve() and target.is_file(), target
        assert load_encoder(bundled, sensor).spec.sensor == sensor


def test_the_default_policys_encoders_are_the_ones_it_was_trained_with():
    pinned = dict(line.split()[::-1] for line in (POLICY / 'encoders.sha256').read_text()
                  .splitlines())
    assert sorted(pinned) == sorted(f'encoders/{s}.pt' for s in SENSORS)
    for name, digest in pinned.items():
        assert hashlib.sha256((POLICY / name).read_bytes()).hexdigest() == digest, name
