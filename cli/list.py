"""``landslide-vv list``: cases, tiers, particle counts and cost estimates."""

from __future__ import annotations

import argparse
from contextlib import closing
from pathlib import Path
from typing import Any

from cases.declarative import load_case_file
from cases.registry import CATALOGUE
from cases.store import latest_runs, open_store
from cli.common import CASE_FILE_HELP, add_reference_dirs, history_path

# Rough throughput for the cost estimate of `list` (fluid particle-steps per second on the
# 2-core reference machine, measured on the stratified column); `make bench` measures it.
# Granular runs are 4-15x slower per particle-step and explicit viscosity adds steps, so
# `list` also prints the latest measured wall time of each tier where one exists.
ESTIMATE_PARTICLE_STEPS_PER_S = 4.0e5


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser("list", help="cases, tiers, particle counts and cost estimates")
    p.add_argument("--case-file", action="append", default=[], metavar="PATH", help=CASE_FILE_HELP)
    p.add_argument("--history", help="result store to read measured wall times from")
    add_reference_dirs(p)
    return p


def measured_runs(history: Path) -> dict[tuple[str, str, float, float], dict]:
    """The latest finished run of each (case, tier, dx, t_end) in the store and in
    reports/recorded, so a tier is matched only by runs of its own size and length."""
    # imported here: the report modules load matplotlib, which the other commands do not need
    from reports.build import load_runs
    from reports.recorded import RECORDED

    runs = load_runs(RECORDED)
    if history.exists():  # listing must not create a store
        with closing(open_store(history)) as conn:
            runs += latest_runs(conn)
    latest: dict[tuple[str, str, float, float], dict] = {}
    for r in runs:
        if r.get("status") not in ("ok", "warning") or not r.get("wall_s"):
            continue
        key = (r["case"], r["tier"], r["dx"], r["t_end"])
        if key not in latest or r["started_utc"] > latest[key]["started_utc"]:
            latest[key] = r
    return latest


def run(args: argparse.Namespace) -> int:
    files = [load_case_file(path) for path in args.case_file]
    measured = measured_runs(history_path(args))
    for case in files or CATALOGUE.values():
        print(f"{case.name}  [{case.kind}]  {case.title}")
        for tier_name, tier in case.tiers.items():
            params = case.resolve(tier_name)
            scene = case.build(params)
            n = scene.particles.n_fluid
            dt = scene.numerics.cfl * scene.numerics.h_m / scene.numerics.c0_m_s
            cost = n * params["t_end"] / dt
            print(
                f"  {tier_name:9s} dx = {tier.dx_m:<7g} m  t_end = {tier.t_end_s:<6g} s  "
                f"{n:>7d} particles  ~{cost:.2e} particle-steps  "
                f"~{cost / ESTIMATE_PARTICLE_STEPS_PER_S:.0f} s   {tier.description}"
            )
            found = measured.get((case.name, tier_name, params["dx"], params["t_end"]))
            if found is not None:
                threads = found.get("machine", {}).get("threads")
                on = f"{threads} thread(s)" if threads else "threads not recorded"
                print(
                    f"  {'':9s} measured {found['wall_s']:.0f} s wall, {found['n_steps']} "
                    f"steps: {found['variant']}, {on}, {found['started_utc'][:10]}"
                )
        if case.variants:
            print(f"  variants: {', '.join(case.variants)}")
    return 0
