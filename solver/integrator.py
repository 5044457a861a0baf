"""RK4 with frozen density diffusion and the three time-step limits (SPEC §4.1-4.2).

Stage 1 evaluates the diffusion term D once from Y^n and freezes it for the step (Antuono et al.
2012); every stage recomputes EOS, ghost states and the fused pressure/viscous/continuity pass.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
from numba import njit, prange

from .config import Numerics, Physics
from .density_diffusion import diffused_field_array, diffusion_gradient, is_corrected
from .eos import update_pressure_and_volume
from .neighbours import NeighbourList, build_neighbour_list, sort_by_cell
from .particles import KIND_FLUID, ParticleSet
from .rates import fluid_rates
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
) -> None:
    """Accumulate stage ``stage`` (0..3) and move to the next stage state or to Y^{n+1}."""
    for i in prange(x.shape[0]):
        if kind[i] != KIND_FLUID:
            continue
        rx = u[i]
        ry = v[i]
        ru = ax[i]
        rv = ay[i]
        rr = drho[i]
        if stage == 0:
            kx[i] = rx
            ky[i] = ry
            ku[i] = ru
            kv[i] = rv
            kr[i] = rr
        else:
            kx[i] += weight * rx
            ky[i] += weight * ry
            ku[i] += weight * ru
            kv[i] += weight * rv
            kr[i] += weight * rr
        if stage < 3:
            a = shift * dt
            x[i] = x0[i] + a * rx
            y[i] = y0[i] + a * ry
            u[i] = u0[i] + a * ru
            v[i] = v0[i] + a * rv
            rho[i] = r0[i] + a * rr
        else:
            a = dt / 6.0
            x[i] = x0[i] + a * kx[i]
            y[i] = y0[i] + a * ky[i]
            u[i] = u0[i] + a * ku[i]
            v[i] = v0[i] + a * kv[i]
            rho[i] = r0[i] + a * kr[i]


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

    @classmethod
    def allocate(cls, n: int) -> Workspace:
        return cls(*(np.zeros(n) for _ in range(len(fields(cls)))))


class RK4Integrator:
    """Owns the particle set, its cell binning and scratch arrays; advances by one step."""

    def __init__(
        self,
        particles: ParticleSet,
        physics: Physics,
        numerics: Numerics,
        bounds: tuple[float, float, float, float],
    ) -> None:
        self.particles = particles
        self.physics = physics
        self.numerics = numerics
        self.bounds = bounds
        self.work = Workspace.allocate(len(particles))
        self.neighbours: NeighbourList = self.rebin()

    def rebin(self) -> NeighbourList:
        """Sort particles by cell and rebuild the neighbour lists (and resize scratch arrays)."""
        pt, num = self.particles, self.numerics
        radius = num.support_m * (1.0 + num.skin)
        pt.take(sort_by_cell(pt.x, pt.y, self.bounds, radius))
        if len(self.work.p) != len(pt):
            self.work = Workspace.allocate(len(pt))
        self.neighbours = build_neighbour_list(pt.x, pt.y, self.bounds, num.support_m, num.skin)
        return self.neighbours

    def evaluate(self, first_stage: bool) -> None:
        """Rates at the current state; at the first stage also the frozen diffusion D."""
        pt, wk, nl, num, phy = (
            self.particles,
            self.work,
            self.neighbours,
            self.numerics,
            self.physics,
        )
        h, c0 = num.h_m, num.c0_m_s
        gx, gy = phy.gravity_m_s2
        mode = phy.diffusion_code
        update_pressure_and_volume(
            pt.rho, pt.rho0, pt.mass, pt.kind, c0, num.eos_gamma, wk.p, pt.vol
        )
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
        )
        diffuse = first_stage and mode != 0 and num.delta > 0.0
        if diffuse:
            diffused_field_array(pt.rho, pt.rho0, wk.p, pt.kind, c0, mode, wk.field)
            if is_corrected(mode):
                diffusion_gradient(
                    pt.x,
                    pt.y,
                    wk.field,
                    pt.vol,
                    pt.phase,
                    pt.kind,
                    nl.start,
                    nl.index,
                    h,
                    mode,
                    wk.grad_x,
                    wk.grad_y,
                )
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
        )

    def stable_dt(self) -> tuple[float, str]:
        """Time step of Eqs. 33-35 from the rates of the last evaluation (Y^n after stage 1)."""
        pt, wk = self.particles, self.work
        fluid = pt.kind == KIND_FLUID
        if not np.any(fluid):
            return time_step(self.numerics, 0.0, 0.0)
        nu_max = float(np.max(pt.eta[fluid] / pt.rho[fluid]))
        acc_max = float(np.sqrt(np.max(wk.ax[fluid] ** 2 + wk.ay[fluid] ** 2)))
        return time_step(self.numerics, nu_max, acc_max)

    def step(self, dt_cap: float) -> tuple[float, str]:
        """One RK4 step with ``dt = min(stable dt, dt_cap)``; returns (dt, limiter)."""
        pt, wk = self.particles, self.work
        np.copyto(wk.x0, pt.x)
        np.copyto(wk.y0, pt.y)
        np.copyto(wk.u0, pt.u)
        np.copyto(wk.v0, pt.v)
        np.copyto(wk.r0, pt.rho)
        self.evaluate(first_stage=True)
        dt, limiter = self.stable_dt()
        if dt_cap < dt:
            dt, limiter = dt_cap, "output"
        for stage in range(4):
            if stage > 0:
                self.evaluate(first_stage=False)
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
            )
        return dt, limiter
