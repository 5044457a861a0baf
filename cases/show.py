"""``landslide-vv show CASE``: a picture of the initial set-up before anything runs."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from cases.case import Case  # noqa: E402
from solver.particles import KIND_FLUID, KIND_GHOST  # noqa: E402


def draw_setup(case: Case, params: Mapping[str, Any], path: Path) -> Path:
    """Fluid particles by phase, ghosts, walls and the probe and gauge positions."""
    scene = case.build(params)
    pt = scene.particles
    fig, ax = plt.subplots(figsize=(8, 5))
    for k, phase in enumerate(scene.phases or [None]):
        sel = (pt.kind == KIND_FLUID) & (pt.phase == k)
        label = phase.name if phase is not None else "fluid"
        ax.plot(pt.x[sel], pt.y[sel], ".", ms=2, color=f"C{k}", label=f"{label} ({sel.sum()})")
    g = pt.kind == KIND_GHOST
    ax.plot(pt.x[g], pt.y[g], ".", ms=2, color="0.6", label=f"ghosts ({g.sum()})")
    for wall in scene.walls:
        ax.plot(*wall.vertices.T, "k-", lw=1)
    for obs in case.observers(params, scene):
        if hasattr(obs, "points"):
            for name, (px, py) in zip(obs.names, obs.points, strict=True):
                ax.plot(px, py, "kx")
                ax.annotate(name, (px, py), xytext=(4, 4), textcoords="offset points", fontsize=8)
        if hasattr(obs, "x") and hasattr(obs, "still_level"):
            for name, gx in zip(obs.names, obs.x, strict=True):
                ax.axvline(gx, color="k", ls=":", lw=0.8)
                ax.annotate(name, (gx, obs.still_level), fontsize=8)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(fontsize=7, loc="upper right")
    n = int(np.count_nonzero(pt.kind == KIND_FLUID))
    ax.set_title(f"{case.name}: {n} fluid particles, dx = {params['dx']:g} m", fontsize=9)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130, bbox_inches="tight")
    plt.close(fig)
    return path
