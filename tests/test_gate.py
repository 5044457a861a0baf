"""Tests of the regression gate (cases.gate) with synthetic results, no simulations."""

from __future__ import annotations

import io
import json
import math
from contextlib import closing
from pathlib import Path
from typing import Any

import pytest

from cases import gate, store
from solver import atomic_write

KEY = "stratified-column|smoke|default"
STRAT = "stratified-column|standard|density_diffusion=incremental_same_phase"
STRAT_HYDRO = STRAT + ",initial_state=hydrostatic"
METRICS = {
    "p_relerr_mean_P1": 0.04,
    "p_relerr_max_Pint": 0.10,
    "settle_time_P2": None,
    "mass_rel_change": 0.0,
}


def make_result(
    *,
    tier: str = "smoke",
    variant: str = "default",
    status: str = "ok",
    started: str = "2026-01-01T00:00:00+00:00",
    digest: str = "h0",
    **metrics: float | None,
) -> dict[str, Any]:
    """A result dict with the keys the gate and the store read."""
    return {
        "case": "stratified-column",
        "tier": tier,
        "variant": variant,
        "status": status,
        "metrics": {**METRICS, **metrics},
        "input_hash": digest,
        "started_utc": started,
        "git_commit": "abc",
        "solver_fingerprint": "f00",
    }


@pytest.fixture
def ref_path(tmp_path: Path) -> Path:
    path = tmp_path / "self_reference.json"
    gate.bless([make_result()], path)
    return path


def _check(
    results: list[dict[str, Any]],
    ref_path: Path,
    thresholds: dict[str, Any] | None = None,
    **kw: Any,
) -> gate.GateReport:
    return gate.check(results, gate.load_self_reference(ref_path), thresholds or {}, **kw)


def test_identical_set_passes(ref_path: Path) -> None:
    report = _check([make_result()], ref_path)
    assert report.ok and report.n_runs == 1
    assert {r.metric for r in report.rows} == {"status", *METRICS}
    assert report.table().startswith("regression gate: 0 failure(s)")
    assert "p_relerr_mean_P1" in report.table(all_rows=True)


def test_rise_beyond_tolerance_fails_with_size_of_change(ref_path: Path) -> None:
    report = _check([make_result(p_relerr_mean_P1=0.05)], ref_path)
    assert not report.ok
    [row] = report.failures
    assert (row.metric, row.verdict) == ("p_relerr_mean_P1", "beyond tolerance")
    assert row.change_abs == pytest.approx(0.01)
    assert row.change_rel == pytest.approx(0.25)
    table = report.table()
    assert "p_relerr_mean_P1" in table and "+0.01" in table and "+25 %" in table
    assert "beyond tolerance" in table and "1 failure(s)" in table


def test_change_within_tolerance_passes(ref_path: Path) -> None:
    # Default rel_tol 1e-6: a change of 1e-8 relative is inside, 1e-5 is outside.
    assert _check([make_result(p_relerr_mean_P1=0.04 * (1 + 1e-8))], ref_path).ok
    assert not _check([make_result(p_relerr_mean_P1=0.04 * (1 - 1e-5))], ref_path).ok
    # abs_tol covers metrics whose reference is zero.
    assert _check([make_result(mass_rel_change=1e-10)], ref_path).ok
    assert not _check([make_result(mass_rel_change=1e-6)], ref_path).ok


def test_status_change_to_unstable_is_a_regression(ref_path: Path) -> None:
    report = _check([make_result(status="unstable")], ref_path)
    [row] = report.failures
    assert (row.metric, row.reference, row.value, row.verdict) == (
        "status",
        "ok",
        "unstable",
        "status regressed",
    )
    assert "status regressed" in report.table()


def test_nan_transitions_fail(ref_path: Path) -> None:
    report = _check([make_result(p_relerr_mean_P1=float("nan"), settle_time_P2=3.2)], ref_path)
    verdicts = {r.metric: r.verdict for r in report.failures}
    assert verdicts == {"p_relerr_mean_P1": "became NaN", "settle_time_P2": "no longer NaN"}
    result = make_result()
    del result["metrics"]["p_relerr_max_Pint"]
    assert [r.verdict for r in _check([result], ref_path).failures] == ["metric missing"]


def test_missing_run_is_reported(ref_path: Path) -> None:
    # a case not run this time is listed as missing but has not regressed; the run without a
    # reference is listed as new
    report = _check([make_result(variant="c0-x2")], ref_path)
    assert report.ok
    assert report.counts() == {"regressed": 0, "improved": 0, "changed": 0, "missing": 1, "new": 1}
    table = report.table()
    assert "1 missing, 1 new" in table and "c0-x2" in table
    # asked for, a missing run fails
    report = _check([make_result(variant="c0-x2")], ref_path, require_all=True)
    [row] = report.failures
    assert (row.case, row.tier, row.variant, row.verdict) == (
        "stratified-column",
        "smoke",
        "default",
        "missing",
    )
    assert "missing" in report.table()


