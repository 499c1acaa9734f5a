"""The shipped encoders are committed once: the default policy's ``encoders/`` link to the
package's, whose content is pinned by ``models/default_policy/encoders.sha256`` (re-training
the encoders in place would change what the shipped policy sees)."""

from __future__ import annotations

import hashlib

import pytest

from hydro_msgs_py.params import project_path
from hydro_nav_policy.feature_extractor import SENSORS, default_encoder_path

POLICY = project_path('models/default_policy')


@pytest.mark.parametrize('sensor', SENSORS)
def test_the_default_policys_encoders_are_the_packages(sensor):
    bundled = POLICY / 'encoders' / f'{sensor}.pt'
    assert bundled.is_symlink(), f'{bundled} should link to the package, not be a second copy'
    assert bundled.resolve() == default_encoder_path(sensor).resolve()


def test_the_shipped_encoders_are_the_ones_the_default_policy_was_trained_with():
    pinned = dict(line.split()[::-1] for line in (POLICY / 'encoders.sha256').read_text()
                  .splitlines())
    assert sorted(pinned) == sorted(f'encoders/{s}.pt' for s in SENSORS)
    for name, digest in pinned.items():
        assert hashlib.sha256((POLICY / name).read_bytes()).hexdigest() == digest, name
