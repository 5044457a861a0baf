"""Scoring a run of a declarative case: its series, tables, declared metrics and reference.

:func:`evaluate_run` turns what the observers of :class:`cases.declarative.DeclarativeCase`
recorded into the :class:`cases.case.CaseOutput` the schema promises (``cases.schema``, "Tables
and metrics"): the declared ``[[metrics]]`` scored against their reference files or the exact
hydrostatic state, the run-health metrics every run reports, and the tables.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

from cases.case import CaseOutput
from cases.hydrostatic import TankHydrostatics
from cases.metrics import relative_error_stats
from cases.probes import PressureProbes, Runout, Snapshots, SurfaceProfile, WaveGauges, sample_times
from cases.schema import CSV_METRICS, HYDROSTATIC, CaseDefinition, MetricSpec
from solver.simulation import Observer, RunSummary, Scene

# Slack for reference times at the ends of the run, which a unit conversion may put a rounding
# error past, and for matching body-history times to the sample times.
TIME_TOL_S = 1e-9

# A series to score: sample times, model values and, for a probe with an exact field, that
# field sampled with the probe's weights.
Series = tuple[np.ndarray, np.ndarray, np.ndarray | None]


def evaluate_run(
    spec: CaseDefinition,
    params: Mapping[str, Any],
    scene: Scene,
    observers: list[Observer],
    summary: RunSummary,
    exact: TankHydrostatics | None,
) -> CaseOutput:
    """Metrics, tables and reference of a run; ``exact`` is the hydrostatic state of its mass
    in the tank when a metric refers to it (else None)."""
    tables: dict[str, pd.DataFrame] = {}
    series = _observed_series(observers, tables)
    if scene.bodies:
        tables["body_history"], frame = _body_tables(spec, params, scene, summary)
        if spec.body_series:
            tables["body_series"] = frame
        for name, body_series in spec.body_series.items():
            series[name] = (frame["t_s"].to_numpy(), frame[body_series.column].to_numpy(), None)
    notes: list[str] = []
    metrics = {}
    for metric in spec.metrics:
        if metric.series in series:
            metrics[metric.name] = _score(spec, params, metric, *series[metric.series], notes)
        else:
            metrics[metric.name] = math.nan
            notes.append(f"metric {metric.name} is NaN: the run did not reach {metric.series}")
    for name in spec.runouts:
        metrics[f"runout_{name}_final_m"] = (
            float(series[name][1][-1]) if len(series[name][1]) else math.nan
        )
    snaps = next((obs for obs in observers if isinstance(obs, Snapshots)), None)
    if snaps is not None and snaps.frames:
        tables.update(_particle_tables(params, snaps, exact))
    metrics.update(_run_health(spec, params, summary, tables))
    reference = _reference(spec, scene, exact)
    return CaseOutput(metrics=metrics, tables=tables, reference=reference, notes=notes)


def _observed_series(
    observers: list[Observer], tables: dict[str, pd.DataFrame]
) -> dict[str, Series]:
    """The probe and gauge series by name; their frames go into ``tables``."""
    series: dict[str, Series] = {}
    for obs in observers:
        if isinstance(obs, PressureProbes):
            frame = tables["probes"] = obs.frame()
            for name in obs.names:
                ref = frame.get(f"p_ref_{name}_pa")
                series[name] = (
                    frame["t_s"].to_numpy(),
                    frame[f"p_{name}_pa"].to_numpy(),
                    None if ref is None else ref.to_numpy(),
                )
        elif isinstance(obs, WaveGauges):
            frame = tables["gauges"] = obs.frame()
            for name in obs.names:
                series[name] = (frame["t_s"].to_numpy(), frame[f"eta_{name}_m"].to_numpy(), None)
        elif isinstance(obs, SurfaceProfile) and obs.y is not None:
            # a profile is a series over x; where no surface was found it is not scored
            found = np.isfinite(obs.y)
            tables[f"profile_{obs.name}"] = pd.DataFrame({"x_m": obs.x, "y_m": obs.y})
            series[obs.name] = (obs.x[found], obs.y[found], None)
        elif isinstance(obs, Runout):
            t, front = np.array(obs.t), np.array(obs.front)
            series[obs.name] = (t, front, None)
            runouts = tables.setdefault("runouts", pd.DataFrame({"t_s": t}))
            runouts[f"runout_{obs.name}_m"] = front
    return series


def _particle_tables(
    params: Mapping[str, Any], snaps: Snapshots, exact: TankHydrostatics | None
) -> dict[str, pd.DataFrame]:
    """The final particles (with the exact pressure, if any) and the requested snapshots."""
    last = snaps.last().assign(t_s=max(snaps.frames))
    if exact is not None:
        last = last.assign(p_exact_pa=exact.pressure(last[["x_m", "y_m"]].to_numpy()))
    tables = {"particles_final": last}
    if len(params["snapshot_times"]):
        tables["snapshots"] = pd.concat(
            [f.assign(t_s=t) for t, f in sorted(snaps.frames.items())], ignore_index=True
        )
    return tables


def _run_health(
    spec: CaseDefinition,
    params: Mapping[str, Any],
    summary: RunSummary,
    tables: dict[str, pd.DataFrame],
) -> dict[str, float]:
    """The metrics every run reports; the diagnostics table goes into ``tables``."""
    metrics: dict[str, float] = {}
    # a case of bodies alone has no particle mass, density or wall distance to report
    if summary.history:
        tables["diagnostics"] = pd.DataFrame(summary.history)
        if spec.regions:
            h0, h1 = summary.history[0], summary.history[-1]
            metrics["mass_rel_change"] = (h1["mass_kg_m"] - h0["mass_kg_m"]) / h0["mass_kg_m"]
            metrics["max_density_deviation"] = max(
                h["max_density_deviation"] for h in summary.history
            )
    metrics["n_wall_penetrations"] = float(summary.n_penetrated)
    metrics["n_deactivated"] = float(summary.n_deactivated)
    if spec.regions:
        metrics["min_wall_distance_dx"] = summary.min_wall_distance / params["dx"]
    return metrics


def _reference(
    spec: CaseDefinition, scene: Scene, exact: TankHydrostatics | None
) -> dict[str, Any]:
    """What the metrics were measured against: files, bodies, the hydrostatic state."""
    reference: dict[str, Any] = {
        "kind": f"declared in the case file {spec.source.name}",
        "case_file": str(spec.source),
        "probe_points_m": spec.probes,
        "gauge_x_m": spec.gauges,
        "files": {
            name: {
                "file": str(curve.source),
                "provenance": curve.provenance,
                "columns": [curve.x_col, curve.y_col],
                "units": [curve.x_units, curve.y_units],
                "t_range_s": [float(curve.x[0]), float(curve.x[-1])],
            }
            for name, curve in spec.references.items()
        },
    }
    if scene.bodies:
        reference["bodies"] = {
            body.name: {
                "mass_kg_m": body.mass_kg,
                "centroid_m": body.centroid.tolist(),
                "motion": type(body.motion).__name__,
                "mu": body.motion.mu,
            }
            for body in scene.bodies
        }
    if exact is not None:
        probe_xy = np.array(list(spec.probes.values()))
        reference[HYDROSTATIC] = {
            "kind": "exact weakly-compressible hydrostatic state of the particle set's mass "
            f"in {spec.tank_key}, Shepard-sampled like the probes",
            "surface_level_m": exact.surface_level,
            "interface_levels_m": exact.interface_levels,
            "consistent_pa": dict(zip(spec.probes, exact.pressure(probe_xy).tolist(), strict=True)),
        }
    return reference


def _body_tables(
    spec: CaseDefinition, params: Mapping[str, Any], scene: Scene, summary: RunSummary
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Every step of every body (with its name), and the body series at the sample times."""
    names = [b.name for b in spec.bodies]
    columns = ["t_s", *(s.column for s in spec.body_series.values())]
    history = pd.DataFrame(summary.bodies)
    if history.empty:
        return history, pd.DataFrame(columns=columns, dtype=float)
    history.insert(1, "name", [names[int(b)] for b in history["body"]])
    on_grid = _on_grid(history["t"].to_numpy(), sample_times(params["t_end"], params["output_dt"]))
    # every body has a row at every step, so all series share the first body's times
    frame = {"t_s": history["t"][on_grid & (history["body"] == 0)].to_numpy()}
    for body_series in spec.body_series.values():
        b = names.index(body_series.body)
        rows = history[on_grid & (history["body"] == b)]
        frame[body_series.column] = body_series.values(rows, scene.bodies[b].centroid)
    return history, pd.DataFrame(frame, columns=columns)


