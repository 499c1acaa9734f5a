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
"""

from __future__ import annotations

import base64
import io
import json
import pickle
import zipfile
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


class ValuesOnlyUnpickler(pickle.Unpickler):
    """An unpickler that resolves only ``VALUE_BUILDERS`` and classes of ``CLASS_PACKAGES``."""

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) in VALUE_BUILDERS:
            return super().find_class(module, name)
        if module.startswith(CLASS_PACKAGES) and not module.startswith(NOT_FROM):
            found = super().find_class(module, name)
            if isinstance(found, type):
                return found
        raise pickle.UnpicklingError(f'{module}.{name} is not a value a model may hold')


def safe_objects(path: Path | str) -> dict[str, Any]:
    """The pickled entries of the SB3 zip ``path``'s ``data``, unpickled by
    ``ValuesOnlyUnpickler`` (for SB3's ``load(custom_objects=...)``); ValueError naming the
    entry and the global when the file asks for anything else."""
    try:
        with zipfile.ZipFile(path) as archive:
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
