"""History across commits: each key metric and the throughput of every tracked run, from the
result store (reports/history.sqlite), one point per commit, so a drift or a regression shows as
a step at the commit that made it.

The x-axis is the commits in the order they were first recorded, labelled with the short hash
and the date. Where a criterion (cases.criteria) bounds the metric, the bound is drawn. A
*change point* is marked where a metric moves from one commit to the next by more than its
measured spread: the tolerance of its self-reference (``abs_tol + rel_tol |previous|``, where
``rel_tol`` was set from two runs of the same inputs when blessed with --spread-from), else the
gate's default relative tolerance, which stands for "not measured".
"""

from __future__ import annotations

import html
import sqlite3
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt

from cases.store import metric_history, open_store
from reports.figures.common import svg

# The metrics a nightly reader looks at first, per case; the first one present is drawn.
KEY_METRICS = (
    "p_relerr_mean_Pint",
    "p_relerr_mean_P1",
    "u_l2_rel_max",
    "omega_relerr",
    "p_relerr_mean_Pmid",
    "ke_relerr_max",
    "nrmse_range_t0.17",
    "max_density_deviation",
)


def short(commit: str) -> str:
    """``abc1234`` (``abc1234+`` for a dirty tree)."""
    commit = str(commit or "unknown")
    return commit[:7] + ("+" if commit.endswith("-dirty") else "")


def _tolerance(self_ref: Mapping[str, Any], key: str, metric: str):
    """(abs_tol, rel_tol, source) of the change-point test for one metric."""
    from cases.gate import DEFAULT_ABS_TOL, DEFAULT_REL_TOL

    spec = self_ref.get(key, {}).get(metric)
    if isinstance(spec, dict):
        return spec["abs_tol"], spec["rel_tol"], "self-reference tolerance"
    return DEFAULT_ABS_TOL, DEFAULT_REL_TOL, "default tolerance (spread not measured)"


def commit_series(
    conn: sqlite3.Connection,
    case: str,
    tier: str,
    variant: str,
    metric: str,
    self_ref: Mapping[str, Any] | None = None,
) -> list[dict[str, Any]]:
    """One row per commit (the latest record of it), oldest first: commit, date, value, the
    change from the previous commit and whether that change is beyond the measured spread."""
    latest: dict[str, tuple[str, float | None]] = {}
    order: list[str] = []
    for utc, commit, value in metric_history(conn, case, tier, variant, metric):
        if commit not in latest:
            order.append(commit)
        latest[commit] = (utc, value)
    abs_tol, rel_tol, source = _tolerance(self_ref or {}, f"{case}|{tier}|{variant}", metric)
    rows, prev = [], None
    for commit in order:
        utc, value = latest[commit]
        change = None if value is None or prev is None else value - prev
        jump = change is not None and abs(change) > abs_tol + rel_tol * abs(prev)
        rows.append(
            {
                "case": case,
                "tier": tier,
                "variant": variant,
                "metric": metric,
                "commit": commit,
                "short": short(commit),
                "date": str(utc)[:10],
                "value": value,
                "change": change,
                "change_point": jump,
                "tolerance": source,
            }
        )
        if value is not None:
            prev = value
    return rows


def _self_reference() -> Mapping[str, Any]:
    from cases.gate import DEFAULT_SELF_REFERENCE, load_self_reference

    try:
        return load_self_reference(DEFAULT_SELF_REFERENCE)
    except (OSError, ValueError):
        return {}


def history_rows(
    conn: sqlite3.Connection, metric: str, *, case: str | None = None, tier: str | None = None
) -> list[dict[str, Any]]:
    """Every (case, tier, variant) that recorded ``metric``: its per-commit series."""
    keys = conn.execute(
        "SELECT DISTINCT r.case_name, r.tier, r.variant FROM runs r JOIN metrics m "
        "ON m.run_id = r.id WHERE m.name = ? ORDER BY r.case_name, r.tier, r.variant",
        (metric,),
    ).fetchall()
    ref = _self_reference()
    rows = []
    for c, t, v in keys:
        if case in (None, c) and tier in (None, t):
            rows += commit_series(conn, c, t, v, metric, ref)
    return rows


def format_history(rows: list[dict[str, Any]]) -> str:
    """The ``landslide-vv history`` table."""
    if not rows:
        return "no recorded run has this metric"
    head = f"{'case':20s} {'tier':8s} {'variant':34s} {'commit':9s} {'date':10s} "
    lines = [head + f"{'value':>12s} {'change':>11s}  change point"]
    for r in rows:
        value = "NaN" if r["value"] is None else f"{r['value']:.6g}"
        change = "" if r["change"] is None else f"{r['change']:+.3g}"
        mark = f"yes (beyond {r['tolerance']})" if r["change_point"] else ""
        lines.append(
            f"{r['case'][:20]:20s} {r['tier'][:8]:8s} {r['variant'][:34]:34s} "
            f"{r['short']:9s} {r['date']:10s} {value:>12s} {change:>11s}  {mark}"
        )
    return "\n".join(lines)


