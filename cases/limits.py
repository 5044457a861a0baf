"""Resource bounds checked before a run allocates anything (issue 18).

A run's size is estimated from its parameters before the scene is built at the requested dx:
the case is built once at its coarsest tier spacing (a few thousand particles, milliseconds),
and the counts are scaled to the run's dx, area-filling particles (fluid and rigid-body
particles) by ``(dx_probe / dx)^2`` and wall ghosts by ``dx_probe / dx``. The step count is
``t_end / dt`` with the acoustic step ``dt = cfl h / c0`` (Eq. 33) at the run's dx, a lower
bound (viscous and force limits only make the step smaller). A run above a limit is refused
with a :class:`ResourceLimitError` (a ``CaseError``: exit 2) that carries the estimate.

Limits (each overridable from the command line or the environment, which spawned ``validate``
workers inherit):

``--max-particles N`` / ``$LANDSLIDE_VV_MAX_PARTICLES``
    default: half the machine's physical memory at ``BYTES_PER_PARTICLE`` each
    (about 6e6 particles on a 24 GB machine).
``--max-steps N`` / ``$LANDSLIDE_VV_MAX_STEPS``
    default ``DEFAULT_MAX_STEPS`` = 1e8 time steps (the catalogue's longest runs take about
    1e5; 1e8 is days of wall time even for the smallest scene).
``--force-size`` / ``$LANDSLIDE_VV_FORCE_SIZE=1``
    skip both checks (the geometry's own lattice guard then allows 1e12 points).

The solver's lattice filling (``solver.geometry.lattice_points`` and ``build_ghosts``) also
refuses a single lattice larger than ``4 x max_particles`` points before building it, which
covers a scene whose geometry the estimate cannot see (a case that fails to build at the probe
spacing, or a hostile domain size).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from cases.case import Case, CaseError

# Memory of one particle over a run: 24 float64/int64 fields, RK4 stage copies and rates
# (about 5 more sets of the evolving fields), the Verlet list (about 60 int32 neighbours
# within 2h + skin) and the cell sort. A round, deliberately generous figure.
BYTES_PER_PARTICLE = 2048
DEFAULT_MAX_STEPS = 100_000_000
MAX_PARTICLES_ENV = "LANDSLIDE_VV_MAX_PARTICLES"
MAX_STEPS_ENV = "LANDSLIDE_VV_MAX_STEPS"
FORCE_SIZE_ENV = "LANDSLIDE_VV_FORCE_SIZE"
# a lattice's bounding box holds more points than the polygon it fills
LATTICE_FACTOR = 4
FORCED_LATTICE_POINTS = 10**12
PROBE_LATTICE_POINTS = 1_000_000


class ResourceLimitError(CaseError):
    """A run would exceed a resource limit; the message carries the estimate and the limit."""


def physical_memory_bytes() -> int:
    """The machine's physical memory (bytes); 8 GiB where the OS does not say."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return 8 * 2**30


