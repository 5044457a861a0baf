"""Solver throughput across commits: every `make bench` appends its record to
``reports/bench_history.jsonl`` (benchmarks/throughput.py), and this section draws the
particle-stage rates of each record against its commit, with the spread of the repeats as an
error bar, so a slow commit shows as a step and one slow sample does not pass for one."""

from __future__ import annotations

import html
import json
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt

from reports.figures.common import svg, table
from reports.figures.history import short

BENCH_HISTORY = Path(__file__).resolve().parent.parent / "bench_history.jsonl"

# (bench.json key, timing whose spread is its error bar, label)
RATES = (
    ("particle_stage_updates_per_s", "stage_with_diffusion", "stage with diffusion + L_i"),
    (
        "particle_stage_updates_per_s_frozen_diffusion",
        "stage_frozen_diffusion",
        "frozen-diffusion stage",
    ),
)


def load(path: Path = BENCH_HISTORY) -> list[dict[str, Any]]:
    """The records, oldest first; a line that is not a JSON object is skipped."""
    if not path.exists():
        return []
    records = []
    for line in path.read_text().splitlines():
        try:
            record = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(record, dict):
            records.append(record)
    return records


def _figure(records: list[dict[str, Any]]) -> str:
    fig, ax = plt.subplots(figsize=(7.5, 3.6))
    x = range(len(records))
    for key, timing, label in RATES:
        for threads in ("1", "2"):
            rates = [r.get(key, {}).get(threads) for r in records]
            spread = [
                r.get("timings", {}).get(threads, {}).get(timing, {}).get("spread") for r in records
            ]
            pts = [(i, v, s or 0.0) for i, v, s in zip(x, rates, spread, strict=True) if v]
            if pts:
                i, v, s = zip(*pts, strict=True)
                # the rate is the fastest repeat; the slowest lies (1 + spread) below it
                low = [vi - vi / (1.0 + si) for vi, si in zip(v, s, strict=True)]
                ax.errorbar(
                    i,
                    v,
                    yerr=[low, [0.0] * len(v)],
                    marker="o",
                    capsize=3,
                    label=f"{label}, {threads} thread(s)",
                )
    ax.set_xticks(
        list(x),
        [f"{short(r.get('git_commit'))}\n{str(r.get('utc', ''))[:10]}" for r in records],
        fontsize=7,
    )
    ax.set_ylabel("particle-stage updates / s")
    ax.set_yscale("log")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    return svg(fig)


def section(path: Path = BENCH_HISTORY) -> str:
    records = load(path)
    if not records:
        return "<p>No benchmark record yet: run <code>make bench</code>.</p>"
    rows = []
    for r in records:
        row = {"commit": short(r.get("git_commit")), "date (UTC)": str(r.get("utc", ""))[:16]}
        for key, _, label in RATES:
            for threads in ("1", "2"):
                value = r.get(key, {}).get(threads)
                row[f"{label}, {threads} thr"] = f"{value:.3g}" if value else ""
        for threads, ratio in r.get("full_stage_over_plain_loop", {}).items():
            row[f"full stage / plain loop, {threads} thr"] = f"{ratio:.2f}"
        for integrator, per_s in r.get("grilli_wall_s_per_simulated_s", {}).items():
            row[f"Grilli 8 mm {integrator} (wall s / sim s)"] = f"{per_s:.0f}"
        for threads, us in r.get("grilli_step_us_per_particle", {}).items():
            row[f"Grilli step (us / particle), {threads} thr"] = f"{us:.2f}"
        for threads, us in r.get("grilli_step_us_per_particle_rkl2_merged", {}).items():
            row[f"Grilli step, rkl2_merged (us / particle), {threads} thr"] = f"{us:.2f}"
        row["machine"] = html.escape(str(r.get("machine", {}).get("platform", "")))
        rows.append(row)
    return (
        "<p>Each <code>make bench</code> on a quiet machine (120,000 particles, about 48 "
        "neighbours each): the rate of the fastest repeat, its error bar down to the slowest. "
        "Compare records of the same machine only.</p>"
        + _figure(records)
        + table(rows)
        + _profiles(records[-1])
    )


def _profiles(record: dict[str, Any]) -> str:
    """The latest record's step profiles: where a step's time goes, pass by pass."""
    parts = []
    for case, prof in record.get("step_profiles", {}).items():
        rows = [
            {
                "pass": name,
                "us / particle / step": f"{row['us']:.3f}",
                "share": f"{row['share']:.1%}",
            }
            for name, row in prof.get("passes_us_per_particle_step", {}).items()
        ]
        parts.append(
            f"<h4>{html.escape(case)} step profile ({html.escape(str(prof.get('tier')))}, "
            f"{prof.get('n_fluid_particles')} fluid particles, {prof.get('threads')} thread(s), "
            f"{short(record.get('git_commit'))})</h4><p>{prof.get('us_per_particle_step', 0):.2f}"
            " us per fluid particle and step uninstrumented; the rows are the profiled window "
            f"({prof.get('us_per_particle_step_profiled', 0):.2f} us), each kernel's own time, "
            "and the Python between the kernels.</p>" + table(rows)
        )
    return "".join(parts)
