"""The compile phase is announced, and recorded once done, per solver source."""

from __future__ import annotations

import shutil

from cases.harness import COMPILING_NOTE, COMPILING_NOTE_FLOAT32, run_case
from cases.registry import get_case
from solver import jit_cache


def test_the_stamp_follows_the_solver_source(tmp_path):
    root = tmp_path / "solver"
    root.mkdir()
    shutil.copy(jit_cache.SOLVER_ROOT / "kernels.py", root / "kernels.py")
    assert not jit_cache.is_warm(root)
    jit_cache.mark_warm(root)
    assert jit_cache.is_warm(root)
    # any edit of a solver source is a new source: its kernels compile again
    (root / "kernels.py").write_text((root / "kernels.py").read_text() + "\n# edited\n")
    assert not jit_cache.is_warm(root)


def test_float32_storage_has_its_own_stamp_and_its_own_note(tmp_path, monkeypatch, capsys):
    root = tmp_path / "solver"
    root.mkdir()
    shutil.copy(jit_cache.SOLVER_ROOT / "kernels.py", root / "kernels.py")
    jit_cache.mark_warm(root)
    # the float64 kernels compiled say nothing of their float32 specialisations
    assert not jit_cache.is_warm(root, precision="float32")
    jit_cache.mark_warm(root, precision="float32")
    assert jit_cache.is_warm(root, precision="float32")
    case = get_case("poiseuille")
    params = case.resolve("smoke", sets={"t_end": "0.005", "precision": "float32"})
    seen = []
    monkeypatch.setattr(
        jit_cache, "is_warm", lambda root=None, precision="float64": seen.append(precision)
    )
    monkeypatch.setattr(jit_cache, "mark_warm", lambda root=None, precision="float64": None)
    run_case(case, params, tmp_path / "cold", tier="smoke", progress=True)
    assert seen == ["float32"] and COMPILING_NOTE_FLOAT32 in capsys.readouterr().err


def test_a_cold_run_says_it_is_compiling(tmp_path, monkeypatch, capsys):
    case = get_case("hydrostatic-tank")
    params = case.resolve("smoke", sets={"t_end": "0.005"})
    monkeypatch.setattr(jit_cache, "is_warm", lambda root=None, precision="float64": False)
    run_case(case, params, tmp_path / "cold", tier="smoke", progress=True)
    assert COMPILING_NOTE in capsys.readouterr().err
    monkeypatch.setattr(jit_cache, "is_warm", lambda root=None, precision="float64": True)
    run_case(case, params, tmp_path / "warm", tier="smoke", progress=True)
    assert COMPILING_NOTE not in capsys.readouterr().err


def test_the_eta_leaves_out_the_compile_time(monkeypatch, capsys):
    # 90 s of compiling before step 1 ends at t = 0.01 s, then 1 s of wall for the next 0.01 s:
    # at t = 0.02 s of 1 s the ETA is 0.98 / 0.01 x 1 s = 98 s, not the 4459 s that counting the
    # compile (91 s for 0.02 s) would give
    from solver import simulation

    clock = iter([0.0, 90.0, 91.0])
    monkeypatch.setattr(simulation.time, "perf_counter", lambda: next(clock))
    progress = simulation._Progress("case", 1.0, True, every_s=0.5)
    progress(0.01, 1, 1e-3, "acoustic", 100)
    progress(0.02, 2, 1e-3, "acoustic", 100, force=True)
    line = capsys.readouterr().err.strip().splitlines()[-1]
    assert "ETA 98 s" in line
