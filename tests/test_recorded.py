"""Recorded long runs (reports.recorded) and their place in the report."""

import json

import pytest

from reports.build import load_runs
from reports.recorded import MAX_TABLE_BYTES, record


def _run(root, rel, wall):
    d = root / rel
    d.mkdir(parents=True)
    (d / "result.json").write_text(json.dumps({"case": "c", "tier": "paper", "wall_s": wall}))
    (d / "profiles.csv").write_text("x_m,y_m\n0,1\n")
    (d / "particles_t0.1.csv").write_bytes(b"0" * (MAX_TABLE_BYTES + 1))
    (d / "checkpoint.npz").write_bytes(b"x")
    return d


def test_record_keeps_the_result_and_small_tables_only(tmp_path):
    runs, dest = tmp_path / "runs", tmp_path / "recorded"
    src = _run(runs, "c/paper/default", 1.0)
    written = record(src, runs_root=runs, dest=dest)
    assert sorted(p.name for p in written) == ["profiles.csv", "result.json"]
    assert (dest / "c" / "paper" / "default" / "result.json").exists()
    with pytest.raises(FileNotFoundError, match="neither a result.json nor a trade.json"):
        record(tmp_path, runs_root=tmp_path, dest=dest)
    with pytest.raises(FileNotFoundError, match="not inside the runs folder"):
        record(tmp_path, runs_root=runs, dest=dest)


def test_report_draws_recorded_runs_the_folder_lacks(tmp_path):
    runs, dest = tmp_path / "runs", tmp_path / "recorded"
    record(_run(runs, "c/paper/default", 1.0), runs_root=runs, dest=dest)
    _run(tmp_path / "other", "c/paper/long", 3.0)
    record(tmp_path / "other" / "c" / "paper" / "long", runs_root=tmp_path / "other", dest=dest)
    # the folder's own run wins over its recorded copy; the recorded-only run is added
    (runs / "c" / "paper" / "default" / "result.json").write_text(
        json.dumps({"case": "c", "tier": "paper", "wall_s": 2.0})
    )
    walls = sorted(r["wall_s"] for r in load_runs(runs, dest))
    assert walls == [2.0, 3.0]
