"""The time loop: RK4 steps, sampling at exact times, checks, progress and checkpoints.

``simulate(scene, t_end, observers)`` advances a :class:`Scene` and hands read-only
:class:`ParticleView` snapshots to observers at the times they ask for (the step is shortened to
land on them). It knows nothing of experiments: probes and metrics are the observers' business.
"""

from __future__ import annotations

import os
import pickle
import sys
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from .config import ConfigError, Numerics, Phase, Physics
from .diagnostics import (
    EnergyMonitor,
    FailureInfo,
    SimulationError,
    check_state,
    conservation,
    fail,
)
from .eos import pressure_array
from .geometry import Wall, segment_table, signed_distance_many
from .integrator import RK4Integrator
from .particles import KIND_FLUID, ParticleSet
from .rigid import RigidBodySpec
from .shifting import ShiftingParameters

# Steps between energy checks: an acoustic instability grows over hundreds of steps, and the
# check costs a pass over the particles.
ENERGY_CHECK_EVERY = 10


@dataclass
class Scene:
    """Particles plus the physics switches, numerics, walls and bounds that govern them.

    ``bounds = (xmin, xmax, ymin, ymax)``: a fluid particle leaving them is deactivated and
    counted (SPEC §2.6), except across a side that ``periodic`` (x, y) makes periodic with the
    bounds as period. ``walls`` are used to detect particles passing through a wall.
    ``bodies`` are rigid bodies (SPEC §3) whose R particles are the ghosts with ``body`` equal
    to their index in the list; fluid particles are not checked against them.
    """

    particles: ParticleSet
    physics: Physics
    numerics: Numerics
    walls: list[Wall]
    bounds: tuple[float, float, float, float]
    phases: list[Phase]
    name: str = "scene"
    periodic: tuple[bool, bool] = (False, False)
    shifting: ShiftingParameters | None = None
    bodies: list[RigidBodySpec] = field(default_factory=list)


@dataclass(frozen=True)
class ParticleView:
    """Copies of the fluid particles' fields at one time (pressure from the EOS; viscosity,
    effective pressure and shear rate of the last stage evaluated)."""

    t: float
    step: int
    x: np.ndarray
    y: np.ndarray
    u: np.ndarray
    v: np.ndarray
    rho: np.ndarray
    p: np.ndarray
    mass: np.ndarray
    vol: np.ndarray
    phase: np.ndarray
    ids: np.ndarray
    h: float
    eta: np.ndarray
    pe: np.ndarray
    gdot: np.ndarray
    wet: np.ndarray
    phi_p: np.ndarray

    @classmethod
    def of(cls, pt: ParticleSet, t: float, step: int, numerics: Numerics) -> ParticleView:
        f = pt.kind == KIND_FLUID
        rho = pt.rho[f].copy()
        rho0 = pt.rho0[f]
        return cls(
            t=t,
            step=step,
            x=pt.x[f].copy(),
            y=pt.y[f].copy(),
            u=pt.u[f].copy(),
            v=pt.v[f].copy(),
            rho=rho,
            p=pressure_array(rho, rho0, numerics.c0_m_s, numerics.eos_gamma),
            mass=pt.mass[f].copy(),
            vol=pt.mass[f] / rho,
            phase=pt.phase[f].copy(),
            ids=pt.ids[f].copy(),
            h=numerics.h_m,
            eta=pt.eta[f].copy(),
            pe=pt.pe[f].copy(),
            gdot=pt.gdot[f].copy(),
            wet=pt.wet[f].copy(),
            phi_p=pt.phi_p[f].copy(),
        )


class Observer(Protocol):
    """Anything with sorted sample ``times`` that accepts a view at each of them."""

    times: np.ndarray

    def __call__(self, view: ParticleView) -> None: ...


@dataclass
class Event:
    """Something a user must hear about that did not stop the run."""

    t: float
    kind: str
    message: str


