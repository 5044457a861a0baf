"""Result store: every run's ``result.json`` recorded in one SQLite database.

The database (default ``reports/history.sqlite``, or ``$LANDSLIDE_VV_HISTORY``) keeps one row
per run in ``runs`` and one row per metric in ``metrics`` (NaN stored as NULL), so metric
histories across commits and machines can be queried without the run directories. A run is
identified by (input hash, git commit, the time it started): recording the same ``result.json``
again, e.g. when the harness reuses an up-to-date run, adds nothing.

Every write is one ``BEGIN IMMEDIATE`` transaction, so a reader (or a crash) never sees a run
without its metrics; WAL mode lets the report and the gate read while a validation run writes.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
import sqlite3
import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import closing, contextmanager
from pathlib import Path
from typing import Any

REPO_ROOT = Path(__file__).resolve().parent.parent
ENV_HISTORY = "LANDSLIDE_VV_HISTORY"
SCHEMA_VERSION = 1
# Seconds a writer waits for another process's transaction (a validation run recording while
# the lead imports) before giving up with "database is locked".
BUSY_TIMEOUT_S = 30.0

REQUIRED_KEYS = ("case", "tier", "variant", "status", "input_hash", "started_utc", "metrics")

# Separate statements, not one script: executescript() would commit the open transaction.
_SCHEMA = (
    """CREATE TABLE IF NOT EXISTS runs (
        id                 INTEGER PRIMARY KEY,
        recorded_utc       TEXT NOT NULL,  -- when the run started (result.json started_utc)
        inserted_utc       TEXT NOT NULL,  -- when it entered this store
        git_commit         TEXT NOT NULL,
        solver_fingerprint TEXT,
        input_hash         TEXT NOT NULL,
        machine            TEXT,           -- JSON of result.json "machine"
        case_name          TEXT NOT NULL,
        tier               TEXT NOT NULL,
        variant            TEXT NOT NULL,
        status             TEXT NOT NULL,
        failure            TEXT,
        dx                 REAL,
        n_particles        INTEGER,
        n_steps            INTEGER,
        t_end              REAL,
        wall_s             REAL,
        particle_steps     REAL,
        parameters_json    TEXT NOT NULL,
        result_json        TEXT NOT NULL,
        UNIQUE (input_hash, git_commit, recorded_utc)
    )""",
    "CREATE INDEX IF NOT EXISTS runs_by_key ON runs (case_name, tier, variant, recorded_utc)",
    """CREATE TABLE IF NOT EXISTS metrics (
        run_id INTEGER NOT NULL REFERENCES runs (id) ON DELETE CASCADE,
        name   TEXT NOT NULL,
        value  REAL,
        PRIMARY KEY (run_id, name)
    )""",
    "CREATE INDEX IF NOT EXISTS metrics_by_name ON metrics (name)",
    f"PRAGMA user_version = {SCHEMA_VERSION}",
)


def default_history_path() -> Path:
    """``$LANDSLIDE_VV_HISTORY`` if set, else ``reports/history.sqlite`` in the repository
    (for an installed copy: in ./landslide-vv/ of the working directory, beside its runs)."""
    env = os.environ.get(ENV_HISTORY)
    root = REPO_ROOT if (REPO_ROOT / "pyproject.toml").exists() else Path.cwd() / "landslide-vv"
    return Path(env) if env else root / "reports" / "history.sqlite"


def open_store(path: str | Path | None = None) -> sqlite3.Connection:
    """Open (creating if needed) the store at ``path`` (default :func:`default_history_path`).

    Raises ``RuntimeError`` for a database written by a newer schema, rather than guessing at
    columns it does not know.
    """
    path = Path(path) if path is not None else default_history_path()
    path.parent.mkdir(parents=True, exist_ok=True)
    # Autocommit mode: transactions are opened explicitly by _transaction, so the module's
    # implicit BEGIN cannot split a run's rows over two transactions.
    conn = sqlite3.connect(path, timeout=BUSY_TIMEOUT_S, isolation_level=None)
    try:
        conn.row_factory = sqlite3.Row
        _retry_while_busy(lambda: _prepare(conn, path))
    except BaseException:
        conn.close()
        raise
    return conn


def _prepare(conn: sqlite3.Connection, path: Path) -> None:
    """Switch to WAL, check the schema version and create the schema if it is missing.

    Idempotent, so a retry after SQLITE_BUSY repeats it safely.
    """
    conn.execute("PRAGMA journal_mode=WAL")
    conn.execute("PRAGMA foreign_keys=ON")
    version = conn.execute("PRAGMA user_version").fetchone()[0]
    if version > SCHEMA_VERSION:
        raise RuntimeError(
            f"{path}: schema version {version} is newer than this code's "
            f"{SCHEMA_VERSION}; update landslide-vv"
        )
    if version < SCHEMA_VERSION:
        # Only a new (or older) database takes the write lock here, so opening the store
        # to read never waits for a validation run's writes.
        with _transaction(conn):
            for statement in _SCHEMA:
                conn.execute(statement)


def _is_busy(exc: sqlite3.OperationalError) -> bool:
    # Primary result code in the low byte: SQLITE_BUSY (5) or SQLITE_LOCKED (6).
    return (exc.sqlite_errorcode & 0xFF) in (5, 6)


def _retry_while_busy(action: Callable[[], None]) -> None:
    """Run ``action``, retrying for up to ``BUSY_TIMEOUT_S`` while the database is busy.

    SQLite returns SQLITE_BUSY at once, without calling the busy handler, when a fresh
    database is switched to WAL while another process holds it (several recorders opening a
    new store together), so the connection's timeout alone does not make opening safe.
    """
    deadline = time.monotonic() + BUSY_TIMEOUT_S
    delay_s = 0.002
    while True:
        try:
            action()
            return
        except sqlite3.OperationalError as exc:
            if not _is_busy(exc) or time.monotonic() + delay_s > deadline:
                raise
        # Jittered by the process id so racing openers do not retry in lockstep.
        time.sleep(delay_s * (1.0 + (os.getpid() % 7) / 7.0))
        delay_s = min(2.0 * delay_s, 0.2)


@contextmanager
def _transaction(conn: sqlite3.Connection) -> Iterator[None]:
    # IMMEDIATE takes the write lock up front, so two recorders queue on the busy timeout
    # instead of one failing half-way with SQLITE_BUSY on lock upgrade.
    conn.execute("BEGIN IMMEDIATE")
    try:
        yield
    except BaseException:
        conn.execute("ROLLBACK")
        raise
    conn.execute("COMMIT")


def _metric_value(name: str, value: Any) -> float | None:
    # Called on _plain() output, where NaN is already None.
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"metric {name!r} is not a number: {value!r}")
    return float(value)


def _insert(conn: sqlite3.Connection, result: Mapping[str, Any]) -> tuple[int, bool]:
    """Record ``result`` inside the caller's transaction: (run id, whether it was new)."""
    # Keys such as "_dir" (reports.build) or "_run_id" describe where a copy came from, not
    # the run; storing them would make a re-read result differ from its result.json.
    result = _plain({k: v for k, v in result.items() if not k.startswith("_")})
    missing = [k for k in REQUIRED_KEYS if k not in result]
    if missing:
        raise ValueError(f"result of {result.get('case', '?')!r} lacks {', '.join(missing)}")
    if not isinstance(result["metrics"], Mapping):
        raise ValueError(f"result of {result['case']!r}: metrics is not an object")
    metrics = {name: _metric_value(name, v) for name, v in result["metrics"].items()}
    git = result.get("git_commit") or "unknown"
    key = (result["input_hash"], git, result["started_utc"])
    row = conn.execute(
        "SELECT id FROM runs WHERE input_hash = ? AND git_commit = ? AND recorded_utc = ?", key
    ).fetchone()
    if row is not None:
        return int(row[0]), False
    now = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    machine = result.get("machine")
    cur = conn.execute(
        "INSERT INTO runs (recorded_utc, inserted_utc, git_commit, solver_fingerprint, "
        "input_hash, machine, case_name, tier, variant, status, failure, dx, n_particles, "
        "n_steps, t_end, wall_s, particle_steps, parameters_json, result_json) "
        "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
        (
            result["started_utc"],
            now,
            git,
            result.get("solver_fingerprint"),
            result["input_hash"],
            None if machine is None else json.dumps(machine, sort_keys=True),
            result["case"],
            result["tier"],
            result["variant"],
            result["status"],
            result.get("failure"),
            result.get("dx"),
            result.get("n_particles"),
            result.get("n_steps"),
            result.get("t_end"),
            result.get("wall_s"),
            result.get("particle_steps"),
            json.dumps(result.get("parameters", {}), sort_keys=True),
            json.dumps(result, allow_nan=False),
        ),
    )
    run_id = int(cur.lastrowid)
    conn.executemany(
        "INSERT INTO metrics (run_id, name, value) VALUES (?, ?, ?)",
        [(run_id, name, value) for name, value in metrics.items()],
    )
    return run_id, True


