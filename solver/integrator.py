"""RK4 with frozen density diffusion and the three time-step limits (SPEC §4.1-4.2).

Stage 1 evaluates the diffusion term D once from Y^n and freezes it for the step (Antuono et al.
2012); every stage recomputes EOS, ghost states and the fused pressure/viscous/continuity pass.
The pieces: :mod:`solver.state` (scratch arrays and constants), :mod:`solver.stage_rates` (the
rates of a stage and the RKL2 substep), :mod:`solver.post_step` (friction, shifting, wetting);
this module holds the state update and the step itself.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import fields

import numpy as np
from numba import njit, prange

from . import post_step as _post
from . import stage_rates as _rates
from .config import (
    ConfigError,
    FrictionMethod,
    GranularRegime,
    Numerics,
    Phase,
    Physics,
    ViscousIntegrator,
    ViscousSplit,
)
from .effective_viscosity import T_DIL, T_DK, T_GRANULAR, phase_table
from .geometry import Wall, segment_table
from .neighbours import NeighbourList, build_neighbour_list, sort_by_cell
from .particles import KIND_FLUID, ParticleArrays, ParticleSet
from .periodic import image_sources, refresh_field, refresh_positions, wrap
from .rebalancing import SplitBalance
from .rigid import RigidBodySpec
from .rigid_coupling import RigidCoupler
from .shifting import ShiftingParameters
from .state import StageConstants, Workspace
from .super_time_stepping import Rkl2Arrays

__all__ = ["RK4Integrator", "StageConstants", "Workspace", "rk4_update", "time_step"]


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
    pt: ParticleArrays,
    wk: Workspace,
    n_owned: int,
) -> None:
    """Accumulate stage ``stage`` (0..3) and move to the next stage state or to Y^{n+1}.

    The state is (r, u, rho, rho_w) of every physical particle (SPEC §4.1); rho_w only moves
    where the rate pass gave it a rate (wet grains of pore option A). The rates are those in
    ``wk`` (``ax, ay, drho, drho_w``), the step's start ``wk.*0`` and the sums ``wk.k*``.
    """
    kind = pt.kind
    x = pt.x
    y = pt.y
    u = pt.u
    v = pt.v
    rho = pt.rho
    rho_w = pt.rho_w
    x0 = wk.x0
    y0 = wk.y0
    u0 = wk.u0
    v0 = wk.v0
    r0 = wk.r0
    rw0 = wk.rw0
    ax = wk.ax
    ay = wk.ay
    drho = wk.drho
    drho_w = wk.drho_w
    kx = wk.kx
    ky = wk.ky
    ku = wk.ku
    kv = wk.kv
    kr = wk.kr
    kw = wk.kw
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
        self.shifting_mode = physics.shifting_code
        code = numerics.viscous_integrator_code
        self.split_viscosity = code in (ViscousIntegrator.RKL2, ViscousIntegrator.RKL2_MERGED)
        self.merge_viscous = code == ViscousIntegrator.RKL2_MERGED
        rebalanced = numerics.viscous_split_code == ViscousSplit.REBALANCED
        self.balance = (
            SplitBalance(int(particles.ids.max()) + 1)
            if self.split_viscosity and rebalanced and len(particles)
            else None
        )
        # the rebalancing acceleration c of the current substep (solver.rebalancing), in the
        # particles' current order; None without rebalancing
        self.split_accel: tuple[np.ndarray, np.ndarray] | None = None
        self.segments = segment_table(list(walls)) if walls else np.zeros((0, 8))
        self._granular_phases(physics, particles)
        # the friction boundary of SPEC §2.5: on, and by the traction method (solver.friction)
        self.wall_friction = (
            self.has_granular and physics.friction_mu_w is not None and len(self.segments) > 0
        )
        traction = physics.friction_method_code == FrictionMethod.TRACTION
        self.wall_traction = self.wall_friction and traction
        self.full = particles
        self.n_owned = len(particles)
        self.origin = np.zeros(0, np.int64)
        self.shift_x = np.zeros(0)
        self.shift_y = np.zeros(0)
        particles.cast(numerics.float_dtype)
        self.work = Workspace.allocate(len(particles), numerics.float_dtype)
        self.members = np.ones(len(particles), np.uint8)
        self.pore_member = np.zeros(len(particles), np.uint8)
        self.fraction_weights = np.zeros((2, len(particles)))
        self.surface = np.full(1, -np.inf)
        self.rkl2: Rkl2Arrays | None = None
        # the trailing viscous half step of the last split step, deferred to be merged with
        # the next step's leading one (step(defer_viscous=True)); 0 when synchronised
        self.pending_viscous_s = 0.0
        # the viscous pair coefficients of the current RKL2 substep, one per neighbour entry
        self.viscous_pairs = np.zeros(0, numerics.float_dtype)
        self.rkl2_stage_counts: Counter = Counter()
        self.coupler = (
            RigidCoupler(bodies, particles, physics.gravity_m_s2, body_states, body_rates)
            if bodies
            else None
        )
        self.neighbours: NeighbourList = self.rebin()
        if self.coupler is not None:
            self.coupler.place(self.particles)

    def _granular_phases(self, physics: Physics, particles: ParticleSet) -> None:
        """Phase table, granular flags, pore-pressure switch and constants of the scene."""
        if physics.water_phase >= len(self.phases):
            raise ConfigError(
                f"water_phase {physics.water_phase} names no phase (the scene has "
                f"{len(self.phases)})"
            )
        regimes = {ph.granular.regime_code for ph in self.phases if ph.granular is not None}
        wet_regimes = {GranularRegime.SUBMERGED, GranularRegime.WETTING}
        if regimes & wet_regimes and physics.water_phase < 0:
            raise ConfigError(
                "submerged or wetting grains need the ambient water: set Physics.water_phase"
            )
        self.table = phase_table(self.phases, physics.water_phase)
        self.granular = np.ascontiguousarray(self.table[:, T_GRANULAR] > 0.0)
        self.has_granular = bool(regimes)
        self.viscosity_pass = self.has_granular or physics.les
        # the pass's Shepard and fraction sums serve grains and the water phase only
        self.viscosity_shepard = self.has_granular or physics.water_phase >= 0
        self.pore = physics.water_phase >= 0 and bool(regimes & wet_regimes)
        self.rho_w0 = self.phases[physics.water_phase].rho0_kg_m3 if self.pore else 0.0

        def of_regime(regime: GranularRegime) -> list[int]:
            return [
                k
                for k, ph in enumerate(self.phases)
                if ph.granular is not None and ph.granular.regime_code == regime
            ]

        self._dilatancy_phases(particles)
        submerged = of_regime(GranularRegime.SUBMERGED)
        self.wetting_phases = of_regime(GranularRegime.WETTING)
        if submerged:
            particles.wet[np.isin(particles.phase, submerged) & (particles.kind == KIND_FLUID)] = 1
        self.constants = StageConstants.of(
            physics, self.numerics, self.bounds[0], self.pore, self.rho_w0
        )

    def _dilatancy_phases(self, particles: ParticleSet) -> None:
        """K per phase (0: no dilatancy law), whose pore water takes the dilatancy source, and
        the initial packing phi_0 of their grains (solver.dilatancy). Only grains whose
        ``phi_s`` is still unset (0) get phi_0: a resumed run keeps its carried phi."""
        table = self.table
        self.dilatancy_k = np.ascontiguousarray(table[:, T_DK] * (table[:, T_DIL] > 0.0))
        self.dilatancy_pore = np.zeros(len(self.dilatancy_k), np.bool_)
        self.has_dilatancy = bool(np.any(self.dilatancy_k > 0.0))
        for k, ph in enumerate(self.phases):
            g = ph.granular
            if g is None or not g.dilatancy:
                continue
            self.dilatancy_pore[k] = g.dilatancy_pore
            unset = (particles.phase == k) & (particles.kind == KIND_FLUID)
            unset &= particles.phi_s == 0.0
            particles.phi_s[unset] = g.phi_0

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
            self._images(pt, radius)
        else:
            self.full = pt
        if self.coupler is not None:
            self.coupler.reindex(self.full)
        if len(self.work.p) != len(self.full):
            self.work = Workspace.allocate(len(self.full), num.float_dtype)
            self.members = np.ones(len(self.full), np.uint8)
            self.pore_member = np.zeros(len(self.full), np.uint8)
            self.fraction_weights = np.zeros((2, len(self.full)))
        full = self.full
        self.neighbours = build_neighbour_list(
            full.x,
            full.y,
            self._cell_bounds(),
            num.support_m,
            num.skin,
            self.n_owned,
            sought=full.kind == KIND_FLUID,
        )
        return self.neighbours

    def _images(self, pt: ParticleSet, radius: float) -> None:
        """Periodic images after the owned particles; ``particles`` become views of ``full``."""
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

    def refresh(self, *arrays: np.ndarray) -> None:
        """Copy owned values to the images (no-op without periodic sides)."""
        if len(self.origin) > 0:
            for a in arrays:
                refresh_field(a, self.origin, self.n_owned)

    def prepare(self, viscosity: bool = True) -> None:
        """EOS, pore pressures, ghost states and (with ``viscosity``) the viscosity pass."""
        _rates.prepare(self, viscosity)

    def evaluate(self, first_stage: bool) -> None:
        """Rates at the current state; at the first stage also the frozen diffusion D."""
        self.prepare(viscosity=not self.split_viscosity)
        _rates.evaluate_rates(self, first_stage)

    def viscous_substep(self, tau: float) -> int:
        """Advance the velocities by ``du/dt = L(u) (+ c)`` over ``tau`` with RKL2; returns s."""
        bal, pt, n = self.balance, self.particles, self.n_owned
        if bal is None:
            return _rates.viscous_substep(self, tau)
        u0, v0 = pt.u[:n].copy(), pt.v[:n].copy()
        self.split_accel = bal.rates(pt, n)
        s = _rates.viscous_substep(self, tau)
        bal.add_viscous(pt, n, u0, v0, tau)
        return s

    def post_step(self, dt: float) -> None:
        """Friction boundary (SPEC §2.5), shifting (§1.11) and wetting (§1.9b) after a step."""
        _post.post_step(self, dt)

    def stable_dt(self) -> tuple[float, str]:
        """Time step of Eqs. 33-35 from the rates of the last evaluation (Y^n after stage 1)."""
        pt, wk, n = self.particles, self.work, self.n_owned
        fluid = pt.kind == KIND_FLUID
        if not np.any(fluid):
            return time_step(self.numerics, 0.0, 0.0)
        nu_max = float(np.max(pt.eta[fluid] / pt.rho[fluid]))
        acc_max = float(np.sqrt(np.max(wk.ax[:n][fluid] ** 2 + wk.ay[:n][fluid] ** 2)))
        return time_step(self.numerics, nu_max, acc_max)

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

    def step(self, dt_cap: float, defer_viscous: bool = False) -> tuple[float, str]:
        """One RK4 step with ``dt = min(stable dt, dt_cap)``, then the post-step corrections
        (friction boundary, shifting, wetting; SPEC §4.1 steps 6-8); returns (dt, limiter).

        With RKL2 the step is ``V(dt/2) A(dt) V(dt/2) P`` (:mod:`solver.super_time_stepping`;
        P the post-step corrections). With ``rkl2_merged`` and ``defer_viscous`` it is
        ``V(dt/2) A(dt) P`` with the trailing ``V(dt/2)`` left pending, to be merged with the
        next step's leading half into one substep of ``(dt_n + dt_(n+1))/2`` (Strang
        splitting's first-same-as-last); a step that ends at ``dt_cap`` (a sample time) and
        :meth:`synchronise` apply it, so that the state is complete wherever it is read.
        """
        split = self.split_viscosity
        if split:
            dt_split, limiter_split = self.split_dt(dt_cap)
            self.viscous_substep(self.pending_viscous_s + 0.5 * dt_split)
            self.pending_viscous_s = 0.0
        dt, limiter = self._rk4(dt_cap, (dt_split, limiter_split) if split else None)
        if split and not (defer_viscous and self.merge_viscous):
            self.viscous_substep(0.5 * dt)
        elif split:
            self.pending_viscous_s = 0.5 * dt
        self.post_step(dt)
        if limiter == "output":
            self.synchronise()
        if self.balance is not None:
            self.balance.finish_step()
        return dt, limiter

    def synchronise(self) -> None:
        """Apply a deferred viscous half step (:meth:`step`), if one is pending."""
        if self.pending_viscous_s > 0.0:
            self.viscous_substep(self.pending_viscous_s)
            self.pending_viscous_s = 0.0

    def _rk4(self, dt_cap: float, split: tuple[float, str] | None) -> tuple[float, str]:
        """The four RK4 stages; ``split`` is the step of the split scheme (None: explicit).

        Rigid bodies: after each evaluation their loads give their rates, accumulated with the
        particles' stage shifts and weights; their particles are then placed at the next stage
        state, and after the update at the state their model's ``after_step`` leaves.
        """
        pt, wk, n, body = self.full, self.work, self.n_owned, self.coupler
        for dst, src in ((wk.x0, pt.x), (wk.y0, pt.y), (wk.u0, pt.u), (wk.v0, pt.v)):
            dst[:n] = src[:n]
        wk.r0[:n] = pt.rho[:n]
        wk.rw0[:n] = pt.rho_w[:n]
        if body is not None:
            body.begin_step()
        if self.balance is not None:
            self.split_accel = self.balance.rates(pt, n)
        self.evaluate(first_stage=True)
        dt, limiter = split if split is not None else self.stable_dt()
        if dt_cap < dt:
            dt, limiter = dt_cap, "output"
        for stage in range(4):
            if stage > 0:
                self.evaluate(first_stage=False)
            shift, weight = _STAGE_SHIFT[min(stage, 2)], _STAGE_WEIGHT[stage]
            if body is not None:
                nl, k = self.neighbours, self.constants
                body.loads(pt, wk.p, wk.uvx, wk.uvy, nl.start, nl.index, k.h, k.eps2, n)
                body.stage(stage, shift, weight, dt)
            rk4_update(stage, shift, weight, dt, pt.arrays(), wk, n)
            if body is not None and stage < 3:
                body.place(pt)
        if body is not None:
            body.end_step(dt)
            body.place(pt)
        if self.balance is not None:
            self.balance.add_rk4(pt, n, wk.u0[:n], wk.v0[:n], dt)
        return dt, limiter
