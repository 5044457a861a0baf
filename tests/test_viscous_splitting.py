"""The split viscous step (solver.super_time_stepping): RKL2 with and without merged half steps."""

from __future__ import annotations

from dataclasses import fields

import numpy as np
import pytest

from cases.probes import PressureProbes
from cases.registry import get_case
from solver.integrator import RK4Integrator
from solver.particles import ParticleSet
from solver.simulation import simulate


def poiseuille(integrator: str):
    # a periodic channel without shifting or friction: the post-step corrections do nothing,
    # so the two schemes differ only where half steps are merged
    case = get_case("poiseuille")
    return case.build(case.resolve("smoke", sets={"viscous_integrator": integrator}))


def integrator_of(scene) -> RK4Integrator:
    s = scene
    return RK4Integrator(
        s.particles, s.physics, s.numerics, s.bounds, s.periodic, s.phases, s.walls, s.shifting
    )


def substeps(integ: RK4Integrator) -> int:
    return sum(integ.rkl2_stage_counts.values())


@pytest.mark.parametrize(("integrator", "per_step"), [("rkl2", 2), ("rkl2_merged", 1)])
def test_merged_half_steps_run_one_viscous_substep_per_step(integrator, per_step) -> None:
    integ = integrator_of(poiseuille(integrator))
    n = 6
    for _ in range(n):
        integ.step(1.0, defer_viscous=True)
    assert substeps(integ) == per_step * n
    # the last trailing half step is still pending with merging, and synchronise applies it
    assert (integ.pending_viscous_s > 0.0) == (integrator == "rkl2_merged")
    integ.synchronise()
    assert integ.pending_viscous_s == 0.0
    assert substeps(integ) == per_step * n + (integrator == "rkl2_merged")


def test_a_run_sampled_at_every_step_is_the_unmerged_scheme() -> None:
    # samples closer than a step: every step ends on one and is synchronised, so nothing is
    # merged and the runs agree bit for bit (the sampled state is never half a step behind)
    times = np.linspace(0.0, 0.02, 41)
    runs = {}
    for integrator in ("rkl2", "rkl2_merged"):
        scene = poiseuille(integrator)
        summary = simulate(scene, 0.02, [PressureProbes({"P": (0.0, 0.0)}, times)], progress=False)
        assert summary.limiters == {"output": summary.n_steps}
        runs[integrator] = scene.particles
    for f in fields(ParticleSet):
        a, b = getattr(runs["rkl2"], f.name), getattr(runs["rkl2_merged"], f.name)
        assert np.array_equal(a, b), f.name