def _plain(obj: Any) -> Any:
    """``obj`` as plain JSON types: NaN/inf become None (as result.json writes them) and
    NumPy scalars become Python ones, since the harness's in-memory result holds both."""
    if isinstance(obj, Mapping):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_plain(v) for v in obj]
    if not isinstance(obj, str | bytes | int | float) and callable(getattr(obj, "item", None)):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def record_run(conn: sqlite3.Connection, result: Mapping[str, Any]) -> int:
    """Record one ``result.json`` dict in one transaction; returns its run id.

    Idempotent: a result already recorded (same input hash, git commit and start time) is
    not added again, and its existing id is returned.
    """
    with _transaction(conn):
        run_id, _ = _insert(conn, result)
    return run_id


def record_result(result: Mapping[str, Any], path: str | Path | None = None) -> int:
    """Open the store at ``path`` (default location), record ``result``, close: for callers
    that record one run, such as the CLI after each ``run_case``."""
    with closing(open_store(path)) as conn:
        return record_run(conn, result)


def load_results(runs_dir: str | Path) -> list[dict[str, Any]]:
    """Every ``result.json`` below ``runs_dir``, in path order (``ValueError`` names a file
    that is not valid JSON)."""
    results = []
    for path in sorted(Path(runs_dir).rglob("result.json")):
        try:
            results.append(json.loads(path.read_text()))
        except json.JSONDecodeError as err:
            raise ValueError(f"{path}: not valid JSON ({err})") from None
    return results


