"""Run requests and the one folder layout of every study.

Each study (``validate``, ``converge``, ``stability``, ``trade``; ``run`` is a study of one run)
only *plans*: it turns its arguments into :class:`RunRequest` values, one per run, each naming
its case, tier, parameter overrides and output folder. :func:`cases.executor.execute` runs
them all the same way, with one :class:`RunOptions` for how (force, resume, checkpoints,
threads, progress). The folder of every run and study comes from the functions below, so the
report and the gate find what the studies write in one place:

* ``RUNS/<case>/<tier>/<variant tag>/``: ``run``, the validation matrix and the trade points;
* ``RUNS/<case>/converge-<tier>/<variant tag>/dx=<dx>/`` with ``converge.json`` one level up;
* ``RUNS/<case>/stability-<tier>/<variant tag>/`` with ``grids.json`` and ``map.csv`` beside;
* ``RUNS/<case>/trade-<tier>/<name>/trade.json`` (its runs are the plain ones above).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from cases.case import Case
from cases.harness import DEFAULT_CHECKPOINT_EVERY_S, variant_tag

CONVERGE = "converge"
STABILITY = "stability"
TRADE = "trade"


@dataclass(frozen=True)
class RunOptions:
    """How the runs of a study are made; the same for every run of one command."""

    force: bool = False  # recompute even where a result of the same inputs exists
    progress: bool = False  # each run's progress bar and the study's per-run lines
    resume: bool = False  # continue from a run folder's checkpoint of the same inputs
    checkpoint_every_s: float = DEFAULT_CHECKPOINT_EVERY_S  # 0: never
    vtk_every: float | None = None  # VTK snapshots every this many simulated seconds
    # numba threads of each run, capped at the worker's NUMBA_NUM_THREADS; 0: all of them
    threads: int = 0
    # the option that chose the output folder, named in the message of a failed write
    out_flag: str = "--out DIR"


# The options of a study called from Python without any: quiet, reusing recorded results.
DEFAULT_OPTIONS = RunOptions()


@dataclass(frozen=True)
class RunRequest:
    """One run to make: a case at a tier with overrides, and the folder it writes.

    The case travels by value (cases pickle to a few kB), so a worker process or a Dask worker
    runs the very case the study planned, also one declared in a case file."""

    case: Case
    tier: str
    out: Path
    sets: tuple[tuple[str, str], ...] = ()
    dx: float | None = None
    variant: str | None = None

    @classmethod
    def of(
        cls,
        case: Case,
        tier: str,
        out: Path,
        *,
        sets: Mapping[str, Any] | None = None,
        dx: float | None = None,
        variant: str | None = None,
    ) -> RunRequest:
        """A request with ``sets`` given as a mapping (values as ``--set`` strings)."""
        pairs = tuple((str(k), str(v)) for k, v in (sets or {}).items())
        return cls(case, tier, Path(out), pairs, dx, variant)

    def params(self) -> dict[str, Any]:
        """The run's parameters, resolved as ``landslide-vv run`` resolves its options."""
        return self.case.resolve(self.tier, dx=self.dx, variant=self.variant, sets=dict(self.sets))


def run_dir(runs_dir: str | Path, case: Case, tier: str, params: Mapping[str, Any]) -> Path:
    """``RUNS/<case>/<tier>/<variant tag>``: the folder of a plain run of these parameters."""
    return Path(runs_dir) / case.name / tier / variant_tag(case, params, tier)


def study_dir(runs_dir: str | Path, case_name: str, study: str, tier: str) -> Path:
    """``RUNS/<case>/<study>-<tier>``: the folder of a case's convergence, stability or trade
    studies at ``tier``."""
    return Path(runs_dir) / case_name / f"{study}-{tier}"


def plain_run(
    case: Case,
    tier: str,
    runs_dir: str | Path,
    *,
    sets: Mapping[str, Any] | None = None,
    dx: float | None = None,
    variant: str | None = None,
) -> RunRequest:
    """A run in its plain folder, ``RUNS/<case>/<tier>/<variant tag of its parameters>``."""
    request = RunRequest.of(case, tier, Path(), sets=sets, dx=dx, variant=variant)
    return replace(request, out=run_dir(runs_dir, case, tier, request.params()))


def plan_matrix(case: Case, tier: str, runs_dir: Path) -> list[RunRequest]:
    """The validation matrix of ``case`` at ``tier``: one plain run per entry."""
    return [plain_run(case, tier, runs_dir, sets=entry) for entry in case.matrix(tier)]