@dataclass
class RunSummary:
    """What a run did: steps, cost, events, the limiter histogram and a conservation history.

    ``bodies`` is the rigid-body history: one row per body and step with the state at the
    step's start and the hydrodynamic load of its first stage (columns of
    :meth:`solver.rigid_coupling.RigidCoupler.rows` plus ``t``), and a last row per body at the
    end of the run (loads NaN). ``body_stop_t`` holds the exact stop time of each
    :class:`~solver.rigid.ConstrainedSlide` body that stopped (Hermite root within the step).
    """

    t: float = 0.0
    n_steps: int = 0
    wall_s: float = 0.0
    n_fluid_initial: int = 0
    n_ghost: int = 0
    particle_steps: float = 0.0
    status: str = "ok"
    failure: FailureInfo | None = None
    events: list[Event] = field(default_factory=list)
    limiters: Counter = field(default_factory=Counter)
    history: list[dict[str, float]] = field(default_factory=list)
    n_deactivated: int = 0
    n_penetrated: int = 0
    min_wall_distance: float = float("inf")
    bodies: list[dict[str, float]] = field(default_factory=list)
    body_stop_t: dict[str, float] = field(default_factory=dict)


class CoupledEnergyMonitor(EnergyMonitor):
    """Fluid energy plus ``body_energy``, the rigid bodies' kinetic and potential energy, which
    the time loop sets before every check: a falling body feeds the fluid, so only the sum of
    both is bounded by its start (the bodies' plastic stops and contacts only remove energy)."""

    def __init__(
        self, pt: ParticleSet, physics: Physics, numerics: Numerics, body_energy: float
    ) -> None:
        self.body_energy = body_energy
        super().__init__(pt, physics, numerics)

    def total(self, pt: ParticleSet) -> float:
        return super().total(pt) + self.body_energy


@dataclass(frozen=True)
class Checkpointing:
    """Write the whole run state to ``path`` every ``every_s`` wall seconds (atomically)."""

    path: str
    every_s: float = 300.0


def _sample_times(observers: Sequence[Observer], t_end: float) -> np.ndarray:
    times = [np.asarray(o.times, dtype=float) for o in observers]
    allt = np.unique(np.concatenate(times)) if times else np.zeros(0)
    allt = allt[(allt >= 0.0) & (allt <= t_end + 1e-12)]
    if allt.size == 0 or abs(allt[-1] - t_end) > 1e-12:
        allt = np.append(allt, t_end)
    return allt


def _write_atomic(path: str, payload: object) -> None:
    tmp = f"{path}.tmp"
    with open(tmp, "wb") as fh:
        pickle.dump(payload, fh, protocol=pickle.HIGHEST_PROTOCOL)
    os.replace(tmp, path)


class _Progress:
    def __init__(self, label: str, t_end: float, enabled: bool, every_s: float = 5.0) -> None:
        self.label, self.t_end, self.enabled, self.every_s = label, t_end, enabled, every_s
        self.start = time.perf_counter()
        self.last = self.start

    def __call__(
        self, t: float, step: int, dt: float, limiter: str, n: int, force: bool = False
    ) -> None:
        now = time.perf_counter()
        if not self.enabled or (not force and now - self.last < self.every_s):
            return
        self.last = now
        el = now - self.start
        eta = el * (self.t_end - t) / t if t > 0 else float("nan")
        rate = n * step / el if el > 0 else 0.0
        print(
            f"[{self.label}] t = {t:.4f}/{self.t_end:.4f} s  step {step}  dt = {dt:.3e} s "
            f"({limiter})  {rate:.3g} particle-steps/s  elapsed {el:.0f} s  ETA {eta:.0f} s",
            file=sys.stderr,
            flush=True,
        )


