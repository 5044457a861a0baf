"""Stability maps: classification of real smoke-tier runs, the CFL limit, files, CLI, report."""

import argparse
import json
import math
from pathlib import Path

import pandas as pd
import pytest

from cases.case import CaseError
from cases.registry import CATALOGUE, get_case
from cases.stability import (
    STABLE_ACCURATE,
    STABLE_INACCURATE,
    UNSTABLE,
    acoustic_limit,
    point_from_result,
    rk4_acoustic_cfl_limit,
    stability_dir,
    summary_table,
    sweep_grids,
    write_map,
)
from cli import stability as stability_command
from reports.build import load_runs
from reports.figures.stability import is_sweep_run, section

CASE = get_case("stratified-column")
# t_end = 2.5 s keeps the metric window [2, 2.5] s and the file inside a minute.
BASE = {"initial_state": "hydrostatic", "density_diffusion": "incremental_same_phase"}
GRIDS = {
    "cfl": {"cfl": ["0.5", "3.0", "4.0"], "t_end": ["2.5"]},
    "start": {"initial_state": ["rest"], "t_end": ["2.5"]},
    "molteni": {"density_diffusion": ["molteni"], "t_end": ["2.5"]},
}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    return tmp_path_factory.mktemp("stability")


@pytest.fixture(scope="module")
def points(runs):
    found = sweep_grids(CASE, GRIDS, base_sets=BASE, runs_dir=runs)
    return {(p.grid, p.label): p for p in found}


def test_cfl_half_from_the_hydrostatic_state_is_stable_and_accurate(points):
    p = points[("cfl", "cfl=0.5, t_end=2.5")]
    # measured 0.3 % at P2, ten times below the 3 % bound
    assert p.classification == STABLE_ACCURATE
    assert p.error < 0.01
    assert math.isnan(p.t_fail) and p.quantity == "" and p.message == ""
    assert p.wall_s > 0.0 and p.particle_steps > 0.0


@pytest.mark.parametrize("cfl", ["3.0", "4.0"])
def test_cfl_beyond_the_rk4_limit_is_stopped_with_a_clear_message(points, cfl):
    # Above the linear RK4 limit (2.49) the acoustic modes grow; the energy check (a closed,
    # viscous system cannot gain energy) stops the run long before the probes drift.
    p = points[("cfl", f"cfl={cfl}, t_end=2.5")]
    assert p.classification == UNSTABLE
    assert p.quantity in ("total energy growth (fraction of M g H)", "|rho - rho0| / rho0")
    assert "acoustic stability range" in p.cause and "acoustic stability range" in p.message
    assert 0.0 < p.t_fail < 0.5


def test_start_from_rest_is_stable_but_inaccurate_on_this_short_window(points):
    # The settling transient of the p = 0 start is still ringing over [2, 2.5] s at this
    # coarse tier: measured 6.3 % at P2, above the 3 % bound, with every check passed.
    p = points[("start", "initial_state=rest, t_end=2.5")]
    assert p.classification == STABLE_INACCURATE
    assert p.error > p.bound
    result = json.loads((Path(p.run_dir) / "result.json").read_text())
    assert result["status"] == "ok"


def test_molteni_across_the_interface_is_unstable(points):
    p = points[("molteni", "density_diffusion=molteni, t_end=2.5")]
    assert p.classification == UNSTABLE
    assert "phase interface" in p.cause
    assert p.t_fail < 0.1


def test_cfl_brackets_and_the_linear_rk4_limit(points):
    assert acoustic_limit(points.values()) == (0.5, 3.0)
    assert acoustic_limit(points.values(), accurate=True) == (0.5, 3.0)
    # Wendland C2, h = 2 dx: h max|G| = 1.136, so 2 sqrt(2) / 1.136
    assert rk4_acoustic_cfl_limit() == pytest.approx(2.49, abs=0.01)


def test_a_second_sweep_reuses_the_recorded_runs(runs, points):
    before = {
        label: json.loads((Path(p.run_dir) / "result.json").read_text())["started_utc"]
        for label, p in points.items()
    }
    again = sweep_grids(CASE, GRIDS, base_sets=BASE, runs_dir=runs)
    for p in again:
        result = json.loads((Path(p.run_dir) / "result.json").read_text())
        assert result["started_utc"] == before[(p.grid, p.label)]
        assert p.classification == points[(p.grid, p.label)].classification


def _result(status, error, events=(), failure=None, t_reached=4.0, penetrations=0):
    metrics = {"n_wall_penetrations": float(penetrations)}
    if error is not None:
        metrics["p_relerr_mean_P2"] = error
    return {
        "case": CASE.name,
        "status": status,
        "metrics": metrics,
        "events": list(events),
        "failure": failure,
        "t_reached": t_reached,
        "wall_s": 1.0,
        "particle_steps": 10.0,
        "n_steps": 5,
    }


CROSSING = {"t": 3.445, "kind": "wall_penetration", "message": "2 particle(s) passed through"}
STOP = (
    "unstable run: |rho - rho0| / rho0 = 0.1049 at particle 420 (x = 0.4444, y = -0.0564 m) at "
    "t = 3.74250 s (step 1497); likely cause: particles crossed a wall (6 so far)"
)


