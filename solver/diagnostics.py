"""Conservation diagnostics and instability detection (SPEC §4.4).

These checks run outside the fastmath kernels (which may assume finite numbers): they are the
ones allowed to see a NaN, and they stop the run with a message that names the quantity, the
particle, the time and the likely cause.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import DiffusionForm, Numerics, Physics
from .particles import KIND_FLUID, ParticleSet

# RK4 is stable on the imaginary axis up to |lambda dt| = 2 sqrt(2); the linearised SPH acoustic
# operator (Wendland C2, h = 2 dx, square lattice) has h max|G(k)| = 1.136, so dt c0 / h must
# stay below 2.83 / 1.136 = 2.49 (cases/stability.py derives it; measured: stable at 2.25,
# growing at 2.5).
RK4_ACOUSTIC_CFL_LIMIT = 2.49


@dataclass
class FailureInfo:
    """What stopped a run: quantity, particle id and position, time, step and likely cause."""

    quantity: str
    particle_id: int
    position: tuple[float, float]
    t: float
    step: int
    value: float
    cause: str


class SimulationError(RuntimeError):
    """A run stopped by its own checks; ``info`` says why and ``summary`` holds what was done."""

    def __init__(self, info: FailureInfo) -> None:
        self.info = info
        self.summary = None
        super().__init__(
            f"unstable run: {info.quantity} = {info.value:.4g} at particle {info.particle_id} "
            f"(x = {info.position[0]:.4f}, y = {info.position[1]:.4f} m) at t = {info.t:.5f} s "
            f"(step {info.step}); likely cause: {info.cause}"
        )


def likely_cause(physics: Physics, numerics: Numerics, quantity: str, n_penetrated: int = 0) -> str:
    """A short diagnosis from the settings and the run's history so far."""
    if quantity.startswith("wall penetration") or n_penetrated:
        return (
            f"particles crossed a wall ({n_penetrated} so far): the ghost pressure did not "
            "hold them (near-wall density error, e.g. an uncorrected diffusion term "
            "compacting the bottom rows)"
        )
    if numerics.cfl > RK4_ACOUSTIC_CFL_LIMIT - 0.1:
        return (
            f"time step above the RK4 acoustic stability range (cfl = {numerics.cfl}; derived "
            f"limit {RK4_ACOUSTIC_CFL_LIMIT} for Wendland C2 at h = 2 dx, 1.25 is the paper's "
            "value)"
        )
    if physics.diffusion_code == DiffusionForm.MOLTENI:
        return (
            "density diffusion of the real density across a phase interface "
            "(density_diffusion = molteni diffuses the density jump itself)"
        )
    if physics.diffusion_code == DiffusionForm.NONE or numerics.delta == 0.0:
        return "no density diffusion: acoustic pressure noise is not damped"
    return "unresolved growth; inspect the particle state near the reported position"


def fail(
    pt: ParticleSet,
    i: int,
    quantity: str,
    value: float,
    t: float,
    step: int,
    physics: Physics,
    numerics: Numerics,
    n_penetrated: int = 0,
) -> SimulationError:
    """The error that stops a run at particle index i."""
    return SimulationError(
        FailureInfo(
            quantity=quantity,
            particle_id=int(pt.ids[i]),
            position=(float(pt.x[i]), float(pt.y[i])),
            t=t,
            step=step,
            value=float(value),
            cause=likely_cause(physics, numerics, quantity, n_penetrated),
        )
    )


def check_state(
    pt: ParticleSet,
    t: float,
    step: int,
    physics: Physics,
    numerics: Numerics,
    n_penetrated: int = 0,
) -> None:
    """Raise :class:`SimulationError` on a non-finite value, a density deviation beyond
    ``max_density_deviation`` or a speed beyond ``max_mach c0``."""
    fluid = pt.kind == KIND_FLUID
    if not fluid.any():
        return
    for name in ("x", "y", "u", "v", "rho"):
        arr = getattr(pt, name)
        bad = ~np.isfinite(arr) & fluid
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise fail(
                pt, i, f"non-finite {name}", float(arr[i]), t, step, physics, numerics, n_penetrated
            )
    dev = np.where(fluid, np.abs(pt.rho - pt.rho0) / np.where(fluid, pt.rho0, 1.0), 0.0)
    i = int(np.argmax(dev))
    if dev[i] > numerics.max_density_deviation:
        raise fail(pt, i, "|rho - rho0| / rho0", dev[i], t, step, physics, numerics, n_penetrated)
    speed = np.where(fluid, np.hypot(pt.u, pt.v), 0.0)
    i = int(np.argmax(speed))
    if speed[i] > numerics.max_mach * numerics.c0_m_s:
        raise fail(pt, i, "speed |u| (m/s)", speed[i], t, step, physics, numerics, n_penetrated)