def test_tier_filter_limits_references_and_runs(ref_path: Path) -> None:
    # Checking the standard tier must not call the smoke reference missing.
    report = _check([make_result(tier="standard")], ref_path, tier="standard")
    assert report.ok and report.rows == [] and report.n_runs == 1
    assert not _check([], ref_path, tier="smoke").ok


def test_latest_of_duplicate_results_counts(ref_path: Path) -> None:
    old = make_result(p_relerr_mean_P1=0.9, started="2025-01-01T00:00:00+00:00")
    assert _check([make_result(), old], ref_path).ok


THRESHOLDS = {
    STRAT: {"p_relerr_mean_P1": {"max": 0.01}},
    "stratified-column|*|*": {"p_relerr_max_Pint": {"min": 0.2}},
}


def test_threshold_violation_fails_with_excess() -> None:
    run = make_result(tier="standard", variant=STRAT.split("|")[2], p_relerr_mean_P1=0.015)
    report = gate.check([run], {}, THRESHOLDS)
    verdicts = {(r.metric, r.verdict) for r in report.failures}
    assert verdicts == {("p_relerr_mean_P1", "above max"), ("p_relerr_max_Pint", "below min")}
    above = next(r for r in report.failures if r.metric == "p_relerr_mean_P1")
    assert above.change_abs == pytest.approx(0.005) and above.change_rel == pytest.approx(0.5)
    assert "max 0.01" in report.table() and "+50 %" in report.table()


def test_threshold_met_and_unmatched_runs_pass() -> None:
    run = make_result(
        tier="standard", variant=STRAT.split("|")[2], p_relerr_mean_P1=0.005, p_relerr_max_Pint=0.3
    )
    report = gate.check([run], {}, THRESHOLDS)
    assert report.ok and len(report.rows) == 2
    assert (
        gate.check([make_result(tier="paper", variant="x")], {}, {STRAT: THRESHOLDS[STRAT]}).rows
        == []
    )


def test_threshold_fails_nan_and_unstable_runs() -> None:
    variant = STRAT.split("|")[2]
    nan_run = make_result(tier="standard", variant=variant, p_relerr_mean_P1=None)
    assert [r.verdict for r in gate.check([nan_run], {}, {STRAT: THRESHOLDS[STRAT]}).failures] == [
        "NaN"
    ]
    unstable = make_result(
        tier="standard", variant=variant, status="unstable", p_relerr_mean_P1=0.001
    )
    report = gate.check([unstable], {}, {STRAT: THRESHOLDS[STRAT]})
    assert [(r.metric, r.verdict) for r in report.failures] == [("status", "unstable")]


def test_repository_thresholds_file_loads_with_the_settling_bound() -> None:
    thresholds = gate.load_thresholds(gate.DEFAULT_THRESHOLDS)
    assert "_note" in thresholds
    for key in (STRAT, STRAT_HYDRO):
        assert thresholds[key] == {
            f"p_relerr_mean_{p}": {"max": 0.01} for p in ("P1", "Pint", "P2")
        }
    # The keys are the variant tags the harness writes for these validation-matrix entries.
    assert (
        STRAT_HYDRO.split("|")[2]
        == "density_diffusion=incremental_same_phase,initial_state=hydrostatic"
    )
    good = make_result(
        tier="standard",
        variant=STRAT_HYDRO.split("|")[2],
        p_relerr_mean_Pint=0.002,
        p_relerr_mean_P2=0.003,
        p_relerr_mean_P1=0.004,
    )
    assert gate.check([good], {}, thresholds).ok
    bad = dict(good, metrics={**good["metrics"], "p_relerr_mean_P2": 0.02})
    assert [r.metric for r in gate.check([bad], {}, thresholds).failures] == ["p_relerr_mean_P2"]


