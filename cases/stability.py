"""Stability maps: short runs over grids of extreme settings, each point classified.

``landslide-vv stability CASE [--grid key=v1,v2,... ...]`` runs the cartesian product of a grid
through the executor (:func:`cases.executor.execute`; cached by input hash, written
atomically) into ``RUNS/<case>/stability-<tier>/<variant tag>/`` and classifies every point as

* ``unstable``: the run's own checks fired (non-finite value, density deviation beyond
  ``max_density_deviation``, speed beyond ``max_mach c0``, particles through a wall), or
  the run finished with a warning after particles passed through a wall;
* ``stable-inaccurate``: the run finished but the case's accuracy metric exceeds its bound
  (``spec.stability.accuracy`` of the case);
* ``stable-accurate``: otherwise.

Each point keeps the time, quantity and likely cause of its first failure and its cost (wall
seconds, fluid particle-steps). The named grids swept into a folder are recorded in its
``grids.json`` so the report can redraw each map from the ``result.json`` files alone.
"""

from __future__ import annotations

import itertools
import json
import math
import re
import sys
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from cases.case import Case, CaseError
from cases.executor import execute
from cases.harness import variant_tag, write_csv_atomic, write_json_atomic
from cases.plan import DEFAULT_OPTIONS, STABILITY, RunOptions, RunRequest, study_dir
from cases.registry import get_case
from solver.config import Numerics
from solver.kernels import dw_array

STABLE_ACCURATE = "stable-accurate"
STABLE_INACCURATE = "stable-inaccurate"
UNSTABLE = "unstable"
CLASSES = (STABLE_ACCURATE, STABLE_INACCURATE, UNSTABLE)

MANIFEST = "grids.json"
STABILITY_PREFIX = f"{STABILITY}-"  # the folder of a sweep (cases.plan), as readers find it

# RK4's stability interval on the imaginary axis: |1 + z + z^2/2 + z^3/6 + z^4/24| <= 1 for
# z = i y exactly when |y| <= 2 sqrt(2).
RK4_IMAGINARY_LIMIT = 2.0 * math.sqrt(2.0)
_H_OVER_DX = Numerics(dx_m=1.0, c0_m_s=1.0).h_over_dx

# The format of solver.diagnostics.SimulationError's message.
_FAILURE = re.compile(
    r"^unstable run: (?P<quantity>.+?) = \S+ at particle .*?; likely cause: (?P<cause>.*)$",
    re.DOTALL,
)


@dataclass
class StabilityPoint:
    """One classified point of a stability grid and what it cost."""

    case: str
    grid: str
    params: dict[str, str]
    classification: str
    error: float
    bound: float
    t_fail: float = math.nan
    quantity: str = ""
    message: str = ""
    cause: str = ""
    wall_s: float = math.nan
    particle_steps: float = math.nan
    run_dir: str = ""
    n_steps: int = 0

    @property
    def label(self) -> str:
        """The grid point as ``key=value, ...``."""
        return ", ".join(f"{k}={v}" for k, v in self.params.items())


def accuracy(case_name: str) -> tuple[str, float, str]:
    """The case's accuracy metric, its bound and a description
    (``spec.stability.accuracy``); CaseError if it declares none."""
    bound = get_case(case_name).spec.stability.accuracy
    if bound is None:
        raise CaseError(
            f"case {case_name!r} declares no accuracy metric (spec.stability.accuracy), so its "
            "stable points cannot be split into accurate and inaccurate"
        )
    return bound


def point_from_result(
    result: Mapping[str, Any], *, grid: str, params: Mapping[str, str], run_dir: str | Path
) -> StabilityPoint:
    """Classify one run from its ``result.json`` content."""
    metric, bound, _ = accuracy(result["case"])
    metrics = result["metrics"]
    error = math.nan if metrics.get(metric) is None else float(metrics[metric])
    penetrations = [e for e in result["events"] if e["kind"] == "wall_penetration"]
    unstable = result["status"] == UNSTABLE or (
        result["status"] == "warning" and metrics.get("n_wall_penetrations", 0) > 0
    )
    point = StabilityPoint(
        case=result["case"],
        grid=grid,
        params=dict(params),
        classification=STABLE_ACCURATE,
        error=error,
        bound=bound,
        wall_s=float(result["wall_s"]),
        particle_steps=float(result["particle_steps"]),
        run_dir=str(run_dir),
        n_steps=int(result["n_steps"]),
    )
    if unstable:
        point.classification = UNSTABLE
        if result.get("failure"):
            point.t_fail = float(result["t_reached"])
            point.message = result["failure"]
            stop = _FAILURE.match(point.message)
            if stop:
                point.quantity, point.cause = stop["quantity"], stop["cause"]
        # A wall crossing that the run survived (on_wall_penetration = warn) is the first
        # failure when it came before the stop.
        if penetrations and (math.isnan(point.t_fail) or penetrations[0]["t"] < point.t_fail):
            point.t_fail = float(penetrations[0]["t"])
            point.quantity = "wall penetration"
            point.message = penetrations[0]["message"]
            point.cause = point.cause or "particles passed through a wall (the run went on)"
        return point
    if math.isnan(error):
        # A run without the metric was asked the wrong question; one whose metric is NaN
        # (probes lost their neighbours) cannot be called accurate.
        if metric not in metrics:
            raise CaseError(
                f"run {run_dir} finished but has no {metric!r}, the accuracy metric of case "
                f"{result['case']!r} (does t_end reach past its metric window?)"
            )
        point.classification = STABLE_INACCURATE
    elif error > bound:
        point.classification = STABLE_INACCURATE
    return point


