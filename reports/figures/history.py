"""History across commits: each key metric and the throughput of every tracked run, from the
result store (reports/history.sqlite), so a drift or a regression shows as a step."""

from __future__ import annotations

import html
from pathlib import Path

import matplotlib.pyplot as plt

from reports.figures.common import svg
from reports.store import metric_history, open_store

# The metrics a nightly reader looks at first, per case; the first one present is drawn.
KEY_METRICS = (
    "p_relerr_mean_Pint",
    "p_relerr_mean_P1",
    "u_l2_rel_max",
    "omega_relerr",
    "p_relerr_mean_Pmid",
    "ke_relerr_max",
)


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
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 3.8))
        for k, (case, tier, variant, _) in enumerate(keys):
            label = f"{case} [{tier}] {variant}"
            for metric in KEY_METRICS:
                series = [
                    (i, v)
                    for i, (_, _, v) in enumerate(metric_history(conn, case, tier, variant, metric))
                    if v is not None
                ]
                if series:
                    a1.plot(
                        *zip(*series, strict=True),
                        "o-",
                        ms=3,
                        color=f"C{k % 10}",
                        label=f"{label}: {metric}",
                    )
                    break
            rate = conn.execute(
                "SELECT particle_steps / wall_s FROM runs WHERE case_name = ? AND tier = ? "
                "AND variant = ? AND wall_s > 0 ORDER BY recorded_utc, id",
                (case, tier, variant),
            ).fetchall()
            a2.plot([r[0] for r in rate], "o-", ms=3, color=f"C{k % 10}")
        a1.set_yscale("log")
        a1.set_xlabel("record (oldest first)")
        a1.set_title("key metric per run", fontsize=9)
        a1.legend(fontsize=5)
        a2.set_yscale("log")
        a2.set_xlabel("record (oldest first)")
        a2.set_title("throughput: particle-steps per wall second", fontsize=9)
        return (
            f"<p>{len(keys)} tracked run(s) from <code>{html.escape(str(history))}</code>."
            "</p>" + svg(fig)
        )
    finally:
        conn.close()