def _score(
    spec: CaseDefinition,
    params: Mapping[str, Any],
    metric: MetricSpec,
    t: np.ndarray,
    value: np.ndarray,
    sampled_exact: np.ndarray | None,
    notes: list[str],
) -> float:
    """One metric, or NaN with a note when the run does not provide what it needs."""
    t_end = params["t_end"] if metric.t_end is None else metric.t_end
    # The metric functions reject what they cannot score (non-finite model values, an
    # empty window): a run its checks stopped still gets a result, with the reason.
    try:
        if metric.reference == HYDROSTATIC:
            stats = relative_error_stats(t, value, sampled_exact, (metric.t_start, t_end))
            return stats.mean if metric.kind == "relerr_mean" else stats.max
        x, y = _reference_window(spec, metric, t, t_end, notes)
        return CSV_METRICS[metric.kind](np.interp(x, t, value), y)
    except ValueError as err:
        notes.append(f"metric {metric.name} is NaN: {err}")
        return math.nan


def _reference_window(
    spec: CaseDefinition, metric: MetricSpec, t: np.ndarray, t_end: float, notes: list[str]
) -> tuple[np.ndarray, np.ndarray]:
    """The reference points inside the metric's window and the run's series span (a note
    when the reference reaches beyond the run); ValueError with fewer than two."""
    curve = spec.references[metric.reference]
    reached = (float(t[0]), float(t[-1])) if len(t) else (0.0, 0.0)
    lo = max(metric.t_start, reached[0]) - TIME_TOL_S
    hi = min(t_end, reached[1]) + TIME_TOL_S
    inside = (curve.x >= lo) & (curve.x <= hi)
    span = f"references.{metric.reference} spans t in [{curve.x[0]:g}, {curve.x[-1]:g}] s"
    run = f"the run's series [{reached[0]:g}, {reached[1]:g}] s"
    if np.count_nonzero(inside) < 2:
        raise ValueError(f"{span}, {run}: fewer than two reference times in the window")
    # reference times the declared window asks for (to its end, or the reference's without
    # one) that the run does not reach
    asked_end = math.inf if metric.t_end is None else metric.t_end
    outside = (curve.x >= metric.t_start - TIME_TOL_S) & (curve.x <= asked_end) & ~inside
    if outside.any():
        notes.append(
            f"metric {metric.name} is scored over t in [{curve.x[inside][0]:g}, "
            f"{curve.x[inside][-1]:g}] s only: {span}, {run}"
        )
    return curve.x[inside], curve.y[inside]


def _on_grid(t: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Times that are sample times (to TIME_TOL_S): the loop lands its steps on them exactly."""
    k = np.searchsorted(grid, t)
    below = grid[np.clip(k - 1, 0, len(grid) - 1)]
    above = grid[np.clip(k, 0, len(grid) - 1)]
    return np.minimum(np.abs(t - below), np.abs(t - above)) <= TIME_TOL_S
