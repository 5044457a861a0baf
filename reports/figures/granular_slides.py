"""Granular slides: profiles against the digitised data, fields, gauges and the NRMSE table.

Analogues of paper Figs. 10-11 (Tajnesaei profiles and viscosity), 13-16 (Grilli profiles, the
resolution study, fields), 18-20 (Viroulet profiles, velocity fields, gauges). Where no data exist
the section says so and shows our curves only.
"""

from __future__ import annotations

import html
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from cases.catalogue.granular_slides import compare_profiles
from cases.references import ReferenceDataError, grilli_profiles
from cases.registry import get_case
from reports.figures.common import load_table, number, svg, table

# Paper Table (Qi et al. 2022, §4.4): NRMSE of the Grilli profiles at 0.17 s and 0.47 s.
PAPER_GRILLI_NRMSE = {
    "present model (paper)": (0.069, 0.088),
    "Herschel-Bulkley VOF": (0.083, 0.121),
    "mu(I) VOF (Tajnesaei et al. 2018)": (0.073, 0.092),
    "Newtonian (Grilli et al. 2017)": (0.089, 0.157),
}


def _profile_figure(run: dict[str, Any], shift: float) -> str:
    prof = load_table(run, "profiles")
    if prof is None:
        return "<p><em>no profiles recorded</em></p>"
    refs: dict[str, Any] = {}
    if run["case"] == "grilli-submerged":
        try:
            refs = grilli_profiles()
        except ReferenceDataError:
            refs = {}
    cols = [c for c in prof.columns if c.startswith("y_t")]
    fig, ax = plt.subplots(figsize=(7.0, 3.2))
    ax.plot(prof["x_m"], prof["bed_m"], "k-", lw=1.0, label="bed")
    k = 0
    for c in cols:
        t_model = float(c[3:-2])
        t_exp = round(t_model - shift, 10)
        label_ref = f"{t_exp:g}"
        if refs and label_ref not in refs:
            continue
        ax.plot(prof["x_m"], prof[c], "-", lw=1.1, color=f"C{k}", label=f"SPH t = {t_model:g} s")
        if label_ref in refs:
            ax.plot(refs[label_ref].x, refs[label_ref].y, "o", ms=2.5, color=f"C{k}")
        variant = f"{label_ref}_sedInterFoam"
        if variant in refs:
            ax.plot(refs[variant].x, refs[variant].y, "x", ms=2.5, color=f"C{k}")
        k += 1
    ax.set_xlabel("x [m] (gate at 0)")
    ax.set_ylabel("y [m]")
    ax.legend(fontsize=6, ncol=2)
    what = "dots/crosses: digitised data (source A/B)" if refs else "no digitised data"
    ax.set_title(
        f"{run['case']} dx = {run['dx']:g} m, model time shift {shift:g} s ({what})", fontsize=8
    )
    return svg(fig)


def _field_figure(run: dict[str, Any]) -> str:
    # a recorded run (reports.recorded) keeps no particle snapshots: draw only what exists
    frames = {
        k: f
        for k in sorted(run.get("files", {}))
        if k.startswith("particles_t") and (f := load_table(run, k)) is not None
    }
    if not frames:
        return ""
    fig, axes = plt.subplots(len(frames), 2, figsize=(9.0, 1.9 * len(frames)), squeeze=False)
    for row, (name, f) in enumerate(frames.items()):
        grains = f["phase"] == 1
        speed = np.hypot(f["u_m_s"], f["v_m_s"])
        a, b = axes[row]
        sc = a.scatter(f["x_m"], f["y_m"], c=speed, s=1.0, cmap="viridis", lw=0, rasterized=True)
        fig.colorbar(sc, ax=a, label="|u| [m/s]")
        eta = np.log10(np.maximum(f["eta_pa_s"][grains], 1e-3))
        sc = b.scatter(
            f["x_m"][grains], f["y_m"][grains], c=eta, s=1.5, cmap="magma", lw=0, rasterized=True
        )
        fig.colorbar(sc, ax=b, label="log10 eta [Pa s]")
        for ax in (a, b):
            ax.set_aspect("equal")
            ax.set_title(name.replace("particles_", ""), fontsize=7)
            ax.tick_params(labelsize=6)
    return svg(fig)


