"""Stratified column: analogues of paper Fig. 4(a) (probe histories) and 4(b) (p against y),
and the diffusion-form table of docs/physics.md §1.5 with this suite's own numbers."""

from __future__ import annotations

import html
import json
import math
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from reports.figures.common import load_table, svg, table

PROBES = ("P1", "Pint", "P2")
FORMS = (
    "incremental",
    "incremental_same_phase",
    "delta_sph_same_phase",
    "molteni_same_phase",
    "molteni",
)
COLOURS = dict(zip(FORMS, ("C0", "C2", "C4", "C3", "C1"), strict=True))


def _form(run: dict[str, Any]) -> str:
    return run["parameters"]["density_diffusion"]


def _family(run: dict[str, Any]) -> str:
    """Runs that differ only in diffusion form and initial state belong to one family."""
    rest = {
        k: v
        for k, v in run["parameters"].items()
        if k not in ("density_diffusion", "initial_state")
    }
    return json.dumps(rest, sort_keys=True)


def _main_family(runs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The largest family: the validation matrix of this tier."""
    families: dict[str, list[dict[str, Any]]] = {}
    for r in runs:
        families.setdefault(_family(r), []).append(r)
    return max(families.values(), key=len) if families else []


def _matrix_runs(runs: list[dict[str, Any]], start: str) -> list[dict[str, Any]]:
    """The main family's runs from one initial state, in FORMS order."""
    sel = [r for r in _main_family(runs) if r["parameters"]["initial_state"] == start]
    return sorted(sel, key=lambda r: FORMS.index(_form(r)) if _form(r) in FORMS else 99)


def _fig_histories(runs: list[dict[str, Any]], start: str) -> str:
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6), sharex=True)
    ref_drawn = False
    for run in runs:
        frame = load_table(run, "probes")
        if frame is None:
            continue
        for ax, name in zip(axes, PROBES, strict=True):
            ax.plot(
                frame["t_s"],
                frame[f"p_{name}_pa"],
                lw=0.9,
                color=COLOURS.get(_form(run)),
                label=_form(run) + (" (stopped)" if run["status"] == "unstable" else ""),
            )
            if not ref_drawn:
                ax.plot(
                    frame["t_s"],
                    frame[f"p_ref_{name}_pa"],
                    "k--",
                    lw=1.0,
                    label="consistent exact (sampled)",
                )
                inc = run["reference"]["incompressible_pa"][name]
                ax.axhline(inc, color="0.5", ls=":", lw=1.0, label="incompressible")
        ref_drawn = True
    for ax, name in zip(axes, PROBES, strict=True):
        ax.set_title(f"{name}")
        ax.set_xlabel("t [s]")
        if runs:
            inc = runs[0]["reference"]["incompressible_pa"][name]
            ax.set_ylim(0.8 * inc, 1.2 * inc)
    axes[0].set_ylabel("p [Pa]")
    axes[-1].legend(fontsize=7, loc="lower right")
    fig.suptitle(f"Pressure at the probes, start from {start} (cf. paper Fig. 4a)")
    return svg(fig)


def _fig_profiles(runs: list[dict[str, Any]], start: str) -> str:
    fig, axes = plt.subplots(
        1, max(len(runs), 1), figsize=(3.0 * max(len(runs), 1), 3.8), sharey=True, squeeze=False
    )
    for ax, run in zip(axes[0], runs, strict=False):
        parts = load_table(run, "particles_final")
        when = f"t = {parts['t_s'].iloc[0]:g} s" if parts is not None and "t_s" in parts else ""
        ax.set_title(f"{_form(run)} {when}", fontsize=8)
        if parts is None:
            ax.text(0.5, 0.5, "no final state\n(run stopped)", ha="center", transform=ax.transAxes)
            continue
        for ph, mk in ((0, "C3"), (1, "C0")):
            sel = parts["phase"] == ph
            ax.plot(parts["p_pa"][sel], parts["y_m"][sel], ".", ms=1.5, color=mk)
        order = np.argsort(parts["y_m"].to_numpy())
        ax.plot(parts["p_exact_pa"].to_numpy()[order], parts["y_m"].to_numpy()[order], "k-", lw=0.8)
        ax.set_xlabel("p [Pa]")
    axes[0][0].set_ylabel("y [m]")
    t_end = runs[0]["t_reached"] if runs else math.nan
    fig.suptitle(
        f"p against y of every particle at t = {t_end:g} s, start from {start} "
        "(cf. paper Fig. 4b; line: exact)"
    )
    return svg(fig)


def _fig_cost(runs: list[dict[str, Any]]) -> str:
    """Accuracy against cost across the numerical options (a Pareto view)."""
    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    for run in runs:
        m = run["metrics"]
        errs = [m.get(f"p_relerr_mean_{p}") for p in PROBES]
        if any(e is None or not math.isfinite(e) for e in errs):
            continue
        marker = "o" if run["parameters"]["initial_state"] == "rest" else "s"
        ax.loglog(
            run["wall_s"],
            max(errs),
            marker,
            color=COLOURS.get(_form(run), "k"),
            label=f"{_form(run)}, {run['parameters']['initial_state']}",
        )
    ax.set_xlabel("wall time [s]")
    ax.set_ylabel("largest mean relative error over the probes")
    ax.legend(fontsize=6)
    ax.set_title("accuracy against cost per diffusion form (runs that finished)", fontsize=8)
    return svg(fig)


