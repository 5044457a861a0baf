"""What a run's result depends on, as digests: the identity behind ``harness.input_hash``.

A result is reused only when every input it was made from is unchanged, so the digest covers:

* ``solver``: every ``solver/*.py`` source (as ``harness.solver_fingerprint``);
* ``cases``: every ``cases/**/*.py`` module and every file under ``cases/catalogue/`` (case
  modules, probes, metrics, references, geometry helpers, TOML cases, exact-solution CSVs),
  except the modules in :data:`DRIVER_MODULES`, which drive runs or judge their results and are
  never imported by a case's ``build``, ``observers`` or ``evaluate`` (a test checks that), and
  the :data:`CASE_FOLDER_JUDGES` of each case folder;
* ``reference_data``: the bytes and relative path of every file under the reference-data folder
  (``cases.references.reference_root``);
* ``case_file``: for a case declared in TOML, the bytes of the case file and of every reference
  CSV it reads (which may live outside the reference-data folder);
* ``versions``: the versions of the packages that change numbers (numpy, numba, llvmlite,
  scipy, pandas, scikit-fem) and of Python.

It is deliberately coarse: an edit to any case module recomputes every case. A stale result
served after a change is the one failure nightly tracking cannot tolerate; a rerun only costs
time. Editing a driver module, README or a report module recomputes nothing.
"""

from __future__ import annotations

import hashlib
import platform
from collections.abc import Iterable
from importlib import metadata
from pathlib import Path
from typing import Any

import solver

SOLVER_ROOT = Path(solver.__file__).resolve().parent
CASES_ROOT = Path(__file__).resolve().parent
# cases/ modules that only record, judge or describe finished results (the result store, the
# gate, the acceptance criteria, the deviations); editing them changes no result.json.
DRIVER_MODULES = frozenset({"store.py", "gate.py", "criteria.py", "deviations.py"})
# files of a case folder that judge or show finished results (the gate's self-references and
# acceptance bounds, the report section); blessing or editing them changes no result.json.
CASE_FOLDER_JUDGES = frozenset({"self_reference.json", "criteria.json", "report.py"})
VERSIONED_PACKAGES = ("numpy", "numba", "llvmlite", "scipy", "pandas", "scikit-fem")


def _digest_files(root: Path, paths: Iterable[Path]) -> str:
    """sha256 over (path relative to ``root``, bytes) of each file, in sorted order."""
    h = hashlib.sha256()
    for path in sorted(paths):
        h.update(str(path.relative_to(root)).encode())
        h.update(b"\0")
        h.update(path.read_bytes())
        h.update(b"\0")
    return h.hexdigest()[:16]


def cases_files(root: Path | None = None) -> list[Path]:
    """The ``cases`` files a result may depend on (see the module docstring)."""
    root = CASES_ROOT if root is None else Path(root)
    catalogue = root / "catalogue"
    files = [
        p
        for p in root.rglob("*")
        if p.is_file()
        and "__pycache__" not in p.parts
        and (p.suffix == ".py" or catalogue in p.parents)
        and not (p.parent == root and p.name in DRIVER_MODULES)
        and not (p.parent.parent == catalogue and p.name in CASE_FOLDER_JUDGES)
    ]
    return sorted(files)


def cases_digest(root: Path | None = None) -> str:
    root = CASES_ROOT if root is None else Path(root)
    return _digest_files(root, cases_files(root))


def solver_digest(root: Path | None = None) -> str:
    root = SOLVER_ROOT if root is None else Path(root)
    return _digest_files(root, root.glob("*.py"))


def reference_data_digest(root: Path | None = None) -> str:
    """Digest of every file under the reference-data folder, or ``"absent"`` without one."""
    if root is None:
        from cases.references import ReferenceDataError, reference_root

        try:
            root = reference_root()
        except ReferenceDataError:
            return "absent"
    root = Path(root)
    files = [
        p
        for p in root.rglob("*")
        if p.is_file() and "__pycache__" not in p.parts and p.suffix != ".pyc"
    ]
    return _digest_files(root, files)


def case_file_digest(case: Any) -> str | None:
    """For a TOML-declared case: its file and every reference CSV it reads; else None."""
    spec = getattr(case, "definition", None)
    source = getattr(spec, "source", None)
    if source is None:
        return None
    h = hashlib.sha256(Path(source).read_bytes())
    for name, curve in sorted(getattr(spec, "references", {}).items()):
        h.update(name.encode() + b"\0" + Path(curve.source).read_bytes())
    return h.hexdigest()[:16]


def package_versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for name in VERSIONED_PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "absent"
    return out


def input_digests(case: Any) -> dict[str, Any]:
    """The digest of each input group of a run of ``case`` (stored in result.json ``inputs``)."""
    out: dict[str, Any] = {
        "solver": solver_digest(),
        "cases": cases_digest(),
        "reference_data": reference_data_digest(),
        "versions": package_versions(),
    }
    case_file = case_file_digest(case)
    if case_file is not None:
        out["case_file"] = case_file
    return out


def changed_inputs(old: dict[str, Any] | None, new: dict[str, Any]) -> list[str]:
    """Names of the input groups that differ (all of them when ``old`` was not recorded)."""
    if not old:
        return ["unrecorded"]
    return sorted(k for k in new.keys() | old.keys() if old.get(k) != new.get(k))