def _gauges_figure(run: dict[str, Any]) -> str:
    g = load_table(run, "gauges")
    if g is None or len(g) < 2:
        return ""
    fig, ax = plt.subplots(figsize=(6.0, 2.6))
    for c in g.columns[1:]:
        ax.plot(g["t_s"], g[c], lw=0.9, label=c.replace("eta_", "").replace("_m", ""))
    ax.set_xlabel("model time [s]")
    ax.set_ylabel("eta [m]")
    ax.legend(fontsize=6)
    ax.set_title(f"{run['case']}: free-surface elevation at the gauges (no gauge data)", fontsize=8)
    return svg(fig)


def _extent_figure(run: dict[str, Any]) -> str:
    e = load_table(run, "slide_extent")
    if e is None or len(e) < 2:
        return ""
    fig, ax = plt.subplots(figsize=(5.0, 2.6))
    ax.plot(e["t_s"], e["front_x_m"], label="front")
    ax.plot(e["t_s"], e["tail_x_m"], label="tail")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("x [m]")
    ax.legend(fontsize=7)
    ax.set_title(f"{run['case']}: front and tail of the grains", fontsize=8)
    return svg(fig)


def _shape_table(run: dict[str, Any]) -> str:
    """The definition-robust errors first (front and curve distance in mm), then the four NRMSE
    normalisations, per digitised time; recomputed from the run's profiles, so runs recorded
    before these metrics existed are scored the same way."""
    prof = load_table(run, "profiles")
    try:
        refs = grilli_profiles()
    except ReferenceDataError:
        return ""
    if prof is None:
        return ""
    params = dict(run["parameters"])
    # recorded before the threshold was a parameter: its default, one grain diameter
    params.setdefault("front_min_thickness", params["d_s"])
    surfaces = {float(c[3:-2]): prof[c].to_numpy() for c in prof.columns if c.startswith("y_t")}
    case = get_case(run["case"])
    _, rows, _ = compare_profiles(
        prof["x_m"].to_numpy(), surfaces, refs, params, bed=case.bed(params)
    )
    out = []
    for r in rows:
        label = f"{r['reference']}" + (f" (+{r['shift_s']:g} s)" if r["shift_s"] else "")
        out.append(
            {
                "data at t [s]": label,
                "front error [mm]": 1e3 * r["front_err_m"],
                "curve distance [mm]": 1e3 * r["curve_dist_m"],
                "area ratio": r["area_ratio"],
                "centroid error [mm]": 1e3 * r["centroid_err_m"],
                "max thickness error [mm]": 1e3 * r["max_thickness_err_m"],
                "RMSE / y-range": r["nrmse_range"],
                "RMSE / y-max": r["nrmse_max"],
                "RMSE / x-range": r["nrmse_xrange"],
                "curve distance / y-range": r["curve_nrmse_range"],
                "note": "floor: the initial state" if r["t_model_s"] == 0.0 else "",
            }
        )
    return (
        f"<p>Shape of the slide against the data (dx = {run['dx']:g} m, {run['variant']}). "
        "The paper does not state how its NRMSE is normalised, so the four readings stand side "
        "by side; the front error (model minus data, negative: the model lags, front = where "
        f"the slide is at least {1e3 * params['front_min_thickness']:g} mm thick) and the curve "
        "distance are lengths that do not depend on that choice. The t = 0 row scores the "
        "initial state against the digitised one: it is the floor of the comparison.</p>"
        + table(out)
    )


def _nrmse_table(runs: list[dict[str, Any]]) -> str:
    rows = []
    paper = PAPER_GRILLI_NRMSE["present model (paper)"]
    for name, (a, b) in PAPER_GRILLI_NRMSE.items():
        rows.append(
            {"model": name, "0.17 s": a, "0.47 s": b, "wall s": "", "dx": "", "verdict": ""}
        )
    for r in runs:
        m = r["metrics"]
        for shift in ("", "_shift0.12"):
            ours = [number(m.get(f"nrmse_range_t{t}{shift}")) for t in ("0.17", "0.47")]
            # against the paper's values, with the margin (paper - ours; negative: missed)
            verdict = ", ".join(
                f"{'pass' if v <= p else 'fail'} at {t} s (margin {p - v:+.3f})"
                for t, v, p in zip(("0.17", "0.47"), ours, paper, strict=True)
                if v == v
            )
            rows.append(
                {
                    "model": f"this suite ({r['variant']}{', +0.12 s' if shift else ''})",
                    "0.17 s": ours[0],
                    "0.47 s": ours[1],
                    "wall s": r["wall_s"],
                    "dx": r["dx"],
                    "verdict": verdict or "n/a",
                }
            )
    return table(rows)


