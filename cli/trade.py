"""``landslide-vv trade``: accuracy against cost over numerical options and resolutions."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from cases import trade
from cases.case import CaseError, parse_sets
from cases.limits import add_limit_arguments
from cases.registry import get_case
from cases.stability import parse_grid
from cases.trade import format_study, trade_study
from cli.common import add_force_and_quiet, add_runs_folder, add_sets, run_options


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """Register ``trade`` on the ``landslide-vv`` sub-command parsers."""
    p = sub.add_parser(
        "trade",
        help="accuracy against cost over a grid of numerical options and resolutions",
        description=trade.__doc__.split("\n\n")[0],
    )
    p.add_argument("case")
    p.add_argument("--dx", type=float, nargs="+", help="resolutions (default: the case's study)")
    p.add_argument("--grid", action="append", default=[], metavar="KEY=V1,V2,...")
    add_sets(p)
    p.add_argument(
        "--reference",
        action="append",
        default=None,
        metavar="KEY=VALUE",
        help="options of the reference point at the finest dx (profile error against it)",
    )
    p.add_argument("--tier")
    p.add_argument("--name", default="default")
    add_runs_folder(p, "runs folder the study writes under (--runs: the old name)")
    add_force_and_quiet(p, "recompute even if inputs match")
    p.add_argument(
        "--recorded-only",
        action="store_true",
        help="run nothing: study only the points already recorded (others listed as not-run)",
    )
    add_limit_arguments(p)
    return p


def run(args: argparse.Namespace) -> int:
    """Run the study and print its table: 0, or 2 for bad input."""
    try:
        case = get_case(args.case)
        default = case.spec.trade
        grid = parse_grid(args.grid) if args.grid else (default.grid if default else None)
        dxs = args.dx or (default.dx if default else None)
        if not grid or not dxs:
            raise CaseError(f"case {case.name!r} has no default trade study; give --grid and --dx")
        sets = {**(default.sets if default and not args.grid else {}), **parse_sets(args.set)}
        reference = (
            parse_sets(args.reference, "--reference")
            if args.reference is not None
            else (default.reference if default and not args.grid else None)
        )
        study = trade_study(
            case,
            grid,
            dxs,
            tier=args.tier or (default.tier if default else "standard"),
            sets=sets,
            reference=reference,
            runs_dir=args.runs,
            name=args.name,
            options=run_options(args),
            run_missing=not args.recorded_only,
        )
    except CaseError as err:
        print(f"landslide-vv: error: {err}", file=sys.stderr)
        return 2
    print(format_study(study))
    return 0
