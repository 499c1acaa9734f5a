"""The simulator core's modules import each other without a cycle, and none hides one behind
an import inside a function (imports under ``if TYPE_CHECKING:`` are annotations only)."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

CORE = Path(__file__).resolve().parents[1] / 'hydro_crowd_sim' / 'core'
MODULES = sorted(p.stem for p in CORE.glob('*.py') if p.stem != '__init__')


def core_imports(tree: ast.Module) -> list[tuple[str, bool]]:
    """(core module imported, at module level) of every runtime import in ``tree``."""
    out = []

    def visit(node: ast.AST, top: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and ast.unparse(child.test) == 'TYPE_CHECKING':
                continue
            if isinstance(child, ast.ImportFrom):
                if child.level == 1 and child.module:
                    out.append((child.module.split('.')[0], top))
                elif child.module and child.module.startswith('hydro_crowd_sim.core'):
                    rest = child.module.split('.')[2:]
                    names = [rest[0]] if rest else [a.name for a in child.names]
                    out.extend((n, top) for n in names if n in MODULES)
            nested = isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef)
            visit(child, top and not nested)

    visit(tree, True)
    return out


GRAPH = {m: core_imports(ast.parse((CORE / f'{m}.py').read_text())) for m in MODULES}


def test_no_core_module_imports_another_inside_a_function():
    lazy = {m: sorted({n for n, top in edges if not top}) for m, edges in GRAPH.items()}
    assert {m: v for m, v in lazy.items() if v} == {}


def test_the_core_import_graph_has_no_cycle():
    edges = {m: {n for n, _ in e} for m, e in GRAPH.items()}
    done: set[str] = set()

    def visit(m: str, path: tuple[str, ...]) -> None:
        assert m not in path, f'import cycle: {" -> ".join((*path, m))}'
        if m in done:
            return
        for n in sorted(edges[m]):
            visit(n, (*path, m))
        done.add(m)

    for m in MODULES:
        visit(m, ())
    assert edges['scenario'] >= {'scenario_types', 'road', 'open_space', 'spawn', 'traffic'}


@pytest.mark.parametrize('module', MODULES)
def test_each_core_module_imports_on_its_own(module):
    importlib.import_module(f'hydro_crowd_sim.core.{module}')
