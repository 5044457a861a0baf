"""Run a case and write its results: ``result.json``, CSV tables, atomically.

``run_case`` is the one path from parameters to files: build the scene, simulate with the
case's observers, evaluate metrics (also for a run that its checks stopped), write everything.
A run directory whose recorded input hash matches is not recomputed unless ``force``.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import os
import platform
import socket
import subprocess
import tempfile
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

import solver
from cases.case import Case
from cases.vtk import VtkSnapshots
from solver.diagnostics import SimulationError
from solver.simulation import RunSummary, simulate

REPO_ROOT = Path(__file__).resolve().parent.parent
DEFAULT_RUNS = REPO_ROOT / "reports" / "runs"


def git_commit() -> str:
    """Commit of the working tree (with ``-dirty`` when it has local changes), or 'unknown'."""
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
    h = hashlib.sha256()
    for path in sorted(Path(solver.__file__).parent.glob("*.py")):
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def input_hash(case: Case, params: Mapping[str, Any]) -> str:
    """Identity of a run: case, every parameter and the solver source."""
    blob = json.dumps(
        {"case": case.name, "params": _jsonable(params), "solver": solver_fingerprint()},
        sort_keys=True,
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:20]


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
    """Write JSON through a temporary file and rename, so a reader never sees half a file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=".json")
    with os.fdopen(fd, "w") as fh:
        json.dump(_jsonable(payload), fh, indent=2, sort_keys=False)
    os.chmod(tmp, 0o644)
    os.replace(tmp, path)


def _write_csv_atomic(path: Path, frame: Any) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=".csv")
    os.close(fd)
    frame.to_csv(tmp, index=False, float_format="%.10g")
    os.chmod(tmp, 0o644)
    os.replace(tmp, path)


def run_case(
    case: Case,
    params: Mapping[str, Any],
    out_dir: Path,
    *,
    tier: str,
    force: bool = False,
    progress: bool = True,
    vtk_every: float | None = None,
) -> dict[str, Any]:
    """Run (or reuse) one case run; returns the content of its ``result.json``.

    ``vtk_every`` (seconds) also writes particle snapshots as VTK under ``out_dir/vtk``.
    """
    out_dir = Path(out_dir)
    digest = input_hash(case, params)
    result_path = out_dir / "result.json"
    if result_path.exists() and not force:
        old = json.loads(result_path.read_text())
        if old.get("input_hash") == digest:
            return old
    started = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    t0 = time.perf_counter()
    scene = case.build(params)
    observers = case.observers(params, scene)
    n_particles = scene.particles.n_fluid
    n_ghost = len(scene.particles) - n_particles
    failure: str | None = None
    try:
        extra = []
        if vtk_every:
            n = int(np.floor(params["t_end"] / vtk_every + 1e-9))
            extra.append(VtkSnapshots(np.arange(n + 1) * vtk_every, out_dir / "vtk"))
        summary = simulate(scene, params["t_end"], [*observers, *extra], progress=progress)
    except SimulationError as err:
        summary = err.summary if isinstance(err.summary, RunSummary) else RunSummary()
        failure = str(err)
    wall = time.perf_counter() - t0
    output = case.evaluate(params, scene, observers, summary)
    out_dir.mkdir(parents=True, exist_ok=True)
    files = {}
    for name, frame in output.tables.items():
        _write_csv_atomic(out_dir / f"{name}.csv", frame)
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
        "solver_version": solver.__version__,
        "solver_fingerprint": solver_fingerprint(),
        "git_commit": git_commit(),
        "input_hash": digest,
        "started_utc": started,
        "machine": {
            "host": socket.gethostname(),
            "platform": platform.platform(),
            "cpus": os.cpu_count(),
        },
    }
    write_json_atomic(result_path, result)
    return result
