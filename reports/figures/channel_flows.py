"""Channel flows (Poiseuille, Couette): velocity profiles against the reference at each time."""

from __future__ import annotations

import html
from typing import Any

import matplotlib.pyplot as plt

from reports.figures.common import load_table, svg, table


def _profiles(run: dict[str, Any]) -> str:
    prof = load_table(run, "profiles")
    if prof is None:
        return "<p><em>no profiles recorded</em></p>"
    fig, ax = plt.subplots(figsize=(5.0, 3.6))
    for k, (t, grp) in enumerate(prof.groupby("t_s")):
        ax.plot(grp["u_m_s"], grp["y_m"], ".", ms=2.5, color=f"C{k}", label=f"SPH t = {t:g} s")
        g = grp.sort_values("y_m")
        ax.plot(g["u_exact_m_s"], g["y_m"], "-", lw=0.9, color=f"C{k}")
    ax.set_xlabel("u [m/s]")
    ax.set_ylabel("y [m]")
    ax.legend(fontsize=7)
    ax.set_title(
        f"{run['case']} {run['variant']} (dx = {run['dx']:g} m; lines: reference)", fontsize=8
    )
    return svg(fig)


def section(runs: list[dict[str, Any]]) -> str:
    """Profiles of each plain run of a tier and a table of the error norms."""
    plain = [r for r in runs if "converge-" not in r["_dir"]]
    parts = []
    for run in plain:
        ref = run.get("reference", {})
        parts.append(
            f"<p>{html.escape(run['variant'])}: reference "
            f"{html.escape(str(ref.get('kind', '?')))}"
            + (
                f", FE observed order {ref['fe_observed_order']:.2f}"
                if "fe_observed_order" in ref
                else ""
            )
            + "</p>"
        )
        parts.append(_profiles(run))
    rows = [
        {
            "variant": r["variant"],
            "dx": r["dx"],
            "status": r["status"],
            **{k: v for k, v in r["metrics"].items() if k.endswith("_rel_max")},
            "wall s": r["wall_s"],
        }
        for r in plain
    ]
    parts.append(table(rows))
    return "\n".join(parts)