def internal_energy(rho: np.ndarray, rho0: np.ndarray, c0: float, gamma: float) -> np.ndarray:
    """Specific internal energy ``e = int_rho0^rho p / rho'^2 drho'`` of the EOS (J/kg).

    Linear EOS: ``c0^2 (ln(rho/rho0) + rho0/rho - 1)``; Tait (exponent g):
    ``c0^2/g (r^(g-1)/(g-1) + 1/r - g/(g-1))`` with ``r = rho/rho0``. Zero at rest density,
    positive either side.
    """
    r = rho / rho0
    if gamma == 1.0:
        return c0 * c0 * (np.log(r) + 1.0 / r - 1.0)
    return c0 * c0 / gamma * (r ** (gamma - 1.0) / (gamma - 1.0) + 1.0 / r - gamma / (gamma - 1.0))


def conservation(
    pt: ParticleSet, gravity: tuple[float, float], c0: float = 0.0, gamma: float = 1.0
) -> dict[str, float]:
    """Mass, momentum, kinetic, potential and internal energy of the fluid (per unit width)."""
    f = pt.kind == KIND_FLUID
    m, u, v = pt.mass[f], pt.u[f], pt.v[f]
    return {
        "internal_j_m": float((m * internal_energy(pt.rho[f], pt.rho0[f], c0, gamma)).sum())
        if c0 > 0
        else 0.0,
        "mass_kg_m": float(m.sum()),
        "momentum_x": float((m * u).sum()),
        "momentum_y": float((m * v).sum()),
        "kinetic_j_m": float(0.5 * (m * (u * u + v * v)).sum()),
        "potential_j_m": float(-(m * (gravity[0] * pt.x[f] + gravity[1] * pt.y[f])).sum()),
        "max_density_deviation": float(
            np.max(np.abs(pt.rho[f] - pt.rho0[f]) / pt.rho0[f], initial=0.0)
        ),
        "n_fluid": int(f.sum()),
    }


class EnergyMonitor:
    """Stops a run whose total energy rises above its start (see ``Numerics.max_energy_growth``)."""

    def __init__(self, pt: ParticleSet, physics: Physics, numerics: Numerics) -> None:
        self.physics, self.numerics = physics, numerics
        f = pt.kind == KIND_FLUID
        self.e0 = self.total(pt)
        g = float(np.hypot(*physics.gravity_m_s2))
        height = float(np.ptp(pt.y[f])) if f.any() else 0.0
        kinetic = float(0.5 * np.sum(pt.mass[f] * (pt.u[f] ** 2 + pt.v[f] ** 2)))
        self.scale = max(float(pt.mass[f].sum()) * g * height, kinetic)

    def total(self, pt: ParticleSet) -> float:
        c = conservation(
            pt, self.physics.gravity_m_s2, self.numerics.c0_m_s, self.numerics.eos_gamma
        )
        return c["kinetic_j_m"] + c["potential_j_m"] + c["internal_j_m"]

    def check(self, pt: ParticleSet, t: float, step: int, n_penetrated: int = 0) -> None:
        bound = self.numerics.max_energy_growth
        if bound is None or self.scale <= 0.0:
            return
        growth = (self.total(pt) - self.e0) / self.scale
        if growth > bound:
            f = np.flatnonzero(pt.kind == KIND_FLUID)
            dev = np.abs(pt.rho[f] - pt.rho0[f]) / pt.rho0[f]
            i = int(f[np.argmax(dev)])
            raise fail(
                pt,
                i,
                "total energy growth (fraction of M g H)",
                growth,
                t,
                step,
                self.physics,
                self.numerics,
                n_penetrated,
            )
