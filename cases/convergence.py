"""Convergence studies: a case at several resolutions, observed orders and cost.

``landslide-vv converge CASE --dx D1 D2 D3`` runs each resolution (at the case's h/dx, or at the
h/dx that the study's ``h_exponent`` gives there) through the harness (cached
by input hash), fits the observed order of every convergence metric of the case (least squares
on log error against log dx, and pairwise orders), and records error, order, wall time,
particle count and steps in ``converge.json`` beside the runs.

Every convergence metric of a case declares its expected band of observed orders
(``spec.convergence.expected_order`` of the case: min, max and the derivation). A study
passes a metric when the fitted order lies in the band and the finest-pair order is no more
than ``FINEST_PAIR_SLACK`` below its minimum; ``landslide-vv check`` fails on a study that does not
(:func:`cases.gate.convergence_rows`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cases.case import Case, CaseError, check_h_exponent
from cases.executor import execute
from cases.harness import variant_tag, write_json_atomic
from cases.metrics import observed_order
from cases.plan import CONVERGE, DEFAULT_OPTIONS, RunOptions, RunRequest, study_dir

# How far the finest-pair order may fall below the band's minimum before the study fails: the
# pairwise order of a three-grid study carries the noise of two errors, which at the errors
# measured here (1e-3 to 1e-2, smooth in dx) moves it by up to about 0.3 between neighbouring
# studies.
FINEST_PAIR_SLACK = 0.3


def band_verdict(
    order: float | None, pairwise: Sequence[float], band: tuple[float, float]
) -> tuple[str, str]:
    """("pass" | "fail", reason) of an observed order against its expected band (lo, hi)."""
    lo, hi = band
    if order is None or not math.isfinite(order):
        return "fail", "no observed order (fewer than two finite positive errors)"
    if not lo <= order <= hi:
        return "fail", f"order {order:.2f} outside the expected band [{lo:g}, {hi:g}]"
    if pairwise and pairwise[-1] < lo - FINEST_PAIR_SLACK:
        return "fail", (
            f"finest-pair order {pairwise[-1]:.2f} is more than {FINEST_PAIR_SLACK:g} below "
            f"the band minimum {lo:g}"
        )
    return "pass", f"order {order:.2f} in [{lo:g}, {hi:g}]"


@dataclass(frozen=True)
class ConvergencePlan:
    """The runs of one convergence study and the folder its ``converge.json`` goes to."""

    folder: Path
    variant: str
    dxs: tuple[float, ...]  # coarsest first
    requests: tuple[RunRequest, ...]
    h_exponent: float = 1.0


def plan_convergence(
    case: Case,
    dxs: Sequence[float],
    *,
    tier: str,
    runs_dir: Path,
    sets: Mapping[str, str] | None = None,
    variant: str | None = None,
    h_exponent: float | None = None,
) -> ConvergencePlan:
    """One run per distinct dx, in ``RUNS/<case>/converge-<tier>/<variant tag>/dx=<dx>``.

    ``h_exponent`` replaces the study's own (:class:`cases.case.ConvergenceStudy`); such a
    study goes to a folder of its own, ``<variant tag>,h_exponent=<q>``, and the gate, which
    judges the declared study, leaves it out.
    """
    if len(dxs) < 2:
        raise CaseError("a convergence study needs at least two resolutions (--dx D1 D2 ...)")
    if not case.spec.convergence.metrics:
        raise CaseError(f"case {case.name!r} declares no convergence metrics")
    ordered = tuple(sorted({float(d) for d in dxs}, reverse=True))
    base = case.resolve(tier, variant=variant, sets=sets)
    tag = variant_tag(case, base, tier)
    declared = case.spec.convergence.h_exponent
    q = declared if h_exponent is None else check_h_exponent(float(h_exponent))
    name = tag if (sets or variant) else "default"
    folder = study_dir(runs_dir, case.name, CONVERGE, tier) / (
        name if q == declared else f"{name},h_exponent={q:g}"
    )
    requests = tuple(
        RunRequest.of(
            case,
            tier,
            folder / f"dx={dx:g}",
            sets=sets_at(case, base, q, ordered[0], dx, sets),
            dx=dx,
            variant=variant,
        )
        for dx in ordered
    )
    return ConvergencePlan(folder, tag, ordered, requests, q)


def sets_at(
    case: Case,
    base: Mapping[str, Any],
    q: float,
    dx0: float,
    dx: float,
    sets: Mapping[str, str] | None,
) -> Mapping[str, str] | None:
    """The ``--set`` values of the study's run at ``dx``: ``sets``, plus the h/dx that
    ``h ~ dx^q`` gives there (:class:`cases.case.ConvergenceStudy`) when h does not follow dx
    at a fixed ratio (q < 1)."""
    if q == 1.0:
        return sets
    if "h_over_dx" not in base:
        raise CaseError(
            f"case {case.name!r} refines h as dx^{q:g} but has no h_over_dx parameter to set"
        )
    h_over_dx = float(base["h_over_dx"]) * (dx0 / dx) ** (1.0 - q)
    return {**(sets or {}), "h_over_dx": f"{h_over_dx:.6g}"}


def converge(
    case: Case,
    dxs: Sequence[float],
    *,
    tier: str,
    runs_dir: Path,
    sets: Mapping[str, str] | None = None,
    variant: str | None = None,
    options: RunOptions = DEFAULT_OPTIONS,
    h_exponent: float | None = None,
) -> dict[str, Any]:
    """Run ``case`` at each dx and return (and write) the study (``h_exponent``: as
    :func:`plan_convergence`)."""
    plan = plan_convergence(
        case, dxs, tier=tier, runs_dir=runs_dir, sets=sets, variant=variant, h_exponent=h_exponent
    )
    return run_study(case, plan, tier=tier, options=options)


def run_study(
    case: Case, plan: ConvergencePlan, *, tier: str, options: RunOptions = DEFAULT_OPTIONS
) -> dict[str, Any]:
    """Run the study ``plan`` of ``case`` and return (and write) its ``converge.json``."""
    runs = execute(plan.requests, options)
    metrics = case.spec.convergence.metrics
    orders = _orders(case, plan.dxs, runs)
    study = {
        "case": case.name,
        "tier": tier,
        "variant": plan.variant,
        "h_over_dx": runs[0]["parameters"].get("h_over_dx", 2.0) if runs else 2.0,
        "h_exponent": plan.h_exponent,
        "resolutions": [
            {
                "dx": r["dx"],
                "h_over_dx": r["parameters"].get("h_over_dx", 2.0),
                "n_particles": r["n_particles"],
                "n_steps": r["n_steps"],
                "wall_s": r["wall_s"],
                "particle_steps": r["particle_steps"],
                "status": r["status"],
                "errors": {m: r["metrics"].get(m) for m in metrics},
                "reference": r.get("reference", {}),
            }
            for r in runs
        ],
        "orders": orders,
        "verdict": ("fail" if any(o.get("verdict") == "fail" for o in orders.values()) else "pass"),
    }
    write_json_atomic(plan.folder / "converge.json", study)
    return study


def _orders(case: Case, dxs: Sequence[float], runs: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The observed order of every convergence metric, with its band verdict where the case
    declares an expected band."""
    orders: dict[str, Any] = {}
    for name in case.spec.convergence.metrics:
        errs = [r["metrics"].get(name) for r in runs]
        usable = [
            (d, e)
            for d, e in zip(dxs, errs, strict=True)
            if e is not None and math.isfinite(e) and e > 0
        ]
        if len(usable) >= 2:
            est = observed_order([d for d, _ in usable], [e for _, e in usable])
            orders[name] = {"order": est.order, "pairwise": list(est.pairwise)}
        else:
            orders[name] = {
                "order": None,
                "pairwise": [],
                "note": "fewer than two finite positive errors",
            }
    expected = case.spec.convergence.expected_order
    for name, (lo, hi, why) in expected.items():
        if name in orders:
            orders[name]["expected"] = {"min": lo, "max": hi, "why": why}
            verdict, reason = band_verdict(
                orders[name]["order"], orders[name]["pairwise"], (lo, hi)
            )
            orders[name]["verdict"] = verdict
            orders[name]["reason"] = reason
    return orders


