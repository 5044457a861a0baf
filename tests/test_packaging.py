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
        "cases/catalogue/stratified_column/self_reference.json",
        "cases/catalogue/stratified_column/criteria.json",
        "cases/catalogue/hydrostatic_tank/case.toml",
        "reports/recorded/grilli-submerged/paper/viscous_integrator=rkl2/result.json",
        "reports/recorded/grilli-submerged/paper/viscous_integrator=rkl2/profiles.csv",
        "reports/recorded/grilli-submerged/trade-standard/default/trade.json",
        "cases/catalogue/rigid_block_incline/rigid_block_incline_exact.csv",
        # a case folder that is not a Python package (a TOML case and its data only)
        "cases/catalogue/prescribed_block_incline/case.toml",
        "cases/catalogue/prescribed_block_incline/block_path.csv",
        "cases/BUILD_COMMIT",
        "cli/__main__.py",
    }
    assert expected <= names, sorted(expected - names)
    n_csv = sum(n.startswith("reference_data/") and n.endswith(".csv") for n in names)
    assert n_csv == len(list((REPO / "reference_data").rglob("*.csv")))


def test_version_names_the_commit_and_python_m_works(capsys):
    from cases.harness import git_commit
    from cli.main import main

    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("landslide-vv ") and f"(commit {git_commit()})" in out
    proc = subprocess.run(
        [sys.executable, "-m", "cli", "--version"], capture_output=True, text=True, cwd=REPO
    )
    assert proc.returncode == 0 and proc.stdout == out


def test_out_is_the_output_flag_and_the_old_names_still_work(tmp_path):
    from cli.main import main

    runs = tmp_path / "runs"
    runs.mkdir()
    for flag in ("--out", "--site"):
        site = tmp_path / flag.strip("-")
        assert main(["report", "--runs", str(runs), flag, str(site)]) == 0
        assert (site / "index.html").exists()


def test_every_option_has_a_help_line_and_every_command_an_example(monkeypatch):
    import argparse

    from cli import main as cli

    seen = {}

    def capture(self, *args, **kwargs):
        seen["parser"] = self
        raise SystemExit(0)

    monkeypatch.setattr(argparse.ArgumentParser, "parse_args", capture)
    with pytest.raises(SystemExit):
        cli.main(["list"])
    (sub,) = [a for a in seen["parser"]._actions if isinstance(a, argparse._SubParsersAction)]
    for name, parser in sub.choices.items():
        assert parser.epilog and parser.epilog.startswith("example: landslide-vv "), name
        for action in parser._actions:
            assert action.help, (name, action.dest)
