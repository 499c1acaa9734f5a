"""A model file cannot run code when loaded: its pickled data goes through an allowlist."""

from __future__ import annotations

import base64
import json
import os
import pickle
import shutil
import zipfile

import pytest

from hydro_msgs_py.params import project_path
from hydro_nav_policy.model_io import load_model, sidecar_path
from hydro_nav_policy.model_trust import safe_objects

SHIPPED = project_path('models/default_policy/model.zip')


class Payload:
    """What a crafted model.zip pickles: a shell command run on unpickling."""

    def __init__(self, marker) -> None:
        self.marker = marker

    def __reduce__(self):
        return os.system, (f'touch {self.marker}',)


def crafted(tmp_path, key: str):
    """A copy of the shipped model whose data entry ``key`` is the payload."""
    path = tmp_path / 'model.zip'
    shutil.copy(sidecar_path(SHIPPED), sidecar_path(path))
    with zipfile.ZipFile(SHIPPED) as src, zipfile.ZipFile(path, 'w') as dst:
        for item in src.namelist():
            body = src.read(item)
            if item == 'data':
                data = json.loads(body)
                payload = pickle.dumps(Payload(tmp_path / 'ran'))
                data[key] = {':type:': 'x', ':serialized:': base64.b64encode(payload).decode()}
                body = json.dumps(data).encode()
            dst.writestr(item, body)
    return path


def test_the_shipped_models_data_passes_the_allowlist():
    objects = safe_objects(SHIPPED)
    assert {'observation_space', 'action_space', 'policy_class', 'lr_schedule'} <= set(objects)


@pytest.mark.parametrize('key', ['lr_schedule', 'an_entry_sb3_does_not_know'])
def test_a_crafted_model_is_refused_without_running_its_payload(tmp_path, key):
    path = crafted(tmp_path, key)
    with pytest.raises(ValueError, match=f"data entry '{key}' refused: posix.system is not a "
                                         'value a model may hold'):
        load_model(path)
    assert not (tmp_path / 'ran').exists()


def test_not_a_zip_is_one_clear_error(tmp_path):
    path = tmp_path / 'model.zip'
    path.write_bytes(b'garbage')
    with pytest.raises(ValueError, match='not an SB3 model file'):
        safe_objects(path)


def test_a_sidecar_claiming_another_layout_is_refused(tmp_path):
    path = tmp_path / 'model.zip'
    shutil.copy(SHIPPED, path)
    meta = json.loads(sidecar_path(SHIPPED).read_text())
    meta['observation_space']['obs'] = {'box': [999]}
    sidecar_path(path).write_text(json.dumps(meta))
    with pytest.raises(ValueError, match=r"says observation_space .*999.*, the model has"):
        load_model(path)
