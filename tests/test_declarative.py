"""Declarative (TOML) cases: loading, the lattice, --set, smoke runs and malformed files."""

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from matplotlib.path import Path as PolygonPath

from cases.case import CaseError
from cases.declarative import CaseFileError, discover, load_case_file
from cases.harness import run_case
from cases.probes import contiguous_front
from cases.references import ReferenceDataError
from cases.registry import discover as discover_case_folders
from cases.schema import BodySeries, marker_track
from solver.config import Granular, Physics
from solver.pore_pressure import hydrostatic_pore_density
from solver.rigid import ConstrainedSlide, PlanarContact, body_particles
from solver.simulation import ParticleView, RunSummary

DATA = Path(__file__).parent / "data" / "toml_case"
CASE_FILE = DATA / "water_column.toml"
GRANULAR_FILE = DATA / "submerged_layer.toml"
CATALOGUE = Path(__file__).resolve().parent.parent / "cases" / "catalogue"
TANK_FILE = CATALOGUE / "hydrostatic_tank" / "case.toml"
BLOCK_TANK_FILE = CATALOGUE / "hydrostatic_block_tank" / "case.toml"
RIGID_FILE = CATALOGUE / "rigid_block_incline" / "case.toml"
RIGID_CSV = CATALOGUE / "rigid_block_incline" / "rigid_block_incline_exact.csv"
# the incline of RIGID_FILE: bed along (4, -3) / 5, mu = 1/4, so a = 9.81 (0.6 - 0.2)
SLOPE_T, SLOPE_N = np.array([0.8, -0.6]), np.array([0.6, 0.8])
BLOCK_A = 9.81 * 0.4


@pytest.fixture(scope="module")
def column():
    return load_case_file(CASE_FILE)


@pytest.fixture(scope="module")
def tank():
    return load_case_file(TANK_FILE)


@pytest.fixture(scope="module")
def layer():
    return load_case_file(GRANULAR_FILE)


@pytest.fixture(scope="module")
def block():
    return load_case_file(RIGID_FILE)


def edited(tmp_path: Path, base: Path, old: str, new: str, name: str = "edited.toml") -> Path:
    """A copy of ``base`` (with its reference files) with ``old`` replaced once by ``new``."""
    text = base.read_text()
    assert text.count(old) >= 1, old
    path = tmp_path / name
    path.write_text(text.replace(old, new, 1))
    for csv in base.parent.glob("*.csv"):
        shutil.copy(csv, tmp_path)
    return path


def test_case_file_maps_to_case_attributes_and_flat_parameters(column):
    assert (column.name, column.kind) == ("toml-water-column", "verification")
    assert column.tiers["smoke"].dx_m == 0.01 and column.tiers["standard"].t_end_s == 2.0
    assert column.variants == {"stiff": {"c0": 30.0}}
    assert column.validation_matrix == (
        {"initial_state_water": "rest"},
        {"initial_state_water": "hydrostatic"},
    )
    params = column.resolve("smoke")
    expected = {
        "dx": 0.01,
        "t_end": 1.0,
        "c0": 20.0,
        "delta": 0.1,
        "density_diffusion": "incremental",
        "viscous_wall": "free_slip",  # the solver's default, not restated in the file
        "cfl": 1.25,
        "gravity": 9.81,
        "gravity_tilt_deg": 0.0,
        "still_water_level": 0.1,
        "rho0_water": 1000.0,
        "eta_water": 1e-3,
        "initial_state_water": "rest",
        "output_dt": 0.01,
        "snapshot_times": (0.5,),
        # the [physics] table is absent: the solver's defaults, friction off (no parameter)
        "les": False,
        "les_cs": 0.12,
        "shifting": "off",
        "pore_pressure": "A",
        "friction_d": 0.5,
        "wetting_water_fraction": 0.05,
    }
    assert {k: params[k] for k in expected} == expected
    assert "friction_mu_w" not in params
    assert column.build(params).physics == Physics(
        density_diffusion="incremental", gravity_m_s2=(0.0, -9.81)
    )
    # The CSV holds ms and kPa; the file's mapping turns them into s (shifted by 0.5 s) and Pa.
    ref = column.definition.references["exact"]
    np.testing.assert_allclose(ref.x, np.linspace(0.5, 1.0, 11), rtol=0, atol=1e-12)
    np.testing.assert_allclose(ref.y, 490.5, rtol=0, atol=1e-9)


def test_particles_follow_the_lattice_rule(column, tank):
    # water 0.2 m x 0.1 m at dx = 0.01: 20 x 10 points ((i + 1/2) dx, (j + 1/2) dx), at rest
    scene = column.build(column.resolve("smoke"))
    pt = scene.particles
    fluid = pt.kind == 0
    assert scene.particles.n_fluid == 20 * 10
    assert column.build(column.resolve("standard")).particles.n_fluid == 40 * 20
    np.testing.assert_allclose(np.sort(np.unique(pt.y[fluid])), (np.arange(10) + 0.5) * 0.01)
    np.testing.assert_allclose(np.sort(np.unique(pt.x[fluid])), (np.arange(20) + 0.5) * 0.01)
    assert np.all(pt.rho[fluid] == 1000.0) and np.all(pt.mass[fluid] == 1000.0 * 0.01**2)
    # the built-in tank, 0.4 m x 0.2 m: 20 x 10 at dx = 0.02 and 40 x 20 at dx = 0.01
    assert tank.build(tank.resolve("smoke")).particles.n_fluid == 20 * 10
    assert tank.build(tank.resolve("standard")).particles.n_fluid == 40 * 20


