"""Every numba kernel of the solver compiles in nopython mode (no object-mode fallback)."""

from __future__ import annotations

import importlib
import pkgutil

import numba
import pytest
from numba.core.registry import CPUDispatcher

import solver


def _dispatchers() -> list[tuple[str, CPUDispatcher]]:
    found = []
    for info in pkgutil.iter_modules(solver.__path__):
        module = importlib.import_module(f"solver.{info.name}")
        for name, obj in vars(module).items():
            if isinstance(obj, CPUDispatcher) and obj.__module__ == module.__name__:
                found.append((f"{module.__name__}.{name}", obj))
    return found


DISPATCHERS = _dispatchers()


def test_the_solver_has_numba_kernels() -> None:
    # the hot loops of the solver are numba kernels; finding none means the scan is broken
    assert len(DISPATCHERS) > 20


@pytest.mark.parametrize("name,dispatcher", DISPATCHERS, ids=[n for n, _ in DISPATCHERS])
def test_kernel_is_nopython(name: str, dispatcher: CPUDispatcher) -> None:
    assert dispatcher.targetoptions.get("nopython", False), f"{name} may fall back to object mode"
    for cres in dispatcher.overloads.values():
        assert not cres.objectmode, f"{name} compiled in object mode"


def test_numba_version_has_no_silent_fallback() -> None:
    # numba >= 0.59 removed the implicit object-mode fallback of @jit; the pins keep us there
    major, minor = (int(v) for v in numba.__version__.split(".")[:2])
    assert (major, minor) >= (0, 59)
