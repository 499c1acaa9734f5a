"""A model file cannot run code when loaded: its pickled data goes through an allowlist; an
announced checkpoint is loaded only when its bytes hash to the announced digest."""

from __future__ import annotations

import base64
import hashlib
import io
import json
import os
import pickle
import shutil
import zipfile
from pathlib import Path

import pytest

from hydro_msgs_py.params import project_path
from hydro_nav_policy.model_io import load_model, sidecar_path
from hydro_nav_policy.model_trust import (
    Announcement,
    DigestError,
    ValuesOnlyUnpickler,
    safe_objects,
    sha256_of,
    verified_bytes,
)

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


def copied(tmp_path) -> Path:
    """A copy of the shipped model (zip + sidecar) in ``tmp_path``."""
    path = tmp_path / 'checkpoint.zip'
    shutil.copy(SHIPPED, path)
    shutil.copy(sidecar_path(SHIPPED), sidecar_path(path))
    return path


def test_an_announcement_round_trips_and_the_plain_path_form_has_no_digest():
    digest = sha256_of(b'model')
    assert digest == hashlib.sha256(b'model').hexdigest()
    announced = Announcement('/out/checkpoint.zip', digest)
    assert json.loads(announced.encode()) == {'path': '/out/checkpoint.zip', 'sha256': digest}
    assert Announcement.decode(announced.encode()) == announced
    assert Announcement.decode('/out/checkpoint.zip') == Announcement('/out/checkpoint.zip')
    assert Announcement.decode('{"path": "/out/c.zip"}') == Announcement('/out/c.zip')


@pytest.mark.parametrize(('text', 'said'), [
    ('{"path": "/out/c.zip", ', 'not a JSON announcement'),
    ('{"sha256": null}', '"path" must be a non-empty string'),
    ('{"path": "/out/c.zip", "sha256": "ABC"}', '"sha256" must be 64 lowercase hex digits'),
])
def test_a_malformed_announcement_is_one_clear_error(text, said):
    with pytest.raises(ValueError, match=said):
        Announcement.decode(text)


def test_a_file_matching_its_digest_is_accepted_and_loads_from_the_bytes_read(tmp_path):
    path = copied(tmp_path)
    data = verified_bytes(Announcement(str(path), sha256_of(path.read_bytes())), True)
    assert data == SHIPPED.read_bytes()
    path.write_bytes(b'swapped after the check')  # never read again: the checked bytes load
    model, _ = load_model(path, data=data)
    assert model.observation_space is not None


@pytest.mark.parametrize('require_digest', [True, False])
def test_an_altered_file_is_refused_naming_both_digests(tmp_path, require_digest):
    path = copied(tmp_path)
    announced = Announcement(str(path), sha256_of(path.read_bytes()))
    with zipfile.ZipFile(path, 'a') as archive:  # still a loadable model, other bytes
        archive.writestr('extra.txt', 'tampered')
    altered = sha256_of(path.read_bytes())
    with pytest.raises(DigestError, match=f'{path}: sha256 {altered}, announced '
                                          f'{announced.sha256}'):
        verified_bytes(announced, require_digest)


def test_a_missing_digest_is_refused_when_required_and_accepted_when_not(tmp_path):
    path = copied(tmp_path)
    with pytest.raises(DigestError, match=f'{path}: announced without a sha256 .*the file\'s '
                                          f'is {sha256_of(path.read_bytes())}'):
        verified_bytes(Announcement(str(path)), True)
    assert verified_bytes(Announcement(str(path)), False) == path.read_bytes()


class ByGetattr:
    """Pickles as ``getattr(owner, name)``: how Python 3.11.2 (and 3.12+) pickle an Enum
    member, and what a crafted file could ask for."""

    def __init__(self, owner, name: str) -> None:
        self.owner, self.name = owner, name

    def __reduce__(self):
        return getattr, (self.owner, self.name)


def test_an_enum_member_pickled_by_getattr_loads_and_no_other_getattr_does():
    """SB3's ``train_freq`` (a TrainFreq holding a TrainFrequencyUnit member) written by a
    Python that pickles Enum members by ``getattr`` loads; ``getattr`` of anything that is
    not an Enum member of an allowed class is refused."""
    from stable_baselines3.common.type_aliases import TrainFreq, TrainFrequencyUnit

    raw = pickle.dumps(TrainFreq(1, ByGetattr(TrainFrequencyUnit, 'STEP')))
    assert ValuesOnlyUnpickler(io.BytesIO(raw)).load() == TrainFreq(1, TrainFrequencyUnit.STEP)
    for owner, name in ((TrainFreq, '__init__'), (TrainFrequencyUnit, 'nope'),
                        (TrainFrequencyUnit, '__class__')):
        raw = pickle.dumps(ByGetattr(owner, name))
        with pytest.raises(pickle.UnpicklingError, match='is not an Enum member'):
            ValuesOnlyUnpickler(io.BytesIO(raw)).load()
    # getattr(os.system, '__call__'), by hand: the owner itself is refused before getattr
    raw = b"cbuiltins\ngetattr\n(cos\nsystem\nS'__call__'\ntR."
    with pytest.raises(pickle.UnpicklingError, match=r'os\.system is not a value'):
        ValuesOnlyUnpickler(io.BytesIO(raw)).load()