def _bound(case: str, tier: str, variant: str, metric: str) -> float | None:
    from cases.criteria import all_criteria

    run = {"case": case, "tier": tier, "variant": variant}
    for c in all_criteria():
        if c.metric == metric and c.bound is not None and c.max_dx is None and c.applies(run):
            return c.bound
    return None


def section(history: Path) -> str:
    """Metric and throughput histories of every (case, tier, variant) recorded twice or more."""
    if not history.exists():
        return "<p><em>No result store yet.</em></p>"
    conn = open_store(history)
    try:
        keys = conn.execute(
            "SELECT case_name, tier, variant, COUNT(*) FROM runs GROUP BY case_name, tier, "
            "variant HAVING COUNT(*) > 1 ORDER BY case_name, tier, variant"
        ).fetchall()
        if not keys:
            return "<p><em>Every run is recorded once so far: no history to draw.</em></p>"
        # the commit axis: every commit in the order it was first recorded
        commits = [
            (row[0], str(row[1])[:10])
            for row in conn.execute(
                "SELECT git_commit, MIN(recorded_utc) AS first FROM runs GROUP BY git_commit "
                "ORDER BY first"
            ).fetchall()
        ]
        x_of = {c: k for k, (c, _) in enumerate(commits)}
        ref = _self_reference()
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4.2))
        n_jumps, drawn = 0, []
        for k, (case, tier, variant, _) in enumerate(keys):
            colour = f"C{k % 10}"
            label = f"{case} [{tier}] {variant}"
            for metric in KEY_METRICS:
                series = [
                    r
                    for r in commit_series(conn, case, tier, variant, metric, ref)
                    if r["value"] is not None
                ]
                if not series:
                    continue
                xs = [x_of[r["commit"]] for r in series]
                a1.plot(
                    xs,
                    [r["value"] for r in series],
                    "o-",
                    ms=3,
                    color=colour,
                    label=f"{label}: {metric}",
                )
                jumps = [r for r in series if r["change_point"]]
                n_jumps += len(jumps)
                if jumps:
                    a1.plot(
                        [x_of[r["commit"]] for r in jumps],
                        [r["value"] for r in jumps],
                        "v",
                        ms=9,
                        mfc="none",
                        color="red",
                    )
                bound = _bound(case, tier, variant, metric)
                if bound is not None and bound > 0:
                    a1.axhline(bound, ls="--", lw=0.8, color=colour)
                drawn.append(metric)
                break
            rate = conn.execute(
                "SELECT git_commit, particle_steps / wall_s FROM runs WHERE case_name = ? "
                "AND tier = ? AND variant = ? AND wall_s > 0 ORDER BY recorded_utc, id",
                (case, tier, variant),
            ).fetchall()
            per_commit = {c: v for c, v in rate}  # the latest record of each commit
            if per_commit:
                pts = sorted((x_of[c], v) for c, v in per_commit.items())
                a2.plot(*zip(*pts, strict=True), "o-", ms=3, color=colour)
        ticks = list(range(len(commits)))
        labels = [f"{short(c)}\n{d}" for c, d in commits]
        for ax in (a1, a2):
            ax.set_yscale("log")
            ax.set_xticks(ticks, labels, fontsize=6, rotation=45, ha="right")
            ax.set_xlabel("commit (short hash, date of its first record)")
            ax.set_xlim(-0.5, max(len(commits) - 0.5, 0.5))
        a1.set_ylabel("key metric (dashed: criterion bound)")
        a1.set_title(
            "key metric per commit (red triangle: change beyond the measured spread)", fontsize=8
        )
        a1.legend(fontsize=5)
        a2.set_ylabel("particle-steps per wall second")
        a2.set_title("throughput", fontsize=9)
        # text stays text in the SVG, so the commit labels can be read and searched
        with plt.rc_context({"svg.fonttype": "none"}):
            figure = svg(fig)
        return (
            f"<p>{len(keys)} tracked run(s) over {len(commits)} commit(s) from "
            f"<code>{html.escape(str(history))}</code>; {n_jumps} change point(s). "
            "<code>landslide-vv history METRIC [--case C]</code> prints the same as a "
            "table.</p>" + figure
        )
    finally:
        conn.close()
