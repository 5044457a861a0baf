"""Convergence studies: error against dx (observed order) and error against cost (wall time)."""

from __future__ import annotations

import html
import json
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt

from reports.figures.common import svg, table


def load_studies(runs_dir: Path) -> list[dict[str, Any]]:
    """Every ``converge.json`` below ``runs_dir``."""
    return [json.loads(p.read_text()) for p in sorted(Path(runs_dir).rglob("converge.json"))]


def _figure(study: dict[str, Any]) -> str:
    res = study["resolutions"]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.6))
    for k, (name, order) in enumerate(study["orders"].items()):
        pts = [
            (r["dx"], r["errors"][name], r["wall_s"])
            for r in res
            if r["errors"].get(name) not in (None, 0)
        ]
        if not pts:
            continue
        dx, err, wall = zip(*pts, strict=True)
        lab = f"{name} (order {order['order']:.2f})" if order["order"] is not None else name
        a1.loglog(dx, err, "o-", color=f"C{k}", label=lab)
        exp = order.get("expected")
        if exp:
            # the expected band as two slopes through the finest point: error ~ dx^p
            d0, e0 = min(zip(dx, err, strict=True))
            ends = (min(dx), max(dx))
            for p, style in ((exp["min"], "--"), (exp["max"], ":")):
                a1.loglog(
                    ends,
                    [e0 * (d / d0) ** p for d in ends],
                    style,
                    color=f"C{k}",
                    lw=0.9,
                    label=f"expected order {p:g}"
                    + (f" ({order['verdict']})" if order.get("verdict") else ""),
                )
        a2.loglog(wall, err, "o-", color=f"C{k}", label=name)
    a1.set_xlabel("dx [m]")
    a1.set_ylabel("error")
    a1.legend(fontsize=7)
    a1.set_title("error against resolution", fontsize=9)
    a2.set_xlabel("wall time [s]")
    a2.set_title("error against cost", fontsize=9)
    fig.suptitle(f"{study['case']} [{study['tier']}] {study['variant']}", fontsize=9)
    return svg(fig)


def section(runs_dir: Path) -> str:
    """All convergence studies: figures and a table of errors, orders and cost."""
    studies = load_studies(runs_dir)
    if not studies:
        return (
            "<p><em>No convergence study recorded yet "
            "(landslide-vv converge CASE --dx ...).</em></p>"
        )
    parts = []
    for st in studies:
        q = st.get("h_exponent", 1.0)
        scaling = "h/dx fixed" if q == 1.0 else f"h ~ dx^{q:g} (joint limit)"
        parts.append(
            f"<h3>{html.escape(st['case'])} [{html.escape(st['tier'])}] "
            f"{html.escape(st['variant'])}, {html.escape(scaling)}</h3>"
        )
        parts.append(_figure(st))
        rows = [
            {
                "dx": r["dx"],
                "h/dx": r.get("h_over_dx", st.get("h_over_dx", 2.0)),
                "particles": r["n_particles"],
                "steps": r["n_steps"],
                "wall s": r["wall_s"],
                **{k: (v if v is not None else float("nan")) for k, v in r["errors"].items()},
            }
            for r in st["resolutions"]
        ]
        parts.append(table(rows))
        parts.append(
            table(
                [
                    {
                        "metric": k,
                        "observed order": o["order"] if o["order"] is not None else float("nan"),
                        "pairwise": ", ".join(f"{p:.2f}" for p in o["pairwise"]),
                        "expected": (
                            f"{o['expected']['min']:g} to {o['expected']['max']:g}"
                            if "expected" in o
                            else "-"
                        ),
                        "verdict": o.get("verdict", "no verdict recorded"),
                        "reason": o.get("reason", ""),
                        "what limits it": o.get("expected", {}).get("why", o.get("note", "")),
                    }
                    for k, o in st["orders"].items()
                ]
            )
        )
    return "\n".join(parts)
