"""Accuracy against cost: one case over a grid of numerical options and resolutions.

``landslide-vv trade CASE --dx D1 D2 --grid eta_max=1e2,1e3,1e4 --grid
viscous_integrator=explicit,rkl2`` runs every point through the executor (cached by input
hash, in the same folders as ``landslide-vv run``), then records for each point its cost (wall time,
wall time per simulated second, particle-steps, the time-step limiter that dominated) and its
error: the case's own error metrics against data, and, where the case writes slide profiles, the
profile error against a reference point of the same study (the finest dx with the reference
options), which is the only error a case without data has. The study is written atomically to
``trade.json`` in ``<runs>/<case>/trade-<tier>/<name>/`` for the report.
"""

from __future__ import annotations

import itertools
import json
import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from cases.case import Case, CaseError
from cases.executor import execute
from cases.harness import DEFAULT_RUNS, recorded_result, stale_result, write_json_atomic
from cases.metrics import nrmse_range
from cases.plan import DEFAULT_OPTIONS, TRADE, RunOptions, RunRequest, plain_run, study_dir
from cases.stability import grid_points


def profile_difference(
    run: pd.DataFrame, ref: pd.DataFrame, *, slide_eps_m: float = 1e-6
) -> dict[str, float]:
    """NRMSE (range-normalised) of the slide surface of ``run`` against ``ref`` at each time
    both recorded (``profiles.csv`` tables: ``x_m``, ``bed_m``, ``y_t<T>_m``).

    Compared on the reference's x samples (the run's profile linearly interpolated) where either
    surface stands above the bed, so the bare bed far from the slide does not dilute the error.
    Named ``profile_nrmse_vs_ref_t<T>``; empty where either table is not a slide-profile table
    (a channel's velocity profiles: its error against the exact solution is the case's own).
    """
    if "bed_m" not in ref.columns or "x_m" not in run.columns:
        return {}
    x_ref = ref["x_m"].to_numpy()
    bed = ref["bed_m"].to_numpy()
    x_run = run["x_m"].to_numpy()
    out: dict[str, float] = {}
    for col in ref.columns:
        if not (col.startswith("y_t") and col in run.columns):
            continue
        y_ref = ref[col].to_numpy()
        y_run = np.interp(x_ref, x_run, run[col].to_numpy())
        slide = (y_ref - bed > slide_eps_m) | (y_run - bed > slide_eps_m)
        if np.count_nonzero(slide) < 2 or np.ptp(y_ref[slide]) == 0.0:
            continue
        out[f"profile_nrmse_vs_ref_{col[2:-2]}"] = nrmse_range(y_run[slide], y_ref[slide])
    return out


def _matches(point: Mapping[str, str], reference: Mapping[str, str]) -> bool:
    return all(point.get(k) == v for k, v in reference.items())


