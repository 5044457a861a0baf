"""The benchmark's record of a timing (benchmarks/throughput.py): its statistics, not its speed."""

from __future__ import annotations

from benchmarks.throughput import _timed


def test_a_timing_keeps_every_repeat_in_its_statistics():
    calls = []
    record = _timed(lambda: calls.append(1), 4)
    assert len(calls) == 4 and record["repeats"] == 4
    assert 0.0 <= record["min_s"] <= record["median_s"] <= record["max_s"]
    assert record["spread"] == (record["max_s"] - record["min_s"]) / record["min_s"]