def format_study(study: Mapping[str, Any]) -> str:
    """Terminal table: one row per resolution, then the observed orders."""
    metrics = list(study["orders"])
    head = f"{'dx':>9} {'particles':>9} {'steps':>7} {'wall s':>8} " + " ".join(
        f"{m:>16}" for m in metrics
    )
    lines = [f"{study['case']} [{study['tier']}] {study['variant']}", head]
    for r in study["resolutions"]:
        errs = " ".join(
            f"{(r['errors'][m] if r['errors'][m] is not None else math.nan):16.4e}" for m in metrics
        )
        lines.append(
            f"{r['dx']:9.4g} {r['n_particles']:9d} {r['n_steps']:7d} {r['wall_s']:8.1f} {errs}"
        )
    for m, o in study["orders"].items():
        order = "n/a" if o["order"] is None else f"{o['order']:.2f}"
        pair = ", ".join(f"{p:.2f}" for p in o["pairwise"])
        verdict = f": {o['verdict']} ({o['reason']})" if "verdict" in o else ""
        lines.append(f"observed order of {m}: {order} (pairwise {pair}){verdict}")
    ref = study["resolutions"][0]["reference"] if study["resolutions"] else {}
    if "fe_observed_order" in ref:
        lines.append(
            f"FE reference: own observed order {ref['fe_observed_order']:.2f}, "
            f"error estimate {ref.get('fe_error_estimate_m_s', math.nan):.2e} m/s"
        )
    return "\n".join(lines)