def test_hydrostatic_start_is_the_exact_state_sampled_like_the_probes(tank):
    params = tank.resolve("smoke")
    scene = tank.build(params)
    pt = scene.particles
    assert np.all(pt.rho[pt.kind == 0] > 1000.0)
    probes = tank.observers(params, scene)[0]
    probes(ParticleView.of(scene.particles, 0.0, 0, scene.numerics))
    # density comes from the exact pressure at each particle: probe and reference agree to
    # round-off, as in the slope basin
    np.testing.assert_allclose(probes.p[0], probes.p_ref[0], rtol=0.0, atol=1e-6)


def test_set_overrides_reach_the_scene_and_unknown_keys_are_rejected(column):
    params = column.resolve("smoke", sets={"c0": "30", "rho0_water": "998.2"})
    scene = column.build(params)
    assert scene.numerics.c0_m_s == 30.0 and scene.phases[0].rho0_kg_m3 == 998.2
    assert column.resolve("smoke", variant="stiff")["c0"] == 30.0
    tilted = column.resolve("smoke", sets={"gravity_tilt_deg": "30"})
    gx, gy = column.build(tilted).physics.gravity_m_s2
    assert (gx, gy) == pytest.approx((9.81 * 0.5, -9.81 * math.sqrt(0.75)))
    with pytest.raises(CaseError, match="unknown parameter 'nonsense'"):
        column.resolve("smoke", sets={"nonsense": "1"})
    with pytest.raises(CaseError, match="expects a float"):
        column.resolve("smoke", sets={"c0": "fast"})
    with pytest.raises(CaseError, match=r"water_column\.toml.*initial_state_water"):
        column.resolve("smoke", sets={"initial_state_water": "moving"})
    with pytest.raises(CaseError, match="density_diffusion"):
        column.resolve("smoke", sets={"density_diffusion": "magic"})
    with pytest.raises(CaseError, match="set by the loader"):
        column.resolve("smoke", sets={"input_files_sha256": "0"})


def test_water_column_smoke_run_scores_against_the_csv_reference(column, tmp_path):
    params = column.resolve("smoke")
    res = run_case(column, params, tmp_path, tier="smoke", progress=False)
    assert res["status"] == "ok" and res["t_reached"] == pytest.approx(1.0)
    on_disk = json.loads((tmp_path / "result.json").read_text())
    metrics = on_disk["metrics"]
    declared = {"rmse_P1_exact", "nrmse_max_P1_exact", "relerr_mean_P1_hydrostatic"}
    assert declared <= set(metrics) and all(math.isfinite(metrics[k]) for k in declared)
    for table in ("probes", "gauges", "snapshots", "particles_final", "diagnostics"):
        assert (tmp_path / f"{table}.csv").exists()
    # Measured 5.13 Pa (1.05 % of 490.5 Pa) at dx = 0.01 m. The start from rest leaves a
    # settling oscillation that is still decaying over the reference's t in [0.5, 1] s (the
    # probe lies between -13 and +18 Pa of the reference there, +0.4 Pa on average); the
    # model's own exact state, 0.9 Pa below the incompressible value since c0 = 20 m/s
    # compresses the column, is a smaller part. The bound, 2 % of the reference, allows for a
    # shifted phase of that oscillation and still catches a wrong unit mapping (x 1000) or time
    # offset (the transient before 0.3 s departs by up to 460 Pa).
    assert metrics["rmse_P1_exact"] < 10.0
    assert metrics["nrmse_max_P1_exact"] == pytest.approx(metrics["rmse_P1_exact"] / 490.5)
    # against its own exact state the same probe errs by 0.87 % (measured), the oscillation
    assert metrics["relerr_mean_P1_hydrostatic"] < 0.015
    # the still surface is found within a fraction of dx (measured |eta| < 1 mm)
    eta = pd.read_csv(tmp_path / "gauges.csv")["eta_G1_m"].to_numpy()
    assert np.all(np.abs(eta) < 0.3 * params["dx"])


def test_builtin_hydrostatic_tank_stays_at_its_exact_state(tank, tmp_path):
    assert "hydrostatic-tank" in discover_case_folders(CATALOGUE)
    res = run_case(tank, tank.resolve("smoke"), tmp_path, tier="smoke", progress=False)
    assert res["status"] == "ok"
    m = res["metrics"]
    assert m["mass_rel_change"] == 0.0 and m["n_wall_penetrations"] == 0.0
    # Measured at dx = 0.02 over [0, 1] s: mean 0.44 % / 0.38 %, max 0.93 % / 0.70 % at
    # P_mid / P_low; the slope basin's hydrostatic smoke run allows 2.5 % / 4 %.
    for probe in ("P_mid", "P_low"):
        assert m[f"p_relerr_mean_{probe}"] < 0.01
        assert m[f"p_relerr_max_{probe}"] < 0.02


