"""granular-column-collapse report section: the published run-out laws, the band they span and
the measured run-out against the aspect ratio; the final profiles; one table of every run."""

from __future__ import annotations

import html
import math
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from cases.catalogue.granular_column_collapse.scaling_laws import (
    BALMFORTH_KERSWELL_EXPONENTS,
    LAWS,
    band,
)
from reports.figures.common import load_table, number, svg, table

FLOORS = {
    "free_slip": ("o", "C0", "free-slip floor + friction boundary (default)"),
    "no_slip": ("s", "C3", "no-slip floor"),
}
# the Coulomb-capped wall traction (solver.friction), one series per wall friction mu_w
TRACTION_STYLES = (("^", "C2"), ("v", "C4"), ("D", "C1"))


def _floor(run: dict[str, Any]) -> str:
    """The floor treatment: the viscous wall, or the wall traction with its mu_w."""
    p = run.get("parameters", {})
    wall = str(p.get("viscous_wall", "free_slip"))
    if p.get("friction_method", "momentum") == "traction":
        return f"traction, mu_w = {number(p.get('mu_w')):.3g}, {wall}"
    return wall


def _floor_styles(runs: list[dict[str, Any]]) -> dict[str, tuple[str, str, str]]:
    """Marker, colour and legend label of every floor treatment among the runs."""
    styles = dict(FLOORS)
    traction = sorted({_floor(r) for r in runs} - set(FLOORS))
    for k, floor in enumerate(traction):
        marker, colour = TRACTION_STYLES[k % len(TRACTION_STYLES)]
        styles[floor] = (marker, colour, f"Coulomb wall {floor}")
    return styles


def _runout_figure(runs: list[dict[str, Any]]) -> str:
    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    a = np.geomspace(0.3, 12.0, 200)
    edges = np.array([band(v) for v in a])
    ax.fill_between(a, edges[:, 0], edges[:, 1], color="0.85", label="published band")
    for k, law in enumerate(LAWS):
        # each fit over the range its paper gives it (the band also spans the gaps between)
        on = (a >= law.a_min) & (a <= law.a_max)
        tag = "" if law.verified else " (secondary)"
        ax.plot(
            a[on],
            law.value(a[on]),
            ls=("-", "--")[k // 2],
            color="0.35",
            lw=0.9,
            label=f"{law.source} ({law.branch}): {law.prefactor:g} a^{law.exponent:.3g}{tag}",
        )
    # Balmforth & Kerswell: exponents only (material-dependent prefactors), anchored at a = 1
    for name, (exponent, _) in BALMFORTH_KERSWELL_EXPONENTS.items():
        ax.plot(
            a,
            1.2 * a**exponent,
            ":",
            color="0.55",
            lw=0.8,
            label=f"slope a^{exponent:g} (Balmforth & Kerswell, {name}; shape only)",
        )
    for floor, (marker, colour, label) in _floor_styles(runs).items():
        pts = [
            r
            for r in runs
            if _floor(r) == floor and number(r["parameters"].get("eta_max")) == 1.0e3
        ]
        xs = [number(r["parameters"]["aspect_ratio"]) for r in pts]
        ys = [number(r["metrics"].get("runout_norm")) for r in pts]
        capped = [number(r["metrics"].get("runout_at_end_wall")) == 1.0 for r in pts]
        for x, y, c in zip(xs, ys, capped, strict=True):
            ax.plot(x, y, marker, ms=6, color=colour, mfc="none" if c else colour)
        if pts:
            ax.plot([], [], marker, color=colour, label=f"SPH, {label}")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("aspect ratio a = H0 / L0")
    ax.set_ylabel("(L_inf - L0) / L0")
    ax.legend(fontsize=5.5, loc="lower right")
    ax.set_title(
        "Run-out against aspect ratio (hollow: the front reached the end wall)", fontsize=8
    )
    return svg(fig)


def _profiles_figure(runs: list[dict[str, Any]]) -> str:
    fig, ax = plt.subplots(figsize=(6.5, 2.8))
    drawn = False
    for k, run in enumerate(sorted(runs, key=lambda r: r["parameters"]["aspect_ratio"])):
        prof = load_table(run, "profiles")
        if prof is None or number(run["parameters"].get("eta_max")) != 1.0e3:
            continue
        last = [c for c in prof.columns if c.startswith("y_t")][-1]
        l0 = number(run["metrics"].get("column_length_m"))
        floor = _floor(run)
        ls = {"free_slip": "-", "no_slip": "--"}.get(floor, ":")
        ax.plot(
            prof["x_m"] / l0,
            prof[last] / l0,
            ls,
            color=f"C{k % 10}",
            lw=0.9,
            label=f"a = {run['parameters']['aspect_ratio']:g}, {floor}",
        )
        drawn = True
    if not drawn:
        plt.close(fig)
        return ""
    ax.set_xlabel("x / L0")
    ax.set_ylabel("y / L0")
    ax.legend(fontsize=5.5, ncol=2)
    ax.set_title(
        "Final deposits (solid: free-slip floor, dashed: no-slip, dotted: wall traction)",
        fontsize=8,
    )
    return svg(fig)


def _row(run: dict[str, Any]) -> dict[str, Any]:
    m, p = run["metrics"], run["parameters"]
    lo, hi = number(m.get("runout_band_lo")), number(m.get("runout_band_hi"))
    inside = number(m.get("runout_band_inside"))
    verdict = "n/a" if math.isnan(inside) else ("inside" if inside == 1.0 else "outside")
    return {
        "a": number(p.get("aspect_ratio")),
        "floor": _floor(run),
        "eta_max [Pa s]": number(p.get("eta_max")),
        "dx [m]": run["dx"],
        "run-out (L-L0)/L0": number(m.get("runout_norm")),
        "band": f"{lo:.3g} to {hi:.3g}",
        "verdict": verdict,
        "front at end wall": "yes" if number(m.get("runout_at_end_wall")) == 1.0 else "no",
        "run-out, profile front": number(m.get("runout_profile_norm")),
        "detached grains": number(m.get("detached_grain_fraction")),
        "wall height / H0": number(m.get("final_wall_height_ratio")),
        "same, t = 0": number(m.get("initial_wall_height_ratio")),
        "rest time [s]": number(m.get("rest_time_1pct_peak_s")),
        "residual speed / peak": number(m.get("residual_speed_rel")),
        "status": run["status"],
        "wall s": run["wall_s"],
    }


def section(runs: list[dict[str, Any]]) -> str:
    plain = [r for r in runs if "converge-" not in r["_dir"]]
    if not plain:
        return ""
    note = plain[0].get("reference", {}).get("note", "")
    rows = sorted((_row(r) for r in plain), key=lambda r: (r["floor"], r["eta_max [Pa s]"], r["a"]))
    return "\n".join(
        [
            f"<p>{html.escape(str(note))} The band at each a is the smallest and largest of the "
            "published laws that apply there. The run-out front is the contiguous front of the "
            "grains (a sheet separated from the mass by more than one kernel support is not "
            "its front); the profile front beside it counts such a sheet. The final wall "
            "height is expected to be H0 for small a (the undisturbed top). Rest time: the "
            "first time the largest grain speed falls below 1 % of its peak (a dash: never, "
            "within the run).</p>",
            _runout_figure(plain),
            _profiles_figure(plain),
            table(rows),
        ]
    )