def test_repository_self_reference_file_is_valid() -> None:
    ref = gate.load_self_reference(gate.DEFAULT_SELF_REFERENCE)
    assert "_note" in ref and "spread_from" in ref["_note"]
    assert any(k.split("|")[1] == "smoke" for k in ref if not k.startswith("_"))


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ([], "expected a JSON object"),
        ({"stratified-column|standard": {"m": {"max": 1}}}, "'stratified-column|standard'"),
        ({"a|b|c": {"m": 0.01}}, "'a|b|c' metric 'm'"),
        ({"a|b|c": {"m": {"below": 1}}}, "'a|b|c' metric 'm'"),
        ({"a|b|c": {"m": {"max": "0.01"}}}, "'a|b|c' metric 'm': max must be a finite number"),
        ({"a|b|c": {"m": {"max": math.nan}}}, "'a|b|c' metric 'm': max must be a finite number"),
        ({"a|b|c": {"m": {"min": 2, "max": 1}}}, "'a|b|c' metric 'm': min 2 > max 1"),
        ({"a|b|c": {}}, "'a|b|c'"),
    ],
)
def test_malformed_thresholds_name_the_key(data: Any, match: str) -> None:
    with pytest.raises(ValueError, match=match.replace("|", r"\|")):
        gate.validate_thresholds(data)
    with pytest.raises(ValueError, match=match.replace("|", r"\|")):
        gate.check([], {}, data)


def test_malformed_thresholds_file(tmp_path: Path) -> None:
    path = tmp_path / "thresholds.json"
    path.write_text('{"a|b|c": {"m": {"max": }}}')
    with pytest.raises(ValueError, match="not valid JSON"):
        gate.load_thresholds(path)
    path.write_text(json.dumps({"a|b|c": {"m": {"mx": 1}}}))
    with pytest.raises(ValueError, match=r"thresholds\.json: 'a\|b\|c' metric 'm'"):
        gate.load_thresholds(path)


def test_malformed_self_reference_names_the_key() -> None:
    with pytest.raises(ValueError, match=r"'a\|b\|c' metric 'm'"):
        gate.validate_self_reference({"a|b|c": {"m": {"value": 1.0, "rel_tol": -1, "abs_tol": 0}}})
    with pytest.raises(ValueError, match=r"'a\|b\|c' metric 'm'"):
        gate.validate_self_reference({"a|b|c": {"m": 1.0}})