def test_granular_phase_and_physics_keys_reach_the_scene(layer):
    params = layer.resolve("smoke")
    expected = {
        "rho0_sand": 1900.0,
        "d_s_sand": 2.0e-3,
        "rho_grain_sand": 2650.0,
        "regime_sand": "submerged",
        "mu1_sand": 0.4,
        "mu2_sand": 0.6,
        "i0_sand": 0.3,
        "c_d_sand": 0.5,
        "m_s_sand": 50.0,
        "eta_max_sand": 1.0,
        "eta_min_sand": 2.0e-3,
        "les": True,
        "les_cs": 0.1,
        "shifting": "two_step",
        "pore_pressure": "B",
        "friction_mu_w": 0.05,
        "friction_d": 0.4,
        "wetting_water_fraction": 0.1,
    }
    assert {k: params[k] for k in expected} == expected
    scene = layer.build(params)
    water, sand = scene.phases
    assert (water.name, water.granular) == ("water", None)
    assert sand.granular == Granular(
        2.0e-3, 2650.0, "submerged", 0.4, 0.6, 0.3, 0.5, 50.0, 1.0, 2e-3
    )
    # the starting viscosity of grains is eta_max, as in the Python granular slides
    assert (sand.rho0_kg_m3, sand.eta_pa_s) == (1900.0, 1.0)
    assert scene.physics == Physics(
        les=True,
        les_cs=0.1,
        water_phase=0,
        pore_pressure="B",
        friction_mu_w=0.05,
        friction_d=0.4,
        shifting="two_step",
        wetting_water_fraction=0.1,
        still_water_level_m=0.1,
    )
    # the hydrostatic start gives the submerged grains hydrostatic pore water below the exact
    # state's surface and leaves the water's own pore density at 0
    pt = scene.particles
    grains, fluid = (pt.kind == 0) & (pt.phase == 1), (pt.kind == 0) & (pt.phase == 0)
    assert np.count_nonzero(grains) == 20 * 4 and np.count_nonzero(fluid) == 20 * 6
    masses = np.array([120 * 1000.0, 80 * 1900.0]) * 0.01**2
    exact = layer.tank_state(params, masses)
    xy = np.column_stack([pt.x[grains], pt.y[grains]])
    pore = hydrostatic_pore_density(xy[:, 1], exact.surface_level, 1000.0, 9.81, 20.0)
    np.testing.assert_allclose(pt.rho_w[grains], pore, rtol=1e-12)  # the same formula
    assert np.all(pt.rho_w[fluid] == 0.0)
    assert np.all(pt.rho_w[grains] > 1000.0)
    # --set reaches the granular constants, checked as Granular checks them
    dry = layer.build(layer.resolve("smoke", sets={"regime_sand": "dry", "mu1_sand": "0.5"}))
    assert (dry.phases[1].granular.regime, dry.phases[1].granular.mu1) == ("dry", 0.5)
    with pytest.raises(CaseError, match=r"phases\.sand .*mu1, mu2 must satisfy"):
        layer.resolve("smoke", sets={"mu1_sand": "0.7"})
    with pytest.raises(CaseError, match=r"regime_sand .*'dry', 'submerged', 'wetting'"):
        layer.resolve("smoke", sets={"regime_sand": "soaked"})


def test_friction_method_key_reaches_the_physics(layer, tmp_path):
    # absent: no parameter, the solver's default (the momentum method)
    assert "friction_method" not in layer.resolve("smoke")
    assert layer.build(layer.resolve("smoke")).physics.friction_method == "momentum"
    path = edited(
        tmp_path,
        GRANULAR_FILE,
        "friction_d = 0.4",
        'friction_d = 0.4\nfriction_method = "traction"',
    )
    case = load_case_file(path)
    params = case.resolve("smoke")
    assert params["friction_method"] == "traction"
    assert case.build(params).physics.friction_method == "traction"
    # and --set switches it back
    back = case.resolve("smoke", sets={"friction_method": "momentum"})
    assert case.build(back).physics.friction_method == "momentum"


def test_granular_defaults_are_those_of_the_solver(tmp_path):
    keys = (
        "mu1 = 0.4\nmu2 = 0.6\ni0 = 0.3\nc_d = 0.5\nm_s = 50.0\neta_max = 1.0\neta_min = 2.0e-3\n"
    )
    case = load_case_file(edited(tmp_path, GRANULAR_FILE, 'regime = "submerged"\n' + keys, ""))
    assert case.build(case.resolve("smoke")).phases[1].granular == Granular(2.0e-3, 2650.0)


def test_submerged_layer_smoke_run_stays_at_rest(layer, tmp_path):
    res = run_case(layer, layer.resolve("smoke"), tmp_path, tier="smoke", progress=False)
    assert res["status"] == "ok" and res["t_reached"] == pytest.approx(0.2)
    m = res["metrics"]
    assert m["mass_rel_change"] == 0.0 and m["n_wall_penetrations"] == 0.0
    final = pd.read_csv(tmp_path / "particles_final.csv")
    speed = np.hypot(final["u_m_s"], final["v_m_s"])
    # Both layers start from their exact hydrostatic state, so only the start transient of the
    # discrete state moves them: measured at 0.2 s, grains 6.5 mm/s and water 16 mm/s, against
    # sqrt(g h) = 0.63 m/s for the 4 cm layer that a collapse or slide would approach. Bound:
    # 5 % of that (31 mm/s), 5x above the grains and 2x above the water.
    assert speed.max() < 0.05 * math.sqrt(9.81 * 0.04)
    # measured 1.96 %: the water probe's support reaches into the sand layer (the hydrostatic
    # tank's probes, all in water, stay within 0.93 %); bound twice that
    assert m["relerr_max_P_water_hydrostatic"] < 0.04


