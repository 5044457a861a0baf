"""The compile phase is announced, and recorded once done, per solver source."""

from __future__ import annotations

import shutil

from cases.harness import COMPILING_NOTE, run_case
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


def test_a_cold_run_says_it_is_compiling(tmp_path, monkeypatch, capsys):
    case = get_case("hydrostatic-tank")
    params = case.resolve("smoke", sets={"t_end": "0.005"})
    monkeypatch.setattr(jit_cache, "is_warm", lambda root=None: False)
    run_case(case, params, tmp_path / "cold", tier="smoke", progress=True)
    assert COMPILING_NOTE in capsys.readouterr().err
    monkeypatch.setattr(jit_cache, "is_warm", lambda root=None: True)
    run_case(case, params, tmp_path / "warm", tier="smoke", progress=True)
    assert COMPILING_NOTE not in capsys.readouterr().err
