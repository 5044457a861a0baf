"""Where the time of a case's step goes, pass by pass (issue 19): a profile table for bench.json.

The case runs to ``warm_s`` (past the release transient, everything compiled), then a timed
window without instrumentation gives the step cost per particle, then the same length of window
again under :mod:`cProfile`. Every numba kernel is one Python-level call, so the profiler's
own time per function ("tottime") is the time of that pass; whatever is left is Python between
the kernels (orchestration, NumPy temporaries, observers). Rows are in microseconds per fluid
particle and step of the profiled window (``us_per_particle_step_profiled``, which they add up
to), with their share of it; ``us_per_particle_step`` is the uninstrumented window's cost. On a
shared machine the two windows can differ by more than the profiler's own overhead: read the
shares.
"""

from __future__ import annotations

import cProfile
import pstats
import time
from dataclasses import dataclass
from pathlib import Path

import numba
import numpy as np

from cases.registry import get_case
from solver.particles import KIND_FLUID
from solver.simulation import simulate

# a row below this share of the window is folded into "other kernels"
MIN_SHARE = 0.01


@dataclass(frozen=True)
class StepProfile:
    case: str
    tier: str
    sets: dict[str, str]
    n_fluid: int
    steps: int
    threads: int
    us_per_particle_step: float
    us_per_particle_step_profiled: float
    passes: dict[str, dict[str, float]]

    def as_json(self) -> dict:
        return {
            "case": self.case,
            "tier": self.tier,
            "sets": self.sets,
            "n_fluid_particles": self.n_fluid,
            "steps_timed": self.steps,
            "threads": self.threads,
            "us_per_particle_step": self.us_per_particle_step,
            "us_per_particle_step_profiled": self.us_per_particle_step_profiled,
            "passes_us_per_particle_step": self.passes,
        }


def _kernels() -> dict[tuple[str, str], str]:
    """(file, function name) of every numba kernel of the solver -> its dotted name."""
    import importlib
    import pkgutil

    import solver

    found = {}
    for mod in pkgutil.iter_modules(solver.__path__):
        module = importlib.import_module(f"solver.{mod.name}")
        for name, obj in vars(module).items():
            if isinstance(obj, numba.core.registry.CPUDispatcher) and obj.__module__ == (
                module.__name__
            ):
                found[(str(Path(module.__file__).resolve()), name)] = f"{mod.name}.{name}"
    return found


def profile_step(
    case_name: str, tier: str, sets: dict[str, str], warm_s: float, window_s: float
) -> StepProfile:
    """Step cost and per-pass profile of ``case_name`` over ``window_s`` after ``warm_s``."""
    case = get_case(case_name)
    scene = case.build(case.resolve(tier, sets=sets))
    n_fluid = int(np.count_nonzero(scene.particles.kind == KIND_FLUID))
    simulate(scene, warm_s, progress=False)
    t0 = time.perf_counter()
    plain = simulate(scene, window_s, progress=False)
    wall = time.perf_counter() - t0
    profiler = cProfile.Profile()
    profiler.enable()
    t0 = time.perf_counter()
    profiled = simulate(scene, window_s, progress=False)
    wall_profiled = time.perf_counter() - t0
    profiler.disable()
    kernels = _kernels()
    per = 1e6 / (n_fluid * profiled.n_steps)
    rows: dict[str, float] = {}
    for (filename, _line, func), stat in pstats.Stats(profiler).stats.items():
        name = kernels.get((str(Path(filename).resolve()), func))
        if name is not None:
            rows[name] = rows.get(name, 0.0) + stat[2] * per  # tottime
    kernel_total = sum(rows.values())
    passes = {
        name: {"us": us, "share": us / (wall_profiled * per)}
        for name, us in sorted(rows.items(), key=lambda kv: -kv[1])
        if us / (wall_profiled * per) >= MIN_SHARE
    }
    folded = kernel_total - sum(p["us"] for p in passes.values())
    total = wall_profiled * per
    passes["other kernels"] = {"us": folded, "share": folded / total}
    python = total - kernel_total
    passes["python between kernels"] = {"us": python, "share": python / total}
    return StepProfile(
        case=case_name,
        tier=tier,
        sets=sets,
        n_fluid=n_fluid,
        steps=plain.n_steps,
        threads=numba.get_num_threads(),
        us_per_particle_step=wall * 1e6 / (n_fluid * plain.n_steps),
        us_per_particle_step_profiled=total,
        passes=passes,
    )


def print_profile(prof: StepProfile) -> None:
    print(
        f"{prof.case} ({prof.tier}, {prof.sets or 'defaults'}; {prof.n_fluid} fluid particles, "
        f"{prof.threads} thread(s)): {prof.us_per_particle_step:.2f} us per particle and step "
        f"({prof.us_per_particle_step_profiled:.2f} in the profiled window the rows add up to)"
    )
    for name, row in prof.passes.items():
        print(f"  {name:<44s} {row['us']:7.3f} us  {row['share']:6.1%}")
