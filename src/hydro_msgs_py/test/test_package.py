"""The package docstring names only modules that exist, and every module once."""

from __future__ import annotations

import re
from pathlib import Path

import hydro_msgs_py


def test_the_package_docstring_names_each_module_that_exists():
    named = re.findall(r'``(\w+)``', hydro_msgs_py.__doc__)
    modules = {p.stem for p in Path(hydro_msgs_py.__file__).parent.glob('*.py')} - {'__init__'}
    assert sorted(named) == sorted(modules)