def test_bless_writes_atomically_and_keeps_other_tiers(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "self_reference.json"
    gate.bless([make_result(tier="standard")], path, tier="standard")
    doc = gate.bless([make_result(), make_result(variant="c0-x2")], path)
    assert set(k for k in doc if not k.startswith("_")) == {
        KEY,
        "stratified-column|smoke|c0-x2",
        "stratified-column|standard|default",
    }
    assert json.loads(path.read_text()) == doc
    entry = doc[KEY]
    assert entry["_status"] == "ok"
    assert entry["settle_time_P2"] == {"value": None, "rel_tol": 1e-6, "abs_tol": 1e-9}
    assert set(doc["_blessed"]) == {"smoke", "standard"}
    # Re-blessing a tier replaces its entries as a whole.
    doc = gate.bless([make_result()], path)
    assert "stratified-column|smoke|c0-x2" not in doc
    before = path.read_text()

    def fail_replace(src: str, dst: str) -> None:
        raise OSError("disk full")

    # the one atomic write of the suite (solver.atomic_write) fails at its rename
    monkeypatch.setattr(atomic_write.os, "replace", fail_replace)
    with pytest.raises(OSError, match="disk full"):
        gate.bless([make_result(p_relerr_mean_P1=1.0)], path)
    assert path.read_text() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["self_reference.json"]


def test_bless_refuses_empty_or_bad_input(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="no 'smoke' results"):
        gate.bless([make_result(tier="standard")], tmp_path / "r.json")
    with pytest.raises(ValueError, match="tolerances"):
        gate.bless([make_result()], tmp_path / "r.json", rel_tol=-1.0)
    assert not (tmp_path / "r.json").exists()


def test_measure_spread() -> None:
    a = [make_result(p_relerr_mean_P1=0.04), make_result(variant="v", p_relerr_mean_P1=1.0)]
    b = [
        make_result(p_relerr_mean_P1=0.04 * (1 + 1e-7)),
        make_result(variant="v", p_relerr_mean_P1=1.0 + 2e-7),
    ]
    spread = gate.measure_spread(a, b)
    assert spread["p_relerr_mean_P1"] == pytest.approx(2e-7, rel=1e-6)
    assert spread["settle_time_P2"] == 0.0 and spread["mass_rel_change"] == 0.0
    assert gate.measure_spread(a, [make_result(settle_time_P2=1.0)])["settle_time_P2"] == math.inf
    with pytest.raises(ValueError, match="share no"):
        gate.measure_spread(a, [make_result(tier="paper")])


def test_bless_with_spread_sets_and_records_tolerances(tmp_path: Path) -> None:
    a = [make_result(p_relerr_mean_P1=0.04)]
    b = [make_result(p_relerr_mean_P1=0.04 * (1 + 3e-8))]
    doc = gate.bless(b, tmp_path / "r.json", spread_from=(a, b))
    assert doc[KEY]["p_relerr_mean_P1"]["rel_tol"] == pytest.approx(3e-7, rel=1e-6)
    assert doc[KEY]["p_relerr_max_Pint"]["rel_tol"] == gate.REL_TOL_FLOOR
    assert doc["_blessed"]["smoke"]["spread"]["p_relerr_mean_P1"] == pytest.approx(3e-8, rel=1e-6)
    # The run-to-run noise it measured passes; ten times more than the spread does not.
    ref = gate.load_self_reference(tmp_path / "r.json")
    assert gate.check(a, ref, {}).ok
    assert not gate.check([make_result(p_relerr_mean_P1=0.04 * (1 + 1e-5))], ref, {}).ok
    with pytest.raises(ValueError, match="settle_time_P2"):
        gate.bless(b, tmp_path / "r.json", spread_from=(a, [make_result(settle_time_P2=2.0)]))


def test_main_check_end_to_end(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    history, ref = tmp_path / "h.sqlite", tmp_path / "ref.json"
    thresholds = tmp_path / "thresholds.json"
    thresholds.write_text(json.dumps({"_note": "test"}))
    kw: dict[str, Any] = {
        "history": history,
        "self_reference_path": ref,
        "thresholds_path": thresholds,
    }
    assert gate.main_check(**kw) == 2
    assert "--bless" in capsys.readouterr().err
    store.record_result(make_result(), history)
    out = io.StringIO()
    assert gate.main_check(do_bless=True, out=out, **kw) == 0
    assert "blessed 1 smoke run(s)" in out.getvalue()
    assert gate.main_check(out=io.StringIO(), **kw) == 0
    store.record_result(
        make_result(started="2026-02-01T00:00:00+00:00", p_relerr_mean_P1=0.05), history
    )
    out = io.StringIO()
    assert gate.main_check(out=out, **kw) == 1
    assert "p_relerr_mean_P1" in out.getvalue() and "+25 %" in out.getvalue()
    thresholds.write_text(json.dumps({"a|b": {}}))
    assert gate.main_check(out=io.StringIO(), **kw) == 2
    assert "'a|b'" in capsys.readouterr().err


def test_main_check_imports_run_dirs(tmp_path: Path) -> None:
    runs = tmp_path / "runs" / "stratified-column" / "smoke" / "default"
    runs.mkdir(parents=True)
    (runs / "result.json").write_text(json.dumps(make_result()))
    history = tmp_path / "h.sqlite"
    out = io.StringIO()
    assert (
        gate.main_check(
            history=history,
            do_bless=True,
            runs_dir=tmp_path / "runs",
            self_reference_path=tmp_path / "ref.json",
            out=out,
        )
        == 0
    )
    assert "imported 1 new run(s)" in out.getvalue()
    with closing(store.open_store(history)) as conn:
        assert len(store.latest_runs(conn)) == 1


def test_bless_of_some_cases_keeps_every_other_entry(tmp_path: Path) -> None:
    path = tmp_path / "self_reference.json"
    gate.bless([make_result(), make_result(variant="c0-x2")], path)
    old_column = json.loads(path.read_text())[KEY]
    wedge = {**make_result(p_relerr_mean_P1=0.5), "case": "heinrich-wedge"}
    # the store's latest smoke runs include a changed column run: a partial bless ignores it
    doc = gate.bless([make_result(p_relerr_mean_P1=9.0), wedge], path, cases=["heinrich-wedge"])
    assert doc[KEY] == old_column and "stratified-column|smoke|c0-x2" in doc
    assert doc["heinrich-wedge|smoke|default"]["p_relerr_mean_P1"]["value"] == 0.5
    assert set(doc["_blessed"]) == {"smoke", "smoke:heinrich-wedge"}
    with pytest.raises(ValueError, match="of taylor-green"):
        gate.bless([make_result()], path, cases=["taylor-green"])


def test_answers_are_reported_apart_and_cases_filter(ref_path: Path) -> None:
    worse = _check([make_result(p_relerr_mean_P1=0.05)], ref_path)
    better = _check([make_result(p_relerr_mean_P1=0.03)], ref_path)
    assert [r.kind for r in worse.failures] == ["regressed"]
    assert [r.kind for r in better.failures] == ["improved"]  # fails: re-bless to accept
    assert "improved (fails)" in better.table()
    assert _check([make_result(status="warning")], ref_path).failures[0].kind == "regressed"
    # --cases: another case's regression and missing runs are out of scope
    other = {**make_result(p_relerr_mean_P1=9.0), "case": "couette"}
    report = _check([make_result(), other], ref_path, cases=["stratified-column"])
    assert report.ok and report.n_runs == 1
    report = _check([make_result()], ref_path, cases=["couette"], require_all=True)
    assert not report.ok and report.n_runs == 0 and report.rows == []
