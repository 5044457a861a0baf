"""Heinrich rigid wedge: displacement, free surface and pressure fields (paper Figs. 6-8).

No digitised Heinrich (1992) record exists here; the section says so and draws our curves with
the exact no-fluid motion (docs/physics.md §6.10) for scale.
"""

from __future__ import annotations

import html
from typing import Any

import matplotlib.pyplot as plt

from reports.figures.common import load_table, number, svg, table


def _displacement(runs: list[dict[str, Any]]) -> str:
    fig, ax = plt.subplots(figsize=(5.5, 3.2))
    drawn = False
    for k, run in enumerate(runs):
        w = load_table(run, "wedge")
        if w is None or not len(w):
            continue
        ax.plot(w["t"], w["dy_m"], color=f"C{k}", lw=1.1, label=f"SPH {run['variant']}")
        if not drawn:
            ax.plot(w["t"], w["dy_dry_exact_m"], "k--", lw=0.8, label="no water (exact)")
            drawn = True
    ax.axvline(0.97, color="0.6", lw=0.6, ls=":", label="paper's stop (0.97 s)")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("vertical displacement [m]")
    ax.legend(fontsize=6)
    ax.set_title("Wedge vertical displacement (paper Fig. 6 analogue; no data)", fontsize=8)
    return svg(fig)


def _surface(run: dict[str, Any]) -> str:
    s = load_table(run, "surface")
    if s is None or len(s.columns) < 2:
        return ""
    fig, ax = plt.subplots(figsize=(6.5, 2.6))
    for c in s.columns[1:]:
        ax.plot(s["x_m"], s[c], lw=1.0, label=c.replace("eta_t", "t = ").replace("_m", " s"))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("eta [m]")
    ax.legend(fontsize=7)
    ax.set_title(f"Free surface along the tank, {run['variant']} (Fig. 7 analogue)", fontsize=8)
    return svg(fig)


def _pressure(run: dict[str, Any]) -> str:
    names = sorted(
        (k for k in run.get("files", {}) if k.startswith("particles_t")),
        key=lambda k: float(k[len("particles_t") :]),
    )
    if not names:
        return ""
    cols = 2
    rows = (len(names) + 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(9.0, 2.2 * rows), squeeze=False)
    for ax in axes.ravel():
        ax.set_visible(False)
    for ax, name in zip(axes.ravel(), names, strict=False):
        f = load_table(run, name)
        if f is None:
            continue
        ax.set_visible(True)
        sc = ax.scatter(
            f["x_m"], f["y_m"], c=f["p_pa"], s=0.8, cmap="coolwarm", lw=0, rasterized=True
        )
        fig.colorbar(sc, ax=ax, label="p [Pa]")
        ax.set_aspect("equal")
        ax.set_title(name.replace("particles_", ""), fontsize=7)
        ax.tick_params(labelsize=6)
    return svg(fig)


def section(runs: list[dict[str, Any]]) -> str:
    """Displacement of every run of the tier, surface and pressure of the default run, table."""
    plain = [r for r in runs if "converge-" not in r["_dir"]]
    if not plain:
        return ""
    base = next((r for r in plain if r["variant"] == "default"), plain[0])
    note = base.get("reference", {}).get("note", "")
    parts = [
        f"<p>{html.escape(str(note))}</p>",
        _displacement(plain),
        _surface(base),
        _pressure(base),
    ]
    rows = []
    for r in sorted(plain, key=lambda r: r["variant"]):
        m = r["metrics"]
        rows.append(
            {
                "variant": r["variant"],
                "dx": r["dx"],
                "status": r["status"],
                **{
                    k: number(m.get(k))
                    for k in ("stop_time_s", "peak_speed_m_s", "max_vertical_displacement_m")
                },
                "particles": r["n_particles"],
                "wall s": r["wall_s"],
            }
        )
    parts.append(table(rows))
    return "\n".join(parts)