def default_max_particles() -> int:
    return max(10_000, physical_memory_bytes() // 2 // BYTES_PER_PARTICLE)


@dataclass(frozen=True)
class Limits:
    max_particles: int
    max_steps: int
    force: bool = False


def _env_int(name: str, default: int) -> int:
    text = os.environ.get(name, "").strip()
    if not text:
        return default
    try:
        value = int(float(text))
    except (ValueError, OverflowError):
        raise CaseError(f"${name} must be a whole number > 0, got {text!r}") from None
    if value <= 0:
        raise CaseError(f"${name} must be a whole number > 0, got {text!r}")
    return value


def current_limits() -> Limits:
    """The limits in force: the environment's overrides, else the defaults."""
    return Limits(
        max_particles=_env_int(MAX_PARTICLES_ENV, default_max_particles()),
        max_steps=_env_int(MAX_STEPS_ENV, DEFAULT_MAX_STEPS),
        force=os.environ.get(FORCE_SIZE_ENV, "").strip() not in ("", "0"),
    )


@dataclass(frozen=True)
class SizeEstimate:
    n_particles: float
    n_steps: float
    dt_s: float
    bytes: float
    probe_dx: float | None  # the spacing the counts were scaled from (None: no probe)


def _probe_dx(case: Case, dx: float) -> float:
    coarsest = max((t.dx_m for t in case.tiers.values()), default=dx)
    return max(dx, coarsest)


def estimate(case: Case, params: Mapping[str, Any]) -> SizeEstimate:
    """Particle count, step count and memory of a run, without building it at its dx."""
    from solver.particles import KIND_FLUID

    dx = float(params["dx"])
    probe = _probe_dx(case, dx)
    try:
        scene = case.build({**params, "dx": probe})
    except Exception:  # noqa: BLE001 - no probe: the step bound and the lattice guard remain
        scene = None
    if scene is None:
        n, probe_dx = 0.0, None
        cfl, h_over_dx, c0 = params.get("cfl", 1.25), 2.0, params.get("c0")
    else:
        pt = scene.particles
        area = int(np.count_nonzero((pt.kind == KIND_FLUID) | (pt.body >= 0)))
        ratio = probe / dx
        n, probe_dx = area * ratio**2 + (len(pt) - area) * ratio, probe
        num = scene.numerics
        cfl, h_over_dx, c0 = num.cfl, num.h_over_dx, num.c0_m_s
    dt = cfl * h_over_dx * dx / c0 if c0 else math.inf
    steps = float(params["t_end"]) / dt
    return SizeEstimate(n, steps, dt, n * BYTES_PER_PARTICLE, probe_dx)


def _gb(n_bytes: float) -> str:
    return f"{n_bytes / 1e9:.2g} GB"


def lattice_limit(limits: Limits) -> int:
    """The largest single lattice ``solver.geometry`` may build under these limits."""
    if limits.force:
        return FORCED_LATTICE_POINTS
    return int(min(FORCED_LATTICE_POINTS, LATTICE_FACTOR * limits.max_particles))


def lattice_guard(value: int | None = None) -> int:
    """The solver's lattice guard (``solver.geometry.MAX_LATTICE_POINTS``), set to ``value``
    if given; returns the value before."""
    from solver import geometry

    before = geometry.MAX_LATTICE_POINTS
    if value is not None:
        geometry.MAX_LATTICE_POINTS = value
    return before


def check_run(
    case: Case, params: Mapping[str, Any], limits: Limits | None = None
) -> SizeEstimate | None:
    """Refuse a run whose estimated size passes a limit (ResourceLimitError, exit 2).

    Returns the estimate, or None with ``force`` (nothing is estimated then)."""
    from solver import geometry

    limits = limits or current_limits()
    if limits.force:
        geometry.MAX_LATTICE_POINTS = lattice_limit(limits)
        return None
    dx = float(params["dx"])
    # the probe is small by construction; the guard bounds a probe that is not (a huge domain)
    geometry.MAX_LATTICE_POINTS = max(lattice_limit(limits), PROBE_LATTICE_POINTS)
    est = estimate(case, params)
    geometry.MAX_LATTICE_POINTS = lattice_limit(limits)
    if not est.n_particles <= limits.max_particles:
        raise ResourceLimitError(
            f"{case.name}: dx = {dx:g} m would make about {est.n_particles:.2g} particles "
            f"(about {_gb(est.bytes)} of memory, scaled from the scene at dx = "
            f"{est.probe_dx:g} m); the limit is {limits.max_particles:.3g} particles "
            f"(half this machine's {_gb(physical_memory_bytes())} at {BYTES_PER_PARTICLE} bytes "
            "each). Use a larger dx, or raise the limit with --max-particles N "
            "(or --force-size)"
        )
    if not est.n_steps <= limits.max_steps:
        raise ResourceLimitError(
            f"{case.name}: t_end = {params['t_end']:g} s at dt <= {est.dt_s:.3g} s "
            f"(cfl h / c0 at dx = {dx:g} m) would take at least {est.n_steps:.2g} time steps; "
            f"the limit is {limits.max_steps:.3g} steps. Shorten t_end, or raise the limit "
            "with --max-steps N (or --force-size)"
        )
    return est


def _count(text: str) -> int:
    import argparse

    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value >= 1 and value == int(value)):
        raise argparse.ArgumentTypeError(f"expects a whole number >= 1 (1e6 allowed), got {text!r}")
    return int(value)


def add_limit_arguments(parser: Any) -> None:
    """``--max-particles``, ``--max-steps`` and ``--force-size`` on a subcommand's parser."""
    parser.add_argument(
        "--max-particles",
        type=_count,
        metavar="N",
        help=f"refuse runs estimated above N particles (default: half the memory at "
        f"{BYTES_PER_PARTICLE} bytes each, {default_max_particles():.2g} here)",
    )
    parser.add_argument(
        "--max-steps",
        type=_count,
        metavar="N",
        help=f"refuse runs estimated above N time steps (default {DEFAULT_MAX_STEPS:.0e})",
    )
    parser.add_argument(
        "--force-size", action="store_true", help="skip the particle and step limits"
    )


def limits_environment(args: Any) -> dict[str, str]:
    """The environment overrides the parsed limit arguments ask for (inherited by workers)."""
    env = {}
    if getattr(args, "max_particles", None):
        env[MAX_PARTICLES_ENV] = str(args.max_particles)
    if getattr(args, "max_steps", None):
        env[MAX_STEPS_ENV] = str(args.max_steps)
    if getattr(args, "force_size", False):
        env[FORCE_SIZE_ENV] = "1"
    return env
