"""Imports run one way: solver <- cases <- reports <- cli.

The solver knows nothing of cases, reports or the command line; cases know nothing of reports
or the command line; reports know nothing of the command line. Every module is parsed (not
imported), so an import inside a function, which runs only on some paths, counts as well.
"""

from __future__ import annotations

import ast
from pathlib import Path, PurePosixPath

import pytest

REPO = Path(__file__).resolve().parent.parent
LAYERS = ("solver", "cases", "reports", "cli")  # each may import only those before it


def layer_of(path: PurePosixPath) -> str:
    """The layer a module (path relative to the repository) belongs to."""
    # The one exception: a case folder's report section is part of the report, which draws
    # it, not of the case; so it may import reports (and the cases below).
    parts = path.parts
    if len(parts) == 4 and parts[:2] == ("cases", "catalogue") and parts[3] == "report.py":
        return "reports"
    return parts[0]


def imported_packages(source: str, path: PurePosixPath) -> list[tuple[int, str]]:
    """(line, dotted module) of every import in ``source``, relative ones made absolute."""
    package = list(path.parent.parts)
    found = []
    for node in ast.walk(ast.parse(source, filename=str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - (node.level - 1)]
                module = ".".join([*base, *([node.module] if node.module else [])])
            else:
                module = node.module or ""
            found.append((node.lineno, module))
    return found


def violations(source: str, path: PurePosixPath) -> list[str]:
    """``file:line: import X`` for every import of a layer above the module's own."""
    rank = LAYERS.index(layer_of(path))
    return [
        f"{path}:{line}: imports {module} ({module.split('.')[0]} is above {layer_of(path)})"
        for line, module in imported_packages(source, path)
        if module.split(".")[0] in LAYERS[rank + 1 :]
    ]


def test_no_module_imports_a_layer_above_its_own():
    bad = []
    for layer in LAYERS:
        for file in sorted((REPO / layer).rglob("*.py")):
            path = PurePosixPath(file.relative_to(REPO).as_posix())
            bad += violations(file.read_text(), path)
    assert not bad, "imports that run back up the layers:\n" + "\n".join(bad)


@pytest.mark.parametrize(
    ("path", "source", "caught"),
    [
        ("solver/x.py", "from cases.case import Case\n", True),
        ("solver/x.py", "def f():\n    import reports.build\n", True),
        ("cases/x.py", "def f():\n    from reports.store import open_store\n", True),
        ("cases/x.py", "import cli.main\n", True),
        ("reports/figures/x.py", "from cli.common import HELP\n", True),
        ("reports/figures/x.py", "from ..build import load_runs\n", False),
        ("cases/x.py", "from solver.config import Numerics\n", False),
        ("solver/x.py", "from .config import Numerics\n", False),
        ("cases/catalogue/poiseuille/report.py", "from reports.figures import common\n", False),
        ("cases/catalogue/poiseuille/report.py", "from cli import main\n", True),
        ("cases/catalogue/poiseuille/case.py", "from reports.figures import common\n", True),
    ],
)
def test_the_rule_catches_upward_imports_anywhere_in_a_module(path, source, caught):
    assert bool(violations(source, PurePosixPath(path))) is caught
