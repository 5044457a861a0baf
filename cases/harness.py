"""Run a case and write its results: ``result.json``, CSV tables, atomically.

``run_case`` is the one path from parameters to files: build the scene, simulate with the
case's observers, evaluate metrics (also for a run that its checks stopped), write everything.
A run directory whose recorded input hash matches is not recomputed unless ``force``. While it
runs, a run keeps ``checkpoint.npz`` in its directory (tagged with its input hash), from which
``resume`` continues an interrupted run; the checkpoint goes once ``result.json`` is written.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import os
import platform
import socket
import subprocess
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

import solver
from cases.case import Case, CaseError
from cases.inputs import changed_inputs, input_digests
from cases.limits import check_run
from cases.scene_checks import check_bodies
from cases.settle import SettleReport, settle
from cases.vtk import VtkSnapshots
from solver import jit_cache
from solver.atomic_write import atomic_file
from solver.diagnostics import SimulationError, conservation
from solver.simulation import (
    Checkpoint,
    CheckpointError,
    Checkpointing,
    Event,
    Observer,
    RunSummary,
    Scene,
    read_checkpoint,
    simulate,
)

REPO_ROOT = Path(__file__).resolve().parent.parent
# A checkout keeps its runs in reports/runs; an installed copy (no pyproject.toml beside the
# packages) in ./landslide-vv/reports/runs of the working directory, never in site-packages.
IS_CHECKOUT = (REPO_ROOT / "pyproject.toml").exists()
WORK_ROOT = REPO_ROOT if IS_CHECKOUT else Path.cwd() / "landslide-vv"
DEFAULT_RUNS = WORK_ROOT / "reports" / "runs"
BUILD_COMMIT = Path(__file__).with_name("BUILD_COMMIT")  # stamped by setup.py into an install
CHECKPOINT_FILE = "checkpoint.npz"
# Wall seconds between checkpoints: a killed run loses at most this much, and writing one costs
# a fraction of a second even for the largest catalogue runs.
DEFAULT_CHECKPOINT_EVERY_S = 120.0


def git_commit() -> str:
    """Commit of the working tree (with ``-dirty`` when it has local changes), or 'unknown';
    for an installed copy, the commit it was built from."""
    if not IS_CHECKOUT:
        return BUILD_COMMIT.read_text().strip() if BUILD_COMMIT.exists() else "unknown"
    try:
        sha = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=REPO_ROOT, capture_output=True, text=True, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=REPO_ROOT,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
        return sha + ("-dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def solver_fingerprint() -> str:
    """Hash of the solver's source: results depend on it, not on the commit message."""
    return jit_cache.source_digest()


def input_hash(case: Case, params: Mapping[str, Any]) -> str:
    """Identity of a run: case, every parameter, the solver source and every other input a
    result depends on (case modules, reference data, package versions: cases.inputs)."""
    blob = json.dumps(
        {
            "case": case.name,
            "params": _jsonable(params),
            "solver": solver_fingerprint(),
            "inputs": input_digests(case),
        },
        sort_keys=True,
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:20]


def reuse_note(result: Mapping[str, Any]) -> str:
    """``reused (inputs unchanged since <commit>, <date>)`` for a result served from disk."""
    commit = str(result.get("git_commit") or "unknown")
    short = commit[:10] + ("-dirty" if commit.endswith("-dirty") else "")
    return f"reused (inputs unchanged since {short}, {str(result.get('started_utc', '?'))[:10]})"


def stale_result(
    case: Case, params: Mapping[str, Any], out_dir: Path
) -> tuple[dict[str, Any], list[str]] | None:
    """The ``result.json`` in ``out_dir`` made from *other* inputs, with the input groups that
    changed since (``cases.inputs.changed_inputs``); None when there is none or it is current."""
    path = Path(out_dir) / "result.json"
    if not path.exists():
        return None
    old = json.loads(path.read_text())
    if old.get("input_hash") == input_hash(case, params):
        return None
    return old, changed_inputs(old.get("inputs"), input_digests(case))


def variant_tag(case: Case, params: Mapping[str, Any], tier: str) -> str:
    """Directory name from the parameters that differ from the tier's defaults."""
    base = case.resolve(tier)
    diff = [f"{k}={params[k]}" for k in sorted(params) if params[k] != base.get(k)]
    return ",".join(diff).replace("/", "_") or "default"


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, Mapping):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    return obj


def write_json_atomic(path: Path, payload: Mapping[str, Any]) -> None:
    """Write a result-like payload as indented JSON (numpy scalars as numbers, non-finite
    floats as null), atomically (solver.atomic_write)."""
    with atomic_file(path) as fh:
        json.dump(_jsonable(payload), fh, indent=2, sort_keys=False)


