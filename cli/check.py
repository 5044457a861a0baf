"""``landslide-vv check``: the regression gate (exit 1 on a regression)."""

from __future__ import annotations

import argparse
from typing import Any

from cases.gate import DEFAULT_SELF_REFERENCE, DEFAULT_THRESHOLDS, main_check
from cli.common import add_history


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "check",
        help="regression gate: latest results against self-references "
        "and experiment thresholds (exit 1 on a regression)",
    )
    add_history(p, "result store (default: $LANDSLIDE_VV_HISTORY, else reports/history.sqlite)")
    p.add_argument("--tier", default="smoke")
    p.add_argument(
        "--bless",
        action="store_true",
        help="write the latest --tier results as the new self-reference",
    )
    p.add_argument(
        "--spread-from",
        nargs=2,
        metavar=("RUNS_A", "RUNS_B"),
        help="with --bless: two run folders of the same inputs; rel_tol from their measured spread",
    )
    p.add_argument(
        "--cases",
        nargs="+",
        metavar="CASE",
        help="check (or with --bless: bless) only these cases; other entries are kept as they are",
    )
    p.add_argument(
        "--require-all",
        action="store_true",
        help="fail when a self-referenced run is missing (default: missing runs are listed, "
        "not failed, since a case not run has not regressed)",
    )
    p.add_argument("--thresholds", default=str(DEFAULT_THRESHOLDS))
    p.add_argument("--self-reference", default=str(DEFAULT_SELF_REFERENCE))
    p.add_argument("--runs", help="first record every result.json below this folder")
    p.add_argument("--all", action="store_true", help="list passing checks too")
    return p


def run(args: argparse.Namespace) -> int:
    return main_check(
        history=args.history,
        tier=args.tier,
        do_bless=args.bless,
        thresholds_path=args.thresholds,
        self_reference_path=args.self_reference,
        runs_dir=args.runs,
        spread_from=args.spread_from,
        show_all=args.all,
        bless_cases=args.cases,
        cases=args.cases,
        require_all=args.require_all,
    )
