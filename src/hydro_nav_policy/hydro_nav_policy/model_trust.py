"""Loading an SB3 model file without running code from it.

An SB3 zip holds the network weights as torch state dicts (SB3 loads them with
``torch.load(weights_only=True)``: tensors only) and a JSON ``data`` whose entries that are
not JSON (spaces, the policy class, schedules, hydro-nav's own configs) are cloudpickled: a
crafted file runs any code when SB3 unpickles them. ``safe_objects`` unpickles those entries
itself, resolving only the globals a hydro-nav model needs (classes of hydro-nav, SB3,
sb3-contrib, gymnasium spaces and torch layers; numpy's array, dtype and random-state
builders; the run's last rollout state loads as None where it needs more); SB3 then takes
them as ``custom_objects`` and unpickles nothing. What remains trusted is what those classes
do with their pickled state (no file, process or import).

A checkpoint announced on ``/hydro/checkpoint`` (a ``std_msgs/String``) carries the SHA-256 of
its model file: ``Announcement`` encodes it as the JSON object ``{"path": ..., "sha256": ...}``
(any text that is not a JSON object is the older form, a plain path with no digest).
``verified_bytes`` reads the announced file once and returns those bytes only when they hash
to the announced digest, so what is loaded (``model_io.load_model(data=...)``) is what was
checked: a file swapped after the check is not read again.
"""

from __future__ import annotations

import base64
import enum
import hashlib
import io
import json
import pickle
import re
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

#: packages whose classes (only classes, never functions) a model's data may name
CLASS_PACKAGES = ('hydro_nav_policy.', 'stable_baselines3.', 'sb3_contrib.',
                  'gymnasium.spaces.', 'torch.nn.modules.', 'torch.optim.')
#: ... but not these: environments, wrappers and callbacks start processes or write files
NOT_FROM = ('stable_baselines3.common.vec_env', 'stable_baselines3.common.callbacks',
            'stable_baselines3.common.monitor', 'stable_baselines3.common.logger',
            'hydro_nav_policy.env', 'hydro_nav_policy.policy_node',
            'hydro_nav_policy.trainer_node')
#: functions of numpy and the standard library that rebuild plain values
VALUE_BUILDERS = {
    ('numpy', 'dtype'), ('numpy', 'ndarray'), ('collections', 'deque'),
    ('collections', 'OrderedDict'),
    ('numpy._core.numeric', '_frombuffer'), ('numpy.core.numeric', '_frombuffer'),
    ('numpy._core.multiarray', 'scalar'), ('numpy.core.multiarray', 'scalar'),
    ('numpy._core.multiarray', '_reconstruct'), ('numpy.core.multiarray', '_reconstruct'),
    ('numpy.random._pickle', '__generator_ctor'),
    ('numpy.random._pickle', '__bit_generator_ctor'),
    ('numpy.random._pickle', '__randomstate_ctor'),
    ('numpy.random._pcg64', 'PCG64'), ('numpy.random._mt19937', 'MT19937'),
    ('numpy.random.bit_generator', '__pyx_unpickle_SeedSequence'),
    ('numpy.random.bit_generator', 'SeedSequence'),
}
#: the run's last rollout state: neither deployment nor a resumed run needs it (SB3 resets the
#: env when it is None); refused (an LSTM's torch tensors, say) it loads as None
RUNTIME_STATE = ('_last_obs', '_last_original_obs', '_last_episode_starts',
                 '_last_lstm_states', 'ep_info_buffer', 'ep_success_buffer')


def enum_member(owner: Any, name: Any) -> Any:
    """``getattr(owner, name)`` for a member of an Enum class only: how some Python versions
    (3.11.2, 3.12+) pickle an Enum member (SB3's ``train_freq`` unit); ``owner`` came through
    ``find_class``, so it is an allowed class; anything else is refused."""
    if (isinstance(owner, type) and issubclass(owner, enum.Enum) and isinstance(name, str)
            and name in owner.__members__):
        return owner[name]
    raise pickle.UnpicklingError(f'getattr({owner!r}, {name!r}) is not an Enum member')


