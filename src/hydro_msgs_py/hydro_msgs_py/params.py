"""Validated, frozen parameter dataclasses loaded from YAML.

A field declares its allowed closed range with ``bounded(default, lo, hi)``; ``load_params``
reads a YAML mapping, rejects unknown and missing keys and out-of-range values with a
message naming the file, the key and the allowed range, and returns the frozen instance.
"""

from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path
from typing import Any, TypeVar

import yaml

T = TypeVar('T')

ROOT_VARIABLE = 'HYDRO_ROOT'


def config_dir() -> Path:
    """The config folder, ``$HYDRO_ROOT/config``: the one root through which config, worlds,
    data and models are found (``scripts/env.sh`` sets it to the repository). Unset, or
    naming a folder without ``config/``, is an error that says so."""
    root = os.environ.get(ROOT_VARIABLE)
    if not root:
        raise RuntimeError(f'{ROOT_VARIABLE} is not set: source scripts/env.sh (it sets '
                           f'{ROOT_VARIABLE} to the repository), or export {ROOT_VARIABLE}=<repo>')
    folder = Path(root) / 'config'
    if not folder.is_dir():
        raise RuntimeError(f'{ROOT_VARIABLE}={root}: no config/ folder there (it must name the '
                           'hydro-nav repository)')
    return folder


def project_path(path: str | Path) -> Path:
    """``path`` as given if absolute, else relative to the project root (the folder holding
    ``config/``), so a results file's repo-relative data path (``data/eth_ucy/...``) opens
    from any working directory."""
    path = Path(path)
    return path if path.is_absolute() else config_dir().parent / path


ROBOT_BOX_KEYS = ('rest_depth', 'rest_width', 'rest_height')


def robot_box(path: str | Path | None = None) -> tuple[float, float, float]:
    """The robot's body box at rest, (b_x depth, b_y width, b_z height) in m: the keys
    ``ROBOT_BOX_KEYS`` of ``config/robot.yaml`` (or ``path``), the one place it is typed. The
    simulator's ``RobotParams`` reads the same keys; the policy side reads them here, without
    importing the simulator."""
    path = Path(path) if path is not None else config_dir() / 'robot.yaml'
    with path.open() as fh:
        data = yaml.safe_load(fh) or {}
    missing = [k for k in ROBOT_BOX_KEYS if k not in data]
    if missing:
        raise ValueError(f'{path.name}: missing key(s) {missing}')
    box = []
    for key in ROBOT_BOX_KEYS:
        value = data[key]
        if (isinstance(value, bool) or not isinstance(value, int | float)
                or not math.isfinite(value) or value <= 0):
            raise ValueError(f'{path.name}: {key}: expected a length > 0 in m, got {value!r}')
        box.append(float(value))
    return box[0], box[1], box[2]


def bounded(default: float, lo: float, hi: float = math.inf) -> Any:
    """A dataclass field with a default and an allowed closed range [lo, hi]."""
    return dataclasses.field(default=default, metadata={'range': (lo, hi)})


def check_ranges(obj: Any, where: str = '') -> None:
    """Raise ValueError if a bounded field of ``obj`` is outside its range or not finite."""
    for f in dataclasses.fields(obj):
        rng = f.metadata.get('range')
        if rng is None:
            continue
        value = getattr(obj, f.name)
        lo, hi = rng
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ValueError(f'{where}{f.name}: expected a number in [{lo}, {hi}], got {value!r}')
        if not math.isfinite(value) or not lo <= value <= hi:
            raise ValueError(
                f'{where}{f.name}: {value!r} is outside the allowed range [{lo}, {hi}]'
            )


def params_from_mapping(cls: type[T], data: dict[str, Any], where: str = '') -> T:
    """Build ``cls`` from a mapping: unknown keys, wrong types and bad ranges raise."""
    if not isinstance(data, dict):
        raise ValueError(f'{where}expected a mapping of keys to values, got {type(data).__name__}')
    names = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(names))
    if unknown:
        raise ValueError(f'{where}unknown key(s) {unknown}; allowed keys: {sorted(names)}')
    values = {}
    for key, value in data.items():
        default = names[key].default
        if isinstance(default, bool):
            if not isinstance(value, bool):
                raise ValueError(f'{where}{key}: expected true or false, got {value!r}')
        elif isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        elif isinstance(default, str) and not isinstance(value, str):
            raise ValueError(f'{where}{key}: expected a string, got {value!r}')
        values[key] = value
    obj = cls(**values)
    check_ranges(obj, where)
    return obj


def load_params(cls: type[T], path: str | Path, section: str | None = None) -> T:
    """Load ``cls`` from a YAML file (optionally one top-level ``section`` of it).

    Every key of the dataclass must be present in the file, so that the YAML is the one
    place that states the configuration.
    """
    path = Path(path)
    with path.open() as fh:
        data = yaml.safe_load(fh) or {}
    where = f'{path.name}: '
    if section is not None:
        if section not in data:
            raise ValueError(f'{where}missing section {section!r}')
        data = data[section]
        where = f'{path.name}: {section}.'
    missing = sorted({f.name for f in dataclasses.fields(cls)} - set(data or {}))
    if missing:
        raise ValueError(f'{where}missing key(s) {missing}')
    return params_from_mapping(cls, data, where)