@pytest.mark.parametrize(
    ("result", "expected", "t_fail", "quantity"),
    [
        (_result("ok", 0.029), STABLE_ACCURATE, math.nan, ""),
        (_result("ok", 0.031), STABLE_INACCURATE, math.nan, ""),
        (_result("warning", 0.01, [CROSSING], penetrations=2), UNSTABLE, 3.445, "wall penetration"),
        # a warning for particles leaving the domain only is not an instability
        (_result("warning", 0.01), STABLE_ACCURATE, math.nan, ""),
        (
            _result("unstable", None, failure=STOP, t_reached=3.7425),
            UNSTABLE,
            3.7425,
            "|rho - rho0| / rho0",
        ),
        # the first failure is the earlier wall crossing, not the later stop
        (
            _result("unstable", None, [CROSSING], STOP, 3.7425, penetrations=6),
            UNSTABLE,
            3.445,
            "wall penetration",
        ),
    ],
)
def test_classification_rules(result, expected, t_fail, quantity):
    p = point_from_result(result, grid="g", params={"cfl": "1"}, run_dir="d")
    assert p.classification == expected
    assert p.t_fail == pytest.approx(t_fail, nan_ok=True)
    assert p.quantity == quantity
    if result["failure"]:
        assert p.cause == "particles crossed a wall (6 so far)"


def test_map_csv_and_report_section_from_the_result_files(runs, points, tmp_path):
    frame = pd.read_csv(write_map(list(points.values()), tmp_path / "map.csv"))
    assert len(frame) == 5
    assert set(frame["classification"]) == {STABLE_ACCURATE, STABLE_INACCURATE, UNSTABLE}
    assert {"cfl", "t_fail", "cause", "wall_s", "particle_steps"} <= set(frame.columns)
    recorded = load_runs(stability_dir(runs, CASE.name, "smoke"))
    assert recorded and all(is_sweep_run(r) for r in recorded)
    page = section(recorded)
    assert page.count("<svg") == 3  # one map per named grid
    assert "acoustic stability range" in page and "RK4 limit 2.49" in page
    # the same table from the points themselves (the SVGs differ in their date stamp only)
    assert page.split("</svg>")[-1] == section(list(points.values())).split("</svg>")[-1]
    assert "stable-inaccurate" in summary_table(list(points.values()))


def _cli(argv):
    sub = argparse.ArgumentParser().add_subparsers(dest="command")
    stability_command.add_parser(sub)
    return stability_command.run(sub.choices["stability"].parse_args(argv))


@pytest.mark.parametrize(
    ("grid", "needle"),
    [
        (["nonsense=1,2"], "unknown parameter 'nonsense'"),
        (["cfl=fast"], "expects a float"),
        (["cfl"], "--grid expects key=v1,v2"),
    ],
)
def test_bad_grid_exits_2_before_running_anything(grid, needle, tmp_path, capsys):
    argv = ["stratified-column", "--runs", str(tmp_path), "--quiet"]
    assert _cli([*argv, *(f"--grid={g}" for g in grid)]) == 2
    assert needle in capsys.readouterr().err
    assert not any(tmp_path.rglob("result.json"))


def test_cli_sweep_exits_0_with_an_unstable_point_and_writes_the_map(tmp_path, capsys):
    argv = ["stratified-column", "--grid", "cfl=4.0", "--grid", "t_end=0.5", "--quiet"]
    assert _cli([*argv, "--runs", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "unstable" in out and "linear RK4" in out
    assert (stability_dir(tmp_path, CASE.name, "smoke") / "map.csv").exists()


def test_a_finished_run_without_the_accuracy_metric_is_bad_input():
    with pytest.raises(CaseError, match="metric window"):
        point_from_result(_result("ok", None), grid="g", params={}, run_dir="d")


@pytest.mark.parametrize(
    "name", sorted(name for name, case in CATALOGUE.items() if case.spec.stability.grids)
)
def test_every_default_grid_resolves_and_has_an_accuracy_bound(name):
    # a grid key the case does not know would only fail when someone runs the sweep
    case = get_case(name)
    study = case.spec.stability
    assert study.accuracy is not None
    for grid in study.grids.values():
        for key, values in grid.items():
            for value in values:
                case.resolve("smoke", sets={**study.base_sets, key: value})


@pytest.fixture(scope="module")
def slide_points(runs):
    # the dry slide's default base (0.1 s) and RKL2, as its default cfl grid runs them
    found = sweep_grids(
        get_case("tajnesaei-dry"),
        {"cfl": {"cfl": ["1.25", "3.0"], "viscous_integrator": ["rkl2"]}},
        runs_dir=runs,
    )
    return {p.label: p for p in found}


def test_granular_slide_at_the_paper_cfl_is_stable_and_accurate(slide_points):
    # measured |rho/rho0 - 1| = 0.15 % against the 3 % WCSPH-validity bound
    p = slide_points["cfl=1.25, viscous_integrator=rkl2"]
    assert p.classification == STABLE_ACCURATE and p.error < 0.01


def test_granular_slide_beyond_the_rk4_limit_stops_with_a_named_quantity(slide_points):
    # cfl 3.0 is above the linear RK4 acoustic limit (2.49 for h/dx = 2): stopped in ~10 steps
    p = slide_points["cfl=3.0, viscous_integrator=rkl2"]
    assert p.classification == UNSTABLE
    assert p.quantity and p.t_fail < 0.01
    assert "at particle" in p.message


def test_wedge_beyond_the_rk4_limit_runs_on_but_is_flagged_inaccurate(runs):
    # The wedge does not blow up at cfl 3.0 within 0.3 s, but its density deviation reaches
    # 5.1 % (1.0 % at the paper's cfl 1.25): the map shows it as stable-inaccurate, not silent.
    (p,) = sweep_grids(get_case("heinrich-wedge"), {"cfl": {"cfl": ["3.0"]}}, runs_dir=runs)
    assert p.classification == STABLE_INACCURATE and p.error > 0.03
