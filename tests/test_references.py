"""Tests of cases.references: CSV validation and the Grilli profiles (SPEC §5.4, PROVENANCE.md)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cases.references import (
    REFERENCE_DATA_ENV,
    ReferenceDataError,
    grilli_profiles,
    load_reference_csv,
    reference_root,
)


def _write(tmp_path: Path, text: str, name: str = "curve.csv") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_load_applies_scale_then_offset_and_keeps_row_order(tmp_path: Path) -> None:
    path = _write(tmp_path, "x_mm, h_mm\r\n30, 5\r\n10, 7\r\n\r\n30, 5\r\n20, 9\r\n")
    curve = load_reference_csv(
        path,
        x_col="x_mm",
        y_col="h_mm",
        x_scale=1e-3,
        y_scale=1e-3,
        x_offset=-0.01,
        provenance="test",
        x_units="m",
        y_units="m",
    )
    assert curve.x == pytest.approx([0.02, 0.0, 0.01])
    assert curve.y == pytest.approx([0.005, 0.007, 0.009])
    # Line 4 is blank and does not shift the line numbers.
    assert curve.dropped_lines == (5,)
    assert curve.points.shape == (3, 2)
    assert (curve.source, curve.x_col, curve.y_col, curve.x_units) == (path, "x_mm", "h_mm", "m")
    with pytest.raises(ValueError):
        curve.x[0] = 1.0


def test_load_can_keep_duplicates(tmp_path: Path) -> None:
    path = _write(tmp_path, "x,y\n1,2\n1,2\n3,4\n")
    curve = load_reference_csv(path, x_col="x", y_col="y", drop_duplicates=False)
    assert curve.x.tolist() == [1.0, 1.0, 3.0]
    assert curve.dropped_lines == ()


@pytest.mark.parametrize(
    ("text", "fragments"),
    [
        ("x,z\n1,2\n3,4\n", ["column 'y' not found", "['x', 'z']"]),
        ("x,y\n1,2\n3,abc\n", ["line 3", "column 'y'", "'abc'", "expected a finite number"]),
        ("x,y\n1,2\nnan,4\n", ["line 3", "column 'x'", "'nan'", "expected a finite number"]),
        ("x,y\n1,2\n3,inf\n", ["line 3", "column 'y'", "'inf'"]),
        ("x,y\n1,2\n3,\n", ["line 3", "column 'y' is empty"]),
        ("x,y\n1,2\n", ["1 distinct data row", "expected at least 2"]),
        ("x,y\n1,2\n1,2\n", ["1 distinct data row", "expected at least 2"]),
        ("x,y\n", ["0 distinct data row"]),
        ("", ["file is empty"]),
        ("x,y\n1,2\n3,4,5\n", ["line 3 has 3 fields; expected 2"]),
    ],
    ids=[
        "missing-column",
        "non-numeric",
        "nan",
        "inf",
        "empty-cell",
        "one-row",
        "one-distinct-row",
        "header-only",
        "empty-file",
        "extra-field",
    ],
)
def test_malformed_csv_names_file_and_problem(
    tmp_path: Path, text: str, fragments: list[str]
) -> None:
    path = _write(tmp_path, text, name="bad_profile.csv")
    with pytest.raises(ReferenceDataError) as info:
        load_reference_csv(path, x_col="x", y_col="y")
    message = str(info.value)
    assert str(path) in message
    for fragment in fragments:
        assert fragment in message


def test_missing_file_is_a_reference_error(tmp_path: Path) -> None:
    path = tmp_path / "absent.csv"
    with pytest.raises(ReferenceDataError, match="absent.csv: file not found"):
        load_reference_csv(path, x_col="x", y_col="y")
    assert issubclass(ReferenceDataError, ValueError)


def test_reference_root_default_and_override(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv(REFERENCE_DATA_ENV, raising=False)
    default = reference_root()
    assert default == Path(__file__).resolve().parent.parent / "reference_data"
    assert (default / "PROVENANCE.md").is_file()
    monkeypatch.setenv(REFERENCE_DATA_ENV, str(tmp_path))
    assert reference_root() == tmp_path
    monkeypatch.setenv(REFERENCE_DATA_ENV, str(tmp_path / "nowhere"))
    with pytest.raises(ReferenceDataError, match=REFERENCE_DATA_ENV):
        reference_root()


def test_grilli_profiles_need_their_folder(tmp_path: Path) -> None:
    with pytest.raises(ReferenceDataError, match="slide_profiles"):
        grilli_profiles(tmp_path)


# PROVENANCE.md: rows per tidy file and the line numbers of its exact duplicate rows.
GRILLI_ROWS = {
    "0": (14, (14,)),
    "0.02": (17, (17,)),
    "0.17": (17, (14,)),
    "0.32": (28, (10, 29)),
    "0.47": (28, ()),
    "0.62": (25, (21,)),
    "0.47_sedInterFoam": (28, ()),
    "0.62_sedInterFoam": (25, (21,)),
}


@pytest.fixture(scope="module")
def grilli() -> dict:
    return grilli_profiles()


def test_grilli_labels_and_row_counts(grilli: dict) -> None:
    assert list(grilli) == [
        "0",
        "0.02",
        "0.17",
        "0.32",
        "0.47",
        "0.47_sedInterFoam",
        "0.62",
        "0.62_sedInterFoam",
    ]
    for label, (rows, duplicates) in GRILLI_ROWS.items():
        curve = grilli[label]
        assert curve.dropped_lines == duplicates, label
        assert curve.x.size == curve.y.size == rows - len(duplicates), label
        assert (curve.x_units, curve.y_units) == ("m", "m")
        assert "PROVENANCE.md" in curve.provenance
    assert "sedInterFoam" in grilli["0.47_sedInterFoam"].provenance
    assert "NHWAVE" in grilli["0.47"].provenance


def test_grilli_profiles_lie_in_the_gate_frame(grilli: dict) -> None:
    initial = grilli["0"]
    # Gate face at x ~ 0 and the rear near B = (-0.1314, 0.288) of docs/physics.md §5.4.
    assert abs(initial.x.max()) < 0.005
    assert -0.135 < initial.x.min() < -0.11
    assert np.all(np.abs(initial.y - 0.288) < 0.08)
    for label, curve in grilli.items():
        assert curve.x.min() > -0.135 and curve.x.max() < 0.36, label
        # Every digitised point lies above the SPEC §5.4 bed (slope down to the toe, then floor).
        bed = np.maximum(0.196 - 0.7002 * curve.x, 0.0)
        assert np.all(curve.y > bed), label
        assert curve.y.max() < 0.33, label


def test_grilli_keeps_file_order_so_folds_survive(grilli: dict) -> None:
    x_032 = grilli["0.32"].x
    # Line 15 (0.49012 after 0.5 in the digitiser's frame) folds back.
    assert x_032[11] == pytest.approx(0.5 - 0.45) and x_032[12] < x_032[11]
    assert np.any(np.diff(grilli["0.02"].x) < 0.0)


def test_grilli_variants_differ_only_near_the_toe(grilli: dict) -> None:
    a, b = grilli["0.47"], grilli["0.47_sedInterFoam"]
    np.testing.assert_array_equal(a.points[:-3], b.points[:-3])
    assert b.x[-3:] + 0.45 == pytest.approx([0.69361, 0.69832, 0.69734], abs=1e-5)
    assert a.x[-3:] + 0.45 == pytest.approx([0.69979, 0.70722, 0.70722], abs=1e-5)


def test_tidy_grilli_files_match_the_upstream_copies(grilli: dict) -> None:
    folder = reference_root() / "grilli2017"
    upstream = {
        "0.17": folder / "original_puigmontella_NHWAVE" / "Grilli_shape_t0.17.csv",
        "0.62_sedInterFoam": folder / "original_SedFoam_sedInterFoam" / "Grilli_shape_t0.62.csv",
    }
    for label, path in upstream.items():
        original = load_reference_csv(path, x_col="x", y_col="y", x_offset=-0.45)
        np.testing.assert_array_equal(original.points, grilli[label].points)