def resolution_orders(chain: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Observed order of the slide profile under refinement from three or more runs that differ
    only in dx (coarse to fine): the profile NRMSE between successive resolutions, e_k =
    |p(dx_k) - p(dx_k+1)|, and the order log(e_k / e_k+1) / log(dx_k / dx_k+1) at every time
    all runs recorded (the three-grid estimate; it needs no exact solution)."""
    runs = [p for p in chain if p["status"] == "ok"]
    if len(runs) < 3:
        return {}
    frames = [pd.read_csv(Path(p["run_dir"]) / "profiles.csv") for p in runs]
    dxs = [p["dx"] for p in runs]
    diffs = [profile_difference(c, f) for c, f in zip(frames, frames[1:], strict=False)]
    common = sorted(set.intersection(*(set(d) for d in diffs)))
    out: dict[str, Any] = {"dx": dxs, "differences": {}, "orders": {}}
    for name in common:
        e = [d[name] for d in diffs]
        t = name.removeprefix("profile_nrmse_vs_ref_")
        out["differences"][t] = e
        out["orders"][t] = [
            math.log(a / b) / math.log(h1 / h2) if a > 0 and b > 0 else math.nan
            for a, b, h1, h2 in zip(e, e[1:], dxs[1:], dxs[2:], strict=False)
        ]
    return out


@dataclass(frozen=True)
class TradePoint:
    """One planned point of a trade study: its dx, grid point and run."""

    dx: float
    combo: dict[str, str]
    request: RunRequest


def plan_trade(
    case: Case,
    grid: Mapping[str, Sequence[str]],
    dxs: Sequence[float],
    *,
    tier: str,
    sets: Mapping[str, str],
    reference: Mapping[str, str] | None,
    runs_dir: Path,
) -> list[TradePoint]:
    """Every (dx, grid point), finest dx last, each in the folder ``landslide-vv run`` would
    write it to; bad input raises CaseError before any run."""
    if not dxs:
        raise CaseError("a trade study needs at least one --dx")
    if any(not (d > 0.0 and math.isfinite(d)) for d in dxs):
        raise CaseError(f"every dx must be a positive length in metres, got {list(dxs)}")
    combos = [c for c, _ in grid_points(case, grid, tier, sets)]
    if reference and not any(_matches(c, reference) for c in combos):
        raise CaseError(f"reference {dict(reference)} is not a point of the grid {dict(grid)}")
    return [
        TradePoint(dx, combo, plain_run(case, tier, runs_dir, sets={**sets, **combo}, dx=dx))
        for dx, combo in itertools.product(sorted(dxs, reverse=True), combos)
    ]


def trade_study(
    case: Case,
    grid: Mapping[str, Sequence[str]],
    dxs: Sequence[float],
    *,
    tier: str,
    sets: Mapping[str, str] | None = None,
    reference: Mapping[str, str] | None = None,
    runs_dir: str | Path = DEFAULT_RUNS,
    name: str = "default",
    options: RunOptions = DEFAULT_OPTIONS,
    run_missing: bool = True,
) -> dict[str, Any]:
    """Run every (dx, grid point) and return (and write) the study.

    ``reference`` selects, at the smallest dx, the point every profile is compared with (keys
    of ``grid`` with one value each); ``None`` means no profile comparison. With
    ``run_missing=False`` only points already recorded (same input hash) enter the study, the
    others are listed as ``not-run``: a costly point can be left out and said so.
    """
    base = {k: str(v) for k, v in (sets or {}).items()}
    runs_dir = Path(runs_dir)
    plan = plan_trade(case, grid, dxs, tier=tier, sets=base, reference=reference, runs_dir=runs_dir)

    def announce(k: int, _: Mapping[str, Any]) -> None:
        if options.progress:
            print(
                f"[trade {k + 1}/{len(plan)}] dx={plan[k].dx:g} {plan[k].combo}",
                file=sys.stderr,
                flush=True,
            )

    if run_missing:
        results: list[Mapping[str, Any] | None] = list(
            execute([p.request for p in plan], options, done=announce)
        )
    else:
        results = [recorded_result(case, p.request.params(), p.request.out) for p in plan]
    points = [
        _point(p, result, case.spec.trade_metrics) for p, result in zip(plan, results, strict=True)
    ]
    ref_point = _compare_with_reference(points, reference, min(dxs)) if reference else None
    resolution = {}
    if reference:
        chain = sorted(
            (p for p in points if _matches(p["params"], reference)), key=lambda p: -p["dx"]
        )
        resolution = resolution_orders(chain)
    study = {
        "case": case.name,
        "tier": tier,
        "name": name,
        "grid": {k: list(v) for k, v in grid.items()},
        "dx": sorted(dxs, reverse=True),
        "sets": base,
        "reference": {"dx": min(dxs), **reference} if reference else None,
        "reference_run_dir": ref_point["run_dir"] if ref_point else None,
        "points": points,
        "resolution": resolution,
    }
    write_json_atomic(trade_dir(runs_dir, case.name, tier, name) / "trade.json", study)
    return study


def _compare_with_reference(
    points: Sequence[dict[str, Any]], reference: Mapping[str, str], finest: float
) -> dict[str, Any]:
    """Add every point's profile error against the reference point (the ``reference``
    options at the finest dx) to its metrics; returns the reference point."""
    ref_point = next(p for p in points if p["dx"] == finest and _matches(p["params"], reference))
    ref_profiles = Path(ref_point["run_dir"]) / "profiles.csv"
    if ref_point["status"] == "ok" and ref_profiles.exists():
        ref_frame = pd.read_csv(ref_profiles)
        for p in points:
            path = Path(p["run_dir"]) / "profiles.csv"
            if p is not ref_point and p["status"] != "not-run" and path.exists():
                p["metrics"].update(profile_difference(pd.read_csv(path), ref_frame))
    return ref_point


def _point(
    planned: TradePoint, result: Mapping[str, Any] | None, metrics: Sequence[str]
) -> dict[str, Any]:
    """One point of the study: its cost and errors, or ``not-run`` where ``result`` is None."""
    r = result or {}
    t_reached = float(r.get("t_reached") or 0.0)
    limiters = r.get("dt_limiters") or {}
    wall = r.get("wall_s", math.nan)
    out = planned.request.out
    point = {
        "dx": planned.dx,
        "params": dict(planned.combo),
        "run_dir": str(out),
        "status": r.get("status", "not-run"),
        "n_particles": r.get("n_particles", 0),
        "n_steps": r.get("n_steps", 0),
        "t_end": planned.request.params()["t_end"],
        "t_reached": t_reached,
        "wall_s": wall,
        "wall_s_per_simulated_s": wall / t_reached if t_reached else math.nan,
        "particle_steps": r.get("particle_steps", 0.0),
        "dominant_limiter": max(limiters, key=limiters.get) if limiters else "",
        "metrics": {m: r["metrics"].get(m) for m in metrics} if result else {},
        "solver_fingerprint": r.get("solver_fingerprint", ""),
        "git_commit": r.get("git_commit", ""),
    }
    if result is None and (
        stale := stale_result(planned.request.case, planned.request.params(), out)
    ):
        # a run of other inputs is not this point: say so rather than use or hide it
        old, changed = stale
        point["note"] = (
            f"recorded at commit {str(old.get('git_commit', 'unknown'))[:10]} "
            f"({str(old.get('started_utc', '?'))[:10]}) with other inputs "
            f"({', '.join(changed)} changed); not used"
        )
    return point


def trade_dir(runs_dir: str | Path, case_name: str, tier: str, name: str = "default") -> Path:
    """``RUNS/<case>/trade-<tier>/<name>``: the folder of a study's ``trade.json``."""
    return study_dir(runs_dir, case_name, TRADE, tier) / name


