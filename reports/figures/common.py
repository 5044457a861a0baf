"""Shared figure helpers: inline SVG from matplotlib, HTML tables, loading a run's tables."""

from __future__ import annotations

import html
import io
import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402


def svg(fig: plt.Figure) -> str:
    """The figure as an inline ``<svg>`` element (the site stays one self-contained file)."""
    buf = io.StringIO()
    fig.savefig(buf, format="svg", bbox_inches="tight")
    plt.close(fig)
    text = buf.getvalue()
    return text[text.index("<svg") :]


def number(value: Any) -> float:
    """A metric as a float; absent or JSON null (a NaN written out) becomes NaN."""
    return float(value) if isinstance(value, int | float) else float("nan")


def table(rows: list[dict[str, Any]], columns: list[str] | None = None) -> str:
    """An HTML table; floats get 4 significant digits, NaN shows as an en dash."""
    if not rows:
        return "<p><em>no rows</em></p>"
    cols = columns or list(rows[0])

    def cell(v: Any) -> str:
        if isinstance(v, float):
            return "&ndash;" if math.isnan(v) else f"{v:.4g}"
        return html.escape(str(v))

    head = "".join(f"<th>{html.escape(c)}</th>" for c in cols)
    body = "".join(
        "<tr>" + "".join(f"<td>{cell(r.get(c, ''))}</td>" for c in cols) + "</tr>" for r in rows
    )
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def load_table(run: dict[str, Any], name: str) -> pd.DataFrame | None:
    """A CSV table written beside a run's result.json, or None."""
    fname = run.get("files", {}).get(name)
    if not fname:
        return None
    path = Path(run["_dir"]) / fname
    return pd.read_csv(path) if path.exists() else None
