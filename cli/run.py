"""``landslide-vv run``: one case, one run."""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

from cases.case import parse_sets
from cases.errors import (
    STORE_ERRORS,
    EnvironmentFaultError,
    check_store,
    describe_store_error,
    ensure_writable_dir,
)
from cases.executor import execute
from cases.harness import CHECKPOINT_FILE, DEFAULT_RUNS
from cases.limits import add_limit_arguments, check_run
from cases.plan import plain_run
from cases.store import default_history_path, record_result
from cli.common import (
    add_case_options,
    add_checkpoint_arguments,
    add_force_and_quiet,
    add_history,
    add_reference_dirs,
    load_case,
    run_options,
)


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser("run", help="run one case")
    p.add_argument("case", nargs="?")
    p.add_argument("--case-file", metavar="PATH", help="a TOML case file instead of a case name")
    add_case_options(p, tier="smoke")
    p.add_argument("--out")
    add_force_and_quiet(p, "recompute even if inputs match")
    add_history(p)
    p.add_argument("--vtk", type=float, metavar="DT", help="also write VTK snapshots every DT s")
    add_checkpoint_arguments(p)
    add_limit_arguments(p)
    add_reference_dirs(p)
    return p


def print_result(result: dict, out: Path) -> None:
    wall = result.get("_reused") or f"{result['wall_s']:.1f} s wall"
    print(
        f"{result['case']} [{result['tier']}] {result['variant']}: status {result['status']}, "
        f"{result['n_particles']} particles, {result['n_steps']} steps, "
        f"{wall} -> {out / 'result.json'}"
    )
    if result.get("failure"):
        print(f"  {result['failure']}")
    for ev in result["events"][:3]:
        print(f"  event: {ev['message']}")
    for key, value in result["metrics"].items():
        print(f"  {key:36s} {value:.6g}" if isinstance(value, float) else f"  {key} {value}")


def run(args: argparse.Namespace) -> int:
    case = load_case(args.case, args.case_file)
    request = plain_run(
        case, args.tier, DEFAULT_RUNS, sets=parse_sets(args.set), dx=args.dx, variant=args.variant
    )
    if args.out:
        request = replace(request, out=Path(args.out))
    out, params = request.out, request.params()
    check_run(case, params)  # size and step bounds before a folder is made (cases/limits.py)
    # the environment's faults before any computing (cases/errors.py)
    ensure_writable_dir(out, "--out DIR")
    history = args.history or default_history_path()
    check_store(history)
    try:
        (result,) = execute([request], run_options(args))
    except KeyboardInterrupt:
        ckpt = out / CHECKPOINT_FILE
        hint = f"; --resume continues from {ckpt}" if ckpt.exists() else ""
        print(f"landslide-vv run: interrupted{hint}", file=sys.stderr)
        return 130
    print_result(result, out)
    if result.get("failure"):
        # the stability message goes to stderr too, where errors are looked for
        print(f"landslide-vv run: stopped: {result['failure']}", file=sys.stderr)
    try:
        record_result(result, args.history)
    except STORE_ERRORS as err:
        raise EnvironmentFaultError(
            f"{describe_store_error(err, history)}. The result is kept in {out / 'result.json'}"
            f"; once the store is fixed, record it with: landslide-vv record {out}"
        ) from None
    return 3 if result["status"] == "unstable" else 0