def load_studies(runs_dir: str | Path) -> list[dict[str, Any]]:
    """Every ``trade.json`` below ``runs_dir``."""
    return [json.loads(p.read_text()) for p in sorted(Path(runs_dir).rglob("trade.json"))]


def format_study(study: Mapping[str, Any]) -> str:
    """Terminal table: one row per point, cost and errors."""
    names = sorted({m for p in study["points"] for m in p["metrics"]})
    lines = [f"{study['case']} [{study['tier']}] trade study {study['name']!r}"]
    head = f"{'dx':>7} {'point':40s} {'status':9s} {'wall s':>8} {'s/sim s':>8}"
    lines.append(head + "".join(f" {m[-22:]:>22s}" for m in names))
    for p in study["points"]:
        label = ", ".join(f"{k}={v}" for k, v in p["params"].items())
        errs = "".join(
            f" {p['metrics'][m]:22.4g}"
            if isinstance(p["metrics"].get(m), int | float)
            else f" {'-':>22s}"
            for m in names
        )
        lines.append(
            f"{p['dx']:7.4g} {label[:40]:40s} {p['status']:9s} {p['wall_s']:8.1f} "
            f"{p['wall_s_per_simulated_s']:8.1f}{errs}"
        )
    lines += [
        f"  dx={p['dx']:g} {', '.join(f'{k}={v}' for k, v in p['params'].items())}: {p['note']}"
        for p in study["points"]
        if p.get("note")
    ]
    return "\n".join(lines)