def _row(run: dict[str, Any]) -> dict[str, Any]:
    m = run["metrics"]
    row: dict[str, Any] = {"diffusion": _form(run), "start": run["parameters"]["initial_state"]}
    for name in PROBES:
        mean = m.get(f"p_relerr_mean_{name}", math.nan) * 100
        mx = m.get(f"p_relerr_max_{name}", math.nan) * 100
        row[f"{name} mean/max %"] = "&ndash;" if math.isnan(mean) else f"{mean:.2f} / {mx:.2f}"
    row["Pint drift Pa/s"] = m.get("p_drift_pa_s_Pint", math.nan)
    row["bottom max err %"] = m.get("particle_p_maxerr_bottom_rel_final", math.nan) * 100
    row["wall crossings"] = int(m.get("n_wall_penetrations", 0))
    behaviour = run["status"]
    if run.get("failure"):
        behaviour = run["failure"]
    elif run["events"]:
        behaviour += "; " + run["events"][0]["message"]
    row["behaviour"] = behaviour
    return row


def _claim(runs: list[dict[str, Any]]) -> str:
    by = {(_form(r), r["parameters"]["initial_state"]): r for r in runs}
    lines = []
    for start in ("rest", "hydrostatic"):
        inc, trad = by.get(("incremental", start)), by.get(("molteni_same_phase", start))
        if not inc or not trad:
            continue
        mi, mt = inc["metrics"], trad["metrics"]
        better_int = mi.get("p_relerr_mean_Pint", math.inf) < mt.get("p_relerr_mean_Pint", math.inf)
        better_bot = (
            mi.get("particle_p_maxerr_bottom_rel_final", math.inf)
            < mt.get("particle_p_maxerr_bottom_rel_final", math.inf)
            or trad["status"] != "ok"
        )
        verdict = "reproduced" if better_int and better_bot else "NOT reproduced"
        lines.append(
            f"<li>start from {start}: <b>{verdict}</b> — mean error at Pint "
            f"{mi.get('p_relerr_mean_Pint', math.nan) * 100:.2f} % (incremental) against "
            f"{mt.get('p_relerr_mean_Pint', math.nan) * 100:.2f} % (molteni_same_phase); "
            f"largest bottom-row error at the end "
            f"{mi.get('particle_p_maxerr_bottom_rel_final', math.nan) * 100:.2f} % against "
            f"{mt.get('particle_p_maxerr_bottom_rel_final', math.nan) * 100:.2f} %; "
            f"baseline status: {html.escape(trad['status'])}, "
            f"{int(mt.get('n_wall_penetrations', 0))} wall crossings.</li>"
        )
    if not lines:
        return ""
    return (
        "<p>Paper claim (§4.1): the incremental term beats the traditional one, above all "
        "at the interface and the bottom wall.</p><ul>" + "".join(lines) + "</ul>"
    )


def section(runs: list[dict[str, Any]]) -> str:
    """HTML for all column runs of one tier."""
    parts = []
    for start in ("rest", "hydrostatic"):
        sel = _matrix_runs(runs, start)
        if not sel:
            continue
        parts.append(_fig_histories(sel, start))
        parts.append(_fig_profiles(sel, start))
    matrix = [r for s in ("rest", "hydrostatic") for r in _matrix_runs(runs, s)]
    ref = matrix[0]["reference"] if matrix else None
    if ref:
        parts.append(
            "<p>Reference: " + html.escape(ref["kind"]) + ". Consistent values at the probe "
            "points "
            + ", ".join(f"{k} = {v:.2f} Pa" for k, v in ref["consistent_pa"].items())
            + "; incompressible "
            + ", ".join(f"{k} = {v:.0f} Pa" for k, v in ref["incompressible_pa"].items())
            + f"; surface at {ref['surface_level_m']:.5f} m, interface at "
            f"{ref['interface_level_m']:.5f} m. Errors are over t in "
            f"[{matrix[0]['parameters']['metric_window_start']}, "
            f"{matrix[0]['parameters']['t_end']}] s.</p>"
        )
    parts.append("<h3>Diffusion forms (cf. docs/physics.md §1.5 table)</h3>")
    rows = [_row(r) for r in matrix]
    parts.append(table(rows).replace("&amp;ndash;", "&ndash;"))
    parts.append(_claim(matrix))
    parts.append(_fig_cost(matrix))
    others = [r for r in runs if r not in matrix]
    if others:
        parts.append("<h3>Variants</h3>")
        parts.append(table([{"variant": r["variant"], **_row(r)} for r in others]))
    return "\n".join(parts)
