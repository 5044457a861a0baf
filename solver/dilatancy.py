"""Dilatancy with pore-pressure feedback of a granular phase (not the paper's; issue 16).

A grain particle of a phase with ``Granular.dilatancy`` carries a solid volume fraction phi
(``ParticleSet.phi_s``, initially the packing ``phi_0``) that relaxes, under shear, towards the
steady value of the flow; the difference is the dilatancy angle psi:

```
tan psi     = K (phi - phi_eq(I))                 Roux & Radjai (1998); Pailha & Pouliquen (2009)
d phi / dt  = -phi tan(psi) gamma_dot             (div u_s = tan(psi) gamma_dot; the same)
phi_eq(I)   = phi_c / (1 + b I)                   I = gamma_dot d_s sqrt(rho*/p_e)
mu          = mu(I) + tan psi                      Pailha & Pouliquen (2009), Bouchut et al. (2016)
```

A dense packing (phi > phi_eq) dilates under shear: tan psi > 0 adds friction and, where the
grains are wet (pore option A), the opened pore space lowers the pore-water density (suction,
a higher p_e); a loose one contracts: less friction and an excess pore pressure. The pore water
of a particle keeps its mass in the particle's pore space ``(1 - phi) V``: at a fixed mixture
volume the contraction adds ``rho_w dphi/(1 - phi)`` to the pore-water density, the dilatancy
source of the pore-water continuity equation (solver.rates: ``drho_w/dt = -rho_w div u + D^w``
holds the mixture's own volumetric strain and the diffusion that dissipates the excess).

Time integration: the viscosity pass of every stage uses the current phi (friction) and leaves
phi_eq of its shear rate and effective pressure (``Workspace.phi_eq``); after each step phi and
rho_w advance over dt by the closed-form solution of the phi equation at that shear rate and
phi_eq (:func:`relaxed_fraction`, exact at a constant shear rate, unconditionally stable), a
first-order operator split like the other post-step corrections. The mixture particle's mass
and WCSPH density are unchanged: phi is a state variable of the rheology and the pore water.
Where p_e <= 0 the grains carry no contact stress, I is undefined and phi is held.

Constants for glass beads (defaults of ``solver.config.Granular``):

* K = 4.09: Pailha & Pouliquen (2009), "A two-phase flow description of the initiation of
  underwater granular avalanches", J. Fluid Mech. 633, 115-135 (their fit to the experiments of
  Pailha, Nicolas & Pouliquen 2008, Phys. Fluids 20, 111701, on glass beads), the value Bouchut,
  Fernandez-Nieto, Mangeney & Narbona-Reina (2016), J. Fluid Mech. 801, 166-221, also use. The
  source texts were not available offline: the value is quoted from memory of those papers and
  was not checked against the originals.
* phi_eq(I) = phi_c/(1 + b I), phi_c = 0.6, b = 0.31: SedFoam's inertial dilatancy law
  (``granularRheologyModels/DilatancyModel/MuIdila``: ``alphaEq = alpha_c/(1 + 0.31 I)``; its
  tutorial ``1DAvalancheMuI``: ``alphaMaxG = 0.6``, ``Bphi = 0.31``; Chauchat et al. 2017,
  Geosci. Model Dev. 10, 4367; Montella et al. 2021, J. Fluid Mech. 925, A13), read in that
  code offline; the papers themselves were not checked. The inertial law, not Boyer et al.'s
  phi_c/(1 + J^1/2): the Grilli beads (4 mm in water) shear at a Stokes number
  rho_p d^2 gamma_dot / eta_f ~ 400, well in the inertial regime (docs/physics.md §1.8a).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .particles import KIND_FLUID, ParticleArrays
from .state import Workspace


@njit(inline="always", fastmath=True, cache=True)
def phi_eq_inertial(inertial: float, phi_c: float, b: float) -> float:
    """Steady volume fraction of a flow at inertial number I: ``phi_c / (1 + b I)``."""
    return phi_c / (1.0 + b * inertial)


@njit(inline="always", fastmath=True, cache=True)
def tan_psi(phi: float, phi_eq: float, k: float) -> float:
    """Dilatancy angle ``tan psi = K (phi - phi_eq)``: > 0 dense (dilates), < 0 loose."""
    return k * (phi - phi_eq)


@njit(inline="always", fastmath=True, cache=True)
def relaxed_fraction(phi: float, phi_eq: float, k: float, gdot: float, dt: float) -> float:
    """phi after dt of ``dphi/dt = -phi K (phi - phi_eq) gamma_dot`` at constant gamma_dot and
    phi_eq: with z = 1/phi the equation is linear, ``dz/dt = K gamma_dot (1 - phi_eq z)``, so
    ``z(dt) = 1/phi_eq + (z - 1/phi_eq) exp(-K gamma_dot phi_eq dt)``; phi stays between its
    start and phi_eq."""
    relax = -np.expm1(-k * gdot * phi_eq * dt)
    return 1.0 / (1.0 / phi + (1.0 / phi_eq - 1.0 / phi) * relax)


@njit(inline="always", fastmath=True, cache=True)
def contracted_pore_density(rho_w: float, phi_old: float, phi_new: float) -> float:
    """Pore-water density after the solid fraction went from phi_old to phi_new at a fixed
    mixture volume: the pore water's mass ``(1 - phi) rho_w V`` is kept, so
    ``rho_w' = rho_w (1 - phi_old)/(1 - phi_new)`` (contraction raises it)."""
    return rho_w * (1.0 - phi_old) / (1.0 - phi_new)


@njit(parallel=True, fastmath=True, cache=True)
def advance_packing(
    pt: ParticleArrays,
    wk: Workspace,
    k_of_phase: np.ndarray,
    pore_of_phase: np.ndarray,
    pore_a: bool,
    dt: float,
    n_owned: int,
) -> None:
    """Advance ``pt.phi_s`` over dt (:func:`relaxed_fraction`) at the shear rate ``pt.gdot``
    and ``wk.phi_eq`` of the last viscosity pass, for the phases with ``k_of_phase[phase]``
    > 0 (K); with ``pore_a`` and ``pore_of_phase[phase]`` the wet grains' pore water takes the
    dilatancy source (:func:`contracted_pore_density`)."""
    kind = pt.kind
    phase = pt.phase
    wet = pt.wet
    gdot = pt.gdot
    phi_eq = wk.phi_eq
    phi_s = pt.phi_s
    rho_w = pt.rho_w
    for i in prange(n_owned):
        if kind[i] != KIND_FLUID:
            continue
        ph = phase[i]
        k = k_of_phase[ph]
        if not k > 0.0:
            continue
        old = phi_s[i]
        new = relaxed_fraction(old, phi_eq[i], k, gdot[i], dt)
        if pore_a and pore_of_phase[ph] and wet[i] != 0:
            rho_w[i] = contracted_pore_density(rho_w[i], old, new)
        phi_s[i] = new
