"""The input hash covers every input of a result: an edit to any of them recomputes the run."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import cases.inputs as inputs
from cases.declarative import load_case_file
from cases.harness import input_hash, run_case, stale_result
from cases.references import REFERENCE_DATA_ENV
from cases.registry import get_case

REPO = Path(__file__).resolve().parent.parent


def _run(case, out, **sets):
    params = case.resolve("smoke", sets={"t_end": "0.01", **sets})
    return run_case(case, params, out, tier="smoke", progress=False, checkpoint_every_s=0)


def _reused(case, out):
    """Run again; True when the result came from disk."""
    return "_reused" in _run(case, out)


@pytest.fixture
def cases_copy(tmp_path, monkeypatch):
    """A copy of the cases/ tree that the input hash reads instead of the checkout's."""
    root = tmp_path / "cases"
    shutil.copytree(REPO / "cases", root, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(inputs, "CASES_ROOT", root)
    return root


@pytest.fixture
def data_copy(tmp_path, monkeypatch):
    root = tmp_path / "reference_data"
    shutil.copytree(REPO / "reference_data", root)
    monkeypatch.setenv(REFERENCE_DATA_ENV, str(root))
    return root


def _append(path: Path, text: str) -> None:
    path.write_text(path.read_text() + text)


def test_a_rerun_with_unchanged_inputs_is_reused_and_says_so(tmp_path, cases_copy, data_copy):
    case = get_case("poiseuille")
    first = _run(case, tmp_path / "run")
    assert "_reused" not in first
    again = _run(case, tmp_path / "run")
    assert again["started_utc"] == first["started_utc"]
    assert again["_reused"].startswith("reused (inputs unchanged since ")
    assert first["started_utc"][:10] in again["_reused"]
    # the store never sees the marker, result.json never holds it
    assert "_reused" not in json.loads((tmp_path / "run" / "result.json").read_text())
    # the hash is reproducible from the recorded parameters (the report relies on it)
    assert input_hash(case, first["parameters"]) == first["input_hash"]
    assert set(first["inputs"]) == {"solver", "cases", "reference_data", "versions"}


@pytest.mark.parametrize(
    ("edit", "group"),
    [
        (lambda c, d: _append(c / "metrics.py", "\n# edited\n"), "cases"),
        (lambda c, d: _append(c / "probes.py", "\n# edited\n"), "cases"),
        (lambda c, d: _append(c / "catalogue" / "channel_flows.py", "\n# edited\n"), "cases"),
        (lambda c, d: _append(c / "catalogue" / "poiseuille" / "case.py", "\n# e\n"), "cases"),
        (
            lambda c, d: _append(
                c / "catalogue" / "rigid_block_incline" / "rigid_block_incline_exact.csv", "\n"
            ),
            "cases",
        ),
        (
            lambda c, d: _append(
                d / "grilli2017" / "slide_profiles" / "slide_profile_t0.17s.csv", "\n"
            ),
            "reference_data",
        ),
    ],
    ids=[
        "metrics.py",
        "probes.py",
        "shared-module",
        "case-folder",
        "catalogue-csv",
        "reference-csv",
    ],
)
def test_an_edited_input_recomputes_the_next_run(tmp_path, cases_copy, data_copy, edit, group):
    case = get_case("poiseuille")
    out = tmp_path / "run"
    first = _run(case, out)
    assert _reused(case, out)
    edit(cases_copy, data_copy)
    params = case.resolve("smoke", sets={"t_end": "0.01"})
    old, changed = stale_result(case, params, out)
    assert old["started_utc"] == first["started_utc"] and changed == [group]
    assert not _reused(case, out)
    assert _reused(case, out)


def test_a_driver_module_edit_recomputes_nothing(tmp_path, cases_copy, data_copy):
    case = get_case("poiseuille")
    out = tmp_path / "run"
    _run(case, out)
    _append(cases_copy / "store.py", "\n# edited\n")
    _append(cases_copy / "gate.py", "\n# edited\n")
    # what judges or shows results in a case folder: blessing or a new bound reruns nothing
    folder = cases_copy / "catalogue" / "poiseuille"
    _append(folder / "self_reference.json", "\n")
    _append(folder / "report.py", "\n")
    (folder / "criteria.json").write_text("{}\n")
    assert _reused(case, out)


def test_driver_modules_are_not_reached_from_the_cases():
    # DRIVER_MODULES are left out of the hash on the ground that no case imports them: check
    code = (
        "import sys, cases.registry, cases.harness, cases.convergence, cases.stability, "
        "cases.trade; bad = [m for m in ('cases.store', 'cases.gate', 'cases.criteria', "
        "'cases.deviations') "
        "if m in sys.modules]; print(bad); sys.exit(1 if bad else 0)"
    )
    proc = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_a_case_file_and_the_csv_it_reads_are_inputs(tmp_path, cases_copy, data_copy):
    src = REPO / "cases" / "catalogue" / "rigid_block_incline"
    shutil.copy(src / "case.toml", tmp_path / "block.toml")
    shutil.copy(src / "rigid_block_incline_exact.csv", tmp_path / "rigid_block_incline_exact.csv")
    case = load_case_file(tmp_path / "block.toml")
    params = case.resolve("smoke")
    digest = input_hash(case, params)
    _append(tmp_path / "rigid_block_incline_exact.csv", "\n")
    assert input_hash(load_case_file(tmp_path / "block.toml"), params) != digest
    digest = input_hash(load_case_file(tmp_path / "block.toml"), params)
    _append(tmp_path / "block.toml", "\n# edited\n")
    assert input_hash(load_case_file(tmp_path / "block.toml"), params) != digest


def test_package_versions_are_inputs(monkeypatch):
    case = get_case("poiseuille")
    params = case.resolve("smoke")
    digest = input_hash(case, params)
    real = inputs.package_versions()
    monkeypatch.setattr(inputs, "package_versions", lambda: {**real, "numpy": "0.0"})
    assert input_hash(case, params) != digest


def test_recorded_only_trade_names_a_run_of_other_inputs(tmp_path, cases_copy, data_copy):
    from cases.trade import format_study, trade_study

    case = get_case("poiseuille")
    kw = {"tier": "smoke", "sets": {"t_end": "0.01"}, "runs_dir": tmp_path}
    trade_study(case, {"cfl": ["1.25"]}, [0.01], **kw)
    _append(cases_copy / "metrics.py", "\n# edited\n")
    st = trade_study(case, {"cfl": ["1.25"]}, [0.01], run_missing=False, **kw)
    (point,) = st["points"]
    assert point["status"] == "not-run"
    assert "with other inputs (cases changed); not used" in point["note"]
    assert point["note"] in format_study(st)
