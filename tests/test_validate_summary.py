"""validate says what happened: a summary by outcome, and exit 1 on an unexpected failure."""

import pytest

import cases.criteria as criteria
from cases.criteria import Criterion, ExpectedFailure
from cli.main import main
from cli.validate import validate_summary


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    return tmp_path_factory.mktemp("validate")


def _validate(runs, capsys):
    argv = [
        "validate",
        "--tier",
        "smoke",
        "--cases",
        "poiseuille",
        "--runs",
        str(runs / "r"),
        "--history",
        str(runs / "h.sqlite"),
        "--no-report",
        "--no-stability",
        "--quiet",
        "--jobs",
        "1",
    ]
    rc = main(argv)
    return rc, capsys.readouterr().out


# an impossible bound: poiseuille's smoke velocity error is of the order of 1 %
IMPOSSIBLE = Criterion(
    "poiseuille", "u_l2_rel_max", "max", 1e-12, "derived", "test only", variant="default"
)


def test_validate_passes_and_summarises(runs, capsys):
    rc, out = _validate(runs, capsys)
    assert rc == 0, out
    assert "validate summary: 4 run(s), 0 reused; 4 passed, 0 failed" in out
    assert "[4/4] poiseuille" in out
    rc, out = _validate(runs, capsys)
    assert rc == 0 and "validate summary: 4 run(s), 4 reused; 4 passed" in out
    assert "reused (inputs unchanged since" in out


def test_an_unexpected_failure_exits_1_and_is_named(runs, capsys, monkeypatch):
    monkeypatch.setattr(criteria, "CRITERIA", (*criteria.CRITERIA, IMPOSSIBLE))
    rc, out = _validate(runs, capsys)
    assert rc == 1
    # the default run and the convergence study's run at the same dx (also variant default)
    assert "2 unexpected-fail" in out
    assert "unexpected-fail: poiseuille|smoke|default: u_l2_rel_max <= 1e-12" in out


def test_a_declared_failure_is_expected_and_exits_0(runs, capsys, monkeypatch):
    monkeypatch.setattr(criteria, "CRITERIA", (*criteria.CRITERIA, IMPOSSIBLE))
    declared = ExpectedFailure("poiseuille", "default", ("u_l2_rel_max",), "test only")
    monkeypatch.setattr(criteria, "EXPECTED_FAILURES", (declared,))
    rc, out = _validate(runs, capsys)
    assert rc == 0
    assert "2 expected-fail" in out and "0 unexpected-fail" in out


def test_a_missed_paper_value_is_reported_not_gated():
    paper = Criterion("c", "e", "max", 0.1, "paper", "p", gating=False)
    run = {"case": "c", "tier": "t", "variant": "v", "status": "ok", "metrics": {"e": 0.2}}
    text, n_unexpected = validate_summary([run])
    assert n_unexpected == 0  # no criterion of case "c" but the "*" ones: all pass
    orig = criteria.CRITERIA
    try:
        criteria.CRITERIA = (*orig, paper)
        text, n_unexpected = validate_summary([run])
    finally:
        criteria.CRITERIA = orig
    assert n_unexpected == 0
    assert "1 missed a reported criterion (paper values; not gated)" in text
    assert "reported: c|t|v: e <= 0.1 (0.2)" in text
