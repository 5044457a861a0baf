"""The catalogue: case name -> case instance, discovered from one folder per case.

Every sub-folder of ``cases/catalogue/`` that holds a ``case.py`` (one :class:`Case` subclass
defined in it) or a ``case.toml`` (a declarative case) is a case, named as the case with ``-``
as ``_``; nothing else registers it.
Beside the definition the folder holds what belongs to that case alone: its reference files or
pointers, ``criteria.json`` (the gate's acceptance bounds), ``self_reference.json`` (the blessed
smoke results) and an optional ``report.py`` (its report section). Shared set-up code of several
cases lives in the catalogue's plain modules (``channel_flows.py``, ``granular_slides.py``).
"""

from __future__ import annotations

import importlib
import inspect
from pathlib import Path

from cases.case import Case, CaseError
from cases.declarative import load_case_file

CATALOGUE_DIR = Path(__file__).resolve().parent / "catalogue"
CASE_MODULE = "case.py"
CASE_FILE = "case.toml"


def case_folder_name(case_name: str) -> str:
    """The folder of a case: its name with ``-`` as ``_`` (a Python package name)."""
    return case_name.replace("-", "_")


def _python_case(folder: Path) -> Case:
    module = importlib.import_module(f"cases.catalogue.{folder.name}.case")
    defined = [
        cls
        for _, cls in inspect.getmembers(module, inspect.isclass)
        if issubclass(cls, Case)
        and cls.__module__ == module.__name__
        and not inspect.isabstract(cls)
    ]
    if len(defined) != 1:
        raise CaseError(
            f"{folder / CASE_MODULE}: defines {len(defined)} concrete Case classes "
            f"({', '.join(c.__name__ for c in defined) or 'none'}); a case folder holds exactly one"
        )
    return defined[0]()


def discover(directory: Path = CATALOGUE_DIR) -> dict[str, Case]:
    """Every case folder of ``directory`` (name order), each case knowing its ``folder``."""
    found: dict[str, Case] = {}
    for folder in sorted(p for p in directory.iterdir() if p.is_dir()):
        has_py, has_toml = (folder / CASE_MODULE).is_file(), (folder / CASE_FILE).is_file()
        if has_py and has_toml:
            raise CaseError(f"{folder}: holds both {CASE_MODULE} and {CASE_FILE}; keep one")
        if not (has_py or has_toml):
            continue
        case = _python_case(folder) if has_py else load_case_file(folder / CASE_FILE)
        if folder.name != case_folder_name(case.name):
            raise CaseError(
                f"{folder}: holds case {case.name!r}, whose folder must be named "
                f"{case_folder_name(case.name)!r} (the gate files its results by that name)"
            )
        case.folder = folder
        found[case.name] = case
    return found


CATALOGUE: dict[str, Case] = discover()


def get_case(name: str) -> Case:
    """The catalogue case called ``name`` (error lists the known ones)."""
    try:
        return CATALOGUE[name]
    except KeyError:
        raise CaseError(
            f"unknown case {name!r}; known cases: {', '.join(sorted(CATALOGUE))}"
        ) from None
