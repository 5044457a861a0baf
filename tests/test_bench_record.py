"""The benchmark's record of a timing (benchmarks/throughput.py): its statistics, not its speed."""

from __future__ import annotations

from benchmarks.throughput import _timed


def test_a_timing_keeps_every_repeat_in_its_statistics():
    calls = []
    record = _timed(lambda: calls.append(1), 4)
    assert len(calls) == 4 and record["repeats"] == 4
    assert 0.0 <= record["min_s"] <= record["median_s"] <= record["max_s"]
    assert record["spread"] == (record["max_s"] - record["min_s"]) / record["min_s"]


def test_each_bench_record_joins_the_history_the_report_draws(tmp_path):
    from benchmarks.throughput import append_history
    from reports.figures import bench

    path = tmp_path / "bench_history.jsonl"
    for commit, rate in (("a" * 40, 6.4e5), ("b" * 40 + "-dirty", 3.2e5)):
        record = {
            "git_commit": commit,
            "utc": "2026-12-17T00:00:00+00:00",
            "particle_stage_updates_per_s": {"1": rate, "2": 2 * rate},
            "timings": {"1": {"stage_with_diffusion": {"spread": 0.1}}},
        }
        append_history(record, path)
    path.write_text(path.read_text() + "not json\n")
    records = bench.load(path)
    assert [r["particle_stage_updates_per_s"]["1"] for r in records] == [6.4e5, 3.2e5]
    page = bench.section(path)
    assert "aaaaaaa" in page and "bbbbbbb+" in page and "<svg" in page
    assert "6.4e+05" in page and "3.2e+05" in page
    assert "make bench" in bench.section(tmp_path / "none.jsonl")


def test_a_step_profile_accounts_for_the_whole_window():
    """The profile's rows (kernels, folded kernels, Python between them) add up to the profiled
    window, and the rate pass appears among them under its module's name."""
    from benchmarks.step_profile import profile_step

    prof = profile_step("hydrostatic-tank", "smoke", {}, 0.002, 0.004)
    shares = [row["share"] for row in prof.passes.values()]
    assert abs(sum(shares) - 1.0) < 1e-9
    total = sum(row["us"] for row in prof.passes.values())
    assert abs(total - prof.us_per_particle_step_profiled) < 1e-9 * total
    assert "rates.fluid_rates" in prof.passes
    assert prof.steps > 0 and prof.n_fluid > 0 and prof.us_per_particle_step > 0.0
    record = prof.as_json()
    assert record["passes_us_per_particle_step"] is prof.passes


def test_the_report_shows_the_latest_step_profile(tmp_path):
    """The bench section tables the last record's step profile, pass by pass, and the
    full-stage ratio and Grilli step cost of every record."""
    from benchmarks.throughput import append_history
    from reports.figures import bench

    path = tmp_path / "bench_history.jsonl"
    profile = {
        "tier": "standard",
        "n_fluid_particles": 9990,
        "threads": 2,
        "us_per_particle_step": 4.6,
        "us_per_particle_step_profiled": 6.1,
        "passes_us_per_particle_step": {
            "rates.fluid_rates": {"us": 1.6, "share": 0.262},
            "python between kernels": {"us": 4.5, "share": 0.738},
        },
    }
    append_history(
        {
            "git_commit": "c" * 40,
            "particle_stage_updates_per_s": {"1": 6.2e5, "2": 1.1e6},
            "full_stage_over_plain_loop": {"1": 0.54, "2": 0.48},
            "grilli_step_us_per_particle": {"2": 4.63},
            "step_profiles": {"grilli-submerged": profile},
        },
        path,
    )
    page = bench.section(path)
    assert "grilli-submerged step profile" in page and "rates.fluid_rates" in page
    assert "26.2%" in page and "0.54" in page and "4.63" in page
