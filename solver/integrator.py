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
from .periodic import image_sources, refresh_field, refresh_positions, wrap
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
    n_owned: int,
) -> None:
    """Accumulate stage ``stage`` (0..3) and move to the next stage state or to Y^{n+1}."""
    for i in prange(n_owned):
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
    """Owns the particle set, its neighbour lists and scratch arrays; advances by one step.

    ``particles`` holds the owned particles. With periodic sides the kernels work on a larger
    set (owned first, then images); ``particles`` then holds views of its first part, so what
    the kernels write is what every caller sees.
    """

    def __init__(
        self,
        particles: ParticleSet,
        physics: Physics,
        numerics: Numerics,
        bounds: tuple[float, float, float, float],
        periodic: tuple[bool, bool] = (False, False),
    ) -> None:
        self.particles = particles
        self.physics = physics
        self.numerics = numerics
        self.bounds = bounds
        self.periodic = periodic
        self.full = particles
        self.n_owned = len(particles)
        self.origin = np.zeros(0, np.int64)
        self.shift_x = np.zeros(0)
        self.shift_y = np.zeros(0)
        self.work = Workspace.allocate(len(particles))
        self.neighbours: NeighbourList = self.rebin()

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
        if len(self.work.p) != len(self.full):
            self.work = Workspace.allocate(len(self.full))
        self.neighbours = build_neighbour_list(
            self.full.x, self.full.y, self._cell_bounds(), num.support_m, num.skin, self.n_owned
        )
        return self.neighbours

    def _refresh(self, *arrays: np.ndarray) -> None:
        """Copy owned values to the images (no-op without periodic sides)."""
        for a in arrays:
            refresh_field(a, self.origin, self.n_owned)

    def evaluate(self, first_stage: bool) -> None:
        """Rates at the current state; at the first stage also the frozen diffusion D."""
        pt, wk, nl, num, phy = self.full, self.work, self.neighbours, self.numerics, self.physics
        n = self.n_owned
        h, c0 = num.h_m, num.c0_m_s
        gx, gy = phy.gravity_m_s2
        mode = phy.diffusion_code
        images = len(self.origin) > 0
        update_pressure_and_volume(
            pt.rho, pt.rho0, pt.mass, pt.kind, c0, num.eos_gamma, wk.p, pt.vol, n
        )
        if images:
            refresh_positions(pt.x, pt.y, self.origin, self.shift_x, self.shift_y, n)
            self._refresh(pt.u, pt.v, pt.rho, pt.vol, wk.p)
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
            n,
        )
        if images:
            self._refresh(wk.p, wk.uvx, wk.uvy, wk.grad_x, wk.grad_y)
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
        """One RK4 step with ``dt = min(stable dt, dt_cap)``; returns (dt, limiter)."""
        pt, wk, n = self.full, self.work, self.n_owned
        for dst, src in (
            (wk.x0, pt.x),
            (wk.y0, pt.y),
            (wk.u0, pt.u),
            (wk.v0, pt.v),
            (wk.r0, pt.rho),
        ):
            dst[:n] = src[:n]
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
                n,
            )
        return dt, limiter
