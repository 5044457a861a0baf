"""Whether the solver's kernels are compiled into numba's on-disk cache for its current source.

Every hot loop is ``@njit(cache=True)``: numba compiles it on its first call and keeps the
machine code beside the source, valid while the source is unchanged. The first run after an
install, or after any solver change, therefore spends a minute or two compiling before its first
step. Which kernels a run compiles depends on the options it uses, so the state is recorded,
not guessed: whoever has compiled the solver's kernels (``landslide-vv warm``, which ``make
venv`` runs, or the end of any run) leaves a stamp named by the digest of the solver's sources.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

SOLVER_ROOT = Path(__file__).resolve().parent


def source_digest(root: Path = SOLVER_ROOT) -> str:
    """Digest of the solver's sources (their bytes in name order): the solver fingerprint that
    results record (``cases.harness.solver_fingerprint``)."""
    h = hashlib.sha256()
    for path in sorted(root.glob("*.py")):
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def _stamp(root: Path, precision: str) -> Path:
    # float32 storage compiles another specialisation of every kernel (Numerics.precision)
    suffix = "" if precision == "float64" else f"-{precision}"
    return root / "__pycache__" / f"kernels-compiled-{source_digest(root)}{suffix}"


def is_warm(root: Path = SOLVER_ROOT, precision: str = "float64") -> bool:
    """True once the kernels were compiled for the current source and the arrays'
    ``precision`` (see the module docstring)."""
    return _stamp(root, precision).exists()


def mark_warm(root: Path = SOLVER_ROOT, precision: str = "float64") -> None:
    """Record that the kernels are compiled for the current source and ``precision`` (silently
    skipped where the cache folder is not writable: numba then cannot cache either)."""
    stamp = _stamp(root, precision)
    try:
        stamp.parent.mkdir(exist_ok=True)
        stamp.touch()
    except OSError:
        pass
