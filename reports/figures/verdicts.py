"""The verdict matrix: case x criterion, pass / fail / expected-fail / not-run, first in the report.

Rows come from :mod:`cases.criteria` (each run against every criterion that applies to it) and
from the convergence studies (the band verdict that ``converge.json`` carries per metric, where
it does). The page carries no script (a case file's text must never run in it), so the matrix
is static: one table per verdict, failures first, each sorted by case, tier and variant, with
an anchor per verdict and per case; the browser's find (Ctrl-F) filters the rest.
"""

from __future__ import annotations

import html
import json
import math
from collections import Counter
from collections.abc import Collection, Iterable, Mapping
from pathlib import Path
from typing import Any

from cases.criteria import (
    EXPECTED_FAIL,
    FAIL,
    NOT_RUN,
    PASS,
    UNEXPECTED_PASS,
    Verdict,
    all_criteria,
    verdicts,
)

NO_VERDICT = "no-verdict"
COLOURS = {
    PASS: "#d9f2d9",
    FAIL: "#f8d0d0",
    EXPECTED_FAIL: "#fde9c8",
    UNEXPECTED_PASS: "#e0e0f8",
    NOT_RUN: "#eeeeee",
    NO_VERDICT: "#eeeeee",
}
GROUP_ORDER = (FAIL, UNEXPECTED_PASS, EXPECTED_FAIL, NO_VERDICT, NOT_RUN, PASS)
COLUMNS = (
    "case",
    "tier",
    "variant",
    "criterion",
    "verdict",
    "measured",
    "bound",
    "margin",
    "margin %",
    "provenance",
    "run",
)


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return "NaN" if math.isnan(value) else f"{value:.4g}"
    return "" if value is None else str(value)


def _run_provenance(run: Mapping[str, Any] | None, current: Mapping[str, bool | None]) -> str:
    """Commit and date of the run; whether it is a recorded long run; whether its inputs are
    those of this checkout."""
    if run is None:
        return ""
    commit = str(run.get("git_commit", "unknown"))[:10]
    text = f"{commit}, {str(run.get('started_utc', '?'))[:10]}"
    if "/reports/recorded/" in str(run.get("_dir", "")).replace("\\", "/") + "/":
        text += ", recorded long run"
    same = current.get(str(run.get("_dir")))
    if same is False:
        text += f"; recorded at commit {commit} with other inputs than this checkout's"
    return text


def inputs_current(runs: Iterable[Mapping[str, Any]]) -> dict[str, bool | None]:
    """Per run folder: True when the run's input hash is what this checkout would compute for
    its case and parameters, False when not, None when the case is not in the catalogue."""
    from cases.case import CaseError
    from cases.harness import input_hash
    from cases.registry import get_case

    out: dict[str, bool | None] = {}
    for r in runs:
        try:
            case = get_case(r["case"])
            out[str(r.get("_dir"))] = input_hash(case, r.get("parameters", {})) == r.get(
                "input_hash"
            )
        except (CaseError, KeyError, TypeError, ValueError):
            out[str(r.get("_dir"))] = None
    return out


def convergence_rows(runs_dir: Path | None) -> list[dict[str, Any]]:
    """One row per metric of each convergence study: the band verdict where converge.json has
    one (orders[metric].verdict, .reason), else no-verdict."""
    rows = []
    if runs_dir is None or not Path(runs_dir).exists():
        return rows
    for path in sorted(Path(runs_dir).rglob("converge.json")):
        st = json.loads(path.read_text())
        for metric, o in st.get("orders", {}).items():
            exp = o.get("expected")
            band = f"{exp['min']:g} to {exp['max']:g}" if exp else "no band declared"
            verdict = o.get("verdict") if o.get("verdict") in (PASS, FAIL) else NO_VERDICT
            order = o.get("order")
            margin = None
            if exp and order is not None:
                margin = min(order - exp["min"], exp["max"] - order)
            rows.append(
                {
                    "case": st["case"],
                    "tier": st["tier"],
                    "variant": st.get("variant", "default"),
                    "criterion": f"observed order of {metric} in the expected band",
                    "verdict": verdict,
                    "measured": order,
                    "bound": band,
                    "margin": margin,
                    "margin %": None,
                    "provenance": "derived (convergence band): "
                    + (o.get("reason") or (exp or {}).get("why") or "no verdict recorded yet"),
                    "run": f"converge.json, {len(st.get('resolutions', []))} resolutions",
                }
            )
    return rows