def test_rigid_phase_becomes_a_body_with_its_motion_model(block, tmp_path):
    params = block.resolve("smoke")
    expected = {"density_block": 2000.0, "motion_block": "slide", "mu_block": 0.25}
    assert {k: params[k] for k in expected} == expected
    assert "stop_travel_block" not in params and "initial_state_block" not in params
    scene = block.build(params)
    (body,) = scene.bodies
    assert scene.particles.n_fluid == 0 and scene.phases == []
    assert body.name == "block" and isinstance(body.motion, ConstrainedSlide)
    # direction (4, -3) normalised; the normal is its perpendicular against gravity
    np.testing.assert_allclose(body.motion.tangent, SLOPE_T, rtol=0, atol=1e-15)
    np.testing.assert_allclose(body.motion.normal, SLOPE_N, rtol=0, atol=1e-15)
    assert body.motion.mu == 0.25 and body.motion.stop_travel_m == math.inf
    assert body.mass_kg == pytest.approx(2000.0 * 0.4 * 0.2, rel=1e-12)  # shoelace: round-off
    n_r = len(body_particles(body, 0.04)[0])
    assert n_r > 0 and np.count_nonzero(scene.particles.body == 0) == n_r
    planar = block.build(block.resolve("smoke", variant="planar")).bodies[0].motion
    assert isinstance(planar, PlanarContact) and planar.contact_spacing_m == 0.02
    assert planar.walls == tuple(block.definition.walls.values()) and planar.mu == 0.25
    # a slope falling to the left, a clockwise polygon and a stop: the normal still points up
    # out of the bed, the polygon is turned counter-clockwise
    text = RIGID_FILE.read_text().replace("[4.0, -3.0]", "[-4.0, -3.0]\nstop_travel = 0.5")
    poly = "[[0.4, 2.7], [0.72, 2.46], [0.84, 2.62], [0.52, 2.86]]"
    path = tmp_path / "mirrored.toml"
    path.write_text(text.replace(poly, "[[0.52, 2.86], [0.84, 2.62], [0.72, 2.46], [0.4, 2.7]]"))
    shutil.copy(RIGID_CSV, tmp_path)
    case = load_case_file(path)
    mirrored = case.build(case.resolve("smoke")).bodies[0]
    np.testing.assert_allclose(mirrored.motion.normal, [-0.6, 0.8], rtol=0, atol=1e-15)
    assert mirrored.motion.stop_travel_m == case.resolve("smoke")["stop_travel_block"] == 0.5
    assert mirrored.mass_kg == pytest.approx(body.mass_kg, rel=1e-12)
    with pytest.raises(CaseError, match=r"motion_block \(phases\.block\.motion\).*'planar'"):
        block.resolve("smoke", sets={"motion_block": "roll"})
    with pytest.raises(CaseError, match=r"regions\.block \(phase block\).*mu must be >= 0"):
        block.resolve("smoke", sets={"mu_block": "-0.1"})


def test_a_planar_body_set_to_slide_needs_a_direction(tmp_path):
    path = edited(tmp_path, RIGID_FILE, 'motion = "slide"\nmu = 0.25\ndirection = [4.0, -3.0]', "")
    text = path.read_text().replace("[phases.block]", '[phases.block]\nmotion = "planar"')
    path.write_text(text.replace('motion_block = "planar"', 'motion_block = "slide"'))
    with pytest.raises(CaseFileError, match=r"variants\.planar: .*needs phases\.block\.direction"):
        load_case_file(path)


def test_fluid_around_a_body_is_cut_out_and_bodies_must_not_overlap(block, tmp_path):
    # water filling a quadrilateral on the bed that holds the block
    water = (
        '[phases.water]\nmodel = "newtonian"\nrho0 = 1000.0\neta = 1.0e-3\n\n'
        '[regions.water]\nphase = "water"\n'
        "polygon = [[0.3, 2.775], [1.0, 2.25], [1.0, 3.0], [0.3, 3.0]]\n\n[regions.block]"
    )
    case = load_case_file(edited(tmp_path, RIGID_FILE, "[regions.block]", water))
    scene = case.build(case.resolve("smoke"))
    pt = scene.particles
    fluid = np.column_stack([pt.x, pt.y])[pt.kind == 0]
    rigid = np.column_stack([pt.x, pt.y])[pt.body == 0]
    assert len(fluid) > 0 and scene.phases[0].name == "water"
    assert not PolygonPath(scene.bodies[0].polygon).contains_points(fluid).any()
    gap = np.min(np.hypot(*(fluid[:, None, :] - rigid[None, :, :]).transpose(2, 0, 1)))
    # points closer than dx/2 to the R particles go, the lattice neighbours one dx away stay
    assert gap == pytest.approx(0.04, rel=1e-9)
    # the hydrostatic state around a body needs a tank: this bed is an open line
    with pytest.raises(CaseError, match="must be a convex polygon"):
        case.resolve("smoke", sets={"initial_state_water": "hydrostatic"})
    twin = '[regions.twin]\nphase = "block"\npolygon = [[0.5, 2.7], [0.8, 2.7], [0.8, 2.8]]\n'
    case = load_case_file(
        edited(tmp_path, RIGID_FILE, "[numerics]", twin + "\n[numerics]", "b.toml")
    )
    with pytest.raises(CaseError, match=r"regions\.twin overlaps regions\.block"):
        case.build(case.resolve("smoke"))
    speck = '[regions.speck]\nphase = "block"\npolygon = [[2.0, 1.6], [2.01, 1.6], [2.0, 1.61]]\n'
    case = load_case_file(
        edited(tmp_path, RIGID_FILE, "[numerics]", speck + "\n[numerics]", "c.toml")
    )
    with pytest.raises(CaseError, match=r"regions\.speck holds no lattice point"):
        case.build(case.resolve("smoke"))


