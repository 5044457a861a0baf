"""Hostile and clumsy input (issue 18): a catalogue of bad command lines and case files, each
refused with exit 2, a message naming the problem and no traceback, run in-process
(``cli.main.main``); and fault injection (kill -9 and --resume, SIGINT and SIGTERM during
``validate``, a corrupt, locked or full history, a read-only runs folder) on smoke scenes.

Every row of the issue's table has a test here, named in its comment.
"""

from __future__ import annotations

import errno
import json
import os
import re
import shutil
import signal
import sqlite3
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

import cases.errors
import cases.store
from cases import harness, limits, references
from cases.registry import get_case
from cli.main import main

REPO = Path(__file__).resolve().parent.parent
RIGID = REPO / "cases" / "catalogue" / "rigid_block_incline" / "case.toml"
RIGID_CSV = RIGID.parent / "rigid_block_incline_exact.csv"
CLI = [sys.executable, "-m", "cli"]
BLOCK = "polygon = [[0.4, 2.7], [0.72, 2.46], [0.84, 2.62], [0.52, 2.86]]"


def run_cli(argv: list[str], capsys) -> tuple[int, str, str]:
    """``landslide-vv ARGV`` in this process: exit status, stdout, stderr (argparse's exits
    included), with every warning recorded so that a numpy warning fails the test."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            rc = main(argv)
        except SystemExit as exc:
            rc = exc.code if isinstance(exc.code, int) else 2
    out, err = capsys.readouterr()
    noisy = [w for w in caught if issubclass(w.category, RuntimeWarning)]
    assert not noisy, f"numpy/runtime warnings: {[str(w.message) for w in noisy]}"
    return rc, out, err


def run_case_file(path, tmp_path, capsys):
    """``landslide-vv run --case-file PATH`` into folders below ``tmp_path``."""
    argv = ["run", "--case-file", str(path), "--out", str(tmp_path / "o")]
    return run_cli([*argv, "--history", str(tmp_path / "h")], capsys)


def assert_clean_error(rc: int, out: str, err: str, fragment: str, code: int = 2) -> None:
    assert rc == code, (rc, out, err)
    assert "Traceback" not in out + err, err
    assert re.search(fragment, err), f"{fragment!r} not in {err!r}"
    lines = [ln for ln in err.splitlines() if ln.startswith("landslide-vv")]
    assert lines, err


# The case-file catalogue: (id, edit of the rigid-block file, extra files, fragment) --------
def case_file(folder: Path, old: str | None = None, new: str = "", name: str = "c.toml") -> Path:
    """The rigid-block case file, with ``old`` replaced by ``new``, and its CSV beside it."""
    folder.mkdir(parents=True, exist_ok=True)
    text = RIGID.read_text()
    if old is not None:
        assert old in text, old
        text = text.replace(old, new)
    shutil.copy(RIGID_CSV, folder)
    path = folder / name
    path.write_text(text)
    return path


REF = 'file = "rigid_block_incline_exact.csv"\nx_col = "t_s"\ny_col = "s_exact_m"'


def ref_file(name: str) -> tuple[str, str]:
    return REF, f'file = "{name}"\nx_col = "t_s"\ny_col = "s_exact_m"'


TOML_CASES = [
    # the rows: /dev/zero, /etc/passwd (absolute and climbing), ../x.csv
    ("dev-zero", ref_file("/dev/zero"), "outside the case file's folder"),
    ("etc-passwd", ref_file("/etc/passwd"), "outside the case file's folder"),
    ("climb-passwd", ref_file("../../../../etc/passwd"), "outside the case file's folder"),
    ("climb-csv", ref_file("../x.csv"), "outside the case file's folder"),
    ("absolute-good-csv", ref_file(str(RIGID_CSV)), "outside the case file's folder"),
    ("empty-name", ref_file(""), r"references\.exact_s\.file must be a file name"),
    ("missing-csv", ref_file("nope.csv"), "file not found"),
    ("folder", ref_file("sub"), "not a regular file"),
    ("symlink-out", ref_file("link.csv"), "outside the case file's folder"),
    ("fifo", ref_file("pipe.csv"), "not a regular file"),
    ("too-big", ref_file("big.csv"), "above the reference file limit"),
    ("too-many-rows", ref_file("rows.csv"), "more than 100000 data rows"),
    ("binary", ref_file("binary.csv"), "UTF-8"),
    ("passwd-copy", ref_file("passwd.csv"), "column 't_s' not found"),
    ("bad-column", (REF, REF.replace('"t_s"', '"time"')), "column 'time' not found"),
    ("toml-syntax", ("[domain]", "[domain"), "not a valid UTF-8 TOML file"),
    ("bad-name", ('name = "rigid-block-incline"', 'name = "a b"'), r"name must be a name"),
    ("bad-kind", ('kind = "verification"', 'kind = "guess"'), "kind must be one of"),
    ("no-domain", ("[domain]\n", "[domainx]\n"), "domain"),
    ("c0-negative", ("c0 = 20.0", "c0 = -20.0"), "c0"),
    ("c0-text", ("c0 = 20.0", 'c0 = "fast"'), "c0"),
    ("dx-zero", ("dx = 0.04", "dx = 0.0"), "dx"),
    (
        "t-end-inf",
        ('t_end = 1.0\ndescription = "dx = 0.04', 't_end = inf\ndescription = "dx = 0.04'),
        "t_end",
    ),
    (
        "bow-tie",
        (BLOCK, "polygon = [[0.4, 2.7], [0.84, 2.62], [0.72, 2.46], [0.52, 2.86]]"),
        "edges 0 and 2 cross: a bow-tie",
    ),
    (
        "bow-tie-symmetric",
        (BLOCK, "polygon = [[0.4, 2.4], [0.8, 2.8], [0.8, 2.4], [0.4, 2.8]]"),
        "a bow-tie",
    ),
    (
        "collinear",
        (BLOCK, "polygon = [[0.4, 2.7], [0.5, 2.8], [0.6, 2.9]]"),
        "a polygon of non-zero area",
    ),
    (
        "repeated-point",
        (BLOCK, "polygon = [[0.4, 2.7], [0.4, 2.7], [0.4, 2.7]]"),
        "a polygon of non-zero area",
    ),
    ("two-points", (BLOCK, "polygon = [[0.4, 2.7], [0.5, 2.8]]"), "polygon"),
    (
        "outside-domain",
        (BLOCK, "polygon = [[0.4, 2.7], [9.0, 2.46], [0.84, 2.62]]"),
        "inside the domain",
    ),
    ("nan-vertex", (BLOCK, "polygon = [[0.4, 2.7], [nan, 2.46], [0.84, 2.62]]"), "polygon"),
    ("polygon-text", (BLOCK, 'polygon = "square"'), "polygon"),
    ("huge-polygon", (BLOCK, "polygon = HUGE"), "at most 10000 points"),
    ("unknown-key", ("[numerics]\n", "[numerics]\nwarp = 9\n"), "warp"),
    ("unknown-phase", ('phase = "block"', 'phase = "lava"'), "phase"),
    ("density-zero", ("density = 2000.0", "density = 0.0"), "density"),
    (
        "matrix-unknown",
        (
            '[[validation_matrix]]\nmotion_block = "planar"',
            '[[validation_matrix]]\nmotion_block = "fly"',
        ),
        "motion_block",
    ),
]


def _extra_files(folder: Path, named: str) -> None:
    """The file a row names, where it is one of: a folder, a link out, a FIFO, a big file, a
    long file, a binary file, a copy of a passwd file."""
    if 'file = "sub"' in named:
        (folder / "sub").mkdir()
    if 'file = "link.csv"' in named:
        (folder / "link.csv").symlink_to("/etc/passwd")
    if 'file = "pipe.csv"' in named:
        os.mkfifo(folder / "pipe.csv")
    if 'file = "big.csv"' in named:
        with (folder / "big.csv").open("w") as fh:  # 9 MB, above the 8 MB limit
            fh.write("t_s,s_exact_m\n")
            fh.write(("0.1234567890,0.1234567890\n" * 1000) * 350)
    if 'file = "rows.csv"' in named:
        with (folder / "rows.csv").open("w") as fh:  # 150,000 short rows, 1.2 MB
            fh.write("t_s,s_exact_m\n")
            fh.writelines(f"{k},{k}\n" for k in range(150_000))
    if 'file = "binary.csv"' in named:
        (folder / "binary.csv").write_bytes(bytes(range(256)) * 4)
    if 'file = "passwd.csv"' in named:
        (folder / "passwd.csv").write_text("root:x:0:0:root:/root:/bin/bash\nbin:x:1:1::/:/sbin\n")


@pytest.mark.parametrize(
    ("edit", "fragment"), [c[1:] for c in TOML_CASES], ids=[c[0] for c in TOML_CASES]
)
def test_a_malformed_case_file_exits_2_naming_the_problem(edit, fragment, tmp_path, capsys):
    folder = tmp_path / "cases" / "here"
    old, new = edit
    if new == "polygon = HUGE":
        ring = np.linspace(0, 2 * np.pi, 10_001, endpoint=False)
        pts = np.column_stack([0.6 + 0.1 * np.cos(ring), 2.8 + 0.1 * np.sin(ring)])
        new = "polygon = " + json.dumps(pts.round(6).tolist())
    path = case_file(folder, old, new)
    _extra_files(folder, new)
    rc, out, err = run_case_file(path, tmp_path, capsys)
    assert_clean_error(rc, out, err, fragment)
    assert str(path) in err or "--case-file" in err
    assert "root:x" not in err and "/bin/bash" not in err  # nothing of the file echoed
    assert not (tmp_path / "o").exists()  # refused before any folder or run


def test_an_allowed_folder_lets_an_outside_reference_in_and_still_echoes_nothing(tmp_path, capsys):
    outside = tmp_path / "data"
    outside.mkdir()
    shutil.copy(RIGID_CSV, outside / "exact.csv")
    (outside / "passwd.csv").write_text("root:x:0:0:root:/root:/bin/bash\n1,2\n")
    path = case_file(tmp_path / "case", *ref_file("../data/passwd.csv"))
    argv = ["list", "--case-file", str(path)]
    rc, out, err = run_cli(argv, capsys)
    assert_clean_error(rc, out, err, "outside the case file's folder")
    rc, out, err = run_cli([*argv, "--allow-reference-dir", str(outside)], capsys)
    # allowed, so it is read: the problem now is its content, of which nothing is quoted
    assert_clean_error(rc, out, err, r"the header \[a value of 31")
    assert "root:x" not in err and "/bin/bash" not in err
    path = case_file(tmp_path / "case", *ref_file("../data/exact.csv"))
    rc, out, err = run_cli([*argv, "--allow-reference-dir", str(outside)], capsys)
    assert rc == 0 and "rigid-block-incline" in out


def test_a_million_row_reference_is_refused_by_size_before_it_is_read(tmp_path, capsys):
    # the 1e6-row CSV (46 MB): refused on its size, before it is opened
    folder = tmp_path / "c"
    path = case_file(folder, *ref_file("million.csv"))
    with (folder / "million.csv").open("w") as fh:
        fh.write("t_s,s_exact_m\n")
        for block in range(100):
            fh.writelines(
                f"{k * 1e-6:.10f},{k * 2e-6:.10f}\n"
                for k in range(block * 10_000, (block + 1) * 10_000)
            )
    assert (folder / "million.csv").stat().st_size > 20e6
    rc, out, err = run_cli(["list", "--case-file", str(path)], capsys)
    assert_clean_error(rc, out, err, r"MB is above the reference file limit of 8 MB")


# The command-line catalogue -----------------------------------------------------------------
CLI_CASES = [
    ("no-case", ["run"], "name a catalogue case"),
    ("unknown-case", ["run", "nosuch"], "unknown case 'nosuch'"),
    ("unknown-tier", ["run", "poiseuille", "--tier", "huge"], "has no tier 'huge'"),
    ("unknown-variant", ["run", "poiseuille", "--variant", "odd"], "has no variant 'odd'"),
    ("unknown-key", ["run", "poiseuille", "--set", "warp=9"], "unknown parameter 'warp'"),
    ("float-text", ["run", "poiseuille", "--set", "cfl=fast"], "expects a float"),
    ("set-no-equals", ["run", "poiseuille", "--set", "cfl"], "expects key=value"),
    ("set-no-key", ["run", "poiseuille", "--set", "=1"], "expects key=value"),
    ("dx-zero", ["run", "poiseuille", "--dx", "0"], "dx must be a finite length > 0"),
    ("dx-negative", ["run", "poiseuille", "--dx", "-1"], "dx must be a finite length > 0"),
    ("dx-nan", ["run", "poiseuille", "--dx", "nan"], "dx must be a finite length > 0"),
    ("dx-inf", ["run", "poiseuille", "--dx", "inf"], "dx must be a finite length > 0"),
    ("dx-text", ["run", "poiseuille", "--dx", "tiny"], "invalid float value"),
    # issue rows: --dx 1e-9 (poiseuille: memory past 15 GB; grilli: 36.4 GiB traceback)
    (
        "dx-1e-9",
        ["run", "poiseuille", "--dx", "1e-9"],
        r"dx = 1e-09 m would make about 1e\+16 particles \(about .* GB",
    ),
    (
        "grilli-1e-9",
        ["run", "grilli-submerged", "--dx", "1e-9"],
        r"would make about .* particles.*the limit is",
    ),
    ("column-1e-6", ["run", "stratified-column", "--dx", "1e-6"], "--max-particles N"),
    # issue row: t_end = 1e30 (ETA 3.9e33 s)
    (
        "t-end-1e30",
        ["run", "poiseuille", "--set", "t_end=1e30"],
        r"at least 8e\+31 time steps; the limit is 1e\+08",
    ),
    ("t-end-1e9", ["run", "stratified-column", "--set", "t_end=1e9"], "time steps"),
    (
        "t-end-negative",
        ["run", "poiseuille", "--set", "t_end=-1"],
        "t_end must be a finite time > 0",
    ),
    ("t-end-nan", ["run", "poiseuille", "--set", "t_end=nan"], "t_end must be a finite time > 0"),
    (
        "max-particles-small",
        ["run", "poiseuille", "--max-particles", "10"],
        "the limit is 10 particles",
    ),
    ("max-steps-small", ["run", "poiseuille", "--max-steps", "5"], "the limit is 5 steps"),
    ("max-particles-zero", ["run", "poiseuille", "--max-particles", "0"], "whole number >= 1"),
    ("max-particles-text", ["run", "poiseuille", "--max-particles", "lots"], "whole number >= 1"),
    ("max-steps-fraction", ["run", "poiseuille", "--max-steps", "2.5"], "whole number >= 1"),
    (
        "checkpoint-negative",
        ["run", "poiseuille", "--checkpoint-every", "-1"],
        "expects seconds >= 0",
    ),
    ("checkpoint-inf", ["run", "poiseuille", "--checkpoint-every", "inf"], "expects seconds >= 0"),
    (
        "missing-case-file",
        ["run", "--case-file", "/nonexistent/case.toml"],
        "cannot read the case file",
    ),
    ("empty-case-file", ["run", "--case-file", "/dev/null"], "name"),
    ("show-1e-9", ["show", "poiseuille", "--dx", "1e-9"], "would make about"),
    ("converge-1e-9", ["converge", "poiseuille", "--dx", "1e-9", "0.01"], "would make about"),
    ("validate-unknown", ["validate", "--cases", "nosuch", "--no-report"], "unknown case 'nosuch'"),
    ("unknown-command", ["launch"], "invalid choice"),
    ("record-missing", ["record", "/nonexistent/run"], "no such file or folder"),
]


@pytest.mark.parametrize(
    ("argv", "fragment"), [c[1:] for c in CLI_CASES], ids=[c[0] for c in CLI_CASES]
)
def test_a_bad_command_line_exits_2_naming_the_problem(argv, fragment, tmp_path, capsys):
    out_dir = tmp_path / "out"
    extra = []
    if argv[0] in ("run", "show"):
        extra = ["--out", str(out_dir / "x.png" if argv[0] == "show" else out_dir)]
    if argv[0] in ("run", "validate", "record"):
        extra += ["--history", str(tmp_path / "h.sqlite")]
    if argv[0] in ("validate", "converge"):
        extra += ["--runs", str(tmp_path / "runs")]
    rc, out, err = run_cli([*argv, *extra] if argv[0] != "launch" else argv, capsys)
    assert rc == 2, (rc, out, err)
    assert "Traceback" not in out + err
    assert re.search(fragment, err), f"{fragment!r} not in {err!r}"
    assert not out_dir.exists()  # nothing made, nothing computed


def test_limits_are_overridable_and_the_defaults_come_from_the_machine(monkeypatch):
    case = get_case("poiseuille")
    params = case.resolve("smoke", dx=0.001)
    est = limits.estimate(case, params)
    # 100 fluid particles at 0.01 m: 10x finer is 100x as many; 80 wall ghosts 10x as many
    assert est.n_particles == pytest.approx(100 * 100 + 80 * 10, rel=0.02)
    assert limits.check_run(case, params) is not None
    with pytest.raises(limits.ResourceLimitError, match="the limit is 5e\\+03 particles"):
        limits.check_run(case, params, limits.Limits(max_particles=5000, max_steps=10**8))
    assert limits.check_run(case, params, limits.Limits(1, 1, force=True)) is None
    monkeypatch.setenv(limits.MAX_STEPS_ENV, "3")
    with pytest.raises(limits.ResourceLimitError, match="the limit is 3 steps"):
        limits.check_run(case, params)
    total = limits.physical_memory_bytes()
    assert limits.default_max_particles() == total // 2 // limits.BYTES_PER_PARTICLE


def test_the_lattice_guard_refuses_a_huge_domain_before_building_it(monkeypatch):
    from solver import geometry
    from solver.config import ConfigError

    monkeypatch.setattr(geometry, "MAX_LATTICE_POINTS", 10_000)
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)
    assert len(geometry.lattice_points(square, 0.02)) == 2500
    with pytest.raises(ConfigError, match="would make 1e\\+08 lattice points"):
        geometry.lattice_points(square * 100.0, 0.01)
    with pytest.raises(ConfigError, match="the wall ghosts"):
        geometry.build_ghosts([geometry.Wall(square * 1000.0)], 0.01)


def test_run_poiseuille_at_1e_9_exits_2_under_500_mb(tmp_path):
    # "Done means": a fresh process, its peak RSS measured by a parent that runs only it. The
    # refusal comes before any array is built, so the peak is the interpreter's and numba's
    # (measured 264-290 MB). Its wall time (2.9 s on an idle core) is measured, not asserted:
    # unit tests carry no timed assertions.
    probe = (
        "import resource, subprocess, sys, time\n"
        "t = time.perf_counter()\n"
        "p = subprocess.run(sys.argv[1:], capture_output=True, text=True)\n"
        "wall = time.perf_counter() - t\n"
        "rss = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024\n"
        "print(p.returncode, wall, rss)\n"
        "sys.stderr.write(p.stderr)\n"
    )
    argv = [*CLI, "run", "poiseuille", "--dx", "1e-9", "--out", str(tmp_path / "o")]
    argv += ["--history", str(tmp_path / "h.sqlite")]
    p = subprocess.run(
        [sys.executable, "-c", probe, *argv], capture_output=True, text=True, cwd=REPO
    )
    rc, wall, peak_mb = p.stdout.split()
    assert int(rc) == 2, p.stderr
    assert "would make about 1e+16 particles" in p.stderr and "Traceback" not in p.stderr
    assert float(peak_mb) < 500.0, (wall, peak_mb)


# Environment faults -------------------------------------------------------------------------
def test_out_that_is_a_file_or_cannot_be_made_exits_2(tmp_path, capsys):
    # issue row: --out an existing file, or /proc/foo (FileExistsError, FileNotFoundError)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    hist = ["--history", str(tmp_path / "h.sqlite")]
    rc, out, err = run_cli(["run", "poiseuille", "--out", str(blocker), *hist], capsys)
    assert_clean_error(
        rc, out, err, f"{blocker}: exists and is not a folder; remove it or choose another --out"
    )
    rc, out, err = run_cli(["run", "poiseuille", "--out", "/proc/foo", *hist], capsys)
    assert_clean_error(
        rc,
        out,
        err,
        r"/proc/foo \(output folder\): .*choose another path \(set it with --out DIR\)",
    )
    rc, out, err = run_cli(["run", "poiseuille", "--out", str(blocker / "below"), *hist], capsys)
    assert_clean_error(rc, out, err, "a part of the path is a file|exists and is not a folder")
    rc, out, err = run_cli(
        ["validate", "--cases", "poiseuille", "--runs", str(blocker), *hist], capsys
    )
    assert_clean_error(
        rc, out, err, "exists and is not a folder; remove it or choose another --runs"
    )


def _read_only(monkeypatch, folder: Path) -> None:
    """Writes below ``folder`` fail as on a read-only file system (EROFS). Mocked: the tests run
    as root in CI, for whom chmod does not make a folder read-only."""
    real_mkstemp, real_mkdir = cases.errors.tempfile.mkstemp, Path.mkdir

    def mkstemp(*args, dir=None, **kw):  # noqa: A002
        if dir is not None and Path(dir).resolve().is_relative_to(folder):
            raise OSError(errno.EROFS, "Read-only file system", str(Path(dir) / "tmp"))
        return real_mkstemp(*args, dir=dir, **kw)

    def mkdir(self, *args, **kw):
        if self.resolve().is_relative_to(folder) and not self.exists():
            raise OSError(errno.EROFS, "Read-only file system", str(self))
        return real_mkdir(self, *args, **kw)

    monkeypatch.setattr(cases.errors.tempfile, "mkstemp", mkstemp)
    monkeypatch.setattr(Path, "mkdir", mkdir)


def test_a_read_only_runs_folder_exits_2_before_computing(tmp_path, capsys, monkeypatch):
    # issue row: read-only runs folder, run and validate (OSError: Read-only file system)
    runs = tmp_path / "runs"
    runs.mkdir()
    _read_only(monkeypatch, runs.resolve())
    hist = ["--history", str(tmp_path / "h.sqlite")]
    rc, out, err = run_cli(["run", "poiseuille", "--out", str(runs / "p"), *hist], capsys)
    assert_clean_error(rc, out, err, r"runs/p.*Read-only file system; the file system is read-only")
    rc, out, err = run_cli(
        [
            "validate",
            "--tier",
            "smoke",
            "--cases",
            "poiseuille",
            "--runs",
            str(runs),
            "--no-report",
            *hist,
        ],
        capsys,
    )
    assert_clean_error(
        rc,
        out,
        err,
        r"Read-only file system; the file system is read-only; choose a writable folder "
        r"\(set it with --runs DIR\)",
    )
    assert "ok (" not in out  # nothing was computed


def test_a_real_read_only_mount_when_available(tmp_path, capsys):
    """The same on a real read-only file system where this machine lets us make one."""
    ro = Path("/proc/sys")  # read-only for everyone, root included, on Linux
    if not ro.is_dir():
        pytest.skip("no /proc/sys")
    rc, out, err = run_cli(
        ["run", "poiseuille", "--out", str(ro / "landslide"), "--history", str(tmp_path / "h")],
        capsys,
    )
    assert_clean_error(rc, out, err, r"/proc/sys/landslide \(output folder\)")


@pytest.fixture
def tmpfs(tmp_path):
    """``make(options)``: a tmpfs mounted with these options (read-only, or a tiny size for a
    full disk); the test is skipped where this machine does not let us mount one."""
    mounted: list[Path] = []

    def make(options: str) -> Path:
        mnt = tmp_path / f"mnt{len(mounted)}"
        mnt.mkdir()
        if os.geteuid() != 0 or not shutil.which("mount"):
            pytest.skip("mounting a tmpfs needs root")
        r = subprocess.run(
            ["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(mnt)], capture_output=True
        )
        if r.returncode != 0:
            pytest.skip(f"cannot mount a tmpfs here: {r.stderr.decode().strip()}")
        mounted.append(mnt)
        return mnt

    yield make
    for mnt in mounted:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


def test_a_real_read_only_file_system_and_a_real_full_disk(tmpfs, tmp_path, capsys):
    ro = tmpfs("ro,size=64k")
    hist = ["--history", str(tmp_path / "h.sqlite")]
    rc, out, err = run_cli(["run", "poiseuille", "--out", str(ro / "p"), *hist], capsys)
    assert_clean_error(
        rc,
        out,
        err,
        rf"{ro}/p \(output folder\): Read-only file system; the file system is read-only",
    )
    rc, out, err = run_cli(
        ["validate", "--cases", "poiseuille", "--runs", str(ro), "--no-report", *hist], capsys
    )
    assert_clean_error(rc, out, err, rf"{ro} \(output folder\): Read-only file system.*--runs DIR")
    rc, out, err = run_cli(
        ["run", "poiseuille", "--out", str(tmp_path / "p"), "--history", str(ro / "h")], capsys
    )
    assert_clean_error(rc, out, err, rf"{ro}/h: the history store cannot be opened or created")
    full = tmpfs("size=256k")
    cases.store.open_store(full / "h.sqlite").close()
    fd = os.open(full / "fill", os.O_WRONLY | os.O_CREAT)
    try:
        with pytest.raises(OSError, match="No space left"):
            while True:
                os.write(fd, b"\0" * 4096)
    finally:
        os.close(fd)
    rc, out, err = run_cli(["run", "poiseuille", "--out", str(full / "p"), *hist], capsys)
    assert_clean_error(
        rc, out, err, rf"{full}/p \(output folder\): No space left on device; the disk is full"
    )
    rc, out, err = run_cli(
        ["run", "poiseuille", "--out", str(tmp_path / "p"), "--history", str(full / "h.sqlite")],
        capsys,
    )
    assert_clean_error(
        rc, out, err, rf"{full}/h.sqlite: the history store cannot be read or written|is full"
    )
    assert not (tmp_path / "p" / "result.json").exists()  # refused before computing


def test_a_corrupt_history_is_refused_before_computing(tmp_path, capsys):
    # issue row: history.sqlite overwritten with random bytes, then run / report / validate
    hist = tmp_path / "history.sqlite"
    hist.write_bytes(np.random.default_rng(0).bytes(64 * 1024))
    fix = rf"{hist}: the history store is not a readable SQLite database .*mv {hist} {hist}.broken"
    out_dir = tmp_path / "p"
    rc, out, err = run_cli(
        ["run", "poiseuille", "--out", str(out_dir), "--history", str(hist)], capsys
    )
    assert_clean_error(rc, out, err, fix)
    assert not (out_dir / "result.json").exists()  # refused before computing
    rc, out, err = run_cli(
        [
            "report",
            "--history",
            str(hist),
            "--runs",
            str(tmp_path / "r"),
            "--site",
            str(tmp_path / "s"),
        ],
        capsys,
    )
    assert_clean_error(rc, out, err, fix)
    rc, out, err = run_cli(
        [
            "validate",
            "--tier",
            "smoke",
            "--cases",
            "poiseuille",
            "--no-report",
            "--history",
            str(hist),
            "--runs",
            str(tmp_path / "r"),
        ],
        capsys,
    )
    assert_clean_error(rc, out, err, fix)
    rc, out, err = run_cli(["record", str(tmp_path), "--history", str(hist)], capsys)
    assert rc == 2 and "Traceback" not in err


def test_a_store_that_fails_after_the_run_keeps_the_result_and_says_how_to_record_it(
    tmp_path, capsys, monkeypatch
):
    # issue row (run computes first, then crashes, and the run is not recorded); disk full is
    # the mocked write: SQLite's own "database or disk is full"
    hist = tmp_path / "h.sqlite"
    out_dir = tmp_path / "p"

    def full(*args, **kw):
        raise sqlite3.OperationalError("database or disk is full")

    monkeypatch.setattr("cli.run.record_result", full)
    rc, out, err = run_cli(
        ["run", "poiseuille", "--out", str(out_dir), "--history", str(hist)], capsys
    )
    assert_clean_error(
        rc,
        out,
        err,
        rf"The result is kept in {out_dir}/result.json; .*landslide-vv record {out_dir}",
    )
    result = json.loads((out_dir / "result.json").read_text())
    monkeypatch.undo()
    rc, out, err = run_cli(["record", str(out_dir), "--history", str(hist)], capsys)
    assert rc == 0 and "recorded 1 new of 1 result(s)" in out
    rows = sqlite3.connect(hist).execute("SELECT input_hash FROM runs").fetchall()
    assert rows == [(result["input_hash"],)]
    rc, out, err = run_cli(["record", str(out_dir), "--history", str(hist)], capsys)
    assert rc == 0 and "recorded 0 new of 1" in out  # idempotent


def test_disk_full_while_writing_the_result_exits_2_naming_the_path(tmp_path, capsys, monkeypatch):
    out_dir = tmp_path / "p"
    real = harness.write_json_atomic

    def full(path, payload):
        if path.name == "result.json":
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        return real(path, payload)

    monkeypatch.setattr(harness, "write_json_atomic", full)
    rc, out, err = run_cli(
        ["run", "poiseuille", "--out", str(out_dir), "--history", str(tmp_path / "h")], capsys
    )
    assert_clean_error(
        rc, out, err, rf"{out_dir}/result.json \(run folder\): No space left on device; the disk"
    )


def test_a_locked_history_exits_2_saying_so(tmp_path, capsys, monkeypatch):
    hist = tmp_path / "h.sqlite"
    cases.store.open_store(hist).close()
    holder = sqlite3.connect(hist, isolation_level=None)
    holder.execute("BEGIN EXCLUSIVE")
    monkeypatch.setattr(cases.store, "BUSY_TIMEOUT_S", 0.2)
    try:
        run_dir = tmp_path / "r"
        run_dir.mkdir()
        (run_dir / "result.json").write_text("{}")
        rc, out, err = run_cli(["record", str(run_dir), "--history", str(hist)], capsys)
        assert_clean_error(rc, out, err, "the history store is locked")
        rc, out, err = run_cli(
            ["run", "poiseuille", "--out", str(tmp_path / "p"), "--history", str(hist)], capsys
        )
        assert_clean_error(rc, out, err, "the history store is locked .* by another process; wait")
    finally:
        holder.close()


# Geometry -----------------------------------------------------------------------------------
def test_a_body_inside_the_bed_is_refused(tmp_path, capsys):
    # issue row: a rigid body polygon placed 0.2 m inside the bed (exit 0, status ok)
    sunk = "polygon = [[0.4, 2.5], [0.72, 2.26], [0.84, 2.42], [0.52, 2.66]]"
    path = case_file(tmp_path / "c", BLOCK, sunk)
    rc, out, err = run_case_file(path, tmp_path, capsys)
    assert_clean_error(
        rc,
        out,
        err,
        r"rigid body 'block' overlaps wall 0 \(from \[0, 3\] to \[4, 0\]\): "
        r".* particles lie inside the solid, about 0.1\d+ m deep",
    )
    assert not (tmp_path / "o" / "result.json").exists()
    # the file as shipped (resting on the bed) passes the check
    case = get_case("rigid-block-incline")
    from cases.scene_checks import check_bodies

    check_bodies(case.build(case.resolve("smoke")), case.name)


def test_a_body_overlapping_another_body_is_refused():
    from cases.scene_checks import check_bodies

    case = get_case("rigid-block-incline")
    scene = case.build(case.resolve("smoke"))
    twin = scene.bodies[0]
    scene.bodies.append(type(twin)("twin", twin.polygon + 0.05, twin.density_kg_m3, twin.motion))
    with pytest.raises(Exception, match="rigid bodies 'block' and 'twin' overlap"):
        check_bodies(scene, case.name)


# Failure records ----------------------------------------------------------------------------
def test_a_stopped_run_reports_on_stderr_and_its_metrics_include_the_failing_step(tmp_path, capsys):
    # issue row: blow-up messages printed to stdout only; max_density_deviation 0.0069 while
    # the failure reports 0.2375
    argv = ["run", "stratified-column", "--set", "max_density_deviation=0.003", "--quiet"]
    rc, out, err = run_cli(
        [*argv, "--out", str(tmp_path / "o"), "--history", str(tmp_path / "h")], capsys
    )
    assert rc == 3 and "Traceback" not in err
    assert "landslide-vv run: stopped: unstable run: |rho - rho0| / rho0 = " in err
    result = json.loads((tmp_path / "o" / "result.json").read_text())
    value = float(re.search(r"\|rho - rho0\| / rho0 = ([0-9.e+-]+)", result["failure"]).group(1))
    assert result["metrics"]["max_density_deviation"] == pytest.approx(value, rel=1e-3)
    assert result["metrics"]["max_density_deviation"] > 0.003


def test_validate_prints_the_thread_count_numba_allows(tmp_path):
    # issue row: validate with NUMBA_NUM_THREADS=1 prints "1 worker(s) x 2 thread(s)"
    env = {**os.environ, "NUMBA_NUM_THREADS": "1"}
    argv = [
        *CLI,
        "validate",
        "--tier",
        "smoke",
        "--cases",
        "couette",
        "--jobs",
        "1",
        "--no-report",
        "--no-stability",
        "--quiet",
    ]
    argv += ["--runs", str(tmp_path / "runs"), "--history", str(tmp_path / "h.sqlite")]
    p = subprocess.run(argv, capture_output=True, text=True, env=env, cwd=REPO, timeout=300)
    assert p.returncode == 0, p.stderr
    assert "with 1 worker(s) x 1 thread(s)" in p.stdout


# Interruption and kill -9 -------------------------------------------------------------------
def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _wait_for(path: Path, proc: subprocess.Popen, timeout: float = 120.0) -> None:
    t0 = time.monotonic()
    while not path.exists():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < timeout, f"{path} never appeared"
        time.sleep(0.05)


def _column_run(out: Path, hist: Path, *extra: str) -> list[str]:
    return [
        *CLI,
        "run",
        "stratified-column",
        "--set",
        "t_end=2.2",
        "--quiet",
        "--out",
        str(out),
        "--history",
        str(hist),
        *extra,
    ]


def test_kill_9_during_a_run_then_resume_gives_the_same_metrics(tmp_path):
    env = {**os.environ, "NUMBA_NUM_THREADS": "1"}
    hist = tmp_path / "h.sqlite"
    ref = subprocess.run(
        _column_run(tmp_path / "ref", hist), env=env, cwd=REPO, capture_output=True, text=True
    )
    assert ref.returncode == 0, ref.stderr
    out = tmp_path / "killed"
    proc = subprocess.Popen(
        _column_run(out, hist, "--checkpoint-every", "0.2"),
        env=env,
        cwd=REPO,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    _wait_for(out / "checkpoint.npz", proc)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL and not (out / "result.json").exists()
    res = subprocess.run(
        _column_run(out, hist, "--resume"), env=env, cwd=REPO, capture_output=True, text=True
    )
    assert res.returncode == 0, res.stderr
    a = json.loads((tmp_path / "ref" / "result.json").read_text())
    b = json.loads((out / "result.json").read_text())
    assert b["resumed_at_t"] and 0.0 < b["resumed_at_t"] < 2.2
    assert b["metrics"] == a["metrics"] and b["n_steps"] == a["n_steps"]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_an_interrupted_validate_records_finished_runs_marks_the_rest_and_exits_130(sig, tmp_path):
    # issue row: SIGINT during validate (raw KeyboardInterrupt traceback; not recorded)
    runs, hist = tmp_path / "runs", tmp_path / "h.sqlite"
    argv = ["validate", "--tier", "smoke", "--cases", "couette", "stratified-column", "--jobs", "2"]
    argv += ["--no-report", "--no-stability", "--quiet", "--checkpoint-every", "0.2"]
    argv += ["--runs", str(runs), "--history", str(hist)]
    env = {**os.environ, "NUMBA_NUM_THREADS": "1"}
    proc = subprocess.Popen(
        [*CLI, *argv],
        cwd=REPO,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # a background job of a non-interactive shell inherits SIGINT ignored, and Python then
        # keeps it ignored: give the child the default disposition, as at a terminal
        preexec_fn=_default_sigint,
    )
    # the first stratified-column run keeps a checkpoint: interrupt it mid-run
    _wait_for(runs / "stratified-column" / "smoke" / "default" / "checkpoint.npz", proc)
    proc.send_signal(sig)
    # no timed bound (the machine's load sets it): the liveness guard is the timeout, and the
    # runs marked interrupted below show the rest of the matrix was not run
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
    assert "landslide-vv validate: interrupted;" in err
    resume = re.search(r"resume with: (landslide-vv validate .* --resume)", err).group(1)
    assert "--cases couette stratified-column" in resume
    marked = sorted(runs.rglob("interrupted.json"))
    first = runs / "stratified-column" / "smoke" / "default"
    assert first / "interrupted.json" in marked and (first / "checkpoint.npz").exists()
    for m in marked:
        assert not (m.parent / "result.json").exists()
        assert json.loads(m.read_text())["status"] == "interrupted"
    # the workers are gone: no process still writes a checkpoint
    stamp = {p: p.stat().st_mtime_ns for p in runs.rglob("checkpoint.npz")}
    time.sleep(1.0)
    assert stamp == {p: p.stat().st_mtime_ns for p in runs.rglob("checkpoint.npz")}
    # every run with a result.json is in the history
    done = {json.loads(p.read_text())["input_hash"] for p in runs.rglob("result.json")}
    with sqlite3.connect(hist) as conn:
        recorded = {r[0] for r in conn.execute("SELECT input_hash FROM runs")}
    assert done and done <= recorded


def test_references_module_limits_are_what_the_docs_say():
    assert references.MAX_REFERENCE_BYTES == 8_000_000
    assert references.MAX_REFERENCE_ROWS == 100_000
    assert limits.DEFAULT_MAX_STEPS == 100_000_000