def grid_name(grid: Mapping[str, Sequence[str]]) -> str:
    """``a=1,2 x b=3,4 [c=5]``: axes with their values, fixed settings in brackets.

    The values are part of the name so that a custom grid never replaces a default grid of the
    same axes in the folder's manifest.
    """
    axes = " x ".join(f"{k}={','.join(v)}" for k, v in grid.items() if len(v) > 1) or "point"
    fixed = ",".join(f"{k}={v[0]}" for k, v in grid.items() if len(v) == 1)
    return f"{axes} [{fixed}]" if fixed else axes


def stability_dir(runs_dir: str | Path, case_name: str, tier: str) -> Path:
    """Where a case's sweep at ``tier`` lives: ``RUNS/<case>/stability-<tier>``."""
    return study_dir(runs_dir, case_name, STABILITY, tier)


def grid_points(
    case: Case, grid: Mapping[str, Sequence[str]], tier: str, base_sets: Mapping[str, str]
) -> list[tuple[dict[str, str], dict[str, Any]]]:
    """Every grid point with its resolved parameters (bad keys or values raise CaseError)."""
    if not grid:
        raise CaseError("a stability grid needs at least one key=v1,v2,... entry")
    for key, values in grid.items():
        if not values:
            raise CaseError(f"grid key {key!r} has no values")
    keys = list(grid)
    plan = []
    for values in itertools.product(*(grid[k] for k in keys)):
        combo = dict(zip(keys, (str(v) for v in values), strict=True))
        plan.append((combo, case.resolve(tier, sets={**base_sets, **combo})))
    return plan


def _record_grids(
    root: Path,
    case: Case,
    tier: str,
    grids: Mapping[str, Mapping[str, Sequence[str]]],
    base: Mapping[str, str],
    points: Sequence[tuple[str, dict[str, str], str]],
) -> None:
    """Merge the named grids into the folder's manifest (a grid re-swept replaces its entry):
    their axes, base settings and (grid point, run folder) pairs."""
    entries = {
        name: {
            "axes": {k: [str(v) for v in vals] for k, vals in grid.items()},
            "base_sets": dict(base),
            "points": [{"params": c, "dir": tag} for g, c, tag in points if g == name],
        }
        for name, grid in grids.items()
    }
    path = root / MANIFEST
    manifest = json.loads(path.read_text()) if path.exists() else {}
    manifest.update({"case": case.name, "tier": tier})
    manifest.setdefault("grids", {}).update(entries)
    write_json_atomic(path, manifest)


def sweep_grids(
    case: Case,
    grids: Mapping[str, Mapping[str, Sequence[str]]],
    *,
    tier: str = "smoke",
    base_sets: Mapping[str, str] | None = None,
    runs_dir: str | Path,
    options: RunOptions = DEFAULT_OPTIONS,
) -> list[StabilityPoint]:
    """Sweep several named grids; a point they share is run (or forced) once."""
    base = dict(case.spec.stability.base_sets if base_sets is None else base_sets)
    accuracy(case.name)
    # Resolve every point before running any, so a bad key costs no simulation.
    plans = {name: grid_points(case, grid, tier, base) for name, grid in grids.items()}
    root = stability_dir(runs_dir, case.name, tier)
    # (grid name, grid point, run folder name) of every point; the folder names its run
    points = [
        (name, combo, variant_tag(case, params, tier))
        for name, plan in plans.items()
        for combo, params in plan
    ]
    _record_grids(root, case, tier, grids, base, points)
    requests: dict[str, RunRequest] = {}
    for _, combo, tag in points:
        requests.setdefault(tag, RunRequest.of(case, tier, root / tag, sets={**base, **combo}))
    tags = list(requests)

    def done(k: int, result: Mapping[str, Any]) -> None:
        if options.progress:
            for name, combo, tag in points:
                if tag == tags[k]:
                    point = point_from_result(result, grid=name, params=combo, run_dir=root / tag)
                    print(f"[stability {name}] {_line(point)}", file=sys.stderr, flush=True)

    results = dict(zip(tags, execute(list(requests.values()), options, done=done), strict=True))
    return [
        point_from_result(results[tag], grid=name, params=combo, run_dir=root / tag)
        for name, combo, tag in points
    ]


