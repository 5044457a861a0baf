"""Stratified column end to end at the smoke tier (dx = 0.02 m, 4 s; docs/physics.md §5.1)."""

import math

import numpy as np
import pytest

import solver
from cases.analytic import TwoLayerModes
from cases.harness import run_case
from cases.registry import get_case

CASE = get_case("stratified-column")


def run(tmp_path, **sets):
    params = CASE.resolve("smoke", sets={k: str(v) for k, v in sets.items()})
    return run_case(CASE, params, tmp_path / "run", tier="smoke", progress=False)


def test_reference_sampled_like_the_probes_on_the_exact_particle_set():
    # docs/physics.md §5.1: Shepard sampling of the exact field on the hydrostatic particle set at
    # dx = 0.01 gives 967.81 / 1991.09 / 3912.01 Pa (the kink at the interface adds ~39 Pa).
    params = CASE.resolve("standard", sets={"initial_state": "hydrostatic"})
    scene = CASE.build(params)
    probes = CASE.observers(params, scene)[0]
    from solver.simulation import ParticleView

    probes(ParticleView.of(scene.particles, 0.0, 0, scene.numerics))
    np.testing.assert_allclose(probes.p_ref[0], [967.81, 1991.09, 3912.01], atol=0.05)
    # the hydrostatic start is that state: the simulated probes agree at t = 0 within the
    # lattice interpolation error of a linear field (measured below 0.2 Pa)
    np.testing.assert_allclose(probes.p[0], probes.p_ref[0], atol=0.5)


def test_hydrostatic_start_with_same_phase_incremental_diffusion_settles(tmp_path):
    # Measured at this tier: mean errors 0.5 / 1.4 / 0.3 % over [2, 4] s; at dx = 0.01 m the
    # same run gives 0.2 / 0.8 / 0.2 %. The 2.5 % bound is above the coarse-tier spread and
    # far below the failing baseline (molteni_same_phase: 7 % at P1).
    res = run(tmp_path, density_diffusion="incremental_same_phase", initial_state="hydrostatic")
    assert res["status"] == "ok"
    for probe in ("P1", "Pint", "P2"):
        assert res["metrics"][f"p_relerr_mean_{probe}"] < 0.025
    assert res["metrics"]["n_wall_penetrations"] == 0
    assert res["metrics"]["mass_rel_change"] == 0.0
    for key in (
        "case",
        "tier",
        "dx",
        "n_particles",
        "n_steps",
        "t_end",
        "wall_s",
        "particle_steps_per_s",
        "parameters",
        "metrics",
        "solver_version",
        "git_commit",
    ):
        assert key in res
    assert res["machine"]["threads"] == solver.compute_threads() >= 1
    assert (tmp_path / "run" / "probes.csv").exists()


def test_molteni_across_phases_is_detected_as_unstable_with_a_clear_message(tmp_path):
    res = run(tmp_path, density_diffusion="molteni")
    assert res["status"] == "unstable"
    assert "density diffusion of the real density across a phase interface" in res["failure"]
    assert "particle" in res["failure"] and "t = " in res["failure"]


def test_traditional_baseline_compacts_through_the_bottom_wall(tmp_path):
    # The paper's failing baseline (docs/physics.md §1.5: bottom rows pass through the wall).
    res = run(tmp_path, density_diffusion="molteni_same_phase", initial_state="hydrostatic")
    assert res["metrics"]["n_wall_penetrations"] > 0
    assert any(e["kind"] == "wall_penetration" for e in res["events"])
    assert res["status"] in ("warning", "unstable")


def test_inverted_stratification_overturns(tmp_path):
    # Heavy over light is Rayleigh-Taylor unstable: the upper (heavy) phase sinks by a large
    # fraction of the layer depth, where a stable column only compresses (~1 mm).
    res = run(tmp_path, **CASE.variants["inverted"], t_end=3.0)
    assert res["metrics"]["upper_centroid_drop_m"] > 0.05