def test_rigid_block_smoke_run_follows_the_exact_slide(block, tmp_path):
    assert "rigid-block-incline" in discover_case_folders(CATALOGUE)
    # Bounds (m, m/s). Slide: RK4 integrates the uniform acceleration exactly
    # (tests/test_rigid_motion.py), so only round-off accumulates over the N = 200 steps, at
    # most N eps |s| = 200 x 2.2e-16 x 1.96 m = 9e-14 m (speed: 1.7e-13 m/s); bound 1e-12
    # (measured 1.8e-15 m, 1.4e-14 m/s). Planar: the impulse solver stops at 1e-12 m/s per
    # step, so the speed errs by at most N 1e-12 = 2e-10 m/s and the travel by
    # N^2 dt 1e-12 / 2 = 1e-10 m (as in tests/test_rigid_motion.py; measured 1.1e-11 m and
    # 2.2e-11 m/s).
    bounds = {None: (1e-12, 1e-12), "planar": (1e-10, 2e-10)}
    for variant, (s_bound, u_bound) in bounds.items():
        out = tmp_path / str(variant)
        params = block.resolve("smoke", variant=variant)
        res = run_case(block, params, out, tier="smoke", progress=False)
        assert res["status"] == "ok" and res["t_reached"] == pytest.approx(1.0)
        m = res["metrics"]
        assert m["body_displacement_max_abs_error_m"] < s_bound
        assert m["body_speed_max_abs_error_m_s"] < u_bound
        # a case of bodies alone reports no fluid health metrics
        assert "mass_rel_change" not in m and "min_wall_distance_dx" not in m
        series = pd.read_csv(out / "body_series.csv")
        assert list(series.columns) == ["t_s", "displacement_S_m", "speed_U_m_s"]
        np.testing.assert_allclose(series["t_s"], np.linspace(0.0, 1.0, 101), atol=1e-12)
        # CSV round-trip at 10 significant digits (the harness's float format): 1e-9 relative
        np.testing.assert_allclose(
            series["displacement_S_m"], 0.5 * BLOCK_A * series["t_s"] ** 2, rtol=1e-9, atol=1e-12
        )
        history = pd.read_csv(out / "body_history.csv")
        assert set(history["name"]) == {"block"} and len(history) == res["n_steps"] + 1
        assert res["reference"]["bodies"]["block"]["mass_kg_m"] == pytest.approx(160.0)
    # the metric can fail: mu = 0.3 lowers a by 9.81 x 0.8 x 0.05 = 0.39 m/s^2, 0.2 m by 1 s
    wrong = block.resolve("smoke", sets={"mu_block": "0.3"})
    res = run_case(block, wrong, tmp_path / "wrong", tier="smoke", progress=False)
    assert res["metrics"]["body_displacement_max_abs_error_m"] == pytest.approx(0.1962, rel=1e-6)


def test_a_run_that_ends_early_gets_nan_metrics_with_the_reason(column):
    params = column.resolve("smoke")
    scene = column.build(params)
    observers = column.observers(params, scene)
    view = ParticleView.of(scene.particles, 0.0, 0, scene.numerics)
    for obs in observers:
        obs(view)
    # as if the run's checks had stopped it right after t = 0
    out = column.evaluate(params, scene, observers, RunSummary())
    declared = ("rmse_P1_exact", "nrmse_max_P1_exact", "relerr_mean_P1_hydrostatic")
    assert all(math.isnan(out.metrics[k]) for k in declared)
    assert any("references.exact spans t in [0.5, 1] s" in n for n in out.notes)
    assert any("relerr_mean_P1_hydrostatic is NaN" in n for n in out.notes)


def test_overlapping_regions_are_refused_when_the_lattice_is_built(tmp_path):
    text = CASE_FILE.read_text() + (
        '\n[regions.more]\nphase = "water"\npolygon = [[0.0, 0.0], [0.1, 0.0], [0.1, 0.05]]\n'
    )
    path = tmp_path / "overlap.toml"
    path.write_text(text)
    shutil.copy(DATA / "water_column_p1.csv", tmp_path)
    case = load_case_file(path)
    with pytest.raises(CaseError, match=r"overlap\.toml: regions\.more overlaps regions\.water"):
        case.build(case.resolve("smoke"))