def _manifest_points(
    root: Path, result_of: Callable[[Path], Mapping[str, Any] | None]
) -> list[StabilityPoint]:
    """The points of every named grid in ``root``'s manifest whose run ``result_of`` finds."""
    path = root / MANIFEST
    if not path.exists():
        return []
    points = []
    for name, entry in json.loads(path.read_text())["grids"].items():
        for pt in entry["points"]:
            run = result_of(root / pt["dir"])
            if run is not None:
                points.append(
                    point_from_result(run, grid=name, params=pt["params"], run_dir=root / pt["dir"])
                )
    return points


def points_from_runs(runs: Iterable[Mapping[str, Any]]) -> list[StabilityPoint]:
    """Points of the named grids recorded beside runs (``result.json`` dicts with ``_dir``).

    Each folder's manifest says which run is which point of which grid; a point whose run is
    not among ``runs`` (not run yet) is left out.
    """
    by_dir = {Path(r["_dir"]).resolve(): r for r in runs}
    return [
        p
        for root in sorted({d.parent for d in by_dir})
        for p in _manifest_points(root, lambda d: by_dir.get(d.resolve()))
    ]


def recorded_points(runs_dir: str | Path, case_name: str, tier: str) -> list[StabilityPoint]:
    """Every point recorded in a case's sweep folder, over all the grids swept into it."""

    def result_of(run_dir: Path) -> dict[str, Any] | None:
        path = run_dir / "result.json"
        return json.loads(path.read_text()) if path.exists() else None

    return _manifest_points(stability_dir(runs_dir, case_name, tier), result_of)


# The acoustic limit -----------------------------------------------------------------------------
def acoustic_spectral_radius(h_over_dx: float = _H_OVER_DX, n_k: int = 181) -> float:
    """``h max_k |G(k)|``: the SPH acoustic operator's spectral radius times ``h / c0``.

    Linearised about rest on a uniform square lattice (spacing dx, volumes dx^2), the
    continuity equation ``drho_i/dt = -rho_i sum_j (u_j - u_i) . grad_i W_ij V_j`` and the
    momentum equation ``du_i/dt = -(1/rho_i) sum_j (p_i + p_j) grad_i W_ij V_j`` with
    ``p = c0^2 (rho - rho0)`` turn a plane wave ``exp(i k . x_j)`` into
    ``drho/dt = i rho0 G . u`` and ``du/dt = i (c0^2 / rho0) G rho``, where
    ``G(k) = sum_j sin(k . r_ij) (W'(r_ij) / r_ij) r_ij V_j`` (the ``i = j`` and constant parts
    cancel by symmetry). The eigenvalues are ``lambda = +-i c0 |G(k)|``; ``|G| -> |k|`` for
    small k and falls to 0 at the lattice's Nyquist wave, so its maximum over the Brillouin
    zone is the effective ``k_max``. With ``dt = cfl h / c0`` (Eq. 33), ``|lambda dt| =
    cfl h |G|`` does not depend on c0. Density diffusion and viscosity add damping (a negative
    real part) that this estimate leaves out.
    """
    reach = math.ceil(2.0 * h_over_dx)
    n = np.arange(-reach, reach + 1, dtype=float)
    rx, ry = (a.ravel() for a in np.meshgrid(n, n))
    r = np.hypot(rx, ry)
    near = (r > 0.0) & (r < 2.0 * h_over_dx)
    rx, ry, r = rx[near], ry[near], r[near]
    weight = dw_array(r, h_over_dx) / r  # W'(r)/r, V_j = dx^2 = 1
    # |G| is even in each wave-number component (the lattice's mirror symmetries).
    k = np.linspace(0.0, math.pi, n_k)
    kx, ky = (a[..., None] for a in np.meshgrid(k, k))
    s = np.sin(kx * rx + ky * ry) * weight
    g = np.hypot((s * rx).sum(-1), (s * ry).sum(-1))
    return float(h_over_dx * g.max())


def rk4_acoustic_cfl_limit(h_over_dx: float = _H_OVER_DX) -> float:
    """CFL beyond which RK4 amplifies the lattice's fastest acoustic mode (2.49 for h = 2 dx)."""
    return RK4_IMAGINARY_LIMIT / acoustic_spectral_radius(h_over_dx)


