"""Size limits on the code (issue 15): no function with more than 12 parameters or 80 lines.

Parameters count every argument (positional-only, ordinary, keyword-only, ``*args``,
``**kwargs``, ``self``); the length is the ``def`` through its last line, decorators excluded.
A kernel with more inputs takes named bundles (:mod:`solver.state`) instead.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MAX_PARAMETERS = 12
MAX_LINES = 80


def n_parameters(fn: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    a = fn.args
    star = (a.vararg is not None) + (a.kwarg is not None)
    return len(a.posonlyargs) + len(a.args) + len(a.kwonlyargs) + star


def violations(folder: str) -> list[str]:
    """``path:line name`` and what is over the limits, for every function under ``folder``."""
    found = []
    for path in sorted((ROOT / folder).rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                continue
            n_par, n_lines = n_parameters(node), node.end_lineno - node.lineno + 1
            over = [f"{n_par} parameters"] * (n_par > MAX_PARAMETERS)
            over += [f"{n_lines} lines"] * (n_lines > MAX_LINES)
            if over:
                where = f"{path.relative_to(ROOT)}:{node.lineno} {node.name}"
                found.append(f"{where}: {', '.join(over)}")
    return found


def test_counts_every_kind_of_parameter() -> None:
    fn = ast.parse("def f(a, /, b, *c, d, **e):\n    pass\n").body[0]
    assert n_parameters(fn) == 5


@pytest.mark.parametrize("folder", ["solver", "cases", "cli"])
def test_functions_within_limits(folder: str) -> None:
    found = violations(folder)
    assert not found, "functions over the limits:\n" + "\n".join(found)
