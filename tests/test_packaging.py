"""A non-editable build carries the data the suite reads (slow: builds a wheel with pip)."""

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent


@pytest.mark.slow
def test_wheel_holds_reference_data_self_references_recorded_runs_and_commit(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp_path), str(REPO)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    (wheel,) = tmp_path.glob("landslide_vv-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    expected = {
        "reference_data/PROVENANCE.md",
        "reference_data/grilli2017/slide_profiles/slide_profile_t0.17s.csv",
        "reports/self_reference.json",
        "reports/recorded/grilli-submerged/paper/viscous_integrator=rkl2/result.json",
        "reports/recorded/grilli-submerged/paper/viscous_integrator=rkl2/profiles.csv",
        "reports/recorded/grilli-submerged/trade-standard/default/trade.json",
        "cases/thresholds.json",
        "cases/catalogue/rigid_block_incline_exact.csv",
        "cases/BUILD_COMMIT",
        "cases/__main__.py",
    }
    assert expected <= names, sorted(expected - names)
    n_csv = sum(n.startswith("reference_data/") and n.endswith(".csv") for n in names)
    assert n_csv == len(list((REPO / "reference_data").rglob("*.csv")))