# Malformed variants of water_column.toml: (old text, new text, what the message must name).
MALFORMED = {
    "unknown-key": ('title = "Water', 'colour = "blue"\ntitle = "Water', ["'colour'", "one of"]),
    "wrong-type": ("c0 = 20.0", 'c0 = "fast"', ["numerics.c0", "finite number > 0 (m/s)"]),
    "missing-key": ('kind = "verification"\n', "", ["missing required key 'kind'", "validation"]),
    "polygon-2-vertices": (
        "polygon = [[0.0, 0.0], [0.2, 0.0], [0.2, 0.1], [0.0, 0.1]]",
        "polygon = [[0.0, 0.0], [0.2, 0.0]]",
        ["regions.water.polygon", "at least 3 [x, y] points"],
    ),
    "probe-outside-domain": (
        "P1 = [0.1, 0.05]",
        "P1 = [0.3, 0.05]",
        ["outputs.pressure_probes.P1", "inside the domain"],
    ),
    "unknown-phase": ('phase = "water"', 'phase = "oil"', ["regions.water.phase", "['water']"]),
    "csv-column-missing": (
        'y_col = "p_kPa"',
        'y_col = "p_MPa"',
        ["references.exact", "column 'p_MPa' not found", "'p_kPa'"],
    ),
    "csv-file-missing": (
        'file = "water_column_p1.csv"',
        'file = "gone.csv"',
        ["references.exact", "gone.csv", "file not found"],
    ),
    "unknown-model": (
        'model = "newtonian"',
        'model = "mu_i"',
        ["phases.water.model", "['granular', 'newtonian', 'rigid']", "'mu_i'"],
    ),
    "not-toml": ("[domain]", "[domain", ["TOML"]),
    "gauge-without-still-level": (
        "still_water_level = 0.1\n",
        "",
        ["missing required key 'still_water_level'", "height"],
    ),
    "variant-unknown-parameter": (
        "c0 = 30.0",
        "c00 = 30.0",
        ["variants.stiff", "unknown parameter 'c00'"],
    ),
    "bad-initial-state": (
        'initial_state = "rest"',
        'initial_state = "moving"',
        ["regions.water.initial_state", "['hydrostatic', 'rest']"],
    ),
    "undefined-normalisation": (
        'kind = "nrmse_max"',
        'kind = "nrmse_range"',
        ["metrics[1].kind", "zero range"],
    ),
    "gravity-twice": (
        "magnitude = 9.81",
        "vector = [0.0, -9.81]\nmagnitude = 9.81",
        ["gravity", "either vector or magnitude"],
    ),
    "unknown-series": ('series = "P1"', 'series = "P9"', ["metrics[0].series", "'G1', 'P1'"]),
    "physics-unknown-key": (
        "[numerics]",
        '[physics]\nles_model = "smagorinsky"\n\n[numerics]',
        ["unknown key 'physics.les_model'", "les", "water_phase"],
    ),
    "physics-les-not-bool": (
        "[numerics]",
        '[physics]\nles = "yes"\n\n[numerics]',
        ["physics.les", "a boolean"],
    ),
    "body-series-without-body": (
        "[outputs.wave_gauges]",
        '[outputs.body_series.S]\nbody = "water"\nquantity = "x"\n\n[outputs.wave_gauges]',
        ["outputs.body_series.S", "no body", 'model = "rigid"'],
    ),
}
# The same for the granular test case (submerged_layer.toml): its phase and [physics] table.
MALFORMED_GRANULAR = {
    "negative-d_s": ("d_s = 2.0e-3", "d_s = -2.0e-3", ["phases.sand.d_s", "> 0 (m)"]),
    "missing-rho_grain": (
        "rho_grain = 2650.0\n",
        "",
        ["missing required key 'phases.sand.rho_grain'", "kg/m^3"],
    ),
    "string-i0": ("i0 = 0.3", 'i0 = "0.3"', ["phases.sand.i0", "a finite number > 0 (-)"]),
    "negative-mu1": ("mu1 = 0.4", "mu1 = -0.1", ["phases.sand.mu1", ">= 0"]),
    "mu2-below-mu1": ("mu2 = 0.6", "mu2 = 0.3", ["phases.sand.mu2", ">= mu1 = 0.4"]),
    "eta_min-above-eta_max": (
        "eta_min = 2.0e-3",
        "eta_min = 2.0",
        ["phases.sand.eta_min", "eta_max = 1]"],
    ),
    "unknown-regime": (
        'regime = "submerged"',
        'regime = "soaked"',
        ["phases.sand.regime", "['dry', 'submerged', 'wetting']"],
    ),
    "viscosity-key": ("m_s = 50.0", "m_s = 50.0\neta = 1.0", ["unknown key 'phases.sand.eta'"]),
    "wet-grains-without-water": (
        'water_phase = "water"\n',
        "",
        ["tiers.smoke", "regime_sand = 'submerged'", "physics.water_phase"],
    ),
    "water-phase-not-newtonian": (
        'water_phase = "water"',
        'water_phase = "sand"',
        ["physics.water_phase", "['water']", "'sand'"],
    ),
    "unknown-shifting": (
        'shifting = "two_step"',
        'shifting = "three_step"',
        ["physics.shifting", "'two_step'"],
    ),
    "negative-friction": (
        "friction_mu_w = 0.05",
        "friction_mu_w = -0.05",
        ["physics.friction_mu_w", ">= 0"],
    ),
    "unknown-friction-method": (
        "friction_d = 0.4",
        'friction_d = 0.4\nfriction_method = "rolling"',
        ["physics.friction_method", "['momentum', 'traction']"],
    ),
    "friction_d-above-1": (
        "friction_d = 0.4",
        "friction_d = 1.5",
        ["physics.friction_d", "[0, 1]"],
    ),
    "colliding-parameters": (
        "[regions.sand]",
        '[phases.max_sand]\nmodel = "newtonian"\nrho0 = 1000.0\neta = 1.0\n\n[regions.sand]',
        ["phases.max_sand.eta", "phases.sand.eta_max", "'eta_max_sand'"],
    ),
}
# The same for the rigid catalogue case (rigid_block_incline.toml): its phase, its region and
# the body series.
MALFORMED_RIGID = {
    "missing-density": (
        "density = 2000.0\n",
        "",
        ["missing required key 'phases.block.density'", "kg/m^3"],
    ),
    "unknown-motion": (
        'motion = "slide"',
        'motion = "roll"',
        ["phases.block.motion", "['planar', 'prescribed', 'slide']", "'roll'"],
    ),
    "slide-without-direction": (
        "direction = [4.0, -3.0]\n",
        "",
        ["missing required key 'phases.block.direction'", "[x, y]"],
    ),
    "zero-direction": (
        "direction = [4.0, -3.0]",
        "direction = [0.0, 0.0]",
        ["phases.block.direction", "non-zero"],
    ),
    "negative-mu": ("mu = 0.25", "mu = -0.25", ["phases.block.mu", ">= 0"]),
    "zero-stop-travel": (
        "direction = [4.0, -3.0]",
        "direction = [4.0, -3.0]\nstop_travel = 0.0",
        ["phases.block.stop_travel", "> 0 (m)"],
    ),
    "body-initial-state": (
        'phase = "block"',
        'phase = "block"\ninitial_state = "rest"',
        ["regions.block.initial_state", "rigid phase"],
    ),
    "body-outside-domain": (
        "[0.4, 2.7], [0.72",
        "[-0.4, 2.7], [0.72",
        ["regions.block.polygon", "inside the domain"],
    ),
    "series-unknown-body": (
        'body = "block"',
        'body = "brick"',
        ["outputs.body_series.S.body", "['block']", "'brick'"],
    ),
    "series-unknown-quantity": (
        'quantity = "displacement"',
        'quantity = "travel"',
        ["outputs.body_series.S.quantity", "'displacement'", "'speed'"],
    ),
    "series-unknown-key": (
        'quantity = "speed"',
        'quantity = "speed"\nunits = "m/s"',
        ["unknown key 'outputs.body_series.U.units'", "body, marker, quantity"],
    ),
    "series-named-like-nothing": (
        'series = "S"',
        'series = "s"',
        ["metrics[0].series", "['S', 'U']"],
    ),
    "variant-unknown-motion": (
        'motion_block = "planar"',
        'motion_block = "planer"',
        [
            "variants.planar",
            "motion_block (phases.block.motion)",
            "['slide', 'planar', 'prescribed']",
        ],
    ),
}


