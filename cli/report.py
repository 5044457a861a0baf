"""``landslide-vv report``: the HTML report from the recorded runs."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from cases.harness import DEFAULT_RUNS
from cli.common import DEFAULT_SITE, add_history


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser("report", help="write the HTML report from the recorded runs")
    p.add_argument("--runs", default=str(DEFAULT_RUNS))
    p.add_argument("--out", "--site", dest="site", default=str(DEFAULT_SITE))
    add_history(p)
    return p


def build_report(runs: str | Path, site: str | Path, history: str | None) -> Path:
    """Write the report of ``runs`` (and the recorded long runs) to ``site``/index.html."""
    # imported here: the report modules load matplotlib, which the other commands do not need
    from reports.build import build_site
    from reports.recorded import RECORDED

    return build_site(Path(runs), Path(site), Path(history) if history else None, RECORDED)


def run(args: argparse.Namespace) -> int:
    print(build_report(args.runs, args.site, args.history))
    return 0
