"""A damped settle before t = 0: let a start that is not a discrete equilibrium relax first.

A start from rest (p = 0, rho = rho0) compresses under gravity and rings acoustically; a lattice
that meets a slanted wall at uneven gaps is pushed until it rearranges. Either can trip the
energy check or shift the free surface before a wave arrives, and both sit inside the metrics of
the run. Kinetic damping removes them: the scene is advanced in short pieces, and after each the
fluid's velocities are set to zero, so the particles creep towards the positions where the
discrete forces balance while the energy the start released is thrown away. The settled
positions and densities are the state at t = 0; the run itself then starts at rest.

The energy check is off during the settle (zeroing velocities is the point, not an
instability); the solver's other checks stay on and a failure is reported as a failed settle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from solver.particles import KIND_FLUID
from solver.simulation import Scene, simulate


@dataclass(frozen=True)
class SettleReport:
    """What the settle did: its pieces, the kinetic energy of the fluid just before the first
    and the last zeroing (J/m), and how far the fluid moved in all (largest, in m)."""

    pieces: int
    kinetic_energy_first_j_m: float
    kinetic_energy_last_j_m: float
    largest_move_m: float


def settle(scene: Scene, duration: float, interval: float) -> SettleReport:
    """Relax ``scene`` in place for ``duration`` seconds of damped motion, zeroing the fluid's
    velocities every ``interval`` seconds (both > 0)."""
    if not (math.isfinite(duration) and duration > 0 and math.isfinite(interval) and interval > 0):
        raise ValueError(f"settle needs duration and interval > 0 s, got {duration} and {interval}")
    pt = scene.particles
    numerics = scene.numerics
    scene.numerics = replace(numerics, max_energy_growth=None)
    fluid = pt.kind == KIND_FLUID
    # the solver sorts particles by cell: follow them by id
    start = {
        int(i): (x, y) for i, x, y in zip(pt.ids[fluid], pt.x[fluid], pt.y[fluid], strict=True)
    }
    energies = []
    pieces = max(1, round(duration / interval))
    try:
        for _ in range(pieces):
            simulate(scene, interval, progress=False)
            fluid = pt.kind == KIND_FLUID
            energies.append(
                float(0.5 * np.sum(pt.mass[fluid] * (pt.u[fluid] ** 2 + pt.v[fluid] ** 2)))
            )
            pt.u[fluid] = 0.0
            pt.v[fluid] = 0.0
    finally:
        scene.numerics = numerics
    fluid = pt.kind == KIND_FLUID
    moved = [
        math.hypot(x - start[int(i)][0], y - start[int(i)][1])
        for i, x, y in zip(pt.ids[fluid], pt.x[fluid], pt.y[fluid], strict=True)
        if int(i) in start
    ]
    return SettleReport(pieces, energies[0], energies[-1], max(moved, default=0.0))
