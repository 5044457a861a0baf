"""The convergence bands are enforced: a study whose order leaves its band fails the gate."""

from __future__ import annotations

import io
import json
from pathlib import Path

import pytest

from cases.convergence import FINEST_PAIR_SLACK, band_verdict
from cases.gate import convergence_rows, main_check
from cases.registry import get_case


def test_band_verdict_passes_inside_and_fails_outside() -> None:
    assert band_verdict(2.1, [2.2, 2.0], (1.5, 2.5))[0] == "pass"
    verdict, reason = band_verdict(0.8, [1.2, 0.44], (1.5, 2.5))
    assert verdict == "fail" and "outside the expected band" in reason
    assert band_verdict(2.6, [2.6, 2.6], (1.5, 2.5))[0] == "fail"
    # fitted order inside, finest pair too far below the minimum
    verdict, reason = band_verdict(1.6, [2.4, 1.5 - FINEST_PAIR_SLACK - 0.01], (1.5, 2.5))
    assert verdict == "fail" and "finest-pair" in reason
    assert band_verdict(1.6, [2.4, 1.5 - FINEST_PAIR_SLACK + 0.01], (1.5, 2.5))[0] == "pass"
    assert band_verdict(None, [], (1.0, 2.0))[0] == "fail"


def _study(case: str, errors: list[float], tier: str = "standard") -> dict:
    """A converge.json as `landslide-vv converge` writes it, for errors at dx, dx/2, dx/4."""
    from cases.metrics import observed_order

    dxs = [0.01, 0.005, 0.0025]
    metrics = get_case(case).spec.convergence.metrics
    est = observed_order(dxs, errors)
    return {
        "case": case,
        "tier": tier,
        "variant": "default",
        "resolutions": [
            {"dx": d, "errors": dict.fromkeys(metrics, e)} for d, e in zip(dxs, errors, strict=True)
        ],
        "orders": {m: {"order": est.order, "pairwise": list(est.pairwise)} for m in metrics},
    }


def _write(runs: Path, study: dict) -> None:
    folder = runs / study["case"] / f"converge-{study['tier']}" / "default"
    folder.mkdir(parents=True)
    (folder / "converge.json").write_text(json.dumps(study))


def test_gate_fails_a_study_whose_errors_do_not_fall(tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    # a broken run: the error stalls at 1e-2 (order ~0.4, the floor this gate exists to catch)
    _write(runs, _study("poiseuille", [3.4e-2, 1.5e-2, 1.1e-2]))
    # a healthy second-order study of another case, which must not fail
    _write(runs, _study("couette", [9.3e-3, 1.9e-3, 4.3e-4]))
    rows = convergence_rows(runs, "standard")
    by_case = {(r.case, r.ok) for r in rows}
    assert ("poiseuille", False) in by_case and ("couette", False) not in by_case
    empty_ref = tmp_path / "self_reference.json"
    empty_ref.write_text("{}")
    no_bounds = tmp_path / "thresholds.json"
    no_bounds.write_text("{}")
    common = {
        "history": tmp_path / "history.sqlite",
        "tier": "standard",
        "thresholds_path": no_bounds,
        "self_reference_path": empty_ref,
        "runs_dir": runs,
    }
    out = io.StringIO()
    assert main_check(**common, out=out) == 1
    assert "outside the expected band" in out.getvalue()
    # the same gate passes once the broken study is repaired
    (runs / "poiseuille" / "converge-standard" / "default" / "converge.json").write_text(
        json.dumps(_study("poiseuille", [2.5e-2, 5.5e-3, 1.25e-3]))
    )
    assert main_check(**common, out=io.StringIO()) == 0


@pytest.mark.parametrize("name", ["poiseuille", "couette", "taylor-green", "standing-wave"])
def test_every_band_can_fail(name: str) -> None:
    """A band is an interval that excludes zero order: a stalled error always fails it."""
    for lo, hi, why in get_case(name).spec.convergence.expected_order.values():
        assert 0.0 < lo - FINEST_PAIR_SLACK < hi and why


def test_a_joint_limit_study_grows_h_over_dx_and_fills_the_wall_support(tmp_path: Path) -> None:
    """h ~ dx^(1/2): h/dx = 2 (dx0/dx)^(1/2), and every run's ghosts fill its kernel support."""
    from cases.convergence import plan_convergence
    from solver.geometry import ghost_layers_for

    case = get_case("standing-wave")
    assert case.spec.convergence.h_exponent == 0.5
    plan = plan_convergence(case, [0.005, 0.02, 0.01], tier="standard", runs_dir=tmp_path)
    params = [r.params() for r in plan.requests]
    assert [p["dx"] for p in params] == [0.02, 0.01, 0.005]
    assert [p["h_over_dx"] for p in params] == pytest.approx(
        [2.0, 2.0 * 2**0.5, 4.0], rel=1e-5
    )  # 6 digits
    assert plan.folder.name == "default"
    assert [ghost_layers_for(q) for q in (2.0, 2.0 * 2**0.5, 4.0)] == [4, 6, 8]
    scene = case.build({**params[1], "dx": 0.02})
    pt = scene.particles
    ghost_y = pt.y[pt.kind != 0]
    # the deepest ghost row sits within dx of 2h below the bed (h = 2.83 dx: 6 rows)
    assert -ghost_y.min() == pytest.approx(5.5 * 0.02, abs=1e-9)
    # the fixed-h/dx contrast goes to its own folder, and every run keeps the case's h/dx
    fixed = plan_convergence(case, [0.02, 0.01], tier="standard", runs_dir=tmp_path, h_exponent=1)
    assert fixed.folder.name == "default,h_exponent=1"
    assert {r.params()["h_over_dx"] for r in fixed.requests} == {2.0}
    with pytest.raises(Exception, match=r"h_exponent must lie in \(0, 1\]"):
        plan_convergence(case, [0.02, 0.01], tier="standard", runs_dir=tmp_path, h_exponent=0)


def test_the_gate_judges_the_declared_study_only(tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    stalled = _study("standing-wave", [6.7e-3, 5.2e-3, 5.1e-3])
    _write(runs, {**stalled, "h_exponent": 1.0})  # a contrast study at fixed h/dx
    assert convergence_rows(runs, "standard") == []
    (runs / "standing-wave" / "converge-standard" / "default" / "converge.json").write_text(
        json.dumps({**stalled, "h_exponent": 0.5})
    )
    (row,) = convergence_rows(runs, "standard")
    assert not row.ok
