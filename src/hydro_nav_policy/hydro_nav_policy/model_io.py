"""Saving and loading trained policies with everything needed to use them again.

A model is an SB3 zip plus a sidecar JSON of the same stem (``model.zip`` + ``model.json``):
the algorithm, the environment config (observation and action layout), the regularization
config, library versions, the training command and git revision. ``load_model`` checks the
sidecar against what it is asked to load into, so a model of another algorithm or
observation layout fails with a message that says which. Loading runs no code from the
file (``model_trust``: weights as tensors only, the pickled data through an allowlist).
"""

from __future__ import annotations

import io
import json
import os
import shutil
import zipfile
from pathlib import Path
from typing import Any

import gymnasium as gym
import sb3_contrib
import stable_baselines3
import torch

from hydro_nav_policy.algorithms import ALGORITHMS
from hydro_nav_policy.model_trust import safe_objects

FORMAT = 'hydro-nav-model/1'


def sidecar_path(path: Path | str) -> Path:
    """``model.json`` beside ``model.zip``."""
    return Path(path).with_suffix('.json')


def beside_model(value: str | None, model_dir: Path | str) -> str | None:
    """A path of a sidecar (e.g. a bundled encoder), made absolute against the model's folder
    when it is relative (how ``training.bundle_encoders`` stores them); None stays None."""
    if value and not Path(value).is_absolute():
        return str(Path(model_dir) / value)
    return value


def space_layout(space: gym.Space) -> Any:
    """A JSON description of a (Dict of) Box/Discrete space, for comparing layouts."""
    if isinstance(space, gym.spaces.Dict):
        return {k: space_layout(s) for k, s in space.spaces.items()}
    if isinstance(space, gym.spaces.Discrete):
        return {'discrete': int(space.n)}
    return {'box': list(space.shape)}


def save_model(model: Any, path: Path | str, algorithm: str, meta: dict[str, Any]) -> Path:
    """Write ``model`` to ``path`` (.zip) and its sidecar, each atomically (temp + rename)."""
    path = Path(path).with_suffix('.zip')
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + '.tmp.zip')
    model.save(tmp)
    os.replace(tmp, path)
    side = {
        'format': FORMAT,
        'algorithm': algorithm,
        'observation_space': space_layout(model.observation_space),
        'action_space': space_layout(model.action_space),
        'num_timesteps': int(model.num_timesteps),
        'versions': {'stable_baselines3': stable_baselines3.__version__,
                     'sb3_contrib': sb3_contrib.__version__, 'torch': torch.__version__},
        **meta,
    }
    side_tmp = sidecar_path(path).with_suffix('.json.tmp')
    side_tmp.write_text(json.dumps(side, indent=2, default=str) + '\n')
    os.replace(side_tmp, sidecar_path(path))
    return path


#: how SB3 names the zip members of optimizers' states (Adam: two moments per parameter):
#: ``policy.optimizer.pth`` (PPO, DQN, ...), ``actor.optimizer.pth`` and
#: ``critic.optimizer.pth`` (SAC, TD3, ...), ``ent_coef_optimizer.pth`` (SAC's temperature)
OPTIMIZER_SUFFIX = 'optimizer.pth'


def save_without_optimizer_state(src: Path | str, dst: Path | str) -> Path:
    """Copy the model ``src`` (zip + sidecar) to ``dst`` with each optimizer's per-parameter
    state (Adam's moment estimates: twice the size of what it trains, read only to resume
    training) emptied: the copy loads and acts exactly as ``src`` at about a third of its
    size, which is what a committed, evaluated candidate needs; training it further starts
    the moments afresh. The sidecar is copied as it is (its encoder paths are relative to
    the model's folder: keep the run folder's layout). Returns ``dst`` (.zip)."""
    src, dst = Path(src).with_suffix('.zip'), Path(dst).with_suffix('.zip')
    read_meta(src)
    dst.parent.mkdir(parents=True, exist_ok=True)
    tmp = dst.with_name(dst.stem + '.tmp.zip')
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(tmp, 'w', zipfile.ZIP_DEFLATED) as zout:
        if not any(name.endswith(OPTIMIZER_SUFFIX) for name in zin.namelist()):
            raise ValueError(f'{src}: has no *{OPTIMIZER_SUFFIX}')
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename.endswith(OPTIMIZER_SUFFIX):
                state = torch.load(io.BytesIO(data), map_location='cpu', weights_only=True)
                buffer = io.BytesIO()
                torch.save({**state, 'state': {}}, buffer)
                data = buffer.getvalue()
            zout.writestr(info.filename, data)
    os.replace(tmp, dst)
    shutil.copyfile(sidecar_path(src), sidecar_path(dst))
    return dst


def read_meta(path: Path | str) -> dict[str, Any]:
    """The sidecar of a saved model; errors name the file."""
    side = sidecar_path(path)
    if not Path(path).with_suffix('.zip').is_file():
        raise FileNotFoundError(f'model file {Path(path).with_suffix(".zip")} not found')
    if not side.is_file():
        raise ValueError(f'{side}: missing: not a hydro-nav model (save it with save_model)')
    meta = json.loads(side.read_text())
    if meta.get('format') != FORMAT:
        raise ValueError(f'{side}: format {meta.get("format")!r}, expected {FORMAT!r}')
    if meta.get('algorithm') not in ALGORITHMS:
        raise ValueError(f'{side}: unknown algorithm {meta.get("algorithm")!r}')
    return meta


def load_model(path: Path | str, env: Any = None, algorithm: str | None = None,
               device: str = 'cpu', data: bytes | None = None) -> tuple[Any, dict[str, Any]]:
    """(model, sidecar). ``algorithm`` and ``env``'s spaces, when given, must match. The zip
    is read once (or is ``data``, its bytes already read and checked:
    ``model_trust.verified_bytes``): the allowlist and SB3 see the same bytes."""
    meta = read_meta(path)
    if algorithm is not None and algorithm != meta['algorithm']:
        raise ValueError(f'{path}: is a {meta["algorithm"]} model, not {algorithm}')
    if env is not None:
        for name in ('observation_space', 'action_space'):
            want = space_layout(getattr(env, name))
            if want != meta[name]:
                raise ValueError(f'{path}: {name} of the model is {meta[name]}, the '
                                 f'environment has {want}')
    zip_path = Path(path).with_suffix('.zip')
    if data is None:
        data = zip_path.read_bytes()
    model = ALGORITHMS[meta['algorithm']].load(io.BytesIO(data), env=env, device=device,
                                               custom_objects=safe_objects(zip_path, data))
    for name in ('observation_space', 'action_space'):  # an edited sidecar must not lie
        if space_layout(getattr(model, name)) != meta[name]:
            raise ValueError(f'{sidecar_path(path)}: says {name} {meta[name]}, the model has '
                             f'{space_layout(getattr(model, name))}')
    return model, meta