def import_run_dirs(conn: sqlite3.Connection, runs_dir: str | Path) -> int:
    """Record every ``result.json`` below ``runs_dir`` in one transaction; returns how many
    were new to the store (already recorded ones are skipped)."""
    paths = sorted(Path(runs_dir).rglob("result.json"))
    n_new = 0
    with _transaction(conn):
        for path in paths:
            try:
                result = json.loads(path.read_text())
                _, new = _insert(conn, result)
            except (json.JSONDecodeError, ValueError) as err:
                raise ValueError(f"{path}: {err}") from None
            n_new += new
    return n_new


def latest_runs(
    conn: sqlite3.Connection, *, tier: str | None = None, case: str | None = None
) -> list[dict[str, Any]]:
    """The most recent run per (case, tier, variant), as ``result.json`` dicts.

    "Most recent" is by start time, then by insertion order for runs started in the same
    second. Each dict also carries ``_run_id`` and ``_recorded_utc``. Sorted by case, tier,
    variant.
    """
    where, args = [], []
    if tier is not None:
        where.append("tier = ?")
        args.append(tier)
    if case is not None:
        where.append("case_name = ?")
        args.append(case)
    clause = f"WHERE {' AND '.join(where)}" if where else ""
    rows = conn.execute(
        "SELECT id, recorded_utc, result_json FROM ("
        "  SELECT id, recorded_utc, result_json, case_name, tier, variant, ROW_NUMBER() OVER ("
        "    PARTITION BY case_name, tier, variant ORDER BY recorded_utc DESC, id DESC) AS k"
        f"  FROM runs {clause}"
        ") WHERE k = 1 ORDER BY case_name, tier, variant",
        args,
    ).fetchall()
    out = []
    for row in rows:
        result = json.loads(row["result_json"])
        result["_run_id"] = int(row["id"])
        result["_recorded_utc"] = row["recorded_utc"]
        out.append(result)
    return out


def metric_history(
    conn: sqlite3.Connection, case: str, tier: str, variant: str, metric: str
) -> list[tuple[str, str, float | None]]:
    """(recorded_utc, git_commit, value) of one metric over every recorded run of one
    (case, tier, variant), oldest first; value is None where the metric was NaN."""
    rows = conn.execute(
        "SELECT r.recorded_utc, r.git_commit, m.value FROM runs r "
        "JOIN metrics m ON m.run_id = r.id "
        "WHERE r.case_name = ? AND r.tier = ? AND r.variant = ? AND m.name = ? "
        "ORDER BY r.recorded_utc, r.id",
        (case, tier, variant, metric),
    ).fetchall()
    return [(row[0], row[1], row[2]) for row in rows]
