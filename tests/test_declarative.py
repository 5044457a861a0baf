"""Declarative (TOML) cases: loading, the lattice, --set, smoke runs and malformed files."""

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from cases.case import CaseError
from cases.declarative import CaseFileError, discover, load_case_file
from cases.harness import run_case
from cases.references import ReferenceDataError
from solver.simulation import ParticleView, RunSummary

DATA = Path(__file__).parent / "data" / "toml_case"
CASE_FILE = DATA / "water_column.toml"
CATALOGUE = Path(__file__).resolve().parent.parent / "cases" / "catalogue"
TANK_FILE = CATALOGUE / "hydrostatic_tank.toml"


@pytest.fixture(scope="module")
def column():
    return load_case_file(CASE_FILE)


@pytest.fixture(scope="module")
def tank():
    return load_case_file(TANK_FILE)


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
    }
    assert {k: params[k] for k in expected} == expected
    # The CSV holds ms and kPa; the file's mapping turns them into s (shifted by 0.5 s) and Pa.
    ref = column.spec.references["exact"]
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
    assert "hydrostatic-tank" in [c.name for c in discover(CATALOGUE)]
    res = run_case(tank, tank.resolve("smoke"), tmp_path, tier="smoke", progress=False)
    assert res["status"] == "ok"
    m = res["metrics"]
    assert m["mass_rel_change"] == 0.0 and m["n_wall_penetrations"] == 0.0
    # Measured at dx = 0.02 over [0, 1] s: mean 0.44 % / 0.38 %, max 0.93 % / 0.70 % at
    # P_mid / P_low; the slope basin's hydrostatic smoke run allows 2.5 % / 4 %.
    for probe in ("P_mid", "P_low"):
        assert m[f"p_relerr_mean_{probe}"] < 0.01
        assert m[f"p_relerr_max_{probe}"] < 0.02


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
    "unsupported-model": (
        'model = "newtonian"',
        'model = "mu_i"',
        ["phases.water.model", "not supported yet", '"newtonian"'],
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
}


@pytest.mark.parametrize("variant", MALFORMED)
def test_malformed_file_names_file_key_and_expectation(variant, tmp_path):
    old, new, needles = MALFORMED[variant]
    text = CASE_FILE.read_text()
    assert text.count(old) >= 1
    bad = tmp_path / f"bad_{variant.replace('-', '_')}.toml"
    bad.write_text(text.replace(old, new, 1))
    shutil.copy(DATA / "water_column_p1.csv", tmp_path)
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