def _row(v: Verdict, current: Mapping[str, bool | None]) -> dict[str, Any]:
    c = v.criterion
    bound = "not unstable" if c.direction == "stable" else f"{c.direction} {c.bound:g}"
    prov = f"{c.provenance}: {c.source}"
    if not c.gating:
        prov += " [reported, not gated]"
    if v.note:
        prov += f" | {v.note}"
    rel = v.margin_rel
    return {
        "case": v.case,
        "tier": v.tier,
        "variant": v.variant,
        "criterion": c.name,
        "verdict": v.verdict,
        "measured": v.value,
        "bound": bound,
        "margin": v.margin,
        "margin %": None if rel is None else 100.0 * rel,
        "provenance": prov,
        "run": _run_provenance(v.run, current),
    }


def matrix_rows(
    runs: list[dict[str, Any]], runs_dir: Path | None = None, criteria=None
) -> list[dict[str, Any]]:
    current = inputs_current(runs)
    crits = list(all_criteria() if criteria is None else criteria)
    rows = [_row(v, current) for v in verdicts(runs, crits)]
    rows += convergence_rows(runs_dir)
    order = {FAIL: 0, UNEXPECTED_PASS: 1, EXPECTED_FAIL: 2, NO_VERDICT: 3, NOT_RUN: 4, PASS: 5}
    rows.sort(key=lambda r: (order.get(r["verdict"], 9), r["case"], r["tier"], r["variant"]))
    return rows


def section(
    runs: list[dict[str, Any]],
    runs_dir: Path | None = None,
    criteria=None,
    linked: Collection[str] = (),
) -> str:
    """The verdict matrix: counts with links, then one static table per verdict; the cases in
    ``linked`` (those with a section of their own) link to it."""
    rows = matrix_rows(runs, runs_dir, criteria)
    counts = Counter(r["verdict"] for r in rows)
    present = [k for k in GROUP_ORDER if counts[k]]
    links = ", ".join(f"<a href='#verdicts-{k}'>{counts[k]} {k}</a>" for k in present)
    parts = [
        f"<p>{len(rows)} verdict(s): {links or 'none'}. Every criterion, its bound and its "
        "provenance live in <code>cases/criteria.py</code> (the gate's bounds in "
        "each case folder's <code>criteria.json</code>); margin is bound &minus; measured for an "
        "upper "
        "bound, measured &minus; bound for a lower one, negative when the bound is missed. "
        "Paper values are reported, not gated.</p>"
    ]
    head = "".join(f"<th>{html.escape(c)}</th>" for c in COLUMNS)
    for kind in present:
        body = []
        for r in (r for r in rows if r["verdict"] == kind):
            cells = []
            for c in COLUMNS:
                v = r.get(c)
                style = f" style='background:{COLOURS[kind]}'" if c == "verdict" else ""
                text = html.escape(_fmt(v))
                if c == "case" and v in linked:
                    text = f"<a href='#case-{html.escape(str(v))}'>{text}</a>"
                cells.append(f"<td{style}>{text}</td>")
            body.append(f"<tr data-verdict='{kind}'>{''.join(cells)}</tr>")
        parts.append(
            f"<h3 id='verdicts-{kind}'>{kind} ({counts[kind]})</h3>"
            f"<table class='verdicts'><thead><tr>{head}</tr></thead>"
            f"<tbody>{''.join(body)}</tbody></table>"
        )
    return "".join(parts)