# The model-form table (issue 16): per form, the shape errors and the four NRMSE readings at
# the two times of the paper's comparison.
FORM_TIMES = ("0.17", "0.47")
FORM_COLUMNS = {
    "front error [mm]": ("front_err_m", 1e3),
    "area ratio": ("area_ratio", 1.0),
    "curve distance [mm]": ("curve_dist_m", 1e3),
    "RMSE / y-range": ("nrmse_range", 1.0),
    "RMSE / y-max": ("nrmse_max", 1.0),
    "RMSE / x-range": ("nrmse_xrange", 1.0),
    "curve distance / y-range": ("curve_nrmse_range", 1.0),
}
PAPER_FORM_ROWS = {
    "present model (paper)": "mu(I) SPH, Qi et al. 2022",
    "Herschel-Bulkley VOF": "Tajnesaei et al. [8]",
    "mu(I) VOF (Tajnesaei et al. 2018)": "Tajnesaei et al. [8]",
    "Newtonian (Grilli et al. 2017)": "Grilli et al. [99]",
}


# Variant items that pick the model form: the rheology, the Newtonian viscosity (eta_N = 1e-3
# Pa s is the bound of no contact friction) and the dilatancy law with its packing.
FORM_SETTINGS = ("rheology=", "eta_newtonian=", "dilatancy", "phi_0=")


def model_form(run: dict[str, Any]) -> str | None:
    """The run's model form: its rheology (the Newtonian one with its eta_N), with the
    dilatancy law (solver.dilatancy) and its initial packing where that is on; None for a run
    that names no rheology."""
    params = run.get("parameters", {})
    form = params.get("rheology")
    if form == "newtonian":
        return f"newtonian (eta_N = {float(params['eta_newtonian']):.3g} Pa s)"
    if form is None or not params.get("dilatancy"):
        return form
    pore = "" if params.get("dilatancy_pore", True) else ", friction only"
    return f"{form} + dilatancy (phi_0 = {float(params['phi_0']):.3g}{pore})"


