"""``landslide-vv history``: one metric across commits, with change points."""

from __future__ import annotations

import argparse
from contextlib import closing
from typing import Any

from cases.case import CaseError
from cases.store import open_store
from cli.common import add_history, history_path


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "history",
        help="one metric across commits, one row per commit, with change points "
        "(e.g. landslide-vv history u_l2_rel_max --case poiseuille)",
    )
    p.add_argument("metric", help="a metric name of result.json, e.g. u_l2_rel_max")
    p.add_argument("--case", help="only this case")
    p.add_argument("--tier", help="only this tier")
    add_history(p)
    return p


def run(args: argparse.Namespace) -> int:
    # imported here: the report modules load matplotlib, which the other commands do not need
    from reports.figures.history import format_history, history_rows

    path = history_path(args)
    if not path.exists():
        raise CaseError(f"no result store at {path} (run or validate first, or give --history)")
    with closing(open_store(path)) as conn:
        rows = history_rows(conn, args.metric, case=args.case, tier=args.tier)
    print(format_history(rows))
    return 0 if rows else 1
