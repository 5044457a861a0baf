"""Print and record particle-stage updates and pair interactions per second (1 and 2 threads).

Writes ``reports/bench.json`` with ``particle_stage_updates_per_s`` and ``pair_interactions_per_s``
keyed by thread count (a contract read by other tools), plus the full-step wall time and the
wall time per simulated second of the Grilli slide at dx = 8 mm (eta_max = 1e3 Pa s) with the
explicit, the RKL2 and the merged RKL2 viscous integrator (``grilli_wall_s_per_simulated_s``),
and the step profiles of the Grilli slide (rkl2 and rkl2_merged) and the Heinrich wedge at the
standard tier (``step_profiles``, :mod:`benchmarks.step_profile`), with the Grilli step cost per
fluid particle (``grilli_step_us_per_particle``, rkl2, and
``grilli_step_us_per_particle_rkl2_merged``, keyed by thread count). The two stages are timed
again with float32 storage (``particle_stage_updates_per_s_float32`` and
``..._frozen_diffusion_float32``, Numerics.precision) on the same lattice.

Each timing is repeated: the rates above come from the fastest repeat (the machine's capacity,
least disturbed by other work); ``timings`` holds the minimum, median and maximum of every one
and their spread, so that one slow sample cannot pass for a regression, and ``workload`` says
what was timed (particles, neighbours per particle, lattice perturbation).
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import statistics
import time
from pathlib import Path

import numba
import numpy as np

from benchmarks.plain_loop import plain_rates
from benchmarks.step_profile import print_profile, profile_step
from benchmarks.workload import WORKLOAD, build, interacting_pairs
from cases.harness import git_commit, write_json_atomic
from cases.registry import get_case
from reports.figures.bench import BENCH_HISTORY
from solver.particles import KIND_FLUID
from solver.simulation import simulate

# Simulated time of the Grilli cost sample: past the release transient, where the slide moves
# and the viscous limit binds (it is the last of these windows that is timed).
GRILLI_WINDOW_S = (0.05, 0.1)


def grilli_cost(integrator: str) -> tuple[float, dict[str, int]]:
    """Wall seconds per simulated second of grilli-submerged at the standard tier's dx."""
    case = get_case("grilli-submerged")
    params = case.resolve("standard", sets={"viscous_integrator": integrator})
    scene = case.build(params)
    simulate(scene, GRILLI_WINDOW_S[0], progress=False)
    t0 = time.perf_counter()
    summary = simulate(scene, GRILLI_WINDOW_S[1] - GRILLI_WINDOW_S[0], progress=False)
    wall = time.perf_counter() - t0
    return wall / (GRILLI_WINDOW_S[1] - GRILLI_WINDOW_S[0]), dict(summary.limiters)


def plain_loop(integ):
    """A call of the plain fused loop (benchmarks.plain_loop) on the integrator's own arrays
    and neighbour list, as the stage sees them."""
    pt, wk, nl = integ.full, integ.work, integ.neighbours.csr
    fluid = pt.kind == KIND_FLUID
    eta = float(pt.eta[fluid].mean())
    consts = np.array([integ.numerics.h_m, eta, integ.numerics.viscous_eps2_m2, -9.81])
    out = np.zeros((len(pt), 3))
    return lambda: plain_rates(
        pt.x, pt.y, pt.u, pt.v, pt.rho, pt.vol, wk.p, fluid, nl.start, nl.index, consts, out
    )


# (label in bench.json, case, --set values, warm-up in simulated s) of the step profiles: the
# Grilli slide with RKL2 (the issue-19 target) and with merged RKL2 half steps, and the Heinrich
# wedge (a rigid body in water); each profiles PROFILE_WINDOW_S of simulated time
PROFILED_STEPS = (
    ("grilli-submerged", "grilli-submerged", {"viscous_integrator": "rkl2"}, GRILLI_WINDOW_S[0]),
    (
        "grilli-submerged, rkl2_merged",
        "grilli-submerged",
        {"viscous_integrator": "rkl2_merged"},
        GRILLI_WINDOW_S[0],
    ),
    ("heinrich-wedge", "heinrich-wedge", {}, 0.1),
)
PROFILE_WINDOW_S = 0.05

# repeats of each timing: the stage is timed more often than the step, which costs four stages
STAGE_REPEATS, STEP_REPEATS = 7, 5


def _timed(fn, repeats: int) -> dict[str, float]:
    """Wall seconds of ``repeats`` calls: min, median, max and the spread (max - min) / min."""
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t0)
    lo, hi = min(samples), max(samples)
    return {
        "min_s": lo,
        "median_s": statistics.median(samples),
        "max_s": hi,
        "spread": (hi - lo) / lo,
        "repeats": repeats,
    }


