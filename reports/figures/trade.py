"""Trade studies: error against wall time per numerical option and resolution (cases.trade)."""

from __future__ import annotations

import html
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt

from cases.trade import load_studies
from reports.figures.common import number, svg, table

_MARKERS = "osD^vP*X"


def _axes(study: dict[str, Any]) -> tuple[str, str]:
    """The grid options drawn as colour and as marker: the first two axes of the study's grid
    (``""`` where it has fewer)."""
    keys = [*study.get("grid", {}), "", ""]
    return keys[0], keys[1]


def _panels(study: dict[str, Any]) -> list[str]:
    """The error metrics drawn: the first of the case's data errors (in its ``trade_metrics``
    order) with a positive value to draw on the log axis, and the profile error against the
    reference run at its latest common time."""
    names = {
        m: None
        for p in study["points"]
        for m, v in p["metrics"].items()
        if isinstance(v, int | float) and v > 0.0
    }
    data = [m for m in names if not m.startswith("profile_nrmse_vs_ref_")]
    vs_ref = sorted(
        (m for m in names if m.startswith("profile_nrmse_vs_ref_")),
        key=lambda m: float(m.rsplit("_t", 1)[1]),
    )
    return data[:1] + vs_ref[-1:]


def _figure(study: dict[str, Any]) -> str:
    panels = _panels(study)
    fig, grid = plt.subplots(1, len(panels), figsize=(5.0 * len(panels), 3.8), squeeze=False)
    axes = list(grid[0])
    by_colour, by_marker = _axes(study)
    colours = list(dict.fromkeys(str(v) for v in study.get("grid", {}).get(by_colour, [""])))
    markers = list(dict.fromkeys(str(v) for v in study.get("grid", {}).get(by_marker, [""])))
    dxs = sorted({p["dx"] for p in study["points"]})
    for ax, metric in zip(axes, panels, strict=False):
        for p in study["points"]:
            err = number(p["metrics"].get(metric))
            if p["status"] != "ok" or err != err:
                continue
            colour = f"C{colours.index(p['params'].get(by_colour, ''))}"
            filled = p["dx"] == dxs[0]
            ax.loglog(
                p["wall_s"],
                err,
                _MARKERS[markers.index(p["params"].get(by_marker, "")) % len(_MARKERS)],
                color=colour,
                markerfacecolor=colour if filled else "none",
                markersize=8,
            )
        ax.set_xlabel("wall time [s]")
        ax.set_ylabel(metric, fontsize=8)
        ax.grid(True, which="both", alpha=0.3)
    handles = [
        plt.Line2D([], [], color=f"C{k}", marker="o", ls="", label=f"{by_colour} = {c}")
        for k, c in enumerate(colours)
        if by_colour
    ]
    handles += [
        plt.Line2D([], [], color="k", marker=_MARKERS[k % len(_MARKERS)], ls="", label=name)
        for k, name in enumerate(markers)
        if by_marker
    ]
    handles += [
        plt.Line2D([], [], color="k", marker="o", ls="", label=f"dx = {dxs[0]:g} m (filled)"),
    ]
    axes[-1].legend(handles=handles, fontsize=7, loc="best")
    fig.suptitle(
        f"{study['case']} [{study['tier']}]: error against cost "
        f"({', '.join(f'{k}={v}' for k, v in study['sets'].items())})",
        fontsize=9,
    )
    return svg(fig)


def section(runs_dir: Path, recorded_dir: Path | None = None) -> str:
    """All trade studies (those of ``recorded_dir`` that ``runs_dir`` lacks too): a figure and a
    table of cost and errors per point."""
    studies = load_studies(runs_dir)
    if recorded_dir is not None:
        have = {(s["case"], s["tier"], s["name"]) for s in studies}
        studies += [
            s for s in load_studies(recorded_dir) if (s["case"], s["tier"], s["name"]) not in have
        ]
    if not studies:
        return "<p><em>No trade study recorded yet (landslide-vv trade CASE).</em></p>"
    parts = []
    for st in studies:
        parts.append(
            f"<h3>{html.escape(st['case'])} [{html.escape(st['tier'])}] "
            f"{html.escape(st['name'])}</h3>"
        )
        ref = st.get("reference")
        parts.append(
            "<p>Reference for the profile error: "
            + (
                html.escape(", ".join(f"{k}={v}" for k, v in ref.items()))
                if ref
                else "none (no profile comparison)"
            )
            + ". Open markers: the coarser dx.</p>"
        )
        if _panels(st):
            parts.append(_figure(st))
        rows = []
        for p in st["points"]:
            rows.append(
                {
                    "dx": p["dx"],
                    **p["params"],
                    "status": p["status"],
                    "particles": p["n_particles"],
                    "steps": p["n_steps"],
                    "limiter": p["dominant_limiter"],
                    "t reached": p["t_reached"],
                    "wall s": number(p["wall_s"]),
                    "wall s / sim s": number(p["wall_s_per_simulated_s"]),
                    **{k: number(v) for k, v in sorted(p["metrics"].items())},
                    "commit": p["git_commit"][:12],
                }
            )
        parts.append(table(rows, columns=list(dict.fromkeys(k for r in rows for k in r))))
        res = st.get("resolution") or {}
        if res.get("orders"):
            dx = res["dx"]
            parts.append(
                "<p>Resolution study of the reference options: profile NRMSE between successive "
                f"resolutions (dx = {', '.join(f'{d:g}' for d in dx)} m) and the observed order "
                "(three-grid estimate).</p>"
            )
            parts.append(
                table(
                    [
                        {
                            "profile time": t,
                            **{
                                f"|p({a:g}) - p({b:g})|": e
                                for a, b, e in zip(dx, dx[1:], res["differences"][t], strict=False)
                            },
                            "observed order": ", ".join(f"{o:.2f}" for o in res["orders"][t]),
                        }
                        for t in res["orders"]
                    ]
                )
            )
    return "".join(parts)
