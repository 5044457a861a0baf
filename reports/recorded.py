"""Recorded long runs: results kept in the repository so every report shows them.

The paper-tier runs, trade studies and resolution studies take from tens of minutes to hours, far
beyond ``make validate``; their ``result.json`` (with commit, solver fingerprint and machine),
the small tables beside it and their ``trade.json`` are copied here by
``python -m reports.recorded RUN_OR_STUDY_DIR ...``, mirroring the runs folder's layout
(``<case>/<tier>/<variant>/``). The report draws them beside the runs of the folder it is
given, which win where both hold the same run.
"""

from __future__ import annotations

import shutil
import sys
from importlib import resources
from pathlib import Path

from cases.harness import DEFAULT_RUNS

# package data of the reports package (its folder in a checkout)
RECORDED = Path(str(resources.files("reports"))) / "recorded"
# particle snapshots of a paper-tier run are tens of MB: the tables the figures need are small
MAX_TABLE_BYTES = 2_000_000


def record(path: str | Path, runs_root: Path = DEFAULT_RUNS, dest: Path = RECORDED) -> list[Path]:
    """Copy one run folder (``result.json`` and its tables under the size limit) or one study
    folder (``trade.json``) from ``runs_root`` into ``dest``; returns the files written."""
    src = Path(path).resolve()
    if not src.is_relative_to(Path(runs_root).resolve()):
        raise FileNotFoundError(f"{src} is not inside the runs folder {runs_root}")
    rel = src.relative_to(Path(runs_root).resolve())
    if not ((src / "result.json").exists() or (src / "trade.json").exists()):
        raise FileNotFoundError(f"{src} holds neither a result.json nor a trade.json")
    out = dest / rel
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for f in sorted(src.iterdir()):
        keep = f.name in ("result.json", "trade.json") or (
            f.suffix == ".csv" and f.stat().st_size <= MAX_TABLE_BYTES
        )
        if f.is_file() and keep:
            shutil.copy2(f, out / f.name)
            written.append(out / f.name)
    return written


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if not args:
        print("usage: python -m reports.recorded RUN_OR_STUDY_DIR ...", file=sys.stderr)
        return 2
    for path in args:
        try:
            written = record(path)
        except FileNotFoundError as err:
            print(f"reports.recorded: error: {err}", file=sys.stderr)
            return 2
        for f in written:
            print(f)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
