"""The granular-column-collapse case: geometry, switches, the band of the published run-out
laws, its verdict, the rest metrics, a short run, and the agreement of the provenance table,
the laws module and criteria.json."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from cases.case import CaseError
from cases.catalogue.granular_column_collapse.case import (
    ASPECT_RATIOS,
    ETA_MAX_STUDY,
    SMOKE_ASPECT_RATIOS,
    column_size,
    deposit_metrics,
    floor_length,
    rest_metrics,
)
from cases.catalogue.granular_column_collapse.scaling_laws import (
    LAWS,
    band,
    band_margin,
    band_verdict,
)
from cases.catalogue.granular_slides import GRAINS, WATER
from cases.harness import run_case
from cases.registry import get_case
from solver.particles import KIND_FLUID

NAME = "granular-column-collapse"


@pytest.fixture(scope="module")
def case():
    return get_case(NAME)


def test_the_case_loads_with_its_matrix_and_tiers(case) -> None:
    assert case.kind == "validation" and {"smoke", "standard"} <= set(case.tiers)
    assert [run["aspect_ratio"] for run in case.validation_matrix] == list(ASPECT_RATIOS)
    assert [run["aspect_ratio"] for run in case.matrix("smoke")] == list(SMOKE_ASPECT_RATIOS)
    standard = case.matrix("standard")
    etas = {run["eta_max"] for run in standard if "eta_max" in run} | {1.0e3}
    assert etas == set(ETA_MAX_STUDY)
    for tier in case.tiers:
        for run in case.matrix(tier):
            params = case.resolve(tier, sets={k: str(v) for k, v in run.items()})
            assert params["viscous_integrator"] == "rkl2"


@pytest.mark.parametrize("a", ASPECT_RATIOS)
def test_the_scene_is_a_dry_mu_i_column_against_the_wall(case, a: float) -> None:
    params = case.resolve("smoke", sets={"aspect_ratio": str(a)})
    scene = case.build(params)
    pt = scene.particles
    fluid = pt.kind == KIND_FLUID
    # no water phase: no water particle, no water phase in the physics, no LES
    assert not np.any(pt.phase[fluid] == WATER)
    assert scene.physics.water_phase == -1 and not scene.physics.les
    # mu(I) on: the grains' phase carries the dry granular rheology
    granular = scene.phases[GRAINS].granular
    assert granular is not None and granular.regime == "dry"
    assert granular.mu1 == params["mu1"] and granular.eta_max_pa_s == params["eta_max"]
    # the column: L0 x H0 = A, H0 / L0 = a, filled by the lattice to the particle
    l0, h0 = column_size(params)
    assert h0 / l0 == pytest.approx(a) and l0 * h0 == pytest.approx(params["column_area"])
    dx = params["dx"]
    grains = fluid & (pt.phase == GRAINS)
    assert grains.sum() == round(l0 / dx) * round(h0 / dx)
    assert pt.x[grains].min() == pytest.approx(0.5 * dx)
    assert pt.y[grains].min() == pytest.approx(0.5 * dx)
    # the back wall's ghosts lie behind x = 0, the floor's below y = 0
    ghosts = ~fluid
    assert np.all((pt.x[ghosts] < 0.0) | (pt.y[ghosts] < 0.0) | (pt.x[ghosts] > l0))


def test_too_coarse_dx_is_refused(case) -> None:
    with pytest.raises(CaseError, match="too coarse"):
        case.resolve("smoke", dx=0.02, sets={"aspect_ratio": "8"})


def test_the_band_takes_the_smallest_and_largest_law_that_applies() -> None:
    assert band(0.5) == pytest.approx((0.6, 0.9))
    assert band(1.0) == pytest.approx((1.2, 1.8))
    # Lube's crossover (1.8 < a < 2.8): both of its branches, and Lajeunesse's linear one
    assert band(2.0) == pytest.approx((2.4, 3.6))
    assert band(2.5) == pytest.approx((3.0, 4.5))
    # above every crossover: the two 2/3 power laws
    assert band(8.0) == pytest.approx((1.9 * 4.0, 2.3 * 4.0))
    with pytest.raises(ValueError):
        band(0.0)


def test_the_band_verdict_from_a_given_run_out() -> None:
    assert band_verdict(0.75, 0.5) == 1.0
    assert band_verdict(0.6, 0.5) == 1.0 and band_verdict(0.9, 0.5) == 1.0  # edges inside
    assert band_verdict(0.59, 0.5) == 0.0 and band_verdict(0.91, 0.5) == 0.0
    assert band_verdict(5.32, 2.0) == 0.0
    assert math.isnan(band_verdict(math.nan, 2.0))
    assert band_margin(0.75, 0.5) == 0.0
    assert band_margin(0.5, 0.5) == pytest.approx(-0.1)
    assert band_margin(5.32, 2.0) == pytest.approx(1.72)


def test_rest_metrics_find_the_first_time_below_one_percent_of_the_peak() -> None:
    t = np.linspace(0.0, 1.0, 11)
    speed = np.array([0.0, 1.0, 2.0, 1.0, 0.5, 0.03, 0.019, 0.01, 0.03, 0.005, 0.004])
    m = rest_metrics(t, speed)
    assert m["peak_speed_m_s"] == 2.0
    assert m["rest_time_1pct_peak_s"] == pytest.approx(0.6)
    assert m["residual_speed_rel"] == pytest.approx(0.002)
    never = rest_metrics(t, np.r_[0.0, np.ones(10)])
    assert math.isnan(never["rest_time_1pct_peak_s"]) and never["residual_speed_rel"] == 1.0


def test_the_run_out_is_the_contiguous_deposit_not_a_detached_sheet(case) -> None:
    params = case.resolve("smoke", sets={"aspect_ratio": "0.5"})
    l0, h0 = column_size(params)
    h = 0.01  # gap 2h = 0.02 m
    # a deposit reaching 1.8 L0 with grains 0.01 m apart, then a sheet beyond a 0.05 m gap
    deposit = np.arange(0.0, 1.8 * l0 + 1e-9, 0.01)
    sheet = 1.8 * l0 + 0.05 + np.arange(0.0, 0.03, 0.01)
    x = np.linspace(0.0, floor_length(params), 400)
    surface = np.where(x <= 1.8 * l0, h0 * (1.0 - x / (1.8 * l0)), 0.0)
    surface[x >= sheet[0]] = 0.005  # the sheet is thicker than the front threshold
    m = deposit_metrics(params, np.r_[deposit, sheet], x, surface, np.full_like(x, h0), h)
    assert m["runout_norm"] == pytest.approx(0.8)
    assert m["runout_band_inside"] == 1.0 and m["runout_at_end_wall"] == 0.0
    assert m["detached_grain_fraction"] == pytest.approx(3 / (len(deposit) + 3))
    # the profile's front counts the sheet, to the last sample
    assert m["runout_profile_norm"] == pytest.approx((x[-1] - l0) / l0)
    assert m["final_wall_height_ratio"] == pytest.approx(1.0)


def test_a_short_smoke_run_writes_the_collapse_metrics(case, tmp_path) -> None:
    params = case.resolve("smoke", sets={"aspect_ratio": "0.5", "t_end": "0.05"})
    result = run_case(case, params, tmp_path / "run", tier="smoke", progress=False)
    assert result["status"] == "ok"
    m = result["metrics"]
    for key in (
        "runout_norm",
        "runout_band_inside",
        "runout_profile_norm",
        "detached_grain_fraction",
        "final_wall_height_ratio",
        "initial_wall_height_ratio",
        "peak_speed_m_s",
        "residual_speed_rel",
    ):
        assert key in m and np.isfinite(m[key]), key
    assert "rest_time_1pct_peak_s" in m
    assert (m["runout_band_lo"], m["runout_band_hi"]) == pytest.approx(band(0.5))
    assert m["runout_band_inside"] == band_verdict(m["runout_norm"], 0.5)
    # the surface detector reads the column's top within one smoothing length h = 2 dx of H0
    # (the kernel sum reaches 1/2 within h of the last row, which sits dx/2 below H0)
    h_rel = 2.0 * params["dx"] / m["column_height_m"]
    assert abs(m["initial_wall_height_ratio"] - 1.0) <= h_rel
    assert 0.0 < m["final_wall_height_ratio"] <= 1.0 + h_rel
    assert abs(m["mass_rel_change"]) < 1e-12


def _variant_aspect_ratio(variant: str, default: float) -> float:
    found = re.search(r"aspect_ratio=([0-9.]+)", variant)
    return float(found.group(1)) if found else default


def test_criteria_hold_the_band_of_the_provenance_numbers(case) -> None:
    folder = case.folder
    criteria = json.loads((folder / "criteria.json").read_text())
    provenance = (folder / "PROVENANCE.md").read_text()
    default_a = case.default_parameters()["aspect_ratio"]
    keys = [k for k in criteria if not k.startswith("_")]
    judged = {_variant_aspect_ratio(k.split("|")[2], default_a) for k in keys}
    assert judged == set(ASPECT_RATIOS)
    for key in keys:
        a = _variant_aspect_ratio(key.split("|")[2], default_a)
        bounds = criteria[key]["runout_norm"]
        assert (bounds["min"], bounds["max"]) == pytest.approx(band(a), rel=1e-12), key
        # the band table of PROVENANCE.md, to its two decimals
        lo, hi = band(a)
        assert re.search(rf"\| {a:g} \| {lo:.2f} .*\| {hi:.2f} ", provenance), a
    # every law's prefactor, exponent and range appear in its row of the provenance table
    rows = [line for line in provenance.splitlines() if line.startswith("| ")]
    for law in LAWS:
        author = law.source.split(" et al.")[0]
        exponent = "1" if law.exponent == 1.0 else "2/3"
        limit = law.a_max if math.isfinite(law.a_max) else law.a_min
        assert any(
            author in row and f"| {law.prefactor:g} | {exponent} |" in row and f"{limit:g}" in row
            for row in rows
        ), law
        # the secondary quotations are marked as such in both places
        assert law.verified == (not any(author in r and "secondary" in r for r in rows)), law


def _report_run(tmp_path, a: float, runout: float, **params: object) -> dict:
    lo, hi = band(a)
    return {
        "_dir": str(tmp_path),
        "dx": 0.0025,
        "status": "ok",
        "wall_s": 1.0,
        "files": {},
        "parameters": {"aspect_ratio": a, "eta_max": 1.0e3, **params},
        "metrics": {
            "runout_norm": runout,
            "runout_band_lo": lo,
            "runout_band_hi": hi,
            "runout_band_inside": band_verdict(runout, a),
            "runout_at_end_wall": 0.0,
        },
    }


def test_the_report_draws_every_floor_treatment_against_the_laws(tmp_path) -> None:
    from cases.catalogue.granular_column_collapse.report import _floor, _floor_styles, section

    runs = [
        _report_run(tmp_path, 0.5, 2.7, viscous_wall="free_slip"),
        _report_run(tmp_path, 0.5, 0.98, viscous_wall="no_slip"),
        _report_run(tmp_path, 0.5, 0.8, friction_method="traction", mu_w=0.38),
        _report_run(tmp_path, 1.0, 1.9, friction_method="traction", mu_w=0.005),
    ]
    floors = [_floor(r) for r in runs]
    assert floors[:2] == ["free_slip", "no_slip"]
    # the traction runs are their own series, one per mu_w, never the momentum method's
    assert floors[2] == "traction, mu_w = 0.38, free_slip" and floors[3] != floors[2]
    styles = _floor_styles(runs)
    assert set(floors) <= set(styles)
    assert len({(m, c) for m, c, _ in styles.values()}) == len(styles)
    text = section(runs)
    assert text.count("<svg") == 1  # the run-out figure (no profile tables here)
    for floor in floors:
        assert floor in text
    assert text.count(">inside<") == 1 and text.count(">outside<") == 3
