"""Trade studies (cases.trade): error against cost over numerical options and resolutions."""

import json

import numpy as np
import pandas as pd
import pytest

from cases.case import CaseError
from cases.registry import get_case
from cases.trade import profile_difference, resolution_orders, trade_study
from cli.main import main
from reports.figures import trade as trade_figure


def _profiles(y_run_offset: float) -> tuple[pd.DataFrame, pd.DataFrame]:
    x = np.linspace(0.0, 1.0, 101)
    bed = np.zeros_like(x)
    window = np.abs(x - 0.5) <= 0.2 + 1e-12
    y = np.where(window, 0.1 * (1.0 - np.abs(x - 0.5) / 0.2), 0.0).clip(0.0)
    ref = pd.DataFrame({"x_m": x, "bed_m": bed, "y_t0.5_m": y})
    run = pd.DataFrame({"x_m": x, "bed_m": bed, "y_t0.5_m": y + y_run_offset * window})
    return run, ref


def test_profile_difference_is_the_range_normalised_error_over_the_slide():
    # 41 slide samples (a triangle 0 to 0.1 m high) raised by 0.01 m: the bare bed is left
    # out, so the NRMSE is exactly 0.01 / 0.1 (not diluted by the 60 bed samples)
    run, ref = _profiles(0.01)
    assert profile_difference(run, ref) == {"profile_nrmse_vs_ref_t0.5": pytest.approx(0.1)}
    same, _ = _profiles(0.0)
    assert profile_difference(same, ref)["profile_nrmse_vs_ref_t0.5"] == 0.0


def test_profile_difference_skips_tables_that_are_not_slide_profiles():
    # a channel's profiles.csv (velocity against height) has no bed: its error is the case's
    # own against the exact solution, so the trade study adds none (it used to raise KeyError)
    velocity = pd.DataFrame({"y_m": [0.0, 0.05, 0.1], "u_t0.5_m_s": [0.0, 0.1, 0.0]})
    _, ref = _profiles(0.0)
    assert profile_difference(velocity, velocity) == {}
    assert profile_difference(velocity, ref) == {}


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    runs = tmp_path_factory.mktemp("trade")
    case = get_case("tajnesaei-dry")
    return runs, trade_study(
        case,
        {"viscous_integrator": ["explicit", "rkl2"]},
        [0.004],
        tier="smoke",
        sets={"t_end": "0.08"},
        reference={"viscous_integrator": "explicit"},
        runs_dir=runs,
    )


def test_trade_study_records_cost_and_the_error_against_the_reference(study):
    runs, st = study
    on_disk = json.loads(
        (runs / "tajnesaei-dry" / "trade-smoke" / "default" / "trade.json").read_text()
    )
    assert on_disk["points"] == st["points"] and len(st["points"]) == 2
    explicit, rkl2 = st["points"]
    for p in st["points"]:
        assert p["status"] == "ok" and p["wall_s"] > 0.0 and p["n_steps"] > 0
        assert p["wall_s_per_simulated_s"] == pytest.approx(p["wall_s"] / 0.08, rel=1e-9)
    # the reference point carries no error against itself
    assert not any(k.startswith("profile_nrmse_vs_ref") for k in explicit["metrics"])
    # RKL2 against explicit at the first profile time ([T] = 1): measured 0.0012; the bound is
    # a tenth of the 1 % a user would call a visible difference in a slide profile
    assert 0.0 < rkl2["metrics"]["profile_nrmse_vs_ref_t0.0782"] < 1e-2


def test_trade_report_section_draws_the_study(study):
    runs, _ = study
    page = trade_figure.section(runs)
    assert page.count("<svg") == 1 and "viscous_integrator=explicit" in page


def test_trade_figure_colours_and_marks_by_the_study_s_own_grid_axes():
    # a study over another option than eta_max and the viscous integrator (the precision
    # study) names its own values in the legend, not the Grilli study's
    points = [
        {
            "dx": 0.01,
            "params": {"precision": precision},
            "status": "ok",
            "wall_s": wall,
            "metrics": {"mass_rel_change": 0.0, "u_l2_rel_max": err},
        }
        for precision, wall, err in (("float64", 2.0, 0.010), ("float32", 1.5, 0.011))
    ]
    study: dict = {"case": "poiseuille", "tier": "standard", "sets": {}, "points": points}
    study["grid"] = {"precision": ["float64", "float32"]}
    # the panel is the first error with a value to draw on a log axis (0 has none)
    assert trade_figure._panels(study) == ["u_l2_rel_max"]
    figure = trade_figure._figure(study)
    assert "precision = float32" in figure and "precision = float64" in figure
    assert "eta_max" not in figure


def test_a_reference_outside_the_grid_is_refused_before_any_run(tmp_path):
    with pytest.raises(CaseError, match="reference"):
        trade_study(
            get_case("tajnesaei-dry"),
            {"viscous_integrator": ["rkl2"]},
            [0.004],
            tier="smoke",
            reference={"viscous_integrator": "explicit"},
            runs_dir=tmp_path,
        )
    assert not any(tmp_path.iterdir())


def test_trade_cli_names_a_bad_grid_key(tmp_path, capsys):
    code = main(
        [
            "trade",
            "tajnesaei-dry",
            "--dx",
            "0.004",
            "--grid",
            "no_such_key=1,2",
            "--runs",
            str(tmp_path),
            "--quiet",
        ]
    )
    assert code == 2 and "no_such_key" in capsys.readouterr().err


def test_resolution_orders_recover_a_known_order(tmp_path):
    # profiles p(dx) = p_exact + 0.5 dx^2 on the slide: successive differences shrink by 4 per
    # halving, so the three-grid order is exactly 2 (up to rounding)
    x = np.linspace(0.0, 1.0, 201)
    y = np.where(np.abs(x - 0.5) <= 0.2, 0.1 * (1.0 - np.abs(x - 0.5) / 0.2), 0.0)
    chain = []
    for dx in (0.04, 0.02, 0.01):
        d = tmp_path / f"dx{dx}"
        d.mkdir()
        slide = np.abs(x - 0.5) <= 0.2
        frame = pd.DataFrame({"x_m": x, "bed_m": 0.0, "y_t0.3_m": y + 0.5 * dx**2 * slide})
        frame.to_csv(d / "profiles.csv", index=False)
        chain.append({"dx": dx, "status": "ok", "run_dir": str(d)})
    res = resolution_orders(chain)
    assert res["orders"]["t0.3"] == [pytest.approx(2.0, abs=1e-9)]
    assert resolution_orders(chain[:2]) == {}


def test_recorded_only_lists_unrun_points_without_running_them(study):
    # the module's study recorded explicit and RKL2 at 4 mm; 8 mm was never run
    runs, _ = study
    st = trade_study(
        get_case("tajnesaei-dry"),
        {"viscous_integrator": ["explicit", "rkl2"]},
        [0.008, 0.004],
        tier="smoke",
        sets={"t_end": "0.08"},
        runs_dir=runs,
        name="recorded-only",
        run_missing=False,
    )
    status = {(p["dx"], p["params"]["viscous_integrator"]): p["status"] for p in st["points"]}
    assert status == {
        (0.008, "explicit"): "not-run",
        (0.008, "rkl2"): "not-run",
        (0.004, "explicit"): "ok",
        (0.004, "rkl2"): "ok",
    }
    assert not (runs / "tajnesaei-dry" / "smoke" / "dx=0.008,t_end=0.08").exists()
    assert "not-run" in trade_figure.section(runs)
