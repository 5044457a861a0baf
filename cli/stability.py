"""``landslide-vv stability``: a stability map of short runs over extreme settings."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Mapping, Sequence
from typing import Any

from cases import stability
from cases.case import CaseError
from cases.limits import add_limit_arguments
from cases.registry import get_case
from cases.stability import (
    CLASSES,
    grid_name,
    limit_sentence,
    parse_grid,
    recorded_points,
    stability_dir,
    summary_table,
    sweep_grids,
    write_map,
)
from cli.common import add_force_and_quiet, add_runs_folder, run_options
from solver.config import ConfigError


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """Register ``stability`` on the ``landslide-vv`` sub-command parsers."""
    p = sub.add_parser(
        "stability",
        help="stability map: sweep short runs over extreme settings and classify each point",
        description=stability.__doc__.split("\n\n")[0],
    )
    p.add_argument("case")
    p.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="KEY=V1,V2,...",
        help="one axis of a single grid (repeat for more axes; one value = a fixed setting); "
        "none: the case's default grids. The case's base settings (the hydrostatic start "
        "for the column) apply unless a grid key overrides them",
    )
    p.add_argument("--tier", default="smoke")
    add_runs_folder(p, "runs folder the sweep writes under (--runs: the old name)")
    add_force_and_quiet(p, "recompute even if inputs match")
    add_limit_arguments(p)
    return p


def run(args: argparse.Namespace) -> int:
    """Sweep, print the table and the CFL limit, write ``map.csv``: 0, or 2 for bad input."""
    try:
        case = get_case(args.case)
        if args.grid:
            grid = parse_grid(args.grid)
            grids: Mapping[str, Mapping[str, Sequence[str]]] = {grid_name(grid): grid}
        elif case.spec.stability.grids:
            grids = case.spec.stability.grids
        else:
            raise CaseError(f"case {case.name!r} has no default stability grid; give --grid")
        t0 = time.perf_counter()
        points = sweep_grids(
            case, grids, tier=args.tier, runs_dir=args.runs, options=run_options(args)
        )
    except (CaseError, ConfigError) as err:
        print(f"landslide-vv: error: {err}", file=sys.stderr)
        return 2
    elapsed = time.perf_counter() - t0
    unique = {p.run_dir: p for p in points}.values()
    # The CSV is the folder's whole map (every grid swept into it), as the report draws it.
    out = write_map(
        recorded_points(args.runs, case.name, args.tier),
        stability_dir(args.runs, case.name, args.tier) / "map.csv",
    )
    print(summary_table(points))
    sentence = limit_sentence(points)
    if sentence:
        print(sentence)
    counts = ", ".join(f"{sum(p.classification == c for p in points)} {c}" for c in CLASSES)
    print(
        f"{len(points)} point(s), {len(unique)} run(s): {counts}; recorded cost "
        f"{sum(p.wall_s for p in unique):.0f} s wall, "
        f"{sum(p.particle_steps for p in unique):.3g} particle-steps "
        f"(this sweep took {elapsed:.0f} s) -> {out}"
    )
    return 0
