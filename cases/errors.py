"""Faults of the environment (files, folders, the history store) as one-line errors (issue 18).

The command line turns these into exit 2 with a line naming the path and the fix, never a
traceback: an output path that is a file or cannot be made, a read-only or full file system, a
corrupt or locked ``history.sqlite``. A result already computed is kept: ``result.json`` is
written before the store is touched, and a failed store write says how to record it later
(``landslide-vv record DIR``).
"""

from __future__ import annotations

import errno
import os
import sqlite3
import tempfile
from pathlib import Path


class EnvironmentFaultError(Exception):
    """A fault of the machine or of the files, not of the case's inputs (exit 2)."""


_FIXES = {
    errno.EROFS: "the file system is read-only; choose a writable folder",
    errno.EACCES: "no permission to write there; choose a folder you can write or fix its "
    "permissions",
    errno.EPERM: "the operation is not permitted there; choose another folder",
    errno.ENOSPC: "the disk is full; free some space or choose a folder on another disk",
    errno.EDQUOT: "the disk quota is exceeded; free some space or choose another folder",
    errno.EEXIST: "a file of that name is in the way; remove it or choose another path",
    errno.ENOTDIR: "a part of the path is a file, not a folder; choose another path",
    errno.EISDIR: "it is a folder, not a file; name a file",
    errno.ENOENT: "the folder does not exist and cannot be made there; choose another path",
    errno.ENAMETOOLONG: "the name is too long; choose a shorter path",
    errno.ELOOP: "too many symbolic links; choose another path",
}


def describe_os_error(err: OSError, what: str = "", flag: str = "") -> str:
    """One line: the path, what went wrong and the fix (``flag``: the option that sets it)."""
    path = err.filename if err.filename is not None else "(unknown path)"
    reason = err.strerror or type(err).__name__
    fix = _FIXES.get(err.errno or -1, "check the path and try again")
    where = f" ({what})" if what else ""
    choose = f" (set it with {flag})" if flag else ""
    return f"{path}{where}: {reason}; {fix}{choose}"


SCRATCH_BYTES = 64 * 1024


def ensure_writable_dir(path: str | Path, flag: str) -> Path:
    """Make ``path`` (and parents) and prove it writable with a scratch file; EnvironmentFaultError
    names the path and the fix otherwise. Nothing is computed before this passes."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise EnvironmentFaultError(
            f"{path}: exists and is not a folder; remove it or choose another {flag}"
        )
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd, scratch = tempfile.mkstemp(dir=path, prefix=".write-test-")
        try:
            # some bytes too: on a full disk an empty file can still be made
            os.write(fd, b"\0" * SCRATCH_BYTES)
            os.fsync(fd)
        finally:
            os.close(fd)
            os.unlink(scratch)
    except OSError as err:
        err.filename = str(path)  # the folder asked for, not a scratch file in it
        raise EnvironmentFaultError(describe_os_error(err, "output folder", flag)) from None
    return path


def describe_store_error(err: Exception, history: str | Path) -> str:
    """One line for a history store that cannot be opened or written (by SQLite result code)."""
    text = str(err)
    code = (getattr(err, "sqlite_errorcode", None) or 0) & 0xFF
    other = "or use another store with --history PATH"
    if code in (5, 6) or "locked" in text:  # SQLITE_BUSY, SQLITE_LOCKED
        return (
            f"{history}: the history store is locked ({text}) by another process; wait for it "
            f"to finish, {other}"
        )
    if code == 13 or "full" in text:  # SQLITE_FULL
        return (
            f"{history}: the disk holding the history store is full ({text}); free space, {other}"
        )
    if code == 8:  # SQLITE_READONLY
        return f"{history}: the history store is read-only ({text}); make it writable, {other}"
    if code == 14:  # SQLITE_CANTOPEN
        return (
            f"{history}: the history store cannot be opened or created ({text}); it must be a "
            f"file in a writable folder; fix the path, {other}"
        )
    if code == 10:  # SQLITE_IOERR
        return (
            f"{history}: the history store cannot be read or written ({text}: a full or failing "
            f"disk, or a read-only folder); free space or fix the folder, {other}"
        )
    if code in (11, 26) or isinstance(err, sqlite3.DatabaseError):  # CORRUPT, NOTADB
        return (
            f"{history}: the history store is not a readable SQLite database ({text}); move it "
            f"aside (mv {history} {history}.broken) to start a new one, {other}"
        )
    if isinstance(err, OSError):
        if err.filename is None:
            err.filename = str(history)
        return describe_os_error(err, "history store", "--history PATH")
    return f"{history}: the history store cannot be used ({text}); use --history PATH"


STORE_ERRORS = (sqlite3.Error, OSError, RuntimeError)


def check_store(history: str | Path) -> None:
    """Open the store once before any computing, so a broken one fails fast."""
    from contextlib import closing

    from cases.store import open_store

    try:
        with closing(open_store(history)) as conn:
            conn.execute("SELECT COUNT(*) FROM runs").fetchone()
    except STORE_ERRORS as err:
        raise EnvironmentFaultError(describe_store_error(err, history)) from None
