"""The rate evaluation of one RK4 stage (SPEC §4.1 steps 1-4) and the RKL2 viscous substep.

:func:`prepare` brings the auxiliary fields up to the current state: EOS, pore pressures,
periodic images, ghost states (Eq. 36) and the viscosity pass; :func:`evaluate_rates` then runs
the frozen diffusion gradients (stage 1 only) and the fused rate pass. The functions act on an
:class:`solver.integrator.RK4Integrator` (its particles, neighbour lists, scratch arrays and
constants) and are its ``prepare``/``evaluate``/``viscous_substep`` steps.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .config import DiffusionForm, PorePressure
from .density_diffusion import diffused_field_array, diffusion_gradient, is_corrected
from .effective_viscosity import update_viscosity
from .eos import update_pressure_and_volume
from .friction import add_wall_traction
from .particles import KIND_FLUID
from .periodic import refresh_positions
from .pore_pressure import fill_pore_pressure, local_water_surface, pore_field
from .rates import fluid_rates
from .super_time_stepping import (
    Rkl2Arrays,
    rkl2_coefficients,
    rkl2_combine,
    rkl2_stages,
    viscous_pair_coefficients,
    viscous_rates,
)
from .walls import update_ghosts

if TYPE_CHECKING:
    from .integrator import RK4Integrator


def fill_pore(it: RK4Integrator) -> None:
    """The pressures the pore-water averages see (SPEC §1.9b), with option B's water surface."""
    pt, k = it.full, it.constants
    if k.pore_option == PorePressure.B:
        n_bins = int(np.ceil((it.bounds[1] - k.x_min) / k.dx)) + 1
        water = (pt.kind == KIND_FLUID) & (pt.phase == k.water_phase)
        it.surface = local_water_surface(pt.x, pt.y, water, k.x_min, k.dx, n_bins)
    fill_pore_pressure(pt.arrays(), it.work, k, it.granular, it.surface, it.n_owned)


def ghosts(it: RK4Integrator) -> None:
    """Ghost pressures (Eq. 36), viscous velocities and gradients from the fluid state."""
    wk = it.work
    update_ghosts(it.full.arrays(), wk, it.neighbours.csr, it.constants, it.n_owned)
    it.refresh(
        wk.p,
        wk.uvx,
        wk.uvy,
        wk.ucx,
        wk.ucy,
        wk.grad_x,
        wk.grad_y,
        wk.p_pore,
        wk.pore_grad_x,
        wk.pore_grad_y,
    )


def prepare(it: RK4Integrator, viscosity: bool = True) -> None:
    """EOS, pore pressures, ghost states and (with ``viscosity``) the viscosity pass."""
    pt, wk, k, n, num = it.full, it.work, it.constants, it.n_owned, it.numerics
    # the settings as given (an integer gamma takes numba's integer power, as it always did)
    c0, gamma = num.c0_m_s, num.eos_gamma
    update_pressure_and_volume(pt.rho, pt.rho0, pt.mass, pt.kind, c0, gamma, wk.p, pt.vol, n)
    if k.pore:
        fill_pore(it)
    if len(it.origin) > 0:
        refresh_positions(pt.x, pt.y, it.origin, it.shift_x, it.shift_y, n)
        it.refresh(pt.u, pt.v, pt.rho, pt.vol, wk.p, wk.p_pore, pt.rho_w)
    ghosts(it)
    if it.viscosity_pass and viscosity:
        nl, weights = it.neighbours.csr, it.fraction_weights
        update_viscosity(pt.arrays(), wk, nl, k, it.table, weights, n, it.viscosity_shepard)
        it.refresh(pt.eta)


def _frozen_diffusion_inputs(it: RK4Integrator) -> None:
    """Stage 1: the diffused fields and, for the corrected forms and the pore water, their
    renormalised gradients G (Eq. 12), frozen for the step with D."""
    pt, wk, k, n, nl = it.full, it.work, it.constants, it.n_owned, it.neighbours.csr
    mode = k.diffusion
    if mode != DiffusionForm.NONE and k.delta > 0.0:
        c0 = it.numerics.c0_m_s
        diffused_field_array(pt.rho, pt.rho0, wk.p, pt.kind, c0, mode, wk.field, n)
        it.refresh(wk.field)
        if is_corrected(mode):
            diffusion_gradient(
                pt.arrays(), nl, wk.field, it.members, k.h, mode, wk.grad_x, wk.grad_y, n
            )
            it.refresh(wk.grad_x, wk.grad_y)
    if k.pore_a and k.delta > 0.0:
        pore_field(pt.arrays(), wk, k, it.pore_member, n)
        it.refresh(wk.field_w, it.pore_member)
        incremental = int(DiffusionForm.INCREMENTAL)
        diffusion_gradient(
            pt.arrays(),
            nl,
            wk.field_w,
            it.pore_member,
            k.h,
            incremental,
            wk.pore_grad_x,
            wk.pore_grad_y,
            n,
        )
        it.refresh(wk.pore_grad_x, wk.pore_grad_y)


