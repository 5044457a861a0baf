"""RK4 with frozen density diffusion and the three time-step limits (SPEC §4.1-4.2).

Stage 1 evaluates the diffusion term D once from Y^n and freezes it for the step (Antuono et al.
2012); every stage recomputes EOS, ghost states and the fused pressure/viscous/continuity pass.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np
from numba import njit, prange

from .config import ConfigError, Numerics, Phase, Physics
from .density_diffusion import (
    INCREMENTAL,
    diffused_field_array,
    diffusion_gradient,
    is_corrected,
)
from .effective_viscosity import T_GRANULAR, phase_table, update_viscosity
from .eos import update_pressure_and_volume
from .friction import apply_friction
from .geometry import Wall, segment_table
from .neighbours import NeighbourList, build_neighbour_list, sort_by_cell
from .particles import KIND_FLUID, ParticleSet
from .periodic import image_sources, refresh_field, refresh_positions, wrap
from .pore_pressure import (
    OPTION_A,
    OPTION_B,
    fill_pore_pressure,
    local_water_surface,
    pore_field,
    wet_grains,
)
from .rates import fluid_rates
from .rigid import RigidBodySpec
from .rigid_coupling import RigidCoupler
from .shifting import ShiftingParameters, ShiftReport, shift_particles
from .super_time_stepping import rkl2_coefficients, rkl2_combine, rkl2_stages, viscous_rates
from .walls import update_ghosts


def time_step(numerics: Numerics, nu_max: float, acc_max: float) -> tuple[float, str]:
    """``min(CFL h/c0, 0.125 h^2/nu_max, 0.25 sqrt(h/|f|_max))`` (Eqs. 33-35) and its limiter."""
    h = numerics.h_m
    candidates = {"acoustic": numerics.cfl * h / numerics.c0_m_s}
    if nu_max > 0.0:
        candidates["viscous"] = numerics.viscous_dt_factor * h * h / nu_max
    if acc_max > 0.0:
        candidates["force"] = numerics.force_dt_factor * np.sqrt(h / acc_max)
    limiter = min(candidates, key=candidates.__getitem__)
    return candidates[limiter], limiter


_STAGE_SHIFT = (0.5, 0.5, 1.0)
_STAGE_WEIGHT = (1.0, 2.0, 2.0, 1.0)


@njit(parallel=True, fastmath=True, cache=True)
def rk4_update(
    stage: int,
    shift: float,
    weight: float,
    dt: float,
    kind: np.ndarray,
    x0: np.ndarray,
    y0: np.ndarray,
    u0: np.ndarray,
    v0: np.ndarray,
    r0: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    u: np.ndarray,
    v: np.ndarray,
    rho: np.ndarray,
    ax: np.ndarray,
    ay: np.ndarray,
    drho: np.ndarray,
    kx: np.ndarray,
    ky: np.ndarray,
    ku: np.ndarray,
    kv: np.ndarray,
    kr: np.ndarray,
    rw0: np.ndarray,
    rho_w: np.ndarray,
    drho_w: np.ndarray,
    kw: np.ndarray,
    n_owned: int,
) -> None:
    """Accumulate stage ``stage`` (0..3) and move to the next stage state or to Y^{n+1}.

    The state is (r, u, rho, rho_w) of every physical particle (SPEC §4.1); rho_w only moves
    where the rate pass gave it a rate (wet grains of pore option A).
    """
    for i in prange(n_owned):
        if kind[i] != KIND_FLUID:
            continue
        rx = u[i]
        ry = v[i]
        ru = ax[i]
        rv = ay[i]
        rr = drho[i]
        rw = drho_w[i]
        if stage == 0:
            kx[i] = rx
            ky[i] = ry
            ku[i] = ru
            kv[i] = rv
            kr[i] = rr
            kw[i] = rw
        else:
            kx[i] += weight * rx
            ky[i] += weight * ry
            ku[i] += weight * ru
            kv[i] += weight * rv
            kr[i] += weight * rr
            kw[i] += weight * rw
        if stage < 3:
            a = shift * dt
            x[i] = x0[i] + a * rx
            y[i] = y0[i] + a * ry
            u[i] = u0[i] + a * ru
            v[i] = v0[i] + a * rv
            rho[i] = r0[i] + a * rr
            rho_w[i] = rw0[i] + a * rw
        else:
            a = dt / 6.0
            x[i] = x0[i] + a * kx[i]
            y[i] = y0[i] + a * ky[i]
            u[i] = u0[i] + a * ku[i]
            v[i] = v0[i] + a * kv[i]
            rho[i] = r0[i] + a * kr[i]
            rho_w[i] = rw0[i] + a * kw[i]


@dataclass
class Workspace:
    """Per-particle scratch arrays, allocated once per particle count (no allocation per step)."""

    p: np.ndarray
    field: np.ndarray
    uvx: np.ndarray
    uvy: np.ndarray
    grad_x: np.ndarray
    grad_y: np.ndarray
    diffusion: np.ndarray
    ax: np.ndarray
    ay: np.ndarray
    drho: np.ndarray
    x0: np.ndarray
    y0: np.ndarray
    u0: np.ndarray
    v0: np.ndarray
    r0: np.ndarray
    kx: np.ndarray
    ky: np.ndarray
    ku: np.ndarray
    kv: np.ndarray
    kr: np.ndarray
    rw0: np.ndarray
    kw: np.ndarray
    drho_w: np.ndarray
    p_pore: np.ndarray
    field_w: np.ndarray
    pore_grad_x: np.ndarray
    pore_grad_y: np.ndarray
    diffusion_w: np.ndarray
    water_fraction: np.ndarray
    friction_x: np.ndarray
    friction_y: np.ndarray

    @classmethod
    def allocate(cls, n: int) -> Workspace:
        return cls(*(np.zeros(n) for _ in range(len(fields(cls)))))


class RK4Integrator:
    """Owns the particle set, its neighbour lists and scratch arrays; advances by one step.

    ``particles`` holds the owned particles. With periodic sides the kernels work on a larger
    set (owned first, then images); ``particles`` then holds views of its first part, so what
    the kernels write is what every caller sees. ``phases`` (the scene's) say which phases are
    granular; ``walls`` are what the friction boundary of granular particles acts against.
    ``bodies`` are rigid bodies whose R particles (ghosts with ``body`` = list index) are
    placed and loaded at every stage (:mod:`solver.rigid_coupling`); ``body_states`` and
    ``body_rates`` resume them.
    """

    def __init__(
        self,
        particles: ParticleSet,
        physics: Physics,
        numerics: Numerics,
        bounds: tuple[float, float, float, float],
        periodic: tuple[bool, bool] = (False, False),
        phases: Sequence[Phase] = (),
        walls: Sequence[Wall] = (),
        shifting: ShiftingParameters | None = None,
        bodies: Sequence[RigidBodySpec] = (),
        body_states: Sequence[np.ndarray] | None = None,
        body_rates: Sequence[np.ndarray] | None = None,
    ) -> None:
        if bodies and any(periodic):
            raise ConfigError("rigid bodies with periodic sides are not supported")
        self.particles = particles
        self.physics = physics
        self.numerics = numerics
        self.bounds = bounds
        self.periodic = periodic
        self.phases = list(phases)
        self.shifting = shifting or ShiftingParameters()
        self.segments = segment_table(list(walls)) if walls else np.zeros((0, 8))
        if physics.water_phase >= len(self.phases):
            raise ConfigError(
                f"water_phase {physics.water_phase} names no phase (the scene has "
                f"{len(self.phases)})"
            )
        regimes = {ph.granular.regime for ph in self.phases if ph.granular is not None}
        if regimes & {"submerged", "wetting"} and physics.water_phase < 0:
            raise ConfigError(
                "submerged or wetting grains need the ambient water: set Physics.water_phase"
            )
        self.table = phase_table(self.phases, physics.water_phase)
        self.granular = np.ascontiguousarray(self.table[:, T_GRANULAR] > 0.0)
        self.has_granular = bool(regimes)
        self.viscosity_pass = self.has_granular or physics.les
        self.pore = physics.water_phase >= 0 and bool(regimes & {"submerged", "wetting"})
        self.rho_w0 = self.phases[physics.water_phase].rho0_kg_m3 if self.pore else 0.0
        submerged = [
            k
            for k, ph in enumerate(self.phases)
            if ph.granular is not None and ph.granular.regime == "submerged"
        ]
        self.wetting_phases = [
            k
            for k, ph in enumerate(self.phases)
            if ph.granular is not None and ph.granular.regime == "wetting"
        ]
        if submerged:
            particles.wet[np.isin(particles.phase, submerged) & (particles.kind == KIND_FLUID)] = 1
        self.full = particles
        self.n_owned = len(particles)
        self.origin = np.zeros(0, np.int64)
        self.shift_x = np.zeros(0)
        self.shift_y = np.zeros(0)
        self.work = Workspace.allocate(len(particles))
        self.members = np.ones(len(particles), np.uint8)
        self.pore_member = np.zeros(len(particles), np.uint8)
        self.surface = np.full(1, -np.inf)
        self.last_shift: ShiftReport | None = None
        self.rkl2: list[np.ndarray] | None = None
        self.rkl2_stage_counts: Counter = Counter()
        self.coupler = (
            RigidCoupler(bodies, particles, physics.gravity_m_s2, body_states, body_rates)
            if bodies
            else None
        )
        self.neighbours: NeighbourList = self.rebin()
        if self.coupler is not None:
            self.coupler.place(self.particles)

    def _cell_bounds(self) -> tuple[float, float, float, float]:
        """The box, grown by the list radius on periodic sides so that images are binned."""
        r = self.numerics.support_m * (1.0 + self.numerics.skin)
        xmin, xmax, ymin, ymax = self.bounds
        px, py = self.periodic
        return (xmin - r * px, xmax + r * px, ymin - r * py, ymax + r * py)

    def rebin(self) -> NeighbourList:
        """Wrap, sort by cell, rebuild periodic images and the neighbour lists."""
        pt, num = self.particles, self.numerics
        radius = num.support_m * (1.0 + num.skin)
        xmin, xmax, ymin, ymax = self.bounds
        if self.periodic[0]:
            wrap(pt.x, xmin, xmax)
        if self.periodic[1]:
            wrap(pt.y, ymin, ymax)
        pt.take(sort_by_cell(pt.x, pt.y, self._cell_bounds(), radius))
        self.n_owned = len(pt)
        if any(self.periodic):
            self.origin, self.shift_x, self.shift_y = image_sources(
                pt.x, pt.y, self.bounds, self.periodic, radius
            )
            full = ParticleSet(
                **{
                    f.name: np.concatenate([getattr(pt, f.name), getattr(pt, f.name)[self.origin]])
                    for f in fields(ParticleSet)
                }
            )
            refresh_positions(full.x, full.y, self.origin, self.shift_x, self.shift_y, self.n_owned)
            self.full = full
            self.particles = ParticleSet(
                **{f.name: getattr(full, f.name)[: self.n_owned] for f in fields(ParticleSet)}
            )
        else:
            self.full = pt
        if self.coupler is not None:
            self.coupler.reindex(self.full)
        if len(self.work.p) != len(self.full):
            self.work = Workspace.allocate(len(self.full))
            self.members = np.ones(len(self.full), np.uint8)
            self.pore_member = np.zeros(len(self.full), np.uint8)
        self.neighbours = build_neighbour_list(
            self.full.x, self.full.y, self._cell_bounds(), num.support_m, num.skin, self.n_owned
        )
        return self.neighbours

    def _refresh(self, *arrays: np.ndarray) -> None:
        """Copy owned values to the images (no-op without periodic sides)."""
        for a in arrays:
            refresh_field(a, self.origin, self.n_owned)

    def _fill_pore_pressure(self) -> None:
        pt, wk, num, phy = self.full, self.work, self.numerics, self.physics
        option = phy.pore_pressure_code
        x0 = self.bounds[0]
        if option == OPTION_B:
            n_bins = int(np.ceil((self.bounds[1] - x0) / num.dx_m)) + 1
            water = (pt.kind == KIND_FLUID) & (pt.phase == phy.water_phase)
            self.surface = local_water_surface(pt.x, pt.y, water, x0, num.dx_m, n_bins)
        fill_pore_pressure(
            option,
            pt.x,
            pt.y,
            wk.p,
            pt.rho_w,
            pt.rho0,
            pt.kind,
            pt.phase,
            pt.wet,
            self.granular,
            phy.water_phase,
            self.rho_w0,
            num.c0_m_s,
            float(np.hypot(*phy.gravity_m_s2)),
            self.surface,
            x0,
            num.dx_m,
            wk.p_pore,
            self.n_owned,
        )

    def evaluate(self, first_stage: bool) -> None:
        """Rates at the current state; at the first stage also the frozen diffusion D."""
        self.prepare(viscosity=self.numerics.viscous_integrator == "explicit")
        self._evaluate_rates(first_stage)

    def _ghosts(self) -> None:
        """Ghost pressures (Eq. 36), viscous velocities and gradients from the fluid state."""
        pt, wk, nl, num, phy = self.full, self.work, self.neighbours, self.numerics, self.physics
        n = self.n_owned
        h, c0 = num.h_m, num.c0_m_s
        gx, gy = phy.gravity_m_s2
        images = len(self.origin) > 0
        update_ghosts(
            pt.x,
            pt.y,
            pt.u,
            pt.v,
            pt.rho,
            wk.p,
            pt.kind,
            pt.nx,
            pt.ny,
            pt.uw,
            pt.vw,
            pt.awx,
            pt.awy,
            nl.start,
            nl.index,
            h,
            gx,
            gy,
            c0,
            phy.viscous_wall_code,
            wk.uvx,
            wk.uvy,
            wk.grad_x,
            wk.grad_y,
            self.pore,
            pt.phase,
            pt.wet,
            phy.water_phase,
            self.rho_w0,
            wk.p_pore,
            wk.pore_grad_x,
            wk.pore_grad_y,
            n,
        )
        if images:
            self._refresh(
                wk.p,
                wk.uvx,
                wk.uvy,
                wk.grad_x,
                wk.grad_y,
                wk.p_pore,
                wk.pore_grad_x,
                wk.pore_grad_y,
            )

    def prepare(self, viscosity: bool = True) -> None:
        """EOS, pore pressures, ghost states and (with ``viscosity``) the viscosity pass."""
        pt, wk, nl, num, phy = self.full, self.work, self.neighbours, self.numerics, self.physics
        n = self.n_owned
        h, c0 = num.h_m, num.c0_m_s
        gx, gy = phy.gravity_m_s2
        images = len(self.origin) > 0
        update_pressure_and_volume(
            pt.rho, pt.rho0, pt.mass, pt.kind, c0, num.eos_gamma, wk.p, pt.vol, n
        )
        if self.pore:
            self._fill_pore_pressure()
        if images:
            refresh_positions(pt.x, pt.y, self.origin, self.shift_x, self.shift_y, n)
            self._refresh(pt.u, pt.v, pt.rho, pt.vol, wk.p, wk.p_pore, pt.rho_w)
        self._ghosts()
        if self.viscosity_pass and viscosity:
            cs_l = phy.les_cs * 2.0 * h if phy.les else 0.0
            update_viscosity(
                pt.x,
                pt.y,
                pt.u,
                pt.v,
                pt.rho,
                wk.p,
                wk.p_pore,
                pt.vol,
                pt.kind,
                pt.phase,
                pt.wet,
                wk.uvx,
                wk.uvy,
                nl.start,
                nl.index,
                h,
                self.table,
                phy.water_phase,
                cs_l * cs_l,
                pt.eta,
                pt.gdot,
                pt.pe,
                pt.phi_p,
                wk.water_fraction,
                n,
            )
            if images:
                self._refresh(pt.eta)

    def _evaluate_rates(self, first_stage: bool) -> None:
        pt, wk, nl, num, phy = self.full, self.work, self.neighbours, self.numerics, self.physics
        n = self.n_owned
        h, c0 = num.h_m, num.c0_m_s
        gx, gy = phy.gravity_m_s2
        mode = phy.diffusion_code
        images = len(self.origin) > 0
        diffuse = first_stage and mode != 0 and num.delta > 0.0
        if diffuse:
            diffused_field_array(pt.rho, pt.rho0, wk.p, pt.kind, c0, mode, wk.field, n)
            if images:
                self._refresh(wk.field)
            if is_corrected(mode):
                diffusion_gradient(
                    pt.x,
                    pt.y,
                    wk.field,
                    pt.vol,
                    pt.phase,
                    pt.kind,
                    self.members,
                    nl.start,
                    nl.index,
                    h,
                    mode,
                    wk.grad_x,
                    wk.grad_y,
                    n,
                )
                if images:
                    self._refresh(wk.grad_x, wk.grad_y)
        pore_a = self.pore and phy.pore_pressure_code == OPTION_A
        if pore_a and first_stage and num.delta > 0.0:
            pore_field(
                pt.rho,
                pt.rho0,
                pt.rho_w,
                wk.p_pore,
                pt.kind,
                pt.phase,
                pt.wet,
                phy.water_phase,
                self.rho_w0,
                c0,
                wk.field_w,
                self.pore_member,
                n,
            )
            if images:
                self._refresh(wk.field_w, self.pore_member)
            diffusion_gradient(
                pt.x,
                pt.y,
                wk.field_w,
                pt.vol,
                pt.phase,
                pt.kind,
                self.pore_member,
                nl.start,
                nl.index,
                h,
                INCREMENTAL,
                wk.pore_grad_x,
                wk.pore_grad_y,
                n,
            )
            if images:
                self._refresh(wk.pore_grad_x, wk.pore_grad_y)
        fluid_rates(
            pt.x,
            pt.y,
            pt.u,
            pt.v,
            pt.rho,
            wk.field,
            wk.p,
            pt.vol,
            pt.eta,
            pt.phase,
            pt.kind,
            pt.uw,
            pt.vw,
            wk.uvx,
            wk.uvy,
            wk.grad_x,
            wk.grad_y,
            nl.start,
            nl.index,
            h,
            gx,
            gy,
            c0,
            num.delta,
            mode,
            first_stage,
            wk.diffusion,
            wk.ax,
            wk.ay,
            wk.drho,
            pore_a,
            pt.wet,
            self.pore_member,
            wk.field_w,
            wk.pore_grad_x,
            wk.pore_grad_y,
            wk.diffusion_w,
            pt.rho_w,
            wk.drho_w,
            self.numerics.viscous_integrator == "explicit",
            num.viscous_eps2_m2,
            num.pressure_gradient == "corrected",
            num.velocity_divergence == "corrected",
            n,
        )

    def stable_dt(self) -> tuple[float, str]:
        """Time step of Eqs. 33-35 from the rates of the last evaluation (Y^n after stage 1)."""
        pt, wk, n = self.particles, self.work, self.n_owned
        fluid = pt.kind == KIND_FLUID
        if not np.any(fluid):
            return time_step(self.numerics, 0.0, 0.0)
        nu_max = float(np.max(pt.eta[fluid] / pt.rho[fluid]))
        acc_max = float(np.sqrt(np.max(wk.ax[:n][fluid] ** 2 + wk.ay[:n][fluid] ** 2)))
        return time_step(self.numerics, nu_max, acc_max)

    def step(self, dt_cap: float) -> tuple[float, str]:
        """One RK4 step with ``dt = min(stable dt, dt_cap)``, then the post-step corrections
        (friction boundary, shifting, wetting; SPEC §4.1 steps 6-8); returns (dt, limiter).

        Rigid bodies: after each evaluation their loads give their rates, accumulated with the
        particles' stage shifts and weights; their particles are then placed at the next stage
        state, and after the update at the state their model's ``after_step`` leaves.
        """
        pt, wk, n, body = self.full, self.work, self.n_owned, self.coupler
        split = self.numerics.viscous_integrator == "rkl2"
        if split:
            dt_split, limiter_split = self.split_dt(dt_cap)
            self.viscous_substep(0.5 * dt_split)
        for dst, src in (
            (wk.x0, pt.x),
            (wk.y0, pt.y),
            (wk.u0, pt.u),
            (wk.v0, pt.v),
            (wk.r0, pt.rho),
            (wk.rw0, pt.rho_w),
        ):
            dst[:n] = src[:n]
        if body is not None:
            body.begin_step()
        self.evaluate(first_stage=True)
        dt, limiter = (dt_split, limiter_split) if split else self.stable_dt()
        if dt_cap < dt:
            dt, limiter = dt_cap, "output"
        for stage in range(4):
            if stage > 0:
                self.evaluate(first_stage=False)
            if body is not None:
                nl = self.neighbours
                num = self.numerics
                body.loads(
                    pt, wk.p, wk.uvx, wk.uvy, nl.start, nl.index, num.h_m, num.viscous_eps2_m2, n
                )
                body.stage(stage, _STAGE_SHIFT[min(stage, 2)], _STAGE_WEIGHT[stage], dt)
            rk4_update(
                stage,
                _STAGE_SHIFT[min(stage, 2)],
                _STAGE_WEIGHT[stage],
                dt,
                pt.kind,
                wk.x0,
                wk.y0,
                wk.u0,
                wk.v0,
                wk.r0,
                pt.x,
                pt.y,
                pt.u,
                pt.v,
                pt.rho,
                wk.ax,
                wk.ay,
                wk.drho,
                wk.kx,
                wk.ky,
                wk.ku,
                wk.kv,
                wk.kr,
                wk.rw0,
                pt.rho_w,
                wk.drho_w,
                wk.kw,
                n,
            )
            if body is not None and stage < 3:
                body.place(pt)
        if body is not None:
            body.end_step(dt)
            body.place(pt)
        if split:
            self.viscous_substep(0.5 * dt)
        self.post_step(dt)
        return dt, limiter

    def split_dt(self, dt_cap: float) -> tuple[float, str]:
        """Step of the split scheme: the acoustic and force limits only (Eqs. 33, 35), the force
        from the last rates evaluated; the viscous term is super-time-stepped."""
        pt, wk, n = self.particles, self.work, self.n_owned
        fluid = pt.kind == KIND_FLUID
        acc = wk.ax[:n][fluid] ** 2 + wk.ay[:n][fluid] ** 2
        acc_max = float(np.sqrt(np.max(acc))) if acc.size else 0.0
        dt, limiter = time_step(self.numerics, 0.0, acc_max)
        if dt_cap < dt:
            return dt_cap, "output"
        return dt, limiter

    def viscous_substep(self, tau: float) -> int:
        """Advance the velocities by ``du/dt = L(u)`` over ``tau`` with RKL2; returns s.

        Positions, densities and viscosities are frozen (one viscosity pass at the start); the
        ghosts' viscous velocities follow every stage.
        """
        pt, wk, nl, num = self.full, self.work, self.neighbours, self.numerics
        n, h = self.n_owned, num.h_m
        images = len(self.origin) > 0
        self.prepare()
        fluid = pt.kind[:n] == KIND_FLUID
        if not fluid.any():
            return 0
        nu_max = float(np.max(pt.eta[:n][fluid] / pt.rho[:n][fluid]))
        if nu_max <= 0.0:
            return 0
        s = rkl2_stages(tau, num.viscous_dt_factor * h * h / nu_max)
        coef = rkl2_coefficients(s)
        st = self.rkl2
        if st is None or len(st[0]) != len(pt):
            st = self.rkl2 = [np.zeros(len(pt)) for _ in range(10)]
        u0, v0, u1, v1, u2, v2, l0x, l0y, l1x, l1y = st

        def rates(lx: np.ndarray, ly: np.ndarray) -> None:
            viscous_rates(
                pt.x,
                pt.y,
                pt.u,
                pt.v,
                pt.rho,
                pt.vol,
                pt.eta,
                pt.kind,
                wk.uvx,
                wk.uvy,
                nl.start,
                nl.index,
                h,
                num.viscous_eps2_m2,
                lx,
                ly,
                n,
            )

        u0[:] = pt.u
        v0[:] = pt.v
        rates(l0x, l0y)
        # Y1 = Y0 + mu~_1 tau L(Y0)
        pt.u[:n][fluid] = u0[:n][fluid] + coef[1, 2] * tau * l0x[:n][fluid]
        pt.v[:n][fluid] = v0[:n][fluid] + coef[1, 2] * tau * l0y[:n][fluid]
        u2[:], v2[:] = u0, v0
        for j in range(2, s + 1):
            if images:
                self._refresh(pt.u, pt.v)
            # positions and densities are frozen over the substep: only the ghosts' viscous
            # velocities follow the new fluid velocities
            self._ghosts()
            rates(l1x, l1y)
            u1[:], v1[:] = pt.u, pt.v
            mu, nu, mu_t, gamma_t = coef[j]
            rkl2_combine(
                mu,
                nu,
                mu_t,
                gamma_t,
                tau,
                pt.kind,
                u0,
                v0,
                u1,
                v1,
                u2,
                v2,
                l0x,
                l0y,
                l1x,
                l1y,
                pt.u,
                pt.v,
                n,
            )
            u2[:], v2[:] = u1, v1
        if images:
            self._refresh(pt.u, pt.v)
        self.rkl2_stage_counts[s] += 1
        return s

    def post_step(self, dt: float) -> None:
        """Friction boundary (SPEC §2.5), shifting (§1.11) and wetting (§1.9b) after a step."""
        pt, wk, nl, num, phy = self.full, self.work, self.neighbours, self.numerics, self.physics
        n = self.n_owned
        if self.has_granular and phy.friction_mu_w is not None and len(self.segments):
            apply_friction(
                pt.x,
                pt.y,
                pt.u,
                pt.v,
                pt.mass,
                pt.kind,
                pt.phase,
                self.granular,
                self.segments,
                num.h_m,
                num.dx_m,
                phy.friction_mu_w,
                phy.friction_d,
                dt,
                wk.friction_x,
                wk.friction_y,
                n,
            )
        if phy.shifting != "off":
            # movable: owned fluid particles only (periodic images follow their sources)
            fluid = np.zeros(len(pt), bool)
            fluid[:n] = pt.kind[:n] == KIND_FLUID
            u_max = float(np.sqrt(np.max(pt.u[fluid] ** 2 + pt.v[fluid] ** 2, initial=0.0)))
            if phy.shifting == "one_step":
                steps = [(fluid, np.ones(len(pt), bool))]
            else:
                grain = self.granular[np.maximum(pt.phase, 0)] & (pt.kind == KIND_FLUID)
                ghost = pt.kind != KIND_FLUID
                steps = [(grain & fluid, grain | ghost), (fluid & ~grain, np.ones(len(pt), bool))]
            self.last_shift = shift_particles(
                pt.x,
                pt.y,
                pt.vol,
                pt.kind,
                pt.phase,
                nl.start,
                nl.index,
                num.h_m,
                num.dx_m,
                dt,
                u_max,
                steps,
                self.shifting,
            )
        wetting = self.wetting_phases
        if self.pore and wetting:
            dry = (pt.kind[:n] == KIND_FLUID) & np.isin(pt.phase[:n], wetting) & (pt.wet[:n] == 0)
            level = phy.still_water_level_m
            touch = wk.water_fraction[:n] > phy.wetting_water_fraction
            if level is not None:
                touch |= pt.y[:n] < level
            new = np.flatnonzero(dry & touch)
            if len(new):
                update_pressure_and_volume(
                    pt.rho, pt.rho0, pt.mass, pt.kind, num.c0_m_s, num.eos_gamma, wk.p, pt.vol, n
                )
                wet_grains(
                    new,
                    pt.x,
                    pt.y,
                    wk.p,
                    pt.vol,
                    pt.rho0,
                    pt.kind,
                    pt.phase,
                    nl.start,
                    nl.index,
                    num.h_m,
                    phy.water_phase,
                    self.rho_w0,
                    num.c0_m_s,
                    pt.rho_w,
                    pt.wet,
                )
