"""The result store under concurrent writers: several processes record into one SQLite file.

``validate --jobs N`` and a nightly gate record runs from separate processes into one
``history.sqlite``; a lost row or a ``database is locked`` error there loses a night's history.
"""

from __future__ import annotations

import multiprocessing
import sqlite3
import threading
from contextlib import closing
from pathlib import Path

from cases import store
from tests.test_store import make_result

N_WORKERS = 4
N_PER_WORKER = 25
# Generous: every worker is past its imports within a second or two even on a loaded 2-core
# machine; the wait only guards the test against hanging if a worker dies before it.
BARRIER_TIMEOUT_S = 60.0

_start: threading.Barrier | None = None


def _init(barrier: threading.Barrier) -> None:
    global _start
    _start = barrier


def _digest(worker: int, k: int) -> str:
    return f"w{worker}-r{k:02d}"


def _write(worker: int, path: str) -> int:
    """Record this worker's results; even workers open the store per run (as the CLI does),
    odd ones keep one connection (as an import of many run directories does)."""
    assert _start is not None
    # Every worker starts at once, so the first ones also race on creating the schema.
    _start.wait(BARRIER_TIMEOUT_S)
    results = [
        make_result(
            digest=_digest(worker, k),
            variant=f"worker-{worker}",
            metrics={"p_relerr_mean_P1": worker + k / 100, "settle_time_P2": None},
        )
        for k in range(N_PER_WORKER)
    ]
    if worker % 2 == 0:
        ids = [store.record_result(r, path) for r in results]
    else:
        with closing(store.open_store(path)) as conn:
            ids = [store.record_run(conn, r) for r in results]
    return len(set(ids))


def test_concurrent_writers_lose_no_row_and_leave_a_sound_database(tmp_path: Path) -> None:
    path = tmp_path / "history.sqlite"
    ctx = multiprocessing.get_context("spawn")
    barrier = ctx.Barrier(N_WORKERS)
    with ctx.Pool(N_WORKERS, initializer=_init, initargs=(barrier,)) as pool:
        # A worker's exception (e.g. "database is locked") is re-raised here with its message.
        distinct_ids = pool.starmap(_write, [(w, str(path)) for w in range(N_WORKERS)], 1)
    assert distinct_ids == [N_PER_WORKER] * N_WORKERS

    with closing(sqlite3.connect(path)) as conn:
        assert conn.execute("PRAGMA integrity_check").fetchall() == [("ok",)]
        hashes = [row[0] for row in conn.execute("SELECT input_hash FROM runs")]
        expected = {_digest(w, k) for w in range(N_WORKERS) for k in range(N_PER_WORKER)}
        assert sorted(hashes) == sorted(expected)  # every run present, none twice
        # every run kept both of its metrics, and a metric row belongs to a run
        per_run = conn.execute(
            "SELECT COUNT(*) FROM runs r JOIN metrics m ON m.run_id = r.id GROUP BY r.id"
        ).fetchall()
        assert per_run == [(2,)] * len(expected)
        assert conn.execute(
            "SELECT COUNT(*) FROM metrics WHERE run_id NOT IN (SELECT id FROM runs)"
        ).fetchone() == (0,)
        assert conn.execute("PRAGMA journal_mode").fetchone() == ("wal",)

    # What the report reads back: the latest run of each worker's variant, with its values.
    with closing(store.open_store(path)) as conn:
        latest = store.latest_runs(conn)
        assert [r["variant"] for r in latest] == [f"worker-{w}" for w in range(N_WORKERS)]
        history = store.metric_history(
            conn, "stratified-column", "smoke", "worker-3", "p_relerr_mean_P1"
        )
        assert sorted(v for _, _, v in history) == [3 + k / 100 for k in range(N_PER_WORKER)]