def acoustic_limit(
    points: Iterable[StabilityPoint], *, accurate: bool = False
) -> tuple[float, float]:
    """``(largest stable cfl, smallest unstable cfl)`` over the points that set cfl.

    ``accurate=False`` counts only what the run's own checks detect; ``accurate=True`` counts
    ``stable-accurate`` as stable and anything else as failed. NaN where no point is on that
    side; a largest stable value above the smallest unstable one means that the limit depends
    on another swept parameter.
    """
    good, bad = [], []
    for p in points:
        if "cfl" not in p.params:
            continue
        failed = p.classification != STABLE_ACCURATE if accurate else p.classification == UNSTABLE
        (bad if failed else good).append(float(p.params["cfl"]))
    return (max(good, default=math.nan), min(bad, default=math.nan))


def _cfl(value: float) -> str:
    return "(none)" if math.isnan(value) else f"{value:g}"


def limit_sentence(points: Sequence[StabilityPoint]) -> str:
    """The measured CFL brackets against the linear RK4 limit, in one sentence ('' if no cfl)."""
    if not any("cfl" in p.params for p in points):
        return ""
    brackets = []
    for accurate, passing, failing in (
        (False, "the run's checks pass up to", "stop a run from"),
        (True, "accurate up to", "inaccurate or unstable from"),
    ):
        good, bad = acoustic_limit(points, accurate=accurate)
        text = f"{passing} {_cfl(good)}, {failing} {_cfl(bad)}"
        if good > bad:
            text += " (overlapping: the limit depends on another swept setting)"
        brackets.append(text)
    return (
        f"CFL: {'; '.join(brackets)}; linear RK4 limit for the SPH acoustic operator "
        f"(h = {_H_OVER_DX:g} dx, square lattice) {rk4_acoustic_cfl_limit():.2f} "
        f"(= 2 sqrt(2) / {acoustic_spectral_radius():.3f})"
    )


# Output -----------------------------------------------------------------------------------------
def map_frame(points: Sequence[StabilityPoint]) -> pd.DataFrame:
    """One row per point: grid, its parameters (one column each), class, error, failure, cost."""
    keys = list(dict.fromkeys(k for p in points for k in p.params))
    return pd.DataFrame(
        {
            "grid": p.grid,
            "point": p.label,
            **{k: p.params.get(k, "") for k in keys},
            **{k: v for k, v in asdict(p).items() if k not in ("grid", "params")},
        }
        for p in points
    )


def write_map(points: Sequence[StabilityPoint], path: str | Path) -> Path:
    """Write the points as CSV (atomically) and return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_csv_atomic(path, map_frame(points))
    return path


def _line(p: StabilityPoint) -> str:
    text = f"{p.label}: {p.classification}"
    if not math.isnan(p.error):
        text += f" (error {100 * p.error:.2f} %)"
    if p.classification == UNSTABLE:
        text += f" at t = {p.t_fail:.4g} s: {p.quantity}"
    return text + f"; {p.wall_s:.1f} s, {p.particle_steps:.3g} particle-steps"


def summary_table(points: Sequence[StabilityPoint]) -> str:
    """A fixed-width text table of the points for the terminal."""
    head = ("grid", "point", "class", "error %", "t_fail s", "wall s", "p-steps", "failure")
    rows = [
        (
            p.grid,
            p.label,
            p.classification,
            "-" if math.isnan(p.error) else f"{100 * p.error:.2f}",
            "-" if math.isnan(p.t_fail) else f"{p.t_fail:.4g}",
            f"{p.wall_s:.1f}",
            f"{p.particle_steps:.3g}",
            f"{p.quantity}: {p.cause}" if p.quantity else "",
        )
        for p in points
    ]
    # The failure text is long: it comes last and is not padded.
    widths = [max(len(r[i]) for r in [head, *rows]) for i in range(len(head) - 1)]
    return "\n".join(
        "  ".join([*(c.ljust(w) for c, w in zip(r, widths, strict=False)), r[-1]]).rstrip()
        for r in [head, *rows]
    )


# Grids from the command line -------------------------------------------------------------------
def parse_grid(items: Sequence[str]) -> dict[str, list[str]]:
    """``--grid KEY=V1,V2,...`` options as a grid (key -> value strings)."""
    grid: dict[str, list[str]] = {}
    for item in items:
        key, sep, values = item.partition("=")
        if not sep or not key.strip() or not values.strip():
            raise CaseError(f"--grid expects key=v1,v2,..., got {item!r}")
        grid[key.strip()] = [v.strip() for v in values.split(",")]
    return grid
