"""Interruption and re-recording for the command line (issue 18).

``stop_on_sigterm`` turns SIGTERM into the same ``KeyboardInterrupt`` as Ctrl-C, so both stop a
command the same clean way. After the executor (``cases.executor``) has stopped the workers of
an interrupted ``validate``, ``interrupted_validate`` marks each unfinished run folder with
``interrupted.json``, prints the resume command and returns exit status 130. Runs that finished
were recorded as each one finished. ``record_dir`` (``landslide-vv record DIR``) records the
``result.json`` of run folders that a failed store write left out of the history.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import shlex
import signal
import sys
import threading
from collections.abc import Iterator, Sequence
from contextlib import closing, contextmanager
from pathlib import Path
from typing import Any

from cases.errors import STORE_ERRORS, EnvironmentFaultError, describe_store_error

INTERRUPTED_FILE = "interrupted.json"
EXIT_INTERRUPTED = 130


@contextmanager
def stop_on_sigterm() -> Iterator[None]:
    """Within the block, SIGTERM raises KeyboardInterrupt (main thread only; else no-op)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def _raise(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt(f"signal {signum}")

    previous = signal.signal(signal.SIGTERM, _raise)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def resume_command(argv: Sequence[str]) -> str:
    args = list(argv)
    if "--resume" not in args:
        args.append("--resume")
    return "landslide-vv " + shlex.join(args)


def interrupted_validate(
    argv: Sequence[str],
    out_dirs: Sequence[Path],
    finished: set[int],
    started: float,
    history: str | Path | None = None,
) -> int:
    """Mark the unfinished runs of an interrupted ``validate`` and print how to resume.

    A run whose worker wrote its ``result.json`` just before it was stopped is recorded here."""
    from cases.harness import CHECKPOINT_FILE
    from cases.store import record_result

    when = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    marked = []
    for k, out in enumerate(out_dirs):
        result = out / "result.json"
        if k in finished:
            continue
        if result.exists() and result.stat().st_mtime >= started:
            with contextlib.suppress(*STORE_ERRORS, ValueError):
                record_result(json.loads(result.read_text()), history)
                finished.add(k)
            continue
        ckpt = out / CHECKPOINT_FILE
        if not out.exists():
            continue  # never started: nothing to mark
        # a folder gone read-only is still named in the list below
        with contextlib.suppress(OSError):
            (out / INTERRUPTED_FILE).write_text(
                json.dumps(
                    {
                        "status": "interrupted",
                        "interrupted_utc": when,
                        "checkpoint": str(ckpt) if ckpt.exists() else None,
                        "resume": resume_command(argv),
                    },
                    indent=2,
                )
            )
        marked.append((out, ckpt.exists()))
    n_done = len(finished)
    print(
        f"landslide-vv validate: interrupted; {n_done} finished run(s) recorded, "
        f"{len(marked)} run(s) marked interrupted ({INTERRUPTED_FILE}; checkpoints kept)",
        file=sys.stderr,
    )
    for out, has_ckpt in marked:
        note = "checkpoint kept" if has_ckpt else "no checkpoint yet"
        print(f"  interrupted: {out} ({note})", file=sys.stderr)
    print(f"resume with: {resume_command(argv)}", file=sys.stderr, flush=True)
    return EXIT_INTERRUPTED


def clear_interrupted(out: Path) -> None:
    """A run folder whose run finished is no longer interrupted."""
    (Path(out) / INTERRUPTED_FILE).unlink(missing_ok=True)


def record_dir(dirs: Sequence[str], history: str | None) -> int:
    """``landslide-vv record DIR ...``: record every ``result.json`` in or below each DIR."""
    from cases.store import default_history_path, import_run_dirs, open_store, record_run

    store = history or default_history_path()
    for d in dirs:
        if not Path(d).exists():
            raise EnvironmentFaultError(f"{d}: no such file or folder; name a run folder")
    try:
        with closing(open_store(store)) as conn:
            for d in dirs:
                path = Path(d)
                if path.is_file():
                    try:
                        result = json.loads(path.read_text())
                    except (json.JSONDecodeError, UnicodeDecodeError) as err:
                        raise EnvironmentFaultError(f"{path}: not a result.json ({err})") from None
                    record_run(conn, result)
                    print(f"recorded {path} in {store}")
                    continue
                n_found = len(list(path.rglob("result.json")))
                if n_found == 0:
                    raise EnvironmentFaultError(f"{path}: holds no result.json; name a run folder")
                try:
                    n_new = import_run_dirs(conn, path)
                except ValueError as err:
                    raise EnvironmentFaultError(str(err)) from None
                print(f"recorded {n_new} new of {n_found} result(s) from {path} in {store}")
    except STORE_ERRORS as err:
        raise EnvironmentFaultError(describe_store_error(err, store)) from None
    return 0
