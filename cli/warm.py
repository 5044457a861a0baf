"""``landslide-vv warm``: compile the solver's kernels into numba's cache ahead of the first run.

Each kernel compiles on its first call for the option set that reaches it; a few steps of
cases that between them take every path (a two-phase fluid column with diffusion, a periodic
vortex with shifting and the corrected operators, a viscous channel with no-slip walls, a
rigid wedge, a dry mu(I) slide with RKL2 and a submerged slide with pore pressure) compile
them all, so that a later run starts stepping at once. ``make venv`` runs it.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

from cases.registry import get_case
from solver import jit_cache
from solver.simulation import simulate

# case, --set values: each compiles the kernels of one option set in a few steps
WARM_RUNS: tuple[tuple[str, dict[str, str]], ...] = (
    ("stratified-column", {}),
    ("taylor-green", {}),
    ("poiseuille", {}),
    ("heinrich-wedge", {}),
    ("tajnesaei-dry", {"viscous_integrator": "rkl2"}),
    ("tajnesaei-dry", {}),
    ("grilli-submerged", {"viscous_integrator": "rkl2"}),
)
STEPS = 3


def add_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser("warm", help="compile the solver's kernels into numba's cache (once)")
    p.add_argument("--force", action="store_true", help="compile even if the cache is warm")
    return p


def run(args: argparse.Namespace) -> int:
    if jit_cache.is_warm() and not args.force:
        print("solver kernels already compiled for this source (numba cache warm)")
        return 0
    print("compiling the solver's kernels into numba's cache (about a minute on 2 cores) ...")
    t0 = time.perf_counter()
    for name, sets in WARM_RUNS:
        case = get_case(name)
        params = case.resolve("smoke", sets=sets)
        scene = case.build(params)
        t1 = time.perf_counter()
        # a few acoustic steps; the solver ends the run at t_end whatever its step is
        simulate(scene, STEPS * params["dx"] / params["c0"], progress=False)
        label = ", ".join(f"{k}={v}" for k, v in sets.items()) or "default"
        print(f"  {name} ({label}): {time.perf_counter() - t1:.0f} s", flush=True)
    jit_cache.mark_warm()
    print(f"compiled in {time.perf_counter() - t0:.0f} s; later runs start at once")
    return 0
