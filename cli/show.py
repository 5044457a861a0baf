"""``landslide-vv show``: draw the initial set-up of a case (PNG)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from cases.case import parse_sets
from cases.harness import DEFAULT_RUNS
from cases.limits import add_limit_arguments, check_run
from cases.registry import get_case
from cases.show import draw_setup
from cli.common import add_case_options


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser("show", help="draw the initial set-up of a case (PNG)")
    p.add_argument("case")
    add_case_options(p, tier="smoke")
    p.add_argument("--out")
    add_limit_arguments(p)
    return p


def run(args: argparse.Namespace) -> int:
    case = get_case(args.case)
    params = case.resolve(args.tier, dx=args.dx, variant=args.variant, sets=parse_sets(args.set))
    out = Path(args.out) if args.out else DEFAULT_RUNS.parent / "setup" / f"{case.name}.png"
    check_run(case, params)
    print(draw_setup(case, params, out))
    return 0
