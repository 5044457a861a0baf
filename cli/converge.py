"""``landslide-vv converge``: a case at several dx and the observed order of its errors."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from cases.case import CaseError, parse_sets
from cases.convergence import format_study, plan_convergence, run_study
from cases.limits import add_limit_arguments, check_run
from cases.registry import get_case
from cli.common import add_force_and_quiet, add_runs_folder, add_sets, run_options


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser("converge", help="run a case at several dx and fit the observed order")
    p.add_argument("case")
    p.add_argument(
        "--dx",
        type=float,
        nargs="+",
        help="the resolutions (default: the case's convergence study at --tier)",
    )
    p.add_argument("--tier", default="standard")
    p.add_argument("--variant")
    p.add_argument(
        "--h-exponent",
        type=float,
        help="refine h as dx^Q instead of the study's own Q (1: fixed h/dx; the gate judges "
        "the declared study only)",
    )
    add_sets(p)
    add_runs_folder(p)
    add_force_and_quiet(p)
    add_limit_arguments(p)
    return p


def run(args: argparse.Namespace) -> int:
    case = get_case(args.case)
    dxs = args.dx or case.spec.convergence.dx.get(args.tier)
    if not dxs:
        declared = ", ".join(case.spec.convergence.dx) or "none"
        raise CaseError(
            f"case {case.name!r} declares no convergence study at tier {args.tier!r} (declared "
            f"tiers: {declared}); give --dx"
        )
    sets = parse_sets(args.set)
    plan = plan_convergence(
        case,
        dxs,
        tier=args.tier,
        runs_dir=Path(args.runs),
        sets=sets,
        variant=args.variant,
        h_exponent=args.h_exponent,
    )
    for request in plan.requests:  # every resolution's size before the first one runs
        check_run(case, request.params())
    study = run_study(case, plan, tier=args.tier, options=run_options(args))
    print(format_study(study))
    return 0
