"""Water at rest beside a 35/45 degree slope: reference, t = 0 state, slope ghosts, smoke run
(docs/physics.md §6.1, §2.1-2.2)."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from cases.case import CaseError
from cases.catalogue.slope_basin.case import PROBES, SlopeBasin
from cases.harness import run_case
from solver.geometry import Wall, build_ghosts, lattice_points, signed_distance
from solver.simulation import ParticleView

CASE = SlopeBasin()
SLOPES = ("slope-35", "slope-45")


@pytest.mark.parametrize("variant", SLOPES)
def test_basin_is_convex_and_the_incompressible_limit_is_rho_g_d_minus_y(variant):
    params = CASE.resolve("standard", variant=variant)
    tank = CASE.tank(params)
    # TankHydrostatics integrates chord widths of a convex cross-section: every turn of the
    # closed polygon (slope, floor, end wall, top) has the same sense.
    edges = np.roll(tank, -1, axis=0) - tank
    following = np.roll(edges, -1, axis=0)
    turns = edges[:, 0] * following[:, 1] - edges[:, 1] * following[:, 0]
    assert np.all(turns > 0.0)
    inc = CASE.hydrostatics(params, params["rho0"] * CASE.water_area(params), compressible=False)
    assert inc.surface_level == pytest.approx(params["depth"], abs=1e-12)
    xy = np.array([[0.2, 0.0], [0.2, 0.1], [-0.05, 0.06], [0.39, 0.19]])
    np.testing.assert_allclose(
        inc.pressure(xy), CASE.incompressible_pressure(params, xy), rtol=1e-10
    )


@pytest.mark.parametrize("variant", SLOPES)
def test_reference_holds_the_particle_set_mass(variant):
    params = CASE.resolve("standard", variant=variant)
    scene = CASE.build(params)
    fluid = scene.particles.kind == 0
    mass = float(scene.particles.mass[fluid].sum())
    exact = CASE.hydrostatics(params, mass)
    # independent of the chord-width code: the basin is L + y / tan(slope) wide at height y
    width = params["floor_length"], 1.0 / math.tan(math.radians(params["slope_deg"]))

    def rho_w(y: float) -> float:
        p = float(exact.pressure(np.array([[0.1, y]]))[0])
        return (params["rho0"] + p / params["c0"] ** 2) * (width[0] + width[1] * y)

    assert quad(rho_w, 0.0, exact.surface_level, epsrel=1e-12)[0] == pytest.approx(mass, rel=1e-9)
    assert exact.mass_table()[1][-1] == pytest.approx(mass, rel=1e-6)
    # The staircase along the slope leaves part of the basin empty (1.5 % at 35 degrees, 1.0 %
    # at 45 here), so the exact surface lies 2-3 mm below the nominal depth; compression under
    # its own weight lowers it by 0.2 mm more.
    assert 0.195 < exact.surface_level < params["depth"]


@pytest.mark.parametrize("variant", SLOPES)
def test_hydrostatic_start_is_the_exact_state_sampled_like_the_probes(variant):
    params = CASE.resolve("standard", variant=variant)
    scene = CASE.build(params)
    probes = CASE.observers(params, scene)[0]
    probes(ParticleView.of(scene.particles, 0.0, 0, scene.numerics))
    # Density is set from the exact pressure at each particle, so the simulated probe and the
    # exact field sampled with the same weights agree to round-off (measured below 2e-11 Pa).
    np.testing.assert_allclose(probes.p[0], probes.p_ref[0], rtol=0.0, atol=1e-6)
    exact = CASE.hydrostatics(params, float(scene.particles.mass[scene.particles.kind == 0].sum()))
    at_point = exact.pressure(np.array([CASE.probe_points(params)[k] for k in PROBES]))
    # Shepard sampling versus the point value, measured (relative): Pmid 1e-5, Pslope -1.4e-3
    # (35) / -6.4e-4 (45), Ptoe -8.5e-4 / -4.3e-4, Pcorner -4e-5. The probe 1.5 h off the slope
    # has a support cut by the slope, and the staircase makes that cut uneven: a one-sided
    # average of a linear field. It halves with dx (smoke 2.1e-3 / 1.3e-3).
    np.testing.assert_allclose(probes.p_ref[0], at_point, rtol=2e-3)


@pytest.mark.parametrize("variant", SLOPES)
def test_slope_ghosts_leave_no_hole_under_the_fluid(variant):
    params = CASE.resolve("standard", variant=variant)
    dx, h = params["dx"], CASE.numerics(params).h_m
    tank = CASE.tank(params)
    ghosts = build_ghosts([Wall(tank)], dx)
    fluid = lattice_points(tank, dx, [Wall(tank)])
    fluid = fluid[fluid[:, 1] < params["depth"]]
    slope = tank[:2]
    t = (slope[1] - slope[0]) / np.linalg.norm(slope[1] - slope[0])
    s = np.clip((fluid - slope[0]) @ t, 0.0, np.linalg.norm(slope[1] - slope[0]))
    foot = slope[0] + np.outer(s, t)
    near = signed_distance(fluid, [Wall(slope)]) < 2.0 * h
    gap = np.min(
        np.hypot(*(foot[near][:, None, :] - ghosts.positions[None, :, :]).transpose(2, 0, 1)),
        axis=1,
    )
    # The slope ghosts form a lattice aligned with the slope whose first row lies dx/2 inside,
    # so a wall foot is at most half a spacing along and half a spacing across from a ghost:
    # sqrt(2)/2 dx (measured 0.7005 dx at 35 degrees, 0.7071 dx at 45). More would be a hole.
    assert near.sum() > 80
    assert gap.max() <= math.sqrt(0.5) * dx + 1e-9
    # ... and none closer than the 0.6 dx merge distance (the toe merges two lattices)
    d = np.hypot(*(ghosts.positions[:, None, :] - ghosts.positions[None, :, :]).transpose(2, 0, 1))
    np.fill_diagonal(d, np.inf)
    assert d.min() >= 0.6 * dx - 1e-12


@pytest.mark.parametrize("variant", SLOPES)
def test_smoke_run_from_the_hydrostatic_start_stays_near_rest(tmp_path, variant):
    params = CASE.resolve("smoke", variant=variant)
    res = run_case(CASE, params, tmp_path / variant, tier="smoke", progress=False)
    m = res["metrics"]
    assert res["status"] in ("ok", "warning")
    assert m["mass_rel_change"] == 0.0
    # The Cartesian fill stands 0.7 dx (45) or 0.5-1.5 dx (35) off the slope where the floor
    # rows stand dx/2 off: the kernel sum drops to 0.88 / 0.81 there, the fluid slumps into
    # the gap and sloshes (rms speed peaks near 1 s). Measured max speed at 2 s: 0.148 / 0.138
    # m/s (0.141 / 0.124 at dx = 0.01, so it does not shrink with dx). The bound 0.25 m/s
    # leaves room for the slosh phase at t_end and is far below sqrt(g d) = 1.4 m/s.
    assert m["max_speed_m_s"] < 0.25
    # Measured mean / max errors over [1, 2] s (35 | 45 degrees): Pmid 1.2/2.6 | 1.1/2.6 %,
    # Pslope 4.3/6.3 | 2.6/4.4 %, Ptoe 1.0/2.1 | 1.2/2.6 %, Pcorner 1.6/2.7 | 0.8/2.1 %.
    # Bounds: 2.5 % mean and 4 % max for the probes away from the slope (1.5 x the worst
    # measured); the slope probe reads the fluid that packs into the gap and gets 6 % / 9 %.
    for probe in ("Pmid", "Ptoe", "Pcorner"):
        assert m[f"p_relerr_mean_{probe}"] < 0.025
        assert m[f"p_relerr_max_{probe}"] < 0.04
    assert m["p_relerr_mean_Pslope"] < 0.06
    assert m["p_relerr_max_Pslope"] < 0.09
    # Particle pressure L2 error at 2 s, measured 4.5 % (35) / 3.7 % (45) of max|p|, most of it
    # in the top rows and along the slope; 6 % keeps the whole field in check, not four points.
    assert m["particle_p_l2_rel_final"] < 0.06
    # Where the surface meets the 35 degree slope one particle slips 0.58 dx into the wall at
    # 1.97 s (measured; none at 45): the ghost pressure is near zero at the contact line. More
    # than two would mean particles leak along the slope.
    assert m["n_wall_penetrations"] <= 2


def test_too_coarse_dx_names_dx_and_the_depth():
    with pytest.raises(CaseError, match=r"dx = 0\.04 m .*depth = 0\.2 m"):
        CASE.resolve("smoke", dx=0.04)
    with pytest.raises(CaseError, match="slope_deg"):
        CASE.resolve("smoke", sets={"slope_deg": "95"})