def main() -> None:
    integ = build()
    integ.evaluate(first_stage=True)
    integ.step(1e-9)  # compile everything outside the timings
    n_fluid = integ.particles.n_fluid
    pairs = interacting_pairs(integ)
    out: dict = {
        "n_fluid_particles": n_fluid,
        "pair_interactions_per_stage": pairs,
        "workload": {
            "what": WORKLOAD,
            "neighbours_per_particle": pairs / n_fluid,
            "h_over_dx": integ.numerics.h_over_dx,
        },
        "timings": {},
        "particle_stage_updates_per_s": {},
        "pair_interactions_per_s": {},
        "particle_stage_updates_per_s_frozen_diffusion": {},
        "full_rk4_step_s": {},
        "particle_stage_updates_per_s_plain_loop": {},
        "full_stage_over_plain_loop": {},
        "git_commit": git_commit(),
        "utc": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count()},
    }
    plain = plain_loop(integ)
    plain()
    max_threads = numba.config.NUMBA_NUM_THREADS
    for threads in sorted({1, min(2, max_threads)}):
        numba.set_num_threads(threads)
        key = str(threads)
        timings = {
            "plain_fused_loop": _timed(plain, STAGE_REPEATS),
            "stage_with_diffusion": _timed(lambda: integ.evaluate(True), STAGE_REPEATS),
            "stage_frozen_diffusion": _timed(lambda: integ.evaluate(False), STAGE_REPEATS),
            "full_rk4_step": _timed(lambda: integ.step(1e-9), STEP_REPEATS),
        }
        out["timings"][key] = timings
        t_plain, t_full, t_frozen, t_step = (timings[k]["min_s"] for k in timings)
        out["particle_stage_updates_per_s_plain_loop"][key] = n_fluid / t_plain
        out["full_stage_over_plain_loop"][key] = t_plain / t_full
        out["particle_stage_updates_per_s"][key] = n_fluid / t_full
        out["pair_interactions_per_s"][key] = pairs / t_full
        out["particle_stage_updates_per_s_frozen_diffusion"][key] = n_fluid / t_frozen
        out["full_rk4_step_s"][key] = t_step
        print(
            f"{threads} thread(s): plain fused loop {n_fluid / t_plain:.3e} updates/s; "
            f"the full stage runs at {t_plain / t_full:.2f} of it"
        )
        print(
            f"{threads} thread(s): stage with diffusion + L_i {t_full * 1e3:.1f} ms -> "
            f"{n_fluid / t_full:.3e} particle-stage updates per second, "
            f"{pairs / t_full:.3e} pair interactions per second; frozen-diffusion stage "
            f"{n_fluid / t_frozen:.3e} updates/s; full RK4 step {t_step:.3f} s"
        )
        print(
            "  spread over the repeats (max - min) / min: "
            + ", ".join(f"{name} {t['spread']:.1%}" for name, t in timings.items())
        )
    out.update(float32_stage_rates(n_fluid, sorted({1, min(2, max_threads)})))
    out["grilli_wall_s_per_simulated_s"] = {}
    for integrator in ("explicit", "rkl2", "rkl2_merged"):
        per_s, limiters = grilli_cost(integrator)
        out["grilli_wall_s_per_simulated_s"][integrator] = per_s
        print(
            f"grilli-submerged, dx = 8 mm, {integrator} viscosity ({max_threads} thread(s)): "
            f"{per_s:.0f} wall s per simulated s (steps by limiter {limiters})"
        )
    gain = out["grilli_wall_s_per_simulated_s"]
    print(f"RKL2 speed-up at this dx: {gain['explicit'] / gain['rkl2']:.2f}x")
    out["step_profiles"] = {}
    for label, name, sets, warm_s in PROFILED_STEPS:
        prof = profile_step(name, "standard", sets, warm_s, PROFILE_WINDOW_S)
        out["step_profiles"][label] = prof.as_json()
        print_profile(prof)
    for key, label in (
        ("grilli_step_us_per_particle", "grilli-submerged"),
        ("grilli_step_us_per_particle_rkl2_merged", "grilli-submerged, rkl2_merged"),
    ):
        prof = out["step_profiles"][label]
        out[key] = {str(prof["threads"]): prof["us_per_particle_step"]}
    path = Path(__file__).resolve().parent.parent / "reports" / "bench.json"
    write_json_atomic(path, out)
    append_history(out)
    print(f"written {path}; appended to {BENCH_HISTORY}")


def float32_stage_rates(n_fluid: int, thread_counts: list[int]) -> dict[str, dict[str, float]]:
    """The two stages on the same lattice with float32 storage (Numerics.precision), keyed by
    thread count beside the float64 rates: ``particle_stage_updates_per_s_float32`` and
    ``particle_stage_updates_per_s_frozen_diffusion_float32``."""
    integ = build(precision="float32")
    integ.evaluate(first_stage=True)
    integ.step(1e-9)  # the float32 specialisations compile here, outside the timings
    full: dict[str, float] = {}
    frozen: dict[str, float] = {}
    for threads in thread_counts:
        numba.set_num_threads(threads)
        key = str(threads)
        full[key] = n_fluid / _timed(lambda: integ.evaluate(True), STAGE_REPEATS)["min_s"]
        frozen[key] = n_fluid / _timed(lambda: integ.evaluate(False), STAGE_REPEATS)["min_s"]
        print(
            f"{threads} thread(s), float32 storage: stage with diffusion + L_i "
            f"{full[key]:.3e}, frozen-diffusion stage {frozen[key]:.3e} updates/s"
        )
    return {
        "particle_stage_updates_per_s_float32": full,
        "particle_stage_updates_per_s_frozen_diffusion_float32": frozen,
    }


def append_history(record: dict, path: Path = BENCH_HISTORY) -> None:
    """Add one line to the benchmark history the report draws (reports.figures.bench)."""
    with path.open("a") as fh:
        fh.write(json.dumps(record, default=float) + "\n")


if __name__ == "__main__":
    main()