def rheology_form_groups(runs: list[dict[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    """Runs that differ only in their model form (:func:`model_form`), grouped by the rest of
    their variant (the FORM_SETTINGS items taken out of it): groups of at least two forms."""
    groups: dict[str, dict[str, dict[str, Any]]] = {}
    for r in runs:
        form = model_form(r)
        if form is None:
            continue
        rest = [p for p in str(r["variant"]).split(",") if not p.startswith(FORM_SETTINGS)]
        groups.setdefault(",".join(rest) or "default", {})[form] = r
    return {k: list(v.values()) for k, v in groups.items() if len(v) >= 2}


def _form_rows(runs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    for name, source in PAPER_FORM_ROWS.items():
        a, b = PAPER_GRILLI_NRMSE[name]
        rows.append(
            {"form": f"{name} ({source})", "paper NRMSE 0.17 s": a, "paper NRMSE 0.47 s": b}
        )
    for r in sorted(runs, key=lambda r: str(model_form(r))):
        m = r["metrics"]
        row: dict[str, Any] = {"form": f"this suite: {model_form(r)}"}
        for t in FORM_TIMES:
            for col, (key, scale) in FORM_COLUMNS.items():
                row[f"{col} {t} s"] = scale * number(m.get(f"{key}_t{t}"))
        row["status"] = r["status"]
        row["wall s"] = r["wall_s"]
        rows.append(row)
    return rows


def _form_profiles_figure(runs: list[dict[str, Any]]) -> str:
    """Each form's surface on the digitised data at the two times (no time shift)."""
    try:
        refs = grilli_profiles()
    except ReferenceDataError:
        return ""
    fig, axes = plt.subplots(1, len(FORM_TIMES), figsize=(10.0, 3.0), squeeze=False)
    for ax, t in zip(axes[0], FORM_TIMES, strict=True):
        for k, r in enumerate(sorted(runs, key=lambda r: str(model_form(r)))):
            prof = load_table(r, "profiles")
            if prof is None or f"y_t{t}_m" not in prof:
                continue
            if k == 0:
                ax.plot(prof["x_m"], prof["bed_m"], "k-", lw=0.8, label="bed")
            ax.plot(
                prof["x_m"],
                prof[f"y_t{t}_m"],
                lw=1.0,
                color=f"C{k}",
                label=str(model_form(r)),
            )
        if t in refs:
            ax.plot(refs[t].x, refs[t].y, "ko", ms=2.5, mfc="none", label="data")
            # the slide's neighbourhood: the data's x-range and a front's overshoot beyond it
            span = float(np.ptp(refs[t].x))
            ax.set_xlim(float(refs[t].x.min()) - 0.3 * span, float(refs[t].x.max()) + 0.5 * span)
        ax.set_title(f"t = {t} s", fontsize=8)
        ax.set_xlabel("x [m] (gate at 0)")
        ax.tick_params(labelsize=6)
    axes[0][0].set_ylabel("y [m]")
    axes[0][0].legend(fontsize=6)
    return svg(fig)


def _model_form_section(runs: list[dict[str, Any]]) -> str:
    """The model-form table (one row per rheology form, beside the paper's four rows) and the
    forms' profiles on the data, for each group of runs that differ only in the form."""
    parts = []
    for rest, group in sorted(rheology_form_groups(runs).items()):
        dx = sorted({r["dx"] for r in group})
        parts.append(
            f"<p>Model forms of the granular rheology ({html.escape(rest)}, dx = "
            f"{', '.join(f'{d:g}' for d in dx)} m; solver.rheology_forms gives each law and its "
            "source, solver.dilatancy the dilatancy law; the Herschel-Bulkley and Newtonian "
            "constants are reduced from the case's "
            "mu(I), cases.catalogue.granular_slides.rheology_reduction, since the paper gives "
            "no values for [8] and [99]). Front error: model minus data (negative: the model "
            "lags); the front is read on profile lines dx/2 apart, so it steps by dx/2. The "
            "paper's NRMSE normalisation is unstated: all four readings stand beside its values "
            "(the paper's at dx = 4 mm). Wall times are those of the run's machine and load.</p>"
        )
        rows = _form_rows(group)
        columns = list(dict.fromkeys(k for r in rows for k in r))
        parts.append(table(rows, columns))
        parts.append(_form_profiles_figure(group))
    return "\n".join(parts)


def _sensitivity_table(runs: list[dict[str, Any]]) -> str:
    """NRMSE of every run of the tier against the tier's default run (SPEC §5.4 sensitivities)."""
    base = next((r for r in runs if r["variant"] == "default"), None)
    if base is None or len(runs) < 2:
        return ""
    keys = (
        "nrmse_range_t0.17",
        "nrmse_range_t0.47",
        "nrmse_range_t0.17_shift0.12",
        "nrmse_range_t0.47_shift0.12",
    )
    rows = []
    for r in sorted(runs, key=lambda r: (r["variant"] != "default", r["variant"])):
        row: dict[str, Any] = {"parameters": r["variant"], "status": r["status"]}
        for k in keys:
            v = number(r["metrics"].get(k))
            row[k.replace("nrmse_range_", "")] = v
            if r is not base:
                row[f"d {k.replace('nrmse_range_', '')}"] = v - number(base["metrics"].get(k))
        row["wall s"] = r["wall_s"]
        rows.append(row)
    cols = list(rows[-1])
    return "<p>Sensitivity of the NRMSE (range-normalised) to one parameter at a time:</p>" + table(
        rows, cols
    )


def section(runs: list[dict[str, Any]]) -> str:
    """Profiles, fields, gauges and (Grilli) the NRMSE table of every plain run of a tier."""
    plain = [r for r in runs if "converge-" not in r["_dir"]]
    parts = []
    shown = [r for r in plain if r["variant"] == "default"] or plain[:1]
    for run in shown:
        ref = run.get("reference", {})
        parts.append(
            f"<h4>{html.escape(run['variant'])} ({html.escape(run['status'])}, "
            f"{run['n_particles']} particles, {run['wall_s']:.0f} s)</h4>"
            f"<p>{html.escape(str(ref.get('note', '')))}</p>"
        )
        shift = float(run.get("parameters", {}).get("time_shift", 0.0))
        parts.append(_profile_figure(run, 0.0))
        if shift:
            parts.append(_profile_figure(run, shift))
        parts.append(_extent_figure(run))
        parts.append(_gauges_figure(run))
        parts.append(_field_figure(run))
        if run["case"] == "grilli-submerged":
            parts.append(_shape_table(run))
        else:
            errors = load_table(run, "profile_errors")
            if errors is not None:
                parts.append(table(errors.to_dict("records")))
    if plain and plain[0]["case"] == "grilli-submerged":
        parts.append("<p>NRMSE (range-normalised) beside the paper's reported values:</p>")
        parts.append(_nrmse_table(shown))
        parts.append(_sensitivity_table(plain))
        parts.append(_model_form_section(plain))
    return "\n".join(parts)
