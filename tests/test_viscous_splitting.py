"""The split viscous step (solver.super_time_stepping): RKL2 with and without merged half steps."""

from __future__ import annotations

from dataclasses import fields

import numpy as np
import pytest

from cases.harness import run_case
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


def test_rebalancing_removes_the_split_steps_error_on_poiseuille(tmp_path) -> None:
    # Poiseuille's start-up at L/40 (standard tier, CFL 1.25): the Strang split leaves a
    # time-step error that does not fall with dx (Linf 0.0176 against the explicit scheme's
    # 0.0041, measured; docs/performance.md), because its steady state misses the stiff
    # near-wall modes. Rebalanced splitting keeps the steady state: measured L2 1.2460e-3 and
    # Linf 4.0538e-3 against the explicit 1.2470e-3 and 4.0538e-3. The bound, 2 % above the
    # explicit errors, is twenty times the measured difference; the Strang run must stay at
    # least 3x above (measured 4.3x), or this comparison could not tell the two apart.
    case = get_case("poiseuille")

    def errors(**sets: str) -> tuple[float, float]:
        params = case.resolve("standard", dx=0.0025, sets=sets)
        name = ",".join(f"{k}={v}" for k, v in sets.items()) or "explicit"
        res = run_case(case, params, tmp_path / name, tier="standard", progress=False)
        assert res["status"] == "ok"
        return res["metrics"]["u_l2_rel_max"], res["metrics"]["u_linf_rel_max"]

    l2_e, linf_e = errors()
    l2_r, linf_r = errors(viscous_integrator="rkl2", viscous_split="rebalanced")
    l2_s, linf_s = errors(viscous_integrator="rkl2", viscous_split="strang")
    assert l2_r <= 1.02 * l2_e and linf_r <= 1.02 * linf_e
    assert linf_s >= 3.0 * linf_e
