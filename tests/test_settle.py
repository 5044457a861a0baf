"""The damped settle before t = 0 (cases.settle) on a start from rest."""

from __future__ import annotations

from pathlib import Path

import pytest

from cases.declarative import load_case_file
from cases.harness import run_case
from cases.settle import settle

COLUMN = Path(__file__).parent / "data" / "toml_case" / "water_column.toml"


def _run(tmp_path: Path, settle_time: str) -> dict:
    case = load_case_file(COLUMN)
    params = case.resolve("smoke", sets={"settle_time": settle_time})
    return run_case(case, params, tmp_path / settle_time, tier="smoke", progress=False)


def test_a_rest_start_settled_first_is_ten_times_closer_to_equilibrium(tmp_path):
    # From rest the column compresses and rings: the mean error at P1 against the exact
    # hydrostatic state over the run is 0.87 % (measured); settled for 0.5 s first it is
    # 0.084 %. The bound, a factor 5, leaves half of the measured factor 10 to spare.
    plain, settled = _run(tmp_path, "0"), _run(tmp_path, "0.5")
    key = "relerr_mean_P1_hydrostatic"
    assert settled["metrics"][key] < plain["metrics"][key] / 5.0
    (event, *_) = settled["events"]
    assert event["kind"] == "settle" and "25 pieces of 0.02 s" in event["message"]
    assert not any(e["kind"] == "settle" for e in plain["events"])


def test_the_settle_throws_the_start_energy_away_and_restores_the_checks():
    case = load_case_file(COLUMN)
    scene = case.build(case.resolve("smoke"))
    numerics = scene.numerics
    report = settle(scene, 0.5, 0.02)
    # measured: 4.6e-3 J/m after the first piece, 1.8e-6 after the last
    assert report.kinetic_energy_last_j_m < 1e-2 * report.kinetic_energy_first_j_m
    assert scene.numerics is numerics and (scene.particles.u == 0.0).all()
    # the column sinks by its compression, a fraction of a spacing (1.4 mm at dx = 10 mm)
    assert 0.0 < report.largest_move_m < 0.5 * numerics.dx_m
    with pytest.raises(ValueError, match="duration and interval > 0"):
        settle(scene, 0.0, 0.02)