@pytest.mark.parametrize("variant", ["density-ratio-10", "tilted-gravity-30"])
def test_extreme_variants_run_and_stay_near_their_reference(tmp_path, variant):
    params = CASE.resolve(
        "smoke",
        variant=variant,
        sets={"initial_state": "hydrostatic", "density_diffusion": "incremental_same_phase"},
    )
    res = run_case(CASE, params, tmp_path / variant, tier="smoke", progress=False)
    assert res["status"] != "unstable"
    # P2 sits in the lower layer, away from interface and surface; measured 2.0 % (ratio 10)
    # and 0.3 % (tilted g, whose reference is the exact state along the tilted levels).
    assert res["metrics"]["p_relerr_mean_P2"] < 0.04


def test_density_ratio_1000_with_one_c0_fails_loudly_not_silently(tmp_path):
    # With a common c0 = 20 m/s the air-like layer (rho0 = 1) cannot hold the interface: the
    # run must stop with a message naming the quantity and the particle, not run on.
    params = CASE.resolve("smoke", variant="density-ratio-1000")
    res = run_case(CASE, params, tmp_path / "dr1000", tier="smoke", progress=False)
    assert res["status"] == "unstable"
    assert "|rho - rho0| / rho0" in res["failure"] and "at particle" in res["failure"]


def test_rayleigh_taylor_mode_grows_at_the_linear_theory_rate(tmp_path):
    # The seeded mode cos(2 pi x / W) of the inverted column starts the Rayleigh-Taylor pair and
    # a surface wave (cases.analytic.TwoLayerModes); the growth rate is fitted against that exact
    # two-mode solution sampled on the run's own particles. Measured: 5.63 /s at dx = 0.01 m and
    # 5.67 /s at 0.005 m against 5.79 /s (two layers under a free surface) and sqrt(A g k) =
    # 5.85 /s, i.e. 2.8 % and 2.1 % below the linear theory. The bound is 20 % of
    # sqrt(A g k); the tighter 5 % bound on the linear theory is about twice the measured gap.
    params = CASE.resolve("standard", variant="inverted", sets={"t_end": "0.4"})
    res = run_case(CASE, params, tmp_path / "rt", tier="standard", progress=False)
    m = res["metrics"]
    assert m["rt_growth_rate_theory_per_s"] == pytest.approx(5.85, abs=0.01)
    assert m["rt_growth_rate_relerr"] < 0.2
    assert m["rt_growth_rate_relerr_linear"] < 0.05
    # the whole amplitude history, not only the fitted rate, follows the exact solution (7 %)
    assert m["rt_amplitude_relerr_max"] < 0.14


def test_two_layer_modes_reduce_to_the_classical_limits():
    # Deep layers: the growth rate tends to sqrt(A g k); a single layer (rho_u -> 0) has only
    # the surface wave omega^2 = g k tanh(k h) among its roots.
    deep = TwoLayerModes(
        k=10.0, g=9.81, rho_lower=1000.0, h_lower=5.0, rho_upper=2000.0, h_upper=5.0
    )
    assert deep.growth_rate == pytest.approx(math.sqrt(9.81 * 10.0 / 3.0), rel=1e-9)
    single = TwoLayerModes(k=3.0, g=9.81, rho_lower=1000.0, h_lower=0.4, rho_upper=0.0, h_upper=0.2)
    assert min(single.roots) == pytest.approx(-9.81 * 3.0 * math.tanh(3.0 * 0.4), rel=1e-9)
    # the seeded amplitudes add up to the interface seed and cancel at the flat surface
    column = TwoLayerModes(
        k=2 * math.pi / 0.6, g=9.81, rho_lower=1000.0, h_lower=0.2, rho_upper=2000.0, h_upper=0.2
    )
    amps = column.seeded_amplitudes(0.01)
    assert sum(amps) == pytest.approx(0.01, rel=1e-12)
    surface = sum(a * column.shape(lam, 0.4) for a, lam in zip(amps, column.roots, strict=True))
    assert abs(surface) < 1e-15


def test_rayleigh_taylor_rate_is_not_reported_when_the_lattice_seeds_no_mode(tmp_path):
    # At dx = 0.02 m the 0.01 m seed is half a row: the phase staircase carries no cos mode, and
    # a fit would only return its start value (the theory); the rate must be NaN instead.
    params = CASE.resolve("smoke", variant="inverted", sets={"t_end": "0.3"})
    m = run_case(CASE, params, tmp_path / "rt", tier="smoke", progress=False)["metrics"]
    assert abs(m["rt_seeded_amplitude_m"]) < 1e-12
    assert math.isnan(m["rt_growth_rate_per_s"])