def simulate(
    scene: Scene,
    t_end: float,
    observers: Sequence[Observer] = (),
    *,
    progress: bool = True,
    checkpointing: Checkpointing | None = None,
    resume_from: str | None = None,
    on_sample: Callable[[ParticleView], None] | None = None,
) -> RunSummary:
    """Advance ``scene`` to ``t_end`` seconds, feeding observers at their sample times.

    Raises :class:`SimulationError` (with ``.summary`` attached) when a check fails.
    """
    if not (np.isfinite(t_end) and t_end >= 0.0):
        raise ConfigError(f"t_end must be a finite time >= 0 s, got {t_end}")
    observers = list(observers)
    if resume_from is not None:
        with open(resume_from, "rb") as fh:
            saved = pickle.load(fh)
        # The caller's scene object carries on from the saved particle state, so whoever holds
        # it sees the resumed run's particles at the end.
        scene.particles = saved["scene"].particles
        observers, summary, t, step = (saved[k] for k in ("observers", "summary", "t", "step"))
        penetrated = saved["penetrated"]
        body_states, body_rates = saved.get("body_states"), saved.get("body_rates")
    else:
        summary = RunSummary(
            n_fluid_initial=scene.particles.n_fluid,
            n_ghost=len(scene.particles) - scene.particles.n_fluid,
        )
        t, step = 0.0, 0
        penetrated: set[int] = set()
        body_states = body_rates = None
    pt0 = scene.particles
    num, phy = scene.numerics, scene.physics
    integ = RK4Integrator(
        pt0,
        phy,
        num,
        scene.bounds,
        scene.periodic,
        scene.phases,
        scene.walls,
        scene.shifting,
        scene.bodies,
        body_states,
        body_rates,
    )
    coupler = integ.coupler
    seg = segment_table(scene.walls)
    times = _sample_times(observers, t_end)
    cursor = {id(o): 0 for o in observers}
    prog = _Progress(scene.name, t_end, progress)
    wall0 = time.perf_counter() - summary.wall_s
    last_ckpt = time.perf_counter()
    dt, limiter = 0.0, "-"

    def sample(now: float) -> None:
        view = ParticleView.of(integ.particles, now, step, num)
        summary.history.append(
            {"t": now, **conservation(integ.particles, phy.gravity_m_s2, num.c0_m_s, num.eos_gamma)}
        )
        for o in observers:
            k = cursor[id(o)]
            ot = np.asarray(o.times, dtype=float)
            while k < len(ot) and ot[k] <= now + 1e-9:
                if abs(ot[k] - now) <= 1e-9:
                    o(view)
                k += 1
            cursor[id(o)] = k
        if on_sample is not None:
            on_sample(view)

    try:
        check_state(integ.particles, t, step, phy, num)
        monitor = (
            saved["monitor"]
            if resume_from is not None
            else CoupledEnergyMonitor(
                integ.particles, phy, num, coupler.energy() if coupler else 0.0
            )
        )
        k_next = int(np.searchsorted(times, t - 1e-12))
        if k_next < len(times) and abs(times[k_next] - t) <= 1e-12:
            sample(t)
            k_next += 1
        while k_next < len(times):
            target = times[k_next]
            t_start = t
            dt, limiter = integ.step(target - t)
            step += 1
            t += dt
            if limiter == "output" or abs(t - target) <= 1e-9 * max(1.0, target):
                t = target
            summary.limiters[limiter] += 1
            if coupler is not None:
                summary.bodies.extend({"t": t_start, **row} for row in coupler.record)
                for name, frac in coupler.stop_fraction.items():
                    summary.body_stop_t[name] = t_start + frac * dt
                    summary.events.append(
                        Event(
                            t,
                            "body_stopped",
                            f"body {name!r} stopped at t = {t_start + frac * dt:.5f} s",
                        )
                    )
                monitor.body_energy = coupler.energy()
            pt = integ.particles
            summary.particle_steps += pt.n_fluid
            check_state(pt, t, step, phy, num, len(penetrated))
            if step % ENERGY_CHECK_EVERY == 0:
                monitor.check(pt, t, step, len(penetrated))
            rebin = integ.neighbours.is_stale(pt.x, pt.y)
            fluid = pt.kind == KIND_FLUID
            xmin, xmax, ymin, ymax = scene.bounds
            # periodic sides wrap at the next rebinning instead of deactivating
            outside = np.zeros_like(fluid)
            if not scene.periodic[0]:
                outside |= (pt.x < xmin) | (pt.x > xmax)
            if not scene.periodic[1]:
                outside |= (pt.y < ymin) | (pt.y > ymax)
            outside &= fluid
            if outside.any():
                n_out = int(outside.sum())
                summary.n_deactivated += n_out
                summary.events.append(
                    Event(
                        t,
                        "deactivated",
                        (
                            f"{n_out} particle(s) left the domain at t = {t:.4f} s and were "
                            f"deactivated (first id {int(pt.ids[outside][0])}); "
                            f"{summary.n_deactivated} so far"
                        ),
                    )
                )
                pt.take(np.flatnonzero(~outside))
                rebin = True
            if len(seg):
                f_idx = np.flatnonzero(pt.kind == KIND_FLUID)
                sd = signed_distance_many(pt.x[f_idx], pt.y[f_idx], seg)
                if len(sd):
                    summary.min_wall_distance = min(summary.min_wall_distance, float(sd.min()))
                inside = f_idx[sd < -num.wall_penetration_depth_dx * num.dx_m]
                new = [int(i) for i in inside if int(pt.ids[i]) not in penetrated]
                if new:
                    penetrated.update(int(pt.ids[i]) for i in new)
                    summary.n_penetrated = len(penetrated)
                    i0 = new[0]
                    msg = (
                        f"{len(new)} particle(s) passed through a wall at t = {t:.4f} s "
                        f"(first id {int(pt.ids[i0])} at x = {pt.x[i0]:.4f}, "
                        f"y = {pt.y[i0]:.4f} m); {len(penetrated)} so far"
                    )
                    summary.events.append(Event(t, "wall_penetration", msg))
                    if num.on_wall_penetration == "stop":
                        raise fail(
                            pt,
                            i0,
                            "wall penetration (signed distance, m)",
                            float(sd.min()),
                            t,
                            step,
                            phy,
                            num,
                            len(penetrated),
                        )
                    if progress:
                        print(f"[{scene.name}] WARNING: {msg}", file=sys.stderr, flush=True)
            if rebin:
                integ.rebin()
            if t == target:
                sample(t)
                k_next += 1
            prog(t, step, dt, limiter, pt.n_fluid)
            if (
                checkpointing is not None
                and time.perf_counter() - last_ckpt > checkpointing.every_s
            ):
                summary.t, summary.n_steps = t, step
                summary.wall_s = time.perf_counter() - wall0
                scene.particles = integ.particles
                _write_atomic(
                    checkpointing.path,
                    {
                        "scene": scene,
                        "observers": observers,
                        "summary": summary,
                        "t": t,
                        "step": step,
                        "penetrated": penetrated,
                        "monitor": monitor,
                        "body_states": coupler.states if coupler else None,
                        "body_rates": coupler.rates if coupler else None,
                    },
                )
                last_ckpt = time.perf_counter()
    except SimulationError as err:
        summary.status = "unstable"
        summary.failure = err.info
        summary.t, summary.n_steps = t, step
        summary.wall_s = time.perf_counter() - wall0
        err.summary = summary
        scene.particles = integ.particles
        raise
    prog(t, step, dt, limiter, integ.particles.n_fluid, force=True)
    if coupler is not None:
        summary.bodies.extend({"t": t, **row} for row in coupler.rows(loads=False))
    scene.particles = integ.particles
    summary.t, summary.n_steps = t, step
    summary.wall_s = time.perf_counter() - wall0
    if summary.n_penetrated or summary.n_deactivated:
        summary.status = "warning"
    return summary