@pytest.mark.parametrize(
    ("base", "variant"),
    [(CASE_FILE, v) for v in MALFORMED]
    + [(GRANULAR_FILE, v) for v in MALFORMED_GRANULAR]
    + [(RIGID_FILE, v) for v in MALFORMED_RIGID],
)
def test_malformed_file_names_file_key_and_expectation(base, variant, tmp_path):
    table = {CASE_FILE: MALFORMED, GRANULAR_FILE: MALFORMED_GRANULAR, RIGID_FILE: MALFORMED_RIGID}
    old, new, needles = table[base][variant]
    bad = edited(tmp_path, base, old, new, f"bad_{variant.replace('-', '_')}.toml")
    with pytest.raises(CaseFileError) as info:
        load_case_file(bad)
    message = str(info.value)
    assert bad.name in message
    for needle in needles:
        assert needle in message
    if variant.startswith("csv-"):
        assert isinstance(info.value, ReferenceDataError)


def test_discover_rejects_two_files_with_one_name(tmp_path):
    for stem in ("a", "b"):
        (tmp_path / f"{stem}.toml").write_text(CASE_FILE.read_text())
    shutil.copy(DATA / "water_column_p1.csv", tmp_path)
    with pytest.raises(CaseFileError, match=r"b\.toml: name 'toml-water-column' is already used"):
        discover(tmp_path)


TWO_LAYER_FILE = CATALOGUE / "hydrostatic_two_layer" / "case.toml"
STUDY = '[studies.convergence]\nmetrics = ["p_relerr_mean_P_water", "p_relerr_mean_P_oil"]'


def test_a_case_file_declares_the_studies_a_python_case_does():
    case = load_case_file(TWO_LAYER_FILE)
    study = case.spec.convergence
    assert study.dx == {"standard": (0.02, 0.01, 0.005)}
    assert (
        set(study.metrics)
        == set(study.expected_order)
        == {
            "p_relerr_mean_P_water",
            "p_relerr_mean_P_oil",
        }
    )
    assert study.expected_order["p_relerr_mean_P_oil"][:2] == (1.0, 2.5)
    assert study.h_exponent == 1.0  # h/dx fixed unless the file says otherwise
    # a file without [studies] declares none
    assert load_case_file(BLOCK_TANK_FILE).spec.convergence.metrics == ()
    # the plain tank declares its own (docs/error-budget.md)
    assert load_case_file(TANK_FILE).spec.convergence.metrics == (
        "p_relerr_mean_P_mid",
        "p_relerr_mean_P_low",
    )


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        # a studied metric without its band could never fail the gate
        (STUDY, STUDY.replace(', "p_relerr_mean_P_oil"', ""), "must name the metrics of"),
        ("standard = [0.02, 0.01, 0.005]", "paper = [0.02, 0.01]", "no tier 'paper'"),
        ("standard = [0.02, 0.01, 0.005]", "standard = [0.02]", "at least two spacings"),
        ("min = 1.0\nmax = 2.5", "min = 3.0\nmax = 2.5", "a number > min = 3"),
        (
            "[studies.convergence]",
            '[studies.stability.grids.c]\nc1 = ["10"]\n\n[studies.convergence]',
            "unknown parameter 'c1'",
        ),
        ("[studies.convergence]", "[studies.convergence]\nh_exponent = 1.5", r"> 0 and <= 1"),
    ],
)
def test_a_malformed_study_is_refused_naming_the_key(tmp_path, old, new, message):
    with pytest.raises(CaseFileError, match=message):
        load_case_file(edited(tmp_path, TWO_LAYER_FILE, old, new))


def test_the_numerics_of_the_python_cases_are_case_file_keys(tmp_path):
    path = edited(
        tmp_path,
        TANK_FILE,
        'viscous_wall = "free_slip"',
        'viscous_wall = "free_slip"\nviscous_integrator = "rkl2"\nmax_energy_growth = 0.01',
    )
    case = load_case_file(path)
    params = case.resolve("smoke")
    assert (params["viscous_integrator"], params["max_energy_growth"]) == ("rkl2", 0.01)
    numerics = case.build(params).numerics
    assert (numerics.viscous_integrator, numerics.max_energy_growth) == ("rkl2", 0.01)
    with pytest.raises(CaseFileError, match="viscous_integrator must be one of"):
        load_case_file(
            edited(tmp_path, TANK_FILE, 'viscous_wall = "free_slip"', 'viscous_integrator = "x"')
        )


def test_a_reference_that_outlasts_the_run_is_scored_over_the_overlap(tmp_path):
    # the exact table runs to 1 s; a run to 0.5 s is scored on its 11 points up to 0.5 s
    block = load_case_file(RIGID_FILE)
    params = block.resolve("smoke", sets={"t_end": "0.5"})
    result = run_case(block, params, tmp_path / "run", tier="smoke", progress=False)
    assert np.isfinite(result["metrics"]["body_displacement_max_abs_error_m"])
    assert any("scored over t in [0, 0.5] s only" in n for n in result["notes"])


def test_a_metric_window_picks_its_reference_times(tmp_path):
    path = edited(
        tmp_path,
        RIGID_FILE,
        'name = "body_speed_max_abs_error_m_s"',
        'name = "body_speed_max_abs_error_m_s"\nt_start = 0.5\nt_end = 0.4',
    )
    with pytest.raises(CaseFileError, match=r"t_end must be a time > t_start = 0.5 s"):
        load_case_file(path)
    late = edited(
        tmp_path,
        RIGID_FILE,
        'name = "body_speed_max_abs_error_m_s"',
        'name = "body_speed_max_abs_error_m_s"\nt_start = 0.5',
        name="late.toml",
    )
    case = load_case_file(late)
    params = case.resolve("smoke", sets={"t_end": "0.3"})
    result = run_case(case, params, tmp_path / "late", tier="smoke", progress=False)
    # the window starts after the run ended: nothing to score, and the notes say why
    assert math.isnan(result["metrics"]["body_speed_max_abs_error_m_s"])
    assert any("fewer than two reference times in the window" in n for n in result["notes"])


