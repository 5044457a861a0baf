"""Physics switches and numerical settings (validated dataclasses).

A scene switches on only the physics it needs: a Newtonian column carries no rheology, a dry slide
no water phase. Values with units carry them in their names or docstrings.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Collection
from dataclasses import dataclass

import numpy as np

# Every option string maps to an ``enum.IntEnum`` member whose value is the integer code the
# numba kernels receive; kernels compare with the members (compile-time constants in numba), so
# no option string is compared inside the step loop. The member name is the option string in
# upper case.


class DiffusionForm(enum.IntEnum):
    """Density diffusion form of the continuity equation (SPEC §1.5)."""

    NONE = 0
    # paper Eqs. 6-12 as written: delta-rho over all phases and ghosts, renormalised correction
    INCREMENTAL = 1
    # the same, restricted to same-phase neighbours and ghosts (SPEC §1.5 note)
    INCREMENTAL_SAME_PHASE = 2
    # paper Eq. 7 taken literally: real density, uncorrected, all physical neighbours
    MOLTENI = 3
    # the paper's "traditional" baseline as best reconstructed: same phase, no ghosts
    MOLTENI_SAME_PHASE = 4
    # renormalised delta-SPH correction on the real density, same phase, no ghosts
    DELTA_SPH_SAME_PHASE = 5


class ViscousWall(enum.IntEnum):
    """Velocity the ghosts show the viscous and strain terms (SPEC §2.3)."""

    FREE_SLIP = 0
    NO_SLIP = 1


class FrictionMethod(enum.IntEnum):
    """Basal friction of granular particles on fixed walls (SPEC §2.5; ``solver.friction``):
    "momentum": the paper's post-step impulse (Eqs. 37-40), proportional to the approach
    impulse; "traction": a wall shear force in the momentum rates, the no-slip viscous wall
    stress capped by Coulomb, mu_w times the normal pressure force of each particle-ghost pair
    (the momentum method's normal contact impulse is kept, its tangential one dropped)."""

    MOMENTUM = 0
    TRACTION = 1


class GranularRegime(enum.IntEnum):
    """SPEC §1.8: which rho* and p_e a granular phase uses; "wetting" grains start dry and
    switch (irreversibly) to the submerged regime on touching water (SPEC §1.9b, §5.5)."""

    DRY = 0
    SUBMERGED = 1
    WETTING = 2


class Rheology(enum.IntEnum):
    """Model form of a granular phase's viscosity (solver.rheology, solver.rheology_forms): the
    regularised mu(I) of the paper (SPEC §1.8, the default), Herschel-Bulkley, a constant
    (Newtonian) viscosity, the viscous-number law mu(J) of Boyer et al. (2011) and the
    visco-inertial law mu(K), K = J + alpha I^2, of Trulsson et al. (2012)."""

    MU_I = 0
    HERSCHEL_BULKLEY = 1
    NEWTONIAN = 2
    MU_J = 3
    VISCO_INERTIAL = 4


class PorePressure(enum.IntEnum):
    """SPEC §1.9b: A = evolved pore-water density (default), B = hydrostatic below the local
    water surface, C = the literal reading p_pw = (rho_w0 / rho_0i) p_i."""

    A = 0
    B = 1
    C = 2


class Shifting(enum.IntEnum):
    """Particle shifting of SPEC §1.11: off, one step, or two steps (grains, then water)."""

    OFF = 0
    ONE_STEP = 1
    TWO_STEP = 2


class ViscousIntegrator(enum.IntEnum):
    """ "explicit": the viscous term inside RK4, under the step limit of Eq. 34 (the reference);
    "rkl2": Runge-Kutta-Legendre super-time-stepping of the viscous term, Strang-split;
    "rkl2_merged": the same splitting with the trailing half step of one step and the leading
    half of the next merged into one RKL2 substep between sample times (one viscosity pass and
    one RKL2 sequence per step instead of two: faster, and less accurate where the RKL2
    error of the substep dominates; solver.super_time_stepping)."""

    EXPLICIT = 0
    RKL2 = 1
    RKL2_MERGED = 2


class ViscousSplit(enum.IntEnum):
    """How a split viscous step (rkl2, rkl2_merged) couples its substeps: "strang" plainly;
    "rebalanced" with the constant of rebalanced splitting (solver.rebalancing), which keeps
    the steady state of the unsplit equations."""

    STRANG = 0
    REBALANCED = 1


class PressureGradient(enum.IntEnum):
    """ "symmetric": -(p_i + p_j) grad W of Eq. 17 (momentum conserving, zeroth-order
    inconsistent on a disordered set); "corrected": -L_i (p_j - p_i) grad W (first order)."""

    SYMMETRIC = 0
    CORRECTED = 1


class VelocityDivergence(enum.IntEnum):
    """ "plain": sum (u_j - u_i) . grad W V_j of Eq. 6; "corrected": with the renormalisation
    L_i, exact for a linear velocity on a strained lattice."""

    PLAIN = 0
    CORRECTED = 1


def _codes(options: type[enum.IntEnum], upper: bool = False) -> dict[str, int]:
    """Option string -> integer code of an option enum (names lower case unless ``upper``)."""
    return {(m.name if upper else m.name.lower()): int(m) for m in options}


DIFFUSION_FORMS: dict[str, int] = _codes(DiffusionForm)
VISCOUS_WALLS: dict[str, int] = _codes(ViscousWall)
FRICTION_METHODS = tuple(_codes(FrictionMethod))
WALL_PENETRATION_POLICIES = ("warn", "stop")
GRANULAR_REGIMES: dict[str, int] = _codes(GranularRegime)
RHEOLOGY_FORMS: dict[str, int] = _codes(Rheology)
PORE_PRESSURE_OPTIONS: dict[str, int] = _codes(PorePressure, upper=True)
SHIFTING_MODES = tuple(_codes(Shifting))
VISCOUS_INTEGRATORS = tuple(_codes(ViscousIntegrator))
VISCOUS_SPLITS = tuple(_codes(ViscousSplit))
PRESSURE_GRADIENTS = tuple(_codes(PressureGradient))
VELOCITY_DIVERGENCES = tuple(_codes(VelocityDivergence))
# storage of the particle and scratch arrays (positions stay float64: solver.particles)
PRECISIONS = ("float64", "float32")


class ConfigError(ValueError):
    """A physical or numerical setting is invalid; the message names it."""


def check_choice(name: str, value: object, choices: Collection[str]) -> None:
    """ConfigError naming ``name``, the bad value and the choices (sorted) unless it is one."""
    if value not in choices:
        raise ConfigError(f"{name}={value!r} is unknown; expected one of {sorted(choices)}")


@dataclass(frozen=True)
class Granular:
    """Constants of a granular phase (SPEC §1.8, §1.12; glass beads by default).

    ``m_s`` is the Papanastasiou exponent m (s); the viscosity is clipped to
    ``[eta_min_pa_s, eta_max_pa_s]``. ``regime`` picks rho* and p_e (SPEC §1.8-1.9).
    ``rheology`` picks the model form (``RHEOLOGY_FORMS``; solver.rheology_forms gives each
    equation and its source): ``"mu_i"`` uses ``mu1``, ``mu2``, ``i0``;
    ``"herschel_bulkley"`` the yield stress ``yield_stress_pa``, consistency
    ``consistency_pa_sn`` (Pa s^n) and flow index ``flow_index``; ``"newtonian"`` the constant
    ``eta_newtonian_pa_s``; ``"mu_j"`` and ``"visco_inertial"`` the interstitial fluid's
    ``eta_fluid_pa_s`` and the constants ``j_mu1``, ``j_mu2``, ``j0``, ``phi_c`` (Boyer,
    Guazzelli & Pouliquen 2011) and ``k_alpha`` (Trulsson, Andreotti & Claudin 2012). The
    Herschel-Bulkley and Newtonian values have no default: a phase that picks the form gives
    them. ``dilatancy`` (mu(I) only; off by default) adds the dilatancy angle
    ``tan psi = K (phi - phi_eq(I))`` of a carried volume fraction phi to the friction and its
    contraction to the pore water (solver.dilatancy gives the equations and sources): initial
    packing ``phi_0`` (no default), ``dilatancy_k`` K, and ``phi_eq(I) = dilatancy_phi_c /
    (1 + dilatancy_b I)``; ``dilatancy_pore`` False keeps the pore water out of it (the
    friction term alone).
    """

    d_s_m: float
    rho_grain_kg_m3: float
    regime: str = "dry"
    mu1: float = math.tan(math.radians(20.9))
    mu2: float = math.tan(math.radians(32.76))
    i0: float = 0.279
    c_d: float = 0.4
    m_s: float = 100.0
    eta_max_pa_s: float = 1.0e3
    eta_min_pa_s: float = 1.0e-3
    rheology: str = "mu_i"
    yield_stress_pa: float | None = None
    consistency_pa_sn: float | None = None
    flow_index: float = 1.0
    eta_newtonian_pa_s: float | None = None
    eta_fluid_pa_s: float = 1.0e-3
    j_mu1: float = 0.32
    j_mu2: float = 0.7
    j0: float = 0.005
    phi_c: float = 0.585
    k_alpha: float = 0.635
    dilatancy: bool = False
    phi_0: float | None = None
    dilatancy_k: float = 4.09
    dilatancy_phi_c: float = 0.6
    dilatancy_b: float = 0.31
    dilatancy_pore: bool = True

    def __post_init__(self) -> None:
        for name in ("d_s_m", "rho_grain_kg_m3", "i0", "c_d", "m_s", "eta_max_pa_s"):
            _require_positive(name, getattr(self, name))
        if not 0.0 <= self.mu1 <= self.mu2:
            raise ConfigError(
                f"granular mu1, mu2 must satisfy 0 <= mu1 <= mu2, got {self.mu1}, {self.mu2}"
            )
        if not 0.0 < self.eta_min_pa_s <= self.eta_max_pa_s:
            raise ConfigError(
                f"granular eta_min must lie in (0, eta_max], got {self.eta_min_pa_s}, "
                f"{self.eta_max_pa_s}"
            )
        check_choice("granular regime", self.regime, GRANULAR_REGIMES)
        check_choice("granular rheology", self.rheology, RHEOLOGY_FORMS)
        self._check_form()
        if self.dilatancy:
            self._check_dilatancy()

    def _check_form(self) -> None:
        """The constants the chosen form reads, each named where it is missing or invalid."""
        form = self.rheology_code
        if form == Rheology.HERSCHEL_BULKLEY:
            tau_y = self.yield_stress_pa
            if tau_y is None or not (math.isfinite(tau_y) and tau_y >= 0.0):
                raise ConfigError(
                    "granular rheology 'herschel_bulkley' needs a finite yield_stress_pa >= 0, "
                    f"got {tau_y!r}"
                )
            _require_positive("consistency_pa_sn", self.consistency_pa_sn)
            _require_positive("flow_index", self.flow_index)
        elif form == Rheology.NEWTONIAN:
            _require_positive("eta_newtonian_pa_s", self.eta_newtonian_pa_s)
        elif form in (Rheology.MU_J, Rheology.VISCO_INERTIAL):
            for name in ("eta_fluid_pa_s", "j0", "phi_c", "k_alpha"):
                _require_positive(name, getattr(self, name))
            if not 0.0 <= self.j_mu1 <= self.j_mu2:
                raise ConfigError(
                    f"granular j_mu1, j_mu2 must satisfy 0 <= j_mu1 <= j_mu2, got {self.j_mu1}, "
                    f"{self.j_mu2}"
                )

    def _check_dilatancy(self) -> None:
        """The dilatancy law's constants (solver.dilatancy), each named where it is invalid."""
        if self.rheology_code != Rheology.MU_I:
            raise ConfigError(
                f"granular dilatancy adds tan(psi) to mu(I): it needs rheology 'mu_i', got "
                f"{self.rheology!r}"
            )
        for name in ("phi_0", "dilatancy_phi_c"):
            value = getattr(self, name)
            if value is None or not 0.0 < value < 1.0:
                raise ConfigError(f"granular {name} must lie in (0, 1), got {value!r}")
        for name in ("dilatancy_k", "dilatancy_b"):
            _require_positive(name, getattr(self, name))

    @property
    def regime_code(self) -> GranularRegime:
        return GranularRegime[self.regime.upper()]

    @property
    def rheology_code(self) -> Rheology:
        return Rheology[self.rheology.upper()]


def _require_positive(name: str, value: float | None) -> None:
    if value is None or not (math.isfinite(value) and value > 0.0):
        raise ConfigError(f"granular {name} must be a finite number > 0, got {value!r}")


@dataclass(frozen=True)
class Phase:
    """A phase: reference density ``rho0_kg_m3`` and dynamic viscosity ``eta_pa_s``.

    A Newtonian phase has ``granular=None``; a granular phase carries its mu(I) constants and
    ``eta_pa_s`` is only its starting viscosity (the rheology sets it every stage).
    """

    name: str
    rho0_kg_m3: float
    eta_pa_s: float
    granular: Granular | None = None

    def __post_init__(self) -> None:
        if not self.rho0_kg_m3 > 0.0:
            raise ConfigError(f"phase {self.name!r}: rho0 must be > 0, got {self.rho0_kg_m3}")
        if self.eta_pa_s < 0.0:
            raise ConfigError(f"phase {self.name!r}: viscosity must be >= 0, got {self.eta_pa_s}")


@dataclass(frozen=True)
class Physics:
    """Which physical terms a scene uses (SPEC §5.6 table).

    ``les`` switches on the delta-LES eddy viscosity (Eq. 20, constant ``les_cs``).
    ``water_phase`` names the ambient water (index into the scene's phases) that the pore
    pressure and the wetting rule of submerged grains refer to (-1: none). ``friction_mu_w``
    switches on the momentum-method friction boundary of the granular particles (SPEC §2.5)
    with that wall friction coefficient (None: off) and energy-loss factor ``friction_d``;
    ``friction_method`` picks the method (``FRICTION_METHODS``: the paper's momentum method, or
    the Coulomb-capped wall traction of ``solver.friction``, which ignores ``friction_d``).
    ``shifting`` is the particle shifting of SPEC §1.11 (one step, or the two-step procedure
    for grains under water). ``wetting_water_fraction`` is the water kernel fraction above
    which a grain counts as wet, ``still_water_level_m`` the level below which it always does
    (SPEC §1.9b).
    """

    density_diffusion: str = "incremental_same_phase"
    viscous_wall: str = "free_slip"
    gravity_m_s2: tuple[float, float] = (0.0, -9.81)
    les: bool = False
    les_cs: float = 0.12
    water_phase: int = -1
    pore_pressure: str = "A"
    friction_mu_w: float | None = None
    friction_d: float = 0.5
    friction_method: str = "momentum"
    shifting: str = "off"
    wetting_water_fraction: float = 0.05
    still_water_level_m: float | None = None

    def __post_init__(self) -> None:
        check_choice("pore_pressure", self.pore_pressure, PORE_PRESSURE_OPTIONS)
        check_choice("shifting", self.shifting, SHIFTING_MODES)
        check_choice("friction_method", self.friction_method, FRICTION_METHODS)
        if self.friction_mu_w is not None and not self.friction_mu_w >= 0.0:
            raise ConfigError(f"friction_mu_w must be >= 0 or None, got {self.friction_mu_w}")
        if not 0.0 <= self.friction_d <= 1.0:
            raise ConfigError(f"friction_d must lie in [0, 1], got {self.friction_d}")
        if not self.les_cs >= 0.0:
            raise ConfigError(f"les_cs must be >= 0, got {self.les_cs}")
        check_choice("density_diffusion", self.density_diffusion, DIFFUSION_FORMS)
        check_choice("viscous_wall", self.viscous_wall, VISCOUS_WALLS)
        if not all(math.isfinite(c) for c in self.gravity_m_s2):
            raise ConfigError(f"gravity must be finite, got {self.gravity_m_s2}")

    @property
    def diffusion_code(self) -> DiffusionForm:
        return DiffusionForm[self.density_diffusion.upper()]

    @property
    def viscous_wall_code(self) -> ViscousWall:
        return ViscousWall[self.viscous_wall.upper()]

    @property
    def friction_method_code(self) -> FrictionMethod:
        return FrictionMethod[self.friction_method.upper()]

    @property
    def pore_pressure_code(self) -> PorePressure:
        return PorePressure[self.pore_pressure]

    @property
    def shifting_code(self) -> Shifting:
        return Shifting[self.shifting.upper()]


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
    ``viscous_integrator`` picks how the viscous term is advanced (``VISCOUS_INTEGRATORS``),
    ``viscous_split`` how a split one couples its substeps (``VISCOUS_SPLITS``).
    ``viscous_regularisation`` is eps in the denominator ``r^2 + eps h^2`` of the viscous term
    (Eq. 17: eps = 0.01). Being a fixed fraction of h it does not vanish under refinement at
    fixed h/dx: on the h = 2 dx lattice it lowers the discrete Laplacian by 1.5 % at every dx
    (1e-4: by 0.1 %, the lattice quadrature error of the kernel itself), so the verification
    problems that measure the viscous operator's order run with 1e-4. ``pressure_gradient``
    picks the pressure term (``PRESSURE_GRADIENTS``), ``velocity_divergence`` the
    divergence of the continuity equation (``VELOCITY_DIVERGENCES``). ``precision`` is the
    storage of every particle and scratch array but the positions (``PRECISIONS``): with
    ``"float32"`` the kernels read and write single precision, while their sums and the
    positions stay in double (DualSPHysics keeps positions in double for the same reason: a
    float32 coordinate of 1 m resolves only 6e-8 m, near a fine dx's displacement per step).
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
    viscous_integrator: str = "explicit"
    viscous_split: str = "rebalanced"
    viscous_regularisation: float = 0.01
    pressure_gradient: str = "symmetric"
    velocity_divergence: str = "plain"
    precision: str = "float64"

    def __post_init__(self) -> None:
        check_choice("precision", self.precision, PRECISIONS)
        check_choice("pressure_gradient", self.pressure_gradient, PRESSURE_GRADIENTS)
        check_choice("velocity_divergence", self.velocity_divergence, VELOCITY_DIVERGENCES)
        check_choice("viscous_integrator", self.viscous_integrator, VISCOUS_INTEGRATORS)
        check_choice("viscous_split", self.viscous_split, VISCOUS_SPLITS)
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
            "viscous_regularisation": self.viscous_regularisation,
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
    def float_dtype(self) -> np.dtype:
        """The dtype of the particle and scratch arrays but the positions."""
        return np.dtype(self.precision)

    @property
    def viscous_integrator_code(self) -> ViscousIntegrator:
        return ViscousIntegrator[self.viscous_integrator.upper()]

    @property
    def viscous_split_code(self) -> ViscousSplit:
        return ViscousSplit[self.viscous_split.upper()]

    @property
    def pressure_gradient_code(self) -> PressureGradient:
        return PressureGradient[self.pressure_gradient.upper()]

    @property
    def velocity_divergence_code(self) -> VelocityDivergence:
        return VelocityDivergence[self.velocity_divergence.upper()]

    @property
    def h_m(self) -> float:
        """Smoothing length h = (h/dx) dx (SPEC §1.3: h = 2 dx)."""
        return self.h_over_dx * self.dx_m

    @property
    def viscous_eps2_m2(self) -> float:
        """``eps h^2`` of the viscous denominator (Eq. 17)."""
        return self.viscous_regularisation * self.h_m * self.h_m

    @property
    def support_m(self) -> float:
        """Kernel support radius 2h."""
        return 2.0 * self.h_m
