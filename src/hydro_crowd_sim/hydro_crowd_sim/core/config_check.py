"""Validation helpers for YAML configuration: every error names the file and the key path."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

_LOADER = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)  # libyaml when available


class ConfigError(ValueError):
    """A configuration value is missing or invalid; the message names the file and the key."""


class Node:
    """A position in a YAML document: the file and the dotted key path, for error messages."""

    def __init__(self, value: Any, file: str, path: str = '') -> None:
        self.value = value
        self.file = file
        self.path = path

    def error(self, message: str, key: str | None = None) -> ConfigError:
        """A ConfigError for this node (or its child ``key``)."""
        where = self.child_path(key) if key is not None else self.path or '<top level>'
        return ConfigError(f'{self.file}: {where}: {message}')

    def child_path(self, key: str | int) -> str:
        if isinstance(key, int):
            return f'{self.path}[{key}]'
        return f'{self.path}.{key}' if self.path else str(key)

    def mapping(self, allowed: Iterable[str]) -> Node:
        """Check the value is a mapping whose keys are all in ``allowed``."""
        if not isinstance(self.value, Mapping):
            raise self.error(f'expected a mapping, got {type(self.value).__name__}')
        allowed = set(allowed)
        unknown = sorted(str(k) for k in self.value if k not in allowed)
        if unknown:
            raise self.error(f'unknown key(s) {unknown}; allowed: {sorted(allowed)}')
        return self

    def has(self, key: str) -> bool:
        return isinstance(self.value, Mapping) and key in self.value

    def get(self, key: str, default: Any = ...) -> Node:
        """Child node; a missing key without a default is an error naming the key."""
        if isinstance(self.value, Mapping) and key in self.value:
            return Node(self.value[key], self.file, self.child_path(key))
        if default is ...:
            raise self.error('missing required key', key)
        return Node(default, self.file, self.child_path(key))

    def items(self) -> list[tuple[str, Node]]:
        if not isinstance(self.value, Mapping):
            raise self.error(f'expected a mapping, got {type(self.value).__name__}')
        return [(str(k), Node(v, self.file, self.child_path(str(k))))
                for k, v in self.value.items()]

    def seq(self, min_len: int = 0) -> list[Node]:
        if not isinstance(self.value, list | tuple):
            raise self.error(f'expected a list, got {type(self.value).__name__}')
        if len(self.value) < min_len:
            raise self.error(f'expected at least {min_len} entries, got {len(self.value)}')
        return [Node(v, self.file, self.child_path(i)) for i, v in enumerate(self.value)]

    def number(self, lo: float = -math.inf, hi: float = math.inf, lo_open: bool = False) -> float:
        """A finite number in [lo, hi] (or (lo, hi] with ``lo_open``)."""
        v = self.value
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise self.error(f'expected a finite number, got {v!r}')
        if v < lo or v > hi or (lo_open and v == lo):
            left = '(' if lo_open else '['
            raise self.error(f'must be in {left}{lo}, {hi}], got {v}')
        return float(v)

    def integer(self, lo: int = 0, hi: int = 2**31) -> int:
        v = self.value
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.error(f'expected an integer, got {v!r}')
        if v < lo or v > hi:
            raise self.error(f'must be in [{lo}, {hi}], got {v}')
        return int(v)

    def boolean(self) -> bool:
        if not isinstance(self.value, bool):
            raise self.error(f'expected true or false, got {self.value!r}')
        return self.value

    def string(self, choices: Iterable[str] | None = None) -> str:
        if not isinstance(self.value, str):
            raise self.error(f'expected a string, got {self.value!r}')
        if choices is not None and self.value not in set(choices):
            raise self.error(f'must be one of {sorted(choices)}, got {self.value!r}')
        return self.value

    def vector(self, n: int) -> np.ndarray:
        """A list of exactly ``n`` finite numbers."""
        items = self.seq()
        if len(items) != n:
            raise self.error(f'expected {n} numbers, got {len(items)}')
        return np.array([it.number() for it in items], dtype=np.float64)

    def points(self, min_len: int = 1) -> np.ndarray:
        """A list of [x, y] points, shape (K, 2)."""
        return np.array([p.vector(2) for p in self.seq(min_len)], dtype=np.float64).reshape(-1, 2)

    def interval(self, lo: float = -math.inf, hi: float = math.inf) -> tuple[float, float]:
        """[a, b] with lo <= a <= b <= hi."""
        a, b = self.vector(2)
        if not lo <= a <= b <= hi:
            raise self.error(f'expected [a, b] with {lo} <= a <= b <= {hi}, got [{a}, {b}]')
        return float(a), float(b)


def load_yaml(path: str | Path) -> Node:
    """Parse a YAML file into a root Node; a syntax error names the file and line."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f'{path}: no such file')
    try:
        data = yaml.load(path.read_text(), Loader=_LOADER)  # a safe loader
    except yaml.YAMLError as exc:
        raise ConfigError(f'{path}: invalid YAML: {exc}') from None
    return Node(data, str(path))
