"""Stability maps: one coloured grid per named sweep grid, the failures and the CFL limit.

Green: stable and accurate; orange: stable but above the case's accuracy bound; red: stopped by
the run's own checks. Each cell carries its cost (wall seconds, particle-steps) and, for a failed
run, the time of the first failure.
"""

from __future__ import annotations

import html
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Patch, Rectangle

from cases.stability import (
    STABILITY_PREFIX,
    STABLE_ACCURATE,
    STABLE_INACCURATE,
    UNSTABLE,
    StabilityPoint,
    accuracy,
    limit_sentence,
    points_from_runs,
    rk4_acoustic_cfl_limit,
)
from reports.figures.common import svg, table

COLOURS = {STABLE_ACCURATE: "#4caf50", STABLE_INACCURATE: "#ff9800", UNSTABLE: "#e53935"}
LABELS = {
    STABLE_ACCURATE: "stable and accurate",
    STABLE_INACCURATE: "stable, above the accuracy bound",
    UNSTABLE: "unstable (run's checks)",
}


def is_sweep_run(run: Mapping[str, Any]) -> bool:
    """True for a run that a stability sweep wrote (it lives in ``<case>/stability-<tier>/``)."""
    return Path(run["_dir"]).parent.name.startswith(STABILITY_PREFIX)


def _axes(points: Sequence[StabilityPoint]) -> list[str]:
    """Grid keys that take several values, in grid order; the first is the map's x axis."""
    keys = list(dict.fromkeys(k for p in points for k in p.params))
    return [k for k in keys if len({p.params.get(k) for p in points}) > 1]


def _cell_text(p: StabilityPoint) -> str:
    first = f"{100 * p.error:.2g} %" if not math.isnan(p.error) else "no error"
    if p.classification == UNSTABLE:
        first = f"t = {p.t_fail:.3g} s"
    return f"{first}\n{p.wall_s:.1f} s\n{p.particle_steps:.2g} ps"


def _map(points: Sequence[StabilityPoint]) -> str:
    axes = _axes(points) or list(points[0].params)[:1]
    x_key, y_keys = axes[0], axes[1:]
    xs = list(dict.fromkeys(p.params[x_key] for p in points))
    rows = list(dict.fromkeys(", ".join(f"{k}={p.params[k]}" for k in y_keys) for p in points))
    fig, ax = plt.subplots(figsize=(1.0 + 1.05 * len(xs), 0.8 + 0.75 * len(rows)))
    for p in points:
        i = xs.index(p.params[x_key])
        j = rows.index(", ".join(f"{k}={p.params[k]}" for k in y_keys))
        ax.add_patch(
            Rectangle((i - 0.5, j - 0.5), 1.0, 1.0, color=COLOURS[p.classification], ec="white")
        )
        ax.text(i, j, _cell_text(p), ha="center", va="center", fontsize=6.5)
    ax.set_xlim(-0.5, len(xs) - 0.5)
    ax.set_ylim(len(rows) - 0.5, -0.5)
    ax.set_xticks(range(len(xs)), xs)
    ax.set_yticks(range(len(rows)), rows if y_keys else [""])
    ax.set_xlabel(x_key)
    if x_key == "cfl":
        # The linear limit, placed between the (sorted, numeric) cfl columns.
        cfl = np.array([float(v) for v in xs])
        limit = rk4_acoustic_cfl_limit()
        if np.all(np.diff(cfl) > 0.0) and cfl[0] <= limit <= cfl[-1]:
            at = float(np.interp(limit, cfl, np.arange(len(cfl))))
            ax.axvline(at, color="k", ls="--", lw=1.0)
            ax.text(at, -0.55, f"RK4 limit {limit:.2f}", ha="center", va="bottom", fontsize=7)
    present = [c for c in COLOURS if any(p.classification == c for p in points)]
    ax.legend(
        handles=[Patch(color=COLOURS[c], label=LABELS[c]) for c in present],
        fontsize=7,
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
    )
    return svg(fig)


def _failure_rows(points: Sequence[StabilityPoint]) -> list[dict[str, Any]]:
    return [
        {
            "grid": p.grid,
            "point": p.label,
            "first failure t [s]": p.t_fail,
            "quantity": p.quantity,
            "likely cause": p.cause,
            "message": p.message,
        }
        for p in points
        if p.classification == UNSTABLE
    ]


def section(points_or_runs: Sequence[StabilityPoint] | Sequence[Mapping[str, Any]]) -> str:
    """HTML for one case's sweep: a map per named grid, the CFL limit, the failures.

    Takes the points of :func:`cases.stability.sweep` or the ``result.json`` dicts (with
    ``_dir``, as :func:`reports.build.load_runs` gives them) found below
    ``RUNS/<case>/stability-<tier>/``.
    """
    points = [p for p in points_or_runs if isinstance(p, StabilityPoint)]
    runs = [r for r in points_or_runs if not isinstance(r, StabilityPoint)]
    points += points_from_runs(runs)
    if not points:
        return "<p><em>no stability sweep recorded</em></p>"
    metric, bound, what = accuracy(points[0].case)
    unique = {p.run_dir: p for p in points}.values()
    parts = [
        "<h3>Stability maps</h3>",
        f"<p>Each cell is one short run. Accuracy: <code>{html.escape(metric)}</code> "
        f"({html.escape(what)}) against a bound of {100 * bound:g} %. Cells show that error "
        "(or the time of the first failure), the wall time and the fluid particle-steps. "
        f"{len(unique)} run(s), {sum(p.wall_s for p in unique):.0f} s wall, "
        f"{sum(p.particle_steps for p in unique):.3g} particle-steps in all.</p>",
    ]
    sentence = limit_sentence(points)
    if sentence:
        parts.append(f"<p>{html.escape(sentence)}.</p>")
    for grid in dict.fromkeys(p.grid for p in points):
        sel = [p for p in points if p.grid == grid]
        parts.append(f"<h4>{html.escape(grid)}</h4>")
        parts.append(_map(sel))
    parts.append("<h4>Unstable points</h4>")
    parts.append(table(_failure_rows(points)))
    return "\n".join(parts)
