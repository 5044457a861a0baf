"""The corrections after an RK4 step (SPEC §4.1 steps 6-8): friction boundary, shifting, wetting.

Each acts on an :class:`solver.integrator.RK4Integrator` at the state the RK4 update (and the
rigid bodies' ``after_step``) left, in this order: the friction boundary of the granular
particles (SPEC §2.5), particle shifting (§1.11), and the wetting of dry grains (§1.9b). A
scene with a dilatancy law first advances the grains' volume fraction and pore water over the
step (solver.dilatancy).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .config import Shifting
from .dilatancy import advance_packing
from .eos import update_pressure_and_volume
from .friction import apply_friction
from .particles import KIND_FLUID
from .pore_pressure import wet_grains
from .shifting import shift_particles

if TYPE_CHECKING:
    from .integrator import RK4Integrator


def friction(it: RK4Integrator, dt: float) -> None:
    """Momentum-method friction of the granular particles next to fixed walls (SPEC §2.5). With
    the traction method the friction acts in the rates (:mod:`solver.friction`) and only the
    normal (contact) impulse of Eq. 39 is applied here: mu_w = 0 zeroes the tangential one."""
    phy = it.physics
    if it.wall_friction:
        apply_friction(
            it.full.arrays(),
            it.work,
            it.constants,
            it.granular,
            it.segments,
            0.0 if it.wall_traction else phy.friction_mu_w,
            phy.friction_d,
            dt,
            it.n_owned,
        )


def shift(it: RK4Integrator, dt: float) -> None:
    """Particle shifting (SPEC §1.11): one step, or grains first and then the water."""
    mode = it.shifting_mode
    if mode == Shifting.OFF:
        return
    pt, n, num = it.full, it.n_owned, it.numerics
    # movable: owned fluid particles only (periodic images follow their sources)
    fluid = np.zeros(len(pt), bool)
    fluid[:n] = pt.kind[:n] == KIND_FLUID
    u_max = float(np.sqrt(np.max(pt.u[fluid] ** 2 + pt.v[fluid] ** 2, initial=0.0)))
    if mode == Shifting.ONE_STEP:
        steps = [(fluid, np.ones(len(pt), bool))]
    else:
        grain = it.granular[np.maximum(pt.phase, 0)] & (pt.kind == KIND_FLUID)
        ghost = pt.kind != KIND_FLUID
        steps = [(grain & fluid, grain | ghost), (fluid & ~grain, np.ones(len(pt), bool))]
    shift_particles(
        pt.x,
        pt.y,
        pt.vol,
        pt.kind,
        it.neighbours.csr,
        num.h_m,
        num.dx_m,
        dt,
        u_max,
        steps,
        it.shifting,
    )


def wetting(it: RK4Integrator) -> None:
    """Dry grains of a wetting phase that touch water become wet (SPEC §1.9b wetting rule)."""
    if not (it.pore and it.wetting_phases):
        return
    pt, wk, n, phy, num = it.full, it.work, it.n_owned, it.physics, it.numerics
    dry = (pt.kind[:n] == KIND_FLUID) & np.isin(pt.phase[:n], it.wetting_phases)
    dry &= pt.wet[:n] == 0
    level = phy.still_water_level_m
    touch = wk.water_fraction[:n] > phy.wetting_water_fraction
    if level is not None:
        touch |= pt.y[:n] < level
    new = np.flatnonzero(dry & touch)
    if len(new):
        update_pressure_and_volume(
            pt.rho, pt.rho0, pt.mass, pt.kind, num.c0_m_s, num.eos_gamma, wk.p, pt.vol, n
        )
        wet_grains(new, pt.arrays(), wk, it.neighbours.csr, it.constants)


def dilatancy(it: RK4Integrator, dt: float) -> None:
    """Volume fraction and pore water of the dilatancy phases over the step (solver.dilatancy),
    at the shear rate and phi_eq of the step's last viscosity pass."""
    if it.has_dilatancy:
        advance_packing(
            it.full.arrays(),
            it.work,
            it.dilatancy_k,
            it.dilatancy_pore,
            it.constants.pore_a,
            dt,
            it.n_owned,
        )


def post_step(it: RK4Integrator, dt: float) -> None:
    """Dilatancy (solver.dilatancy), friction boundary (SPEC §2.5), shifting (§1.11) and
    wetting (§1.9b) after a step."""
    dilatancy(it, dt)
    friction(it, dt)
    shift(it, dt)
    wetting(it)