def evaluate_rates(it: RK4Integrator, first_stage: bool) -> None:
    """Rates of the prepared state; at the first stage also the frozen diffusion D."""
    if first_stage:
        _frozen_diffusion_inputs(it)
    pt, nl = it.full.arrays(), it.neighbours.csr
    fluid_rates(pt, it.work, nl, it.constants, it.members, it.pore_member, first_stage)
    if it.wall_traction and not it.split_viscosity:
        wall_traction(it, it.work.ax, it.work.ay)
    if it.split_viscosity:
        add_split_accel(it, it.work.ax, it.work.ay, -1.0)


def add_split_accel(it: RK4Integrator, ax: np.ndarray, ay: np.ndarray, sign: float) -> None:
    """Add ``sign`` times the rebalancing acceleration c (solver.rebalancing) to the rates of
    the owned particles: + in the viscous substep, - in the RK4 stages of the split step."""
    if it.split_accel is None:
        return
    cx, cy = it.split_accel
    n = it.n_owned
    ax[:n] += sign * cx
    ay[:n] += sign * cy


def wall_traction(it: RK4Integrator, ax: np.ndarray, ay: np.ndarray) -> None:
    """Add the traction method's wall shear (:mod:`solver.friction`) to the viscous rates."""
    mu_w = it.physics.friction_mu_w
    pt, nl, k, n = it.full.arrays(), it.neighbours.csr, it.constants, it.n_owned
    add_wall_traction(pt, it.work, nl, k, it.granular, mu_w, ax, ay, n)


def viscous_substep(it: RK4Integrator, tau: float) -> int:
    """Advance the velocities by ``du/dt = L(u)`` over ``tau`` with RKL2; returns s.

    Positions, densities and viscosities are frozen (one viscosity pass and one pass for the
    viscous pair coefficients at the start); the ghosts' viscous velocities follow every stage.
    """
    pt, k, n = it.full, it.constants, it.n_owned
    prepare(it)
    fluid = pt.kind[:n] == KIND_FLUID
    if not fluid.any():
        return 0
    nu_max = float(np.max(pt.eta[:n][fluid] / pt.rho[:n][fluid]))
    if nu_max <= 0.0:
        return 0
    s = rkl2_stages(tau, it.numerics.viscous_dt_factor * k.h * k.h / nu_max)
    coef = rkl2_coefficients(s)
    if it.rkl2 is None or len(it.rkl2.u0) != len(pt):
        it.rkl2 = Rkl2Arrays.allocate(len(pt), it.numerics.float_dtype)
    st = it.rkl2
    nl = it.neighbours.csr
    if len(it.viscous_pairs) != len(nl.index):
        it.viscous_pairs = np.zeros(len(nl.index), it.numerics.float_dtype)
    pairs = it.viscous_pairs
    viscous_pair_coefficients(pt.arrays(), nl, k, pairs, n)
    st.u0[:] = pt.u
    st.v0[:] = pt.v
    viscous_rates(pt.arrays(), it.work, nl, pairs, st.l0x, st.l0y, n)
    if it.wall_traction:
        wall_traction(it, st.l0x, st.l0y)
    add_split_accel(it, st.l0x, st.l0y, 1.0)
    # Y1 = Y0 + mu~_1 tau L(Y0)
    pt.u[:n][fluid] = st.u0[:n][fluid] + coef[1, 2] * tau * st.l0x[:n][fluid]
    pt.v[:n][fluid] = st.v0[:n][fluid] + coef[1, 2] * tau * st.l0y[:n][fluid]
    st.u2[:], st.v2[:] = st.u0, st.v0
    for j in range(2, s + 1):
        it.refresh(pt.u, pt.v)
        # positions and densities are frozen over the substep: only the ghosts' viscous
        # velocities follow the new fluid velocities
        ghosts(it)
        viscous_rates(pt.arrays(), it.work, nl, pairs, st.l1x, st.l1y, n)
        if it.wall_traction:
            wall_traction(it, st.l1x, st.l1y)
        add_split_accel(it, st.l1x, st.l1y, 1.0)
        st.u1[:], st.v1[:] = pt.u, pt.v
        rkl2_combine(coef[j], tau, pt.kind, st, pt.u, pt.v, n)
        st.u2[:], st.v2[:] = st.u1, st.v1
    it.refresh(pt.u, pt.v)
    it.rkl2_stage_counts[s] += 1
    return s