class ValuesOnlyUnpickler(pickle.Unpickler):
    """An unpickler that resolves only ``VALUE_BUILDERS``, classes of ``CLASS_PACKAGES`` and
    ``getattr`` as ``enum_member``."""

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) in VALUE_BUILDERS:
            return super().find_class(module, name)
        if (module, name) == ('builtins', 'getattr'):
            return enum_member
        if module.startswith(CLASS_PACKAGES) and not module.startswith(NOT_FROM):
            found = super().find_class(module, name)
            if isinstance(found, type):
                return found
        raise pickle.UnpicklingError(f'{module}.{name} is not a value a model may hold')


def safe_objects(path: Path | str, content: bytes | None = None) -> dict[str, Any]:
    """The pickled entries of the SB3 zip ``path``'s ``data``, unpickled by
    ``ValuesOnlyUnpickler`` (for SB3's ``load(custom_objects=...)``); ValueError naming the
    entry and the global when the file asks for anything else. ``content``: the zip's bytes,
    already read (``path`` then only names it)."""
    try:
        with zipfile.ZipFile(path if content is None else io.BytesIO(content)) as archive:
            data = json.loads(archive.read('data'))
    except (OSError, KeyError, zipfile.BadZipFile, json.JSONDecodeError) as err:
        raise ValueError(f'{path}: not an SB3 model file: {err}') from None
    objects = {}
    for key, value in data.items():
        if isinstance(value, dict) and ':serialized:' in value:
            try:
                raw = base64.b64decode(value[':serialized:'])
                objects[key] = ValuesOnlyUnpickler(io.BytesIO(raw)).load()
            except Exception as err:  # any failure: the file is refused, nothing was run
                if key in RUNTIME_STATE:
                    objects[key] = None
                    continue
                raise ValueError(f'{path}: data entry {key!r} refused: {err}') from None
    return objects


SHA256_HEX = re.compile(r'[0-9a-f]{64}')


class DigestError(ValueError):
    """A checkpoint whose model file does not hash to its announced digest, or that came
    without one where a digest is required."""


@dataclass(frozen=True)
class Announcement:
    """A checkpoint announcement: the model file and the SHA-256 (lowercase hex) of its bytes
    as the trainer wrote them (None: the older plain-path form)."""

    path: str
    sha256: str | None = None

    def encode(self) -> str:
        """The ``std_msgs/String`` data: ``{"path": ..., "sha256": ...}`` (``decode``'s)."""
        return json.dumps({'path': self.path, 'sha256': self.sha256})

    @classmethod
    def decode(cls, text: str) -> Announcement:
        """An announcement from a ``std_msgs/String``'s data: a JSON object with a string
        ``path`` and a ``sha256`` of 64 lowercase hex digits (absent or null: no digest), or
        a plain path (no digest); ValueError naming what is wrong with a JSON one."""
        if not text.lstrip().startswith('{'):
            return cls(text)
        try:
            fields = json.loads(text)
        except json.JSONDecodeError as err:
            raise ValueError(f'not a JSON announcement: {err}') from None
        path, digest = fields.get('path'), fields.get('sha256')
        if not isinstance(path, str) or not path:
            raise ValueError('"path" must be a non-empty string')
        if digest is not None and not (isinstance(digest, str)
                                       and SHA256_HEX.fullmatch(digest)):
            raise ValueError(f'"sha256" must be 64 lowercase hex digits, got {digest!r}')
        return cls(path, digest)


def sha256_of(data: bytes) -> str:
    """The SHA-256 of ``data``, lowercase hex."""
    return hashlib.sha256(data).hexdigest()


def verified_bytes(announcement: Announcement, require_digest: bool) -> bytes:
    """The bytes of the announced model file (``path`` with the suffix .zip, the file
    ``model_io.load_model`` reads), read once; DigestError naming the file and both digests
    when they hash to another digest than the announced one, or when the announcement has
    none and ``require_digest``."""
    model_file = Path(announcement.path).with_suffix('.zip')
    data = model_file.read_bytes()
    actual = sha256_of(data)
    if announcement.sha256 is None:
        if require_digest:
            raise DigestError(f'{model_file}: announced without a sha256 (require_digest '
                              f'is true); the file\'s is {actual}')
    elif actual != announcement.sha256:
        raise DigestError(f'{model_file}: sha256 {actual}, announced {announcement.sha256}')
    return data
