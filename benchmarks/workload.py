"""The benchmark workload: a randomly perturbed lattice of about 120,000 fluid particles
(the Grilli paper resolution) in a walled box, two phases, hydrostatic density."""

from __future__ import annotations

import numpy as np

from solver.config import Numerics, Physics
from solver.geometry import Wall, build_ghosts
from solver.integrator import RK4Integrator
from solver.particles import make_particles

DX = 0.004
WORKLOAD = (
    "400 x 300 fluid particles (dx = 4 mm) on a lattice perturbed by up to 0.2 dx, two phases "
    "(1000 and 1900 kg/m^3), hydrostatic density, in a walled box; h = 2 dx; incremental "
    "density diffusion"
)


def build(nx: int = 400, ny: int = 300, seed: int = 7, precision: str = "float64") -> RK4Integrator:
    """Integrator over ``nx * ny`` fluid particles perturbed by up to 0.2 dx, plus wall ghosts;
    ``precision`` the storage of its arrays (Numerics.precision)."""
    width, depth = nx * DX, ny * DX
    walls = [Wall(np.array([[0.0, depth + 0.1], [0.0, 0.0], [width, 0.0], [width, depth + 0.1]]))]
    ghosts = build_ghosts(walls, DX)
    xs, ys = np.meshgrid((np.arange(nx) + 0.5) * DX, (np.arange(ny) + 0.5) * DX, indexing="ij")
    pts = np.column_stack([xs.ravel(), ys.ravel()])
    pts += 0.2 * DX * np.random.default_rng(seed).uniform(-1, 1, pts.shape)
    phase = (pts[:, 1] < 0.3 * depth).astype(int)
    rho0 = np.array([1000.0, 1900.0])
    c0 = 20.0
    rho = rho0[phase] * (1 + 9.81 * (depth - pts[:, 1]) / c0**2)
    particles = make_particles(
        pts,
        phase,
        rho0,
        np.array([1e-3, 1.0]),
        DX,
        ghosts.positions,
        ghosts.normals,
        rho_init=rho,
        ghost_volumes=ghosts.volumes,
    )
    physics = Physics(density_diffusion="incremental")
    numerics = Numerics(dx_m=DX, c0_m_s=c0, precision=precision)
    margin = 6 * DX
    return RK4Integrator(
        particles, physics, numerics, (-margin, width + margin, -margin, depth + 0.1 + margin)
    )


def interacting_pairs(integ: RK4Integrator) -> int:
    """Ordered pairs (i fluid, j any) closer than 2h: the pair interactions of one stage."""
    pt, nl = integ.particles, integ.neighbours
    i = np.repeat(np.arange(len(pt)), np.diff(nl.start))
    j = nl.index
    close = (pt.x[i] - pt.x[j]) ** 2 + (pt.y[i] - pt.y[j]) ** 2 < nl.support**2
    return int(np.count_nonzero(close & (pt.kind[i] == 0)))