def test_a_body_marker_follows_a_point_of_the_rotating_body():
    # a body spinning at omega about its fixed centroid: the marker at (1, 0) runs on the unit
    # circle, with velocity omega x r
    t = np.linspace(0.0, 1.0, 11)
    omega = 2.0
    history = pd.DataFrame(
        {
            "x_m": 0.0 * t,
            "y_m": 0.0 * t,
            "angle_rad": omega * t,
            "u_m_s": 0.0 * t,
            "v_m_s": 0.0 * t,
            "omega_rad_s": omega + 0.0 * t,
        }
    )
    track = marker_track(history, (1.0, 0.0))
    np.testing.assert_allclose(track["x"], np.cos(omega * t), atol=1e-15)
    np.testing.assert_allclose(track["y"], np.sin(omega * t), atol=1e-15)
    np.testing.assert_allclose(track["u"], -omega * np.sin(omega * t), atol=1e-15)
    np.testing.assert_allclose(track["v"], omega * np.cos(omega * t), atol=1e-15)
    travel = BodySeries("M", "block", "travel_x", (1.0, 0.0)).values(history, np.zeros(2))
    np.testing.assert_allclose(travel, np.cos(omega * t) - 1.0, atol=1e-15)


def test_a_still_water_level_of_zero_gets_a_gauge_band(tmp_path):
    # the default band was the level itself, so a level at y = 0 made it 0 and the file failed
    path = edited(tmp_path, CASE_FILE, "still_water_level = 0.1", "still_water_level = 0.0")
    params = load_case_file(path).resolve("smoke")
    assert params["gauge_band"] == 0.15  # the domain reaches from y = 0 to 0.15 m
    assert load_case_file(CASE_FILE).resolve("smoke")["gauge_band"] == pytest.approx(0.1)


PROFILE_AND_RUNOUT = """
[outputs.profiles.S]
kind = "surface"
time = 0.0
x = [0.01, 0.19]

[outputs.runouts.F]
phase = "water"

[references.still]
file = "still_surface.csv"
x_col = "x_m"
y_col = "y_m"
x_units = "m"
y_units = "m"
provenance = "the still level y = 0.1 m of the file's water column (PROVENANCE.md)"

[[metrics]]
series = "S"
reference = "still"
kind = "max_abs_error"
name = "surface_max_abs_error_m"

[references.exact]"""


def test_a_surface_profile_and_a_runout_are_declared_and_scored(tmp_path):
    path = edited(tmp_path, CASE_FILE, "\n[references.exact]", PROFILE_AND_RUNOUT)
    shutil.copy(DATA / "still_surface.csv", tmp_path)
    case = load_case_file(path)
    params = case.resolve("smoke", sets={"t_end": "0.05"})
    result = run_case(case, params, tmp_path / "run", tier="smoke", progress=False)
    m = result["metrics"]
    # at rest the kernel-sum level 1/2 sits within half a spacing of the last row's top (0.1 m);
    # measured 0.32 mm at dx = 10 mm
    assert m["surface_max_abs_error_m"] < 0.5 * params["dx"]
    # the column fills the tank from wall to wall: its front is the last row, dx/2 off the wall
    # (measured 0.19505 m: the row has moved 0.05 mm in 0.05 s)
    assert m["runout_F_final_m"] == pytest.approx(0.2 - 0.5 * params["dx"], abs=0.25 * params["dx"])
    assert {"profile_S", "runouts"} <= set(result["files"])


def test_a_profile_the_run_does_not_reach_is_nan_with_a_note(tmp_path):
    path = edited(
        tmp_path,
        CASE_FILE,
        "\n[references.exact]",
        PROFILE_AND_RUNOUT.replace("time = 0.0", "time = 0.5"),
    )
    shutil.copy(DATA / "still_surface.csv", tmp_path)
    case = load_case_file(path)
    result = run_case(
        case,
        case.resolve("smoke", sets={"t_end": "0.05"}),
        tmp_path / "r",
        tier="smoke",
        progress=False,
    )
    assert math.isnan(result["metrics"]["surface_max_abs_error_m"])
    assert any("did not reach S" in n for n in result["notes"])


def test_the_contiguous_front_leaves_out_a_detached_particle():
    x = np.array([0.0, 0.01, 0.02, 0.03, 0.2])
    assert contiguous_front(x, +1, gap=0.05) == 0.03
    assert contiguous_front(x, -1, gap=0.05) == 0.0
    assert contiguous_front(x, +1, gap=0.5) == 0.2


def test_water_around_a_body_starts_in_its_exact_hydrostatic_state_and_stays(tmp_path):
    case = load_case_file(BLOCK_TANK_FILE)
    params = case.resolve("smoke")
    result = run_case(case, params, tmp_path / "run", tier="smoke", progress=False)
    m = result["metrics"]
    # at t = 0 the probes read the exact state around the block to round-off (measured 8e-14)
    for probe in ("P_left", "P_right", "P_above"):
        assert m[f"p_relerr_start_{probe}"] < 1e-10
    # and the 2 s at c0 = 20 m/s trip no check; the mean error above the block over the run is
    # 0.38 % (measured): the bound 1 % is the issue's
    assert result["status"] == "ok" and m["n_wall_penetrations"] == 0
    assert m["p_relerr_mean_P_above"] < 0.01
    # the water (0.3 - 0.02 m^2: the lattice inside the block is left out) stands as high as
    # the block makes it, 0.3 m, less the weak compression g H^2 / (2 c0^2) = 1.1 mm; without
    # the displacement it would stand at 0.28 m
    level = result["reference"]["hydrostatic"]["surface_level_m"]
    assert level == pytest.approx(0.3 - 9.81 * 0.3**2 / (2 * 20.0**2), abs=2e-4)