def write_csv_atomic(path: Path, frame: Any) -> None:
    """Write a pandas table as CSV (10 significant digits), atomically."""
    with atomic_file(path) as fh:
        frame.to_csv(fh, index=False, float_format="%.10g")


def _discard(path: Path, err: CheckpointError) -> None:
    print(f"warning: {err}; discarded, the run starts over", file=sys.stderr, flush=True)
    path.unlink(missing_ok=True)


COMPILING_NOTE = (
    "compiling the solver's kernels (the first run after an install or a solver change: about "
    "a minute on 2 cores before step 1, once; `landslide-vv warm` compiles them ahead)"
)
# measured: the first float32 run of the column and of the Grilli slide took 30 and 34 s longer
COMPILING_NOTE_FLOAT32 = (
    "compiling the kernels' float32 specialisations (the first run with precision = float32 "
    "after an install or a solver change: about half a minute on 2 cores before step 1, once)"
)


def _simulate(
    case: Case,
    params: Mapping[str, Any],
    out_dir: Path,
    progress: bool,
    vtk_every: float | None,
    checkpointing: Checkpointing | None,
    saved: Checkpoint | None,
) -> tuple[Scene, list[Observer], RunSummary, str | None]:
    """Build the scene and observers and simulate, from ``saved`` if given; returns the scene,
    the case's observers, the summary and the failure message of a run its checks stopped."""
    scene = case.build(params)
    check_bodies(scene, case.name)  # a body inside a wall, a bed or another body: exit 2
    settled = None
    if saved is None and params.get("settle_time", 0.0) > 0.0:
        settled = settle(scene, params["settle_time"], params["settle_interval"])
    observers = case.observers(params, scene)
    n_fluid, n_ghost = scene.particles.n_fluid, len(scene.particles) - scene.particles.n_fluid
    extra = []
    if vtk_every:
        n = int(np.floor(params["t_end"] / vtk_every + 1e-9))
        extra.append(VtkSnapshots(np.arange(n + 1) * vtk_every, out_dir / "vtk"))
    precision = scene.numerics.precision
    if progress and not jit_cache.is_warm(precision=precision):
        note = COMPILING_NOTE if precision == "float64" else COMPILING_NOTE_FLOAT32
        print(note, file=sys.stderr, flush=True)
    try:
        summary = simulate(
            scene,
            params["t_end"],
            [*observers, *extra],
            progress=progress,
            checkpointing=checkpointing,
            resume_from=saved,
        )
    except SimulationError as err:
        if not isinstance(err.summary, RunSummary):
            err.summary = RunSummary(n_fluid_initial=n_fluid, n_ghost=n_ghost)
        _add_failing_state(scene, err)
        summary, failure = err.summary, str(err)
    else:
        failure = None
    finally:
        jit_cache.mark_warm(precision=precision)
    if settled is not None:
        summary.events.insert(0, settle_event(settled, params))
    return scene, observers, summary, failure


def settle_event(report: SettleReport, params: Mapping[str, Any]) -> Event:
    """The settle before t = 0 as the first event of the run."""
    return Event(
        0.0,
        "settle",
        f"settled for {params['settle_time']:g} s before t = 0 ({report.pieces} pieces of "
        f"{params['settle_interval']:g} s, velocities zeroed after each): fluid kinetic energy "
        f"{report.kinetic_energy_first_j_m:.3g} -> {report.kinetic_energy_last_j_m:.3g} J/m, "
        f"largest move {report.largest_move_m:.3g} m",
    )


def _add_failing_state(scene: Scene, err: SimulationError) -> None:
    """Append the diagnostics of the state that failed the checks to the run's history, so
    the metrics from it (max_density_deviation, mass_rel_change) include the failing step and
    agree with the failure record."""
    history = err.summary.history
    t = err.info.t
    if history and history[-1]["t"] >= t:
        return
    num, phy = scene.numerics, scene.physics
    with np.errstate(all="ignore"):  # a non-finite state gives NaN rows, not warnings
        history.append(
            {"t": t, **conservation(scene.particles, phy.gravity_m_s2, num.c0_m_s, num.eos_gamma)}
        )


def _provenance(
    digest: str, inputs: Mapping[str, Any], started: str, saved: Checkpoint | None
) -> dict[str, Any]:
    """What a result was made from, when, and on which machine (the end of result.json)."""
    return {
        "solver_version": solver.__version__,
        "solver_fingerprint": solver_fingerprint(),
        "git_commit": git_commit(),
        "input_hash": digest,
        "inputs": inputs,
        "started_utc": started,
        "resumed_at_t": saved.t if saved is not None else None,
        "machine": {
            "host": socket.gethostname(),
            "platform": platform.platform(),
            "cpus": os.cpu_count(),
            # wall times are comparable only between runs on the same number of threads
            "threads": solver.compute_threads(),
        },
    }


