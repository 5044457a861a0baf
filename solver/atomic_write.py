"""Atomic file writes: a reader (the report, the gate, a resumed run) never sees half a file.

Every file the suite writes for another process to read goes through :func:`atomic_file`: the
content is written to a temporary file in the target's own folder (a rename is atomic only
within one file system), flushed to disk, and renamed over the target; on any error the
temporary file is removed and the previous target, if any, is left as it was. It lives in the
solver, the lowest layer that writes such files (checkpoints), so that every layer above uses
this one copy.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

# The mode of every written file: mkstemp makes 0600 files, but results, reports and
# checkpoints are read by other users of a shared runs folder.
FILE_MODE = 0o644


@contextmanager
def atomic_file(path: str | Path, mode: str = "w") -> Iterator[IO[Any]]:
    """An open temporary file (text ``"w"`` or binary ``"wb"``) that replaces ``path`` when
    the block ends without an error. The target's folder is made if missing."""
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_file writes text ('w') or bytes ('wb'), not {mode!r}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=path.suffix)
    try:
        # newline="": text is written as given (pandas and json choose their own line ends)
        with os.fdopen(fd, mode, **({"newline": ""} if mode == "w" else {})) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, FILE_MODE)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically."""
    with atomic_file(path) as fh:
        fh.write(text)
