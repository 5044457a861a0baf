"""The scene-assembly helpers shared by the Python and TOML cases, and the schema's typed tables."""

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from cases.declarative import discover, load_case_file
from cases.hydrostatic import Layer, TankHydrostatics
from cases.probes import sample_times
from cases.scene_assembly import (
    BOUNDS_MARGIN_DX,
    hydrostatic_start,
    padded_bounds,
    tilted_gravity,
)
from cases.schema import CaseDefinition, RegionSpec, read_case_definition
from solver.geometry import lattice_points

CATALOGUE = Path(__file__).resolve().parent.parent / "cases" / "catalogue"


def test_padded_bounds_grow_the_bounding_box_by_the_margin():
    points = np.array([[0.5, -1.0], [2.0, 3.0], [1.0, 0.0]])
    m = BOUNDS_MARGIN_DX * 0.1
    assert padded_bounds(points, 0.1) == (0.5 - m, 2.0 + m, -1.0 - m, 3.0 + m)
    assert all(isinstance(v, float) for v in padded_bounds(points, 0.1))


def test_tilted_gravity_turns_g_from_minus_y_towards_plus_x():
    assert tilted_gravity(9.81, 0.0) == (0.0, -9.81)
    gx, gy = tilted_gravity(9.81, 30.0)
    assert gx == pytest.approx(9.81 / 2) and gy == pytest.approx(-9.81 * math.sqrt(3) / 2)
    assert math.hypot(gx, gy) == pytest.approx(9.81)


def test_sample_times_end_on_the_multiple_of_dt_nearest_t_end():
    assert np.array_equal(sample_times(1.0, 0.25), [0.0, 0.25, 0.5, 0.75, 1.0])
    assert sample_times(1.04, 0.1)[-1] == pytest.approx(1.0)


def test_hydrostatic_start_moves_particles_down_along_g_and_compresses_them():
    tank = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    dx, rho0 = 0.05, np.array([1000.0])
    pts = lattice_points(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.5], [0.0, 0.5]]), dx)
    phase = np.zeros(len(pts), dtype=int)

    def state(masses: np.ndarray, compressible: bool) -> TankHydrostatics:
        c0 = 20.0 if compressible else math.inf
        return TankHydrostatics(tank, [Layer(1000.0, float(masses[0]))], (0.0, -9.81), c0, 7.0)

    moved, rho, exact = hydrostatic_start(pts, phase, rho0, dx, state)
    assert np.array_equal(moved[:, 0], pts[:, 0])  # along g only
    assert np.all(moved[:, 1] <= pts[:, 1] + 1e-12) and np.all(rho > 1000.0)
    # both states hold the particle set's mass, so the exact surface lies just below 0.5 m
    assert exact.surface_level == pytest.approx(0.5, abs=0.01)


def test_read_case_definition_gives_typed_tables():
    spec = read_case_definition(CATALOGUE / "hydrostatic_tank" / "case.toml")
    assert isinstance(spec, CaseDefinition) and spec.name == "hydrostatic-tank"
    (region,) = spec.regions
    assert isinstance(region, RegionSpec) and region.polygon.shape == (4, 2)
    assert spec.tiers["smoke"].dx_m == 0.02 and spec.defaults["c0"] == 20.0
    assert spec.origins["c0"] == "numerics.c0"


def test_a_case_folder_of_its_own_is_discovered_with_its_reference(tmp_path, monkeypatch):
    """The layout of one folder per case: reference paths stay relative to the TOML file."""
    folder = tmp_path / "rigid_block_incline"
    folder.mkdir()
    for name in ("case.toml", "rigid_block_incline_exact.csv"):
        shutil.copy(CATALOGUE / "rigid_block_incline" / name, folder / name)
    (case,) = discover(folder)
    assert case.name == "rigid-block-incline"
    assert {c.source.parent for c in case.definition.references.values()} == {folder.resolve()}
    monkeypatch.chdir(tmp_path)
    again = load_case_file("rigid_block_incline/case.toml")
    assert again.default_parameters() == case.default_parameters()
