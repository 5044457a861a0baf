"""A case is one folder: discovery, its declared studies, and the gate's per-case files."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from cases import gate
from cases.case import Case, CaseError
from cases.references import reference_root
from cases.registry import CATALOGUE, CATALOGUE_DIR, case_folder_name, discover
from tests.test_gate import make_result

TANK = CATALOGUE_DIR / "hydrostatic_tank"


def test_every_case_folder_is_a_case_that_knows_its_folder():
    folders = {
        p.name
        for p in CATALOGUE_DIR.iterdir()
        if (p / "case.py").exists() or (p / "case.toml").exists()
    }
    assert folders == {case_folder_name(name) for name in CATALOGUE}
    for name, case in CATALOGUE.items():
        assert isinstance(case, Case) and case.folder == CATALOGUE_DIR / case_folder_name(name)


def test_every_declared_study_names_a_tier_and_a_declared_metric_band():
    for name, case in CATALOGUE.items():
        study = case.spec.convergence
        assert set(study.dx) <= set(case.tiers), name
        # a convergence metric without its expected band could never fail the gate
        assert set(study.metrics) == set(study.expected_order), name
        if case.spec.trade is not None:
            assert case.spec.trade.tier in case.tiers, name


def test_a_new_case_is_one_folder(tmp_path: Path):
    shutil.copytree(TANK, tmp_path / "hydrostatic_tank")
    found = discover(tmp_path)
    assert list(found) == ["hydrostatic-tank"]
    assert found["hydrostatic-tank"].folder == tmp_path / "hydrostatic_tank"
    # a folder without a definition (shared code, data) is not a case
    (tmp_path / "notes").mkdir()
    assert list(discover(tmp_path)) == ["hydrostatic-tank"]


def test_a_folder_must_hold_one_definition_under_its_case_name(tmp_path: Path):
    shutil.copytree(TANK, tmp_path / "tank")
    with pytest.raises(CaseError, match="folder must be named 'hydrostatic_tank'"):
        discover(tmp_path)
    (tmp_path / "tank").rename(tmp_path / "hydrostatic_tank")
    (tmp_path / "hydrostatic_tank" / "case.py").write_text("")
    with pytest.raises(CaseError, match="both case.py and case.toml"):
        discover(tmp_path)


def _catalogue(tmp_path: Path, *cases: str) -> Path:
    root = tmp_path / "catalogue"
    for case in cases:
        (root / case_folder_name(case)).mkdir(parents=True)
    return root


def test_bless_writes_each_case_into_its_own_folder_and_load_merges_them(tmp_path: Path):
    root = _catalogue(tmp_path, "stratified-column", "heinrich-wedge")
    wedge = {**make_result(p_relerr_mean_P1=0.5), "case": "heinrich-wedge"}
    gate.bless([make_result(), wedge], root)
    column = json.loads((root / "stratified_column" / "self_reference.json").read_text())
    assert [k for k in column if not k.startswith("_")] == ["stratified-column|smoke|default"]
    assert column["_blessed"]["smoke"]["n_runs"] == 1
    merged = gate.load_self_reference(root)
    assert {"stratified-column|smoke|default", "heinrich-wedge|smoke|default"} <= set(merged)
    # blessing one case rewrites its folder's file only
    before = (root / "stratified_column" / "self_reference.json").read_text()
    gate.bless([make_result(p_relerr_mean_P1=9.0), wedge], root, cases=["heinrich-wedge"])
    assert (root / "stratified_column" / "self_reference.json").read_text() == before


def test_an_entry_filed_in_another_case_folder_is_refused(tmp_path: Path):
    root = _catalogue(tmp_path, "heinrich-wedge")
    (root / "heinrich_wedge" / "criteria.json").write_text(
        json.dumps({"stratified-column|smoke|*": {"p_relerr_mean_P1": {"max": 0.05}}})
    )
    with pytest.raises(ValueError, match="belongs to case 'stratified-column'"):
        gate.load_thresholds(root)


def test_bless_needs_the_case_folder(tmp_path: Path):
    root = _catalogue(tmp_path, "heinrich-wedge")
    with pytest.raises(ValueError, match="no case folder .* for stratified-column"):
        gate.bless([make_result()], root)


def test_every_reference_data_pointer_names_a_folder_with_provenance():
    root = reference_root()
    provenance = (root / "PROVENANCE.md").read_text()
    pointers = {d for case in CATALOGUE.values() for d in case.spec.reference_data}
    # every folder of reference_data/ is some case's
    assert pointers == {p.name for p in root.iterdir() if p.is_dir() and p.name != "__pycache__"}
    for folder in pointers:
        assert (root / folder).is_dir() and folder in provenance
