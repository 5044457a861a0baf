"""Print and record particle-stage updates and pair interactions per second (1 and 2 threads).

Writes ``reports/bench.json`` with ``particle_stage_updates_per_s`` and ``pair_interactions_per_s``
keyed by thread count (a contract read by other tools), plus the full-step wall time.
"""

from __future__ import annotations

import os
import platform
import time
from pathlib import Path

import numba

from benchmarks.workload import build, interacting_pairs
from cases.harness import git_commit, write_json_atomic


def _best(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    integ = build()
    integ.evaluate(first_stage=True)
    integ.step(1e-9)  # compile everything outside the timings
    n_fluid = integ.particles.n_fluid
    pairs = interacting_pairs(integ)
    out: dict = {
        "n_fluid_particles": n_fluid,
        "pair_interactions_per_stage": pairs,
        "particle_stage_updates_per_s": {},
        "pair_interactions_per_s": {},
        "particle_stage_updates_per_s_frozen_diffusion": {},
        "full_rk4_step_s": {},
        "git_commit": git_commit(),
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count()},
    }
    max_threads = numba.config.NUMBA_NUM_THREADS
    for threads in sorted({1, min(2, max_threads)}):
        numba.set_num_threads(threads)
        t_full = _best(lambda: integ.evaluate(True), 5)
        t_frozen = _best(lambda: integ.evaluate(False), 5)
        t_step = _best(lambda: integ.step(1e-9), 3)
        key = str(threads)
        out["particle_stage_updates_per_s"][key] = n_fluid / t_full
        out["pair_interactions_per_s"][key] = pairs / t_full
        out["particle_stage_updates_per_s_frozen_diffusion"][key] = n_fluid / t_frozen
        out["full_rk4_step_s"][key] = t_step
        print(
            f"{threads} thread(s): stage with diffusion + L_i {t_full * 1e3:.1f} ms -> "
            f"{n_fluid / t_full:.3e} particle-stage updates per second, "
            f"{pairs / t_full:.3e} pair interactions per second; frozen-diffusion stage "
            f"{n_fluid / t_frozen:.3e} updates/s; full RK4 step {t_step:.3f} s"
        )
    path = Path(__file__).resolve().parent.parent / "reports" / "bench.json"
    write_json_atomic(path, out)
    print(f"written {path}")


if __name__ == "__main__":
    main()
