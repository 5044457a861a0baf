"""Physics switches and numerical settings (validated dataclasses).

A scene switches on only the physics it needs: a Newtonian column carries no rheology, a dry slide
no water phase. Values with units carry them in their names or docstrings.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

DIFFUSION_FORMS: dict[str, int] = {
    "none": 0,
    # paper Eqs. 6-12 as written: delta-rho over all phases and ghosts, renormalised correction
    "incremental": 1,
    # the same, restricted to same-phase neighbours and ghosts (SPEC §1.5 note)
    "incremental_same_phase": 2,
    # paper Eq. 7 taken literally: real density, uncorrected, all physical neighbours
    "molteni": 3,
    # the paper's "traditional" baseline as best reconstructed: same phase, no ghosts
    "molteni_same_phase": 4,
    # renormalised delta-SPH correction on the real density, same phase, no ghosts
    "delta_sph_same_phase": 5,
}

VISCOUS_WALLS: dict[str, int] = {"free_slip": 0, "no_slip": 1}
WALL_PENETRATION_POLICIES = ("warn", "stop")


class ConfigError(ValueError):
    """A physical or numerical setting is invalid; the message names it."""


@dataclass(frozen=True)
class Phase:
    """A Newtonian phase: reference density ``rho0_kg_m3`` and dynamic viscosity ``eta_pa_s``."""

    name: str
    rho0_kg_m3: float
    eta_pa_s: float

    def __post_init__(self) -> None:
        if not self.rho0_kg_m3 > 0.0:
            raise ConfigError(f"phase {self.name!r}: rho0 must be > 0, got {self.rho0_kg_m3}")
        if self.eta_pa_s < 0.0:
            raise ConfigError(f"phase {self.name!r}: viscosity must be >= 0, got {self.eta_pa_s}")


@dataclass(frozen=True)
class Physics:
    """Which physical terms a scene uses (SPEC §5.6 table)."""

    density_diffusion: str = "incremental_same_phase"
    viscous_wall: str = "free_slip"
    gravity_m_s2: tuple[float, float] = (0.0, -9.81)

    def __post_init__(self) -> None:
        if self.density_diffusion not in DIFFUSION_FORMS:
            raise ConfigError(
                f"density_diffusion={self.density_diffusion!r} is unknown; "
                f"expected one of {sorted(DIFFUSION_FORMS)}"
            )
        if self.viscous_wall not in VISCOUS_WALLS:
            raise ConfigError(
                f"viscous_wall={self.viscous_wall!r} is unknown; expected one of "
                f"{sorted(VISCOUS_WALLS)}"
            )
        if not all(math.isfinite(c) for c in self.gravity_m_s2):
            raise ConfigError(f"gravity must be finite, got {self.gravity_m_s2}")

    @property
    def diffusion_code(self) -> int:
        return DIFFUSION_FORMS[self.density_diffusion]

    @property
    def viscous_wall_code(self) -> int:
        return VISCOUS_WALLS[self.viscous_wall]


@dataclass(frozen=True)
class Numerics:
    """Numerical settings (SPEC §1.12, §4).

    ``cfl`` enters ``dt = cfl h / c0`` (Eq. 33); the viscous and force factors are those of
    Eqs. 34-35. ``skin`` is the relative enlargement of the cell size so that cell lists survive
    several steps. The instability bounds stop a run with a clear message (SPEC §4.4). A fluid
    particle counts as having passed through a wall once its centre lies deeper than
    ``wall_penetration_depth_dx`` spacings inside the solid: there it sits on the first ghost
    row, which a particle merely touching the wall line (the dummy walls have no repulsion, so
    this happens in violent transients) never reaches. ``max_energy_growth`` bounds the rise of
    the total (kinetic + potential + internal) energy above its initial value, as a fraction of
    ``max(M |g| H, kinetic energy at t = 0)``: a closed, viscous system can only lose energy, so
    growth is an instability (None for driven flows, where walls or body forces do work).
    Measured at the smoke tier: stable runs gain at most 4.4e-4 (wall and interface
    transients: hydrostatic box 2.1e-4, tilted column 2.7e-4, inverted column from rest 4.4e-4;
    the column at CFL <= 2.25 only 2.3e-5), while acoustically unstable runs keep growing
    (CFL 3: 1.9e-2 and 2.4e-2 by 4 s). The bound 5e-3 sits ten times above the first group;
    CFL 2.5 (growth 5e-4 to 2e-3 by 4 s) is left to the accuracy bounds of the stability map.
    """

    dx_m: float
    c0_m_s: float
    h_over_dx: float = 2.0
    cfl: float = 1.25
    eos_gamma: float = 1.0
    delta: float = 0.1
    viscous_dt_factor: float = 0.125
    force_dt_factor: float = 0.25
    skin: float = 0.1
    max_density_deviation: float = 0.1
    max_mach: float = 1.0
    on_wall_penetration: str = "warn"
    wall_penetration_depth_dx: float = 0.5
    max_energy_growth: float | None = 5.0e-3

    def __post_init__(self) -> None:
        positive = {
            "dx_m": self.dx_m,
            "c0_m_s": self.c0_m_s,
            "h_over_dx": self.h_over_dx,
            "cfl": self.cfl,
            "eos_gamma": self.eos_gamma,
            "viscous_dt_factor": self.viscous_dt_factor,
            "force_dt_factor": self.force_dt_factor,
            "max_density_deviation": self.max_density_deviation,
            "max_mach": self.max_mach,
            "wall_penetration_depth_dx": self.wall_penetration_depth_dx,
        }
        for name, value in positive.items():
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0.0):
                raise ConfigError(f"{name} must be a finite number > 0, got {value!r}")
        if not 0.0 <= self.delta <= 1.0:
            raise ConfigError(f"delta must lie in [0, 1], got {self.delta}")
        if not 0.0 <= self.skin <= 1.0:
            raise ConfigError(f"skin must lie in [0, 1], got {self.skin}")
        if self.max_energy_growth is not None and not self.max_energy_growth > 0.0:
            raise ConfigError(
                f"max_energy_growth must be > 0 or None, got {self.max_energy_growth}"
            )
        if self.on_wall_penetration not in WALL_PENETRATION_POLICIES:
            raise ConfigError(
                f"on_wall_penetration={self.on_wall_penetration!r}; expected one of "
                f"{WALL_PENETRATION_POLICIES}"
            )

    @property
    def h_m(self) -> float:
        """Smoothing length h = (h/dx) dx (SPEC §1.3: h = 2 dx)."""
        return self.h_over_dx * self.dx_m

    @property
    def support_m(self) -> float:
        """Kernel support radius 2h."""
        return 2.0 * self.h_m
