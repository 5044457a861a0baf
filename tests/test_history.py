"""History by commit: one point per commit, change points beyond the measured spread, the
`landslide-vv history` table and the figure's commit axis."""

from contextlib import closing

from cases import store
from cli.main import main
from reports.figures import history


def _result(commit, utc, value, variant="default"):
    return {
        "case": "poiseuille",
        "tier": "smoke",
        "variant": variant,
        "status": "ok",
        "input_hash": f"h-{commit}-{utc}",
        "started_utc": utc,
        "git_commit": commit,
        "metrics": {"u_l2_rel_max": value},
        "wall_s": 1.0,
        "particle_steps": 100.0,
    }


def _store(tmp_path):
    path = tmp_path / "h.sqlite"
    for commit, utc, value in [
        ("a" * 40, "2026-01-01T00:00:00+00:00", 0.020),
        ("b" * 40, "2026-01-02T00:00:00+00:00", 0.030),  # replaced by the later record
        ("b" * 40, "2026-01-02T01:00:00+00:00", 0.020),
        ("c" * 40 + "-dirty", "2026-01-03T00:00:00+00:00", 0.025),
    ]:
        store.record_result(_result(commit, utc, value), path)
    return path


def test_one_point_per_commit_and_change_points(tmp_path):
    path = _store(tmp_path)
    ref = {
        "poiseuille|smoke|default": {
            "u_l2_rel_max": {"value": 0.02, "rel_tol": 0.1, "abs_tol": 0.0}
        }
    }
    with closing(store.open_store(path)) as conn:
        rows = history.commit_series(conn, "poiseuille", "smoke", "default", "u_l2_rel_max", ref)
        loose = {
            "poiseuille|smoke|default": {
                "u_l2_rel_max": {"value": 0.02, "rel_tol": 0.5, "abs_tol": 0.0}
            }
        }
        within = history.commit_series(
            conn, "poiseuille", "smoke", "default", "u_l2_rel_max", loose
        )
    assert [(r["short"], r["date"], r["value"]) for r in rows] == [
        ("aaaaaaa", "2026-01-01", 0.020),
        ("bbbbbbb", "2026-01-02", 0.020),
        ("ccccccc+", "2026-01-03", 0.025),
    ]
    # 0.020 -> 0.020 is no change; 0.020 -> 0.025 is 25 %: beyond a 10 % spread, within 50 %
    assert [r["change_point"] for r in rows] == [False, False, True]
    assert [r["change_point"] for r in within] == [False, False, False]


def test_history_command_prints_the_table(tmp_path, capsys):
    path = _store(tmp_path)
    assert main(["history", "u_l2_rel_max", "--case", "poiseuille", "--history", str(path)]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[0].split()[:5] == ["case", "tier", "variant", "commit", "date"]
    assert "aaaaaaa" in lines[1] and "2026-01-01" in lines[1]
    assert "ccccccc+" in lines[3] and "+0.005" in lines[3]
    # an unknown metric prints that no run has it and exits 1
    assert main(["history", "nope", "--history", str(path)]) == 1
    assert "no recorded run has this metric" in capsys.readouterr().out


def test_figure_axis_carries_the_commits(tmp_path):
    page = history.section(_store(tmp_path))
    for label in ("aaaaaaa", "bbbbbbb", "ccccccc+", "2026-01-03"):
        assert label in page
    assert "over 3 commit(s)" in page
