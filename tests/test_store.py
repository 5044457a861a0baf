"""Tests of the SQLite result store (cases.store) with synthetic results, no simulations."""

from __future__ import annotations

import json
import math
import sqlite3
from collections.abc import Iterator
from contextlib import closing
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cases import store


def make_result(
    *,
    case: str = "stratified-column",
    tier: str = "smoke",
    variant: str = "default",
    started: str = "2026-01-01T00:00:00+00:00",
    commit: str = "abc123",
    digest: str = "hash0",
    status: str = "ok",
    metrics: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """A result dict with the keys ``run_case`` writes."""
    return {
        "case": case,
        "kind": "validation",
        "tier": tier,
        "variant": variant,
        "status": status,
        "failure": None,
        "events": [],
        "dx": 0.02,
        "n_particles": 600,
        "n_steps": 1600,
        "t_end": 4.0,
        "wall_s": 10.0,
        "particle_steps": 960000.0,
        "particle_steps_per_s": 96000.0,
        "parameters": {"dx": 0.02, "t_end": 4.0},
        "metrics": {"p_relerr_mean_P1": 0.04, "settle_time_P2": None}
        if metrics is None
        else metrics,
        "reference": {},
        "files": {},
        "solver_version": "0.1.0",
        "solver_fingerprint": "f00",
        "git_commit": commit,
        "input_hash": digest,
        "started_utc": started,
        "machine": {"host": "vm", "platform": "Linux", "cpus": 2},
    }


@pytest.fixture
def conn(tmp_path: Path) -> Iterator[sqlite3.Connection]:
    with closing(store.open_store(tmp_path / "history.sqlite")) as c:
        yield c


def _count(conn: sqlite3.Connection, table: str) -> int:
    return conn.execute(f"SELECT COUNT(*) FROM {table}").fetchone()[0]


def test_open_store_creates_schema_wal_and_version(tmp_path: Path) -> None:
    path = tmp_path / "sub" / "history.sqlite"
    with closing(store.open_store(path)) as conn:
        tables = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        assert {"runs", "metrics"} <= tables
        columns = {r[1] for r in conn.execute("PRAGMA table_info(runs)")}
        assert {
            "id",
            "recorded_utc",
            "git_commit",
            "solver_fingerprint",
            "input_hash",
            "machine",
            "case_name",
            "tier",
            "variant",
            "status",
            "failure",
            "dx",
            "n_particles",
            "n_steps",
            "t_end",
            "wall_s",
            "particle_steps",
            "parameters_json",
            "result_json",
        } <= columns
        assert {r[1] for r in conn.execute("PRAGMA table_info(metrics)")} == {
            "run_id",
            "name",
            "value",
        }
        assert conn.execute("PRAGMA user_version").fetchone()[0] == store.SCHEMA_VERSION
        assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    # Reopening an existing store keeps its content.
    with closing(store.open_store(path)) as again:
        assert _count(again, "runs") == 0


def test_open_store_refuses_newer_schema(tmp_path: Path) -> None:
    path = tmp_path / "history.sqlite"
    raw = sqlite3.connect(path)
    raw.execute(f"PRAGMA user_version = {store.SCHEMA_VERSION + 1}")
    raw.close()
    with pytest.raises(RuntimeError, match="newer"):
        store.open_store(path)


def _sqlite_error(code: int) -> sqlite3.OperationalError:
    exc = sqlite3.OperationalError("database is locked" if code == 5 else "disk I/O error")
    exc.sqlite_errorcode = code  # type: ignore[attr-defined]
    return exc


def test_open_retries_a_busy_database_and_gives_up_at_the_timeout(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # Two processes that switch a new store to WAL at once can get SQLITE_BUSY without the
    # busy handler being called (SQLite's deadlock avoidance); opening must retry, as the
    # concurrent-writer test exercises for real.
    calls = []

    def busy_twice() -> None:
        calls.append(1)
        if len(calls) <= 2:
            raise _sqlite_error(5)

    store._retry_while_busy(busy_twice)
    assert len(calls) == 3

    def other_error() -> None:
        calls.append(1)
        raise _sqlite_error(10)  # SQLITE_IOERR: not a lock, so no retry

    calls.clear()
    with pytest.raises(sqlite3.OperationalError, match="I/O"):
        store._retry_while_busy(other_error)
    assert len(calls) == 1

    def always_busy() -> None:
        raise _sqlite_error(5)

    monkeypatch.setattr(store, "BUSY_TIMEOUT_S", 0.05)
    with pytest.raises(sqlite3.OperationalError, match="locked"):
        store._retry_while_busy(always_busy)


def test_default_path_and_env_override(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.delenv(store.ENV_HISTORY, raising=False)
    assert store.default_history_path() == store.REPO_ROOT / "reports" / "history.sqlite"
    assert (store.REPO_ROOT / "cases" / "store.py").is_file()
    monkeypatch.setenv(store.ENV_HISTORY, str(tmp_path / "elsewhere.sqlite"))
    assert store.default_history_path() == tmp_path / "elsewhere.sqlite"
    store.open_store().close()
    assert (tmp_path / "elsewhere.sqlite").is_file()


def test_record_run_is_idempotent(conn: sqlite3.Connection) -> None:
    result = make_result()
    first = store.record_run(conn, result)
    assert store.record_run(conn, result) == first
    assert store.record_run(conn, json.loads(json.dumps(result))) == first
    assert _count(conn, "runs") == 1
    assert _count(conn, "metrics") == 2
    # A rerun (new start time) of the same inputs is a new run.
    assert store.record_run(conn, make_result(started="2026-01-02T00:00:00+00:00")) != first
    assert _count(conn, "runs") == 2


def test_record_run_stores_columns_and_full_result(conn: sqlite3.Connection) -> None:
    result = make_result()
    result["_dir"] = "/somewhere"  # where a copy was loaded from, not part of the run
    run_id = store.record_run(conn, result)
    row = conn.execute("SELECT * FROM runs WHERE id = ?", (run_id,)).fetchone()
    assert (row["case_name"], row["tier"], row["variant"], row["status"]) == (
        "stratified-column",
        "smoke",
        "default",
        "ok",
    )
    assert row["recorded_utc"] == result["started_utc"]
    assert row["particle_steps"] == 960000.0 and row["n_particles"] == 600
    assert json.loads(row["machine"])["cpus"] == 2
    assert json.loads(row["parameters_json"]) == {"dx": 0.02, "t_end": 4.0}
    stored = json.loads(row["result_json"])
    assert "_dir" not in stored and stored["metrics"] == result["metrics"]


def test_nan_metrics_are_null(conn: sqlite3.Connection) -> None:
    # The harness's in-memory result holds NaN floats and NumPy scalars, result.json nulls.
    metrics = {"a": float("nan"), "b": None, "c": np.float64(1.5), "d": math.inf}
    run_id = store.record_run(conn, make_result(metrics=metrics))
    values = dict(conn.execute("SELECT name, value FROM metrics WHERE run_id = ?", (run_id,)))
    assert values == {"a": None, "b": None, "c": 1.5, "d": None}
    stored = json.loads(conn.execute("SELECT result_json FROM runs").fetchone()[0])
    assert stored["metrics"] == {"a": None, "b": None, "c": 1.5, "d": None}


def test_record_run_rejects_incomplete_or_non_numeric(conn: sqlite3.Connection) -> None:
    result = make_result()
    del result["input_hash"]
    with pytest.raises(ValueError, match="input_hash"):
        store.record_run(conn, result)
    with pytest.raises(ValueError, match="'label'"):
        store.record_run(conn, make_result(metrics={"label": "text"}))
    assert _count(conn, "runs") == 0


def test_latest_runs_per_key(conn: sqlite3.Connection) -> None:
    # Inserted out of start order: "latest" follows when the run started, not insertion.
    store.record_run(
        conn, make_result(started="2026-01-03T00:00:00+00:00", digest="new", metrics={"m": 3.0})
    )
    store.record_run(
        conn, make_result(started="2026-01-01T00:00:00+00:00", digest="old", metrics={"m": 1.0})
    )
    # Different inputs have different hashes; a shared hash would mean the same run.
    store.record_run(conn, make_result(variant="c0-x2", digest="v", metrics={"m": 7.0}))
    store.record_run(conn, make_result(tier="standard", digest="t", metrics={"m": 9.0}))
    store.record_run(conn, make_result(case="other", digest="c", metrics={"m": 5.0}))
    latest = store.latest_runs(conn)
    assert [(r["case"], r["tier"], r["variant"]) for r in latest] == [
        ("other", "smoke", "default"),
        ("stratified-column", "smoke", "c0-x2"),
        ("stratified-column", "smoke", "default"),
        ("stratified-column", "standard", "default"),
    ]
    default = latest[2]
    assert default["metrics"] == {"m": 3.0} and default["input_hash"] == "new"
    assert isinstance(default["_run_id"], int)
    assert default["_recorded_utc"] == "2026-01-03T00:00:00+00:00"
    smoke = store.latest_runs(conn, tier="smoke", case="stratified-column")
    assert [r["variant"] for r in smoke] == ["c0-x2", "default"]
    assert store.latest_runs(conn, tier="paper") == []


def test_latest_runs_breaks_same_second_ties_by_insertion(conn: sqlite3.Connection) -> None:
    store.record_run(conn, make_result(digest="first", metrics={"m": 1.0}))
    store.record_run(conn, make_result(digest="second", metrics={"m": 2.0}))
    assert store.latest_runs(conn)[0]["input_hash"] == "second"


def test_metric_history_in_time_order(conn: sqlite3.Connection) -> None:
    for day, commit, value in (("03", "c3", 0.03), ("01", "c1", 0.01), ("02", "c2", None)):
        store.record_run(
            conn,
            make_result(
                started=f"2026-01-{day}T00:00:00+00:00", commit=commit, metrics={"p": value}
            ),
        )
    store.record_run(conn, make_result(variant="other", digest="v", metrics={"p": 9.0}))
    assert store.metric_history(conn, "stratified-column", "smoke", "default", "p") == [
        ("2026-01-01T00:00:00+00:00", "c1", 0.01),
        ("2026-01-02T00:00:00+00:00", "c2", None),
        ("2026-01-03T00:00:00+00:00", "c3", 0.03),
    ]
    assert store.metric_history(conn, "stratified-column", "smoke", "default", "nope") == []


def _write_run(root: Path, rel: str, result: dict[str, Any]) -> None:
    (root / rel).mkdir(parents=True)
    (root / rel / "result.json").write_text(json.dumps(result))


def test_import_run_dirs(conn: sqlite3.Connection, tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    _write_run(runs, "stratified-column/smoke/default", make_result())
    _write_run(
        runs, "stratified-column/standard/default", make_result(tier="standard", digest="std")
    )
    assert store.import_run_dirs(conn, runs) == 2
    assert store.import_run_dirs(conn, runs) == 0
    assert _count(conn, "runs") == 2
    assert len(store.load_results(runs)) == 2


def test_import_run_dirs_is_one_transaction(conn: sqlite3.Connection, tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    _write_run(runs, "a", make_result())
    (runs / "b").mkdir()
    (runs / "b" / "result.json").write_text("{not json")
    with pytest.raises(ValueError, match=r"b/result\.json"):
        store.import_run_dirs(conn, runs)
    assert _count(conn, "runs") == 0
    # The connection is usable after the rollback.
    assert store.record_run(conn, make_result()) > 0


def test_record_result_opens_and_closes(tmp_path: Path) -> None:
    path = tmp_path / "h.sqlite"
    run_id = store.record_result(make_result(), path)
    assert store.record_result(make_result(), path) == run_id
    with closing(store.open_store(path)) as conn:
        assert _count(conn, "runs") == 1


def test_report_draws_the_history_of_a_run_recorded_twice(tmp_path: Path) -> None:
    from reports.figures.history import section

    path = tmp_path / "h.sqlite"
    conn = store.open_store(path)
    for k, value in enumerate((0.010, 0.012)):
        store.record_run(
            conn,
            make_result(
                started=f"2026-01-0{k + 1}T00:00:00+00:00",
                commit=f"c{k}",
                digest=f"d{k}",
                metrics={"p_relerr_mean_Pint": value},
            ),
        )
    conn.close()
    page = section(path)
    assert "<svg" in page and "1 tracked run(s)" in page
    assert "no history" in section(
        tmp_path / "absent.sqlite"
    ).lower() or "No result store" in section(tmp_path / "absent.sqlite")