def _simulate_resumable(
    run: tuple, ckpt_path: Path, resume: bool, digest: str
) -> tuple[Scene, list[Observer], RunSummary, str | None, Checkpoint | None]:
    """:func:`_simulate` the ``run`` arguments, from the checkpoint of these inputs where
    ``resume`` asks for it and one is there; also returns the checkpoint it started from."""
    saved = None
    if resume and ckpt_path.exists():
        try:
            saved = read_checkpoint(ckpt_path, tag=digest)
        except CheckpointError as err:
            _discard(ckpt_path, err)
    try:
        return (*_simulate(*run, saved), saved)
    except CheckpointError as err:
        if saved is None:
            raise
        # same inputs, other observers: --vtk is not in the input hash
        _discard(ckpt_path, err)
        return (*_simulate(*run, None), None)


def recorded_result(case: Case, params: Mapping[str, Any], out_dir: Path) -> dict[str, Any] | None:
    """The ``result.json`` in ``out_dir`` if it was made from these inputs, else None."""
    path = Path(out_dir) / "result.json"
    if not path.exists():
        return None
    old = json.loads(path.read_text())
    return old if old.get("input_hash") == input_hash(case, params) else None


def run_case(
    case: Case,
    params: Mapping[str, Any],
    out_dir: Path,
    *,
    tier: str,
    force: bool = False,
    progress: bool = True,
    vtk_every: float | None = None,
    resume: bool = False,
    checkpoint_every_s: float = DEFAULT_CHECKPOINT_EVERY_S,
) -> dict[str, Any]:
    """Run (or reuse) one case run; returns the content of its ``result.json``.

    ``vtk_every`` (seconds) also writes particle snapshots as VTK under ``out_dir/vtk``. The run
    writes ``out_dir/checkpoint.npz`` every ``checkpoint_every_s`` wall seconds (0: never);
    with ``resume`` it continues from that checkpoint when it was written for the same inputs,
    with the same result as an uninterrupted run. A checkpoint of other inputs, or one that is
    unreadable, is discarded with a warning and the run starts over.
    """
    out_dir = Path(out_dir)
    digest = input_hash(case, params)
    inputs = input_digests(case)  # taken with the hash, before the run
    result_path = out_dir / "result.json"
    if not force and (old := recorded_result(case, params, out_dir)) is not None:
        old["_reused"] = reuse_note(old)  # "_" keys stay out of the store (cases.store)
        return old
    if not (np.isfinite(checkpoint_every_s) and checkpoint_every_s >= 0.0):
        raise CaseError(f"checkpoint_every_s must be >= 0 s (0: never), got {checkpoint_every_s}")
    # size and step bounds before anything is built at this dx (cases/limits.py)
    check_run(case, params)
    started = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    t0 = time.perf_counter()
    ckpt_path = out_dir / CHECKPOINT_FILE
    checkpointing = None
    if checkpoint_every_s > 0.0:
        out_dir.mkdir(parents=True, exist_ok=True)
        checkpointing = Checkpointing(str(ckpt_path), checkpoint_every_s, tag=digest)
    run = (case, params, out_dir, progress, vtk_every, checkpointing)
    scene, observers, summary, failure, saved = _simulate_resumable(run, ckpt_path, resume, digest)
    wall = time.perf_counter() - t0
    n_particles, n_ghost = summary.n_fluid_initial, summary.n_ghost
    output = case.evaluate(params, scene, observers, summary)
    out_dir.mkdir(parents=True, exist_ok=True)
    files = {}
    for name, frame in output.tables.items():
        write_csv_atomic(out_dir / f"{name}.csv", frame)
        files[name] = f"{name}.csv"
    result = {
        "case": case.name,
        "kind": case.kind,
        "tier": tier,
        "variant": variant_tag(case, params, tier),
        "status": summary.status,
        "failure": failure,
        "events": [{"t": e.t, "kind": e.kind, "message": e.message} for e in summary.events],
        "dx": params["dx"],
        "n_particles": n_particles,
        "n_ghost": n_ghost,
        "n_steps": summary.n_steps,
        "t_end": params["t_end"],
        "t_reached": summary.t,
        "wall_s": wall,
        "sim_wall_s": summary.wall_s,
        "particle_steps": summary.particle_steps,
        "particle_steps_per_s": summary.particle_steps / summary.wall_s
        if summary.wall_s > 0
        else 0.0,
        "dt_limiters": dict(summary.limiters),
        "parameters": dict(params),
        "metrics": output.metrics,
        "reference": output.reference,
        "notes": output.notes,
        "files": files,
        **_provenance(digest, inputs, started, saved),
    }
    write_json_atomic(result_path, result)
    ckpt_path.unlink(missing_ok=True)
    return result
