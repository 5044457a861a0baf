"""The time loop: RK4 steps, sampling at exact times, checks, progress and checkpoints.

``simulate(scene, t_end, observers)`` advances a :class:`Scene` and hands read-only
:class:`ParticleView` snapshots to observers at the times they ask for (the step is shortened to
land on them). It knows nothing of experiments: probes and metrics are the observers' business.

A checkpoint is data only (an ``.npz`` of numpy arrays with the metadata as JSON inside it), so
it loads with ``np.load(path, allow_pickle=False)``: reading one never runs code.
"""

from __future__ import annotations

import json
import os
import sys
import time
import zipfile
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, fields
from typing import Any

import numpy as np

from .atomic_write import atomic_file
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
from .integrator import RK4Integrator, Workspace
from .particles import KIND_FLUID, ParticleSet
from .rigid import RigidBodySpec
from .rigid_coupling import RigidCoupler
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
    phi_s: np.ndarray
    rho_w: np.ndarray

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
            phi_s=pt.phi_s[f].copy(),
            rho_w=pt.rho_w[f].copy(),
        )


class Observer:
    """Base of the observers: sorted sample ``times`` (s) and a call with a view at each.

    A checkpoint carries what an observer recorded through :meth:`state` and :meth:`restore`.
    The default holds nothing, right for an observer that keeps no records; one that records
    overrides both. A state maps names to numpy arrays (not of objects) or JSON-able values,
    so that the checkpoint stays data only.
    """

    times: np.ndarray

    def __call__(self, view: ParticleView) -> None:
        raise NotImplementedError

    def state(self) -> dict[str, Any]:
        """What was recorded so far, for a checkpoint."""
        return {}

    def restore(self, state: Mapping[str, Any]) -> None:
        """Take back the records of :meth:`state` (the observer is fresh from its constructor)."""
        if state:
            raise CheckpointError(
                f"{type(self).__name__} keeps no records but the checkpoint holds {sorted(state)}"
            )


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


class CheckpointError(ConfigError):
    """A checkpoint that cannot resume the run: unreadable, of other inputs or of another scene.

    The message names the file and the problem."""


# Bumped whenever the arrays or metadata a checkpoint holds change meaning.
CHECKPOINT_FORMAT = 4


@dataclass(frozen=True)
class Checkpointing:
    """Write the whole run state to ``path`` every ``every_s`` wall seconds (atomically).

    ``tag`` names the run's inputs (the harness puts its input hash there); resuming with a
    ``checkpointing`` whose tag differs from the checkpoint's is refused.
    """

    path: str
    every_s: float = 300.0
    tag: str = ""


@dataclass(frozen=True)
class Checkpoint:
    """A run state read back from a checkpoint file: its arrays by name and its metadata."""

    path: str
    arrays: dict[str, np.ndarray]
    meta: dict[str, Any]

    @property
    def t(self) -> float:
        return float(self.meta["t"])

    @property
    def tag(self) -> str:
        return str(self.meta["tag"])


def read_checkpoint(path: str | os.PathLike[str], tag: str | None = None) -> Checkpoint:
    """Load a checkpoint without pickle; with ``tag``, refuse one written for other inputs.

    Raises :class:`CheckpointError` naming the file for a missing, corrupt, foreign or
    mismatched checkpoint.
    """
    path = os.fspath(path)
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {name: npz[name] for name in npz.files}
        meta = json.loads(arrays.pop("meta").tobytes().decode())
    except FileNotFoundError as err:
        raise CheckpointError(f"checkpoint {path}: no such file") from err
    except (OSError, EOFError, KeyError, ValueError, zipfile.BadZipFile) as err:
        # truncated or overwritten files, pickles (refused), other .npz files
        raise CheckpointError(
            f"checkpoint {path} is unreadable (corrupt, or not a checkpoint): {err}"
        ) from err
    if not isinstance(meta, dict) or meta.get("format") != CHECKPOINT_FORMAT:
        found = meta.get("format") if isinstance(meta, dict) else None
        raise CheckpointError(
            f"checkpoint {path} has format {found!r}; this solver reads format {CHECKPOINT_FORMAT}"
        )
    if tag is not None and meta.get("tag") != tag:
        raise CheckpointError(
            f"checkpoint {path} was written for other inputs (tag {meta.get('tag')!r}, "
            f"this run's is {tag!r})"
        )
    return Checkpoint(path, arrays, meta)


def _plain(obj: object) -> object:
    """numpy scalars as Python numbers for JSON (their values round-trip exactly)."""
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"{type(obj).__name__} is not JSON-able")


def _write_checkpoint(path: str, arrays: Mapping[str, np.ndarray], meta: Mapping) -> None:
    """One ``.npz`` through a temporary file and a rename: a reader never sees half a file."""
    blob = np.frombuffer(json.dumps(meta, default=_plain).encode(), dtype=np.uint8)
    with atomic_file(path, "wb") as fh:
        np.savez(fh, meta=blob, **arrays)


def _require_state(observers: Sequence[Observer]) -> None:
    """Before a checkpointed run starts, not at its first checkpoint minutes later."""
    for o in observers:
        if not (callable(getattr(o, "state", None)) and callable(getattr(o, "restore", None))):
            raise ConfigError(
                f"observer {type(o).__name__} cannot be checkpointed: it has no state() and "
                "restore() (derive it from solver.simulation.Observer)"
            )


def _observer_states(observers: Sequence[Observer]) -> tuple[dict[str, np.ndarray], list[dict]]:
    """Arrays (``observer<k>.<name>``) and JSON metadata of every observer's state."""
    arrays: dict[str, np.ndarray] = {}
    meta = []
    for k, o in enumerate(observers):
        plain = {}
        for name, value in o.state().items():
            if isinstance(value, np.ndarray) and not value.dtype.hasobject:
                arrays[f"observer{k}.{name}"] = value
                continue
            try:
                json.dumps(value, default=_plain)
            except (TypeError, ValueError) as err:
                raise ConfigError(
                    f"observer {type(o).__name__}: state {name!r} is neither a numeric array "
                    f"nor JSON-able ({err})"
                ) from err
            plain[name] = value
        meta.append({"class": type(o).__name__, "state": plain})
    return arrays, meta


def _checkpoint_payload(
    integ: RK4Integrator,
    summary: RunSummary,
    monitor: CoupledEnergyMonitor,
    observers: Sequence[Observer],
    t: float,
    step: int,
    penetrated: set[int],
    tag: str,
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Everything the next step reads: particles, the positions the neighbour lists were built
    at, the scratch arrays (the force limit of a split step reads the last rates), the body
    states with their body-frame geometry, the energy reference and the records so far."""
    pt, n = integ.particles, integ.n_owned
    arrays = {f"particles.{f.name}": getattr(pt, f.name) for f in fields(ParticleSet)}
    arrays["built.x"], arrays["built.y"] = integ.neighbours.x_built, integ.neighbours.y_built
    arrays.update({f"work.{name}": getattr(integ.work, name)[:n] for name in Workspace._fields})
    arrays["penetrated"] = np.array(sorted(penetrated), dtype=np.int64)
    balance = None
    if integ.balance is not None:
        balance_arrays, balance = integ.balance.state()
        arrays.update({f"balance.{name}": a for name, a in balance_arrays.items()})
    coupler = integ.coupler
    n_bodies = len(coupler.bodies) if coupler else 0
    for b in range(n_bodies):
        arrays[f"body{b}.state"], arrays[f"body{b}.rate"] = coupler.states[b], coupler.rates[b]
        arrays[f"body{b}.offsets"] = coupler.offsets[b]
        arrays[f"body{b}.normals"] = coupler.normals[b]
    obs_arrays, obs_meta = _observer_states(observers)
    arrays.update(obs_arrays)
    meta = {
        "format": CHECKPOINT_FORMAT,
        "tag": tag,
        "t": t,
        "step": step,
        "n_bodies": n_bodies,
        "summary": {
            **{f.name: getattr(summary, f.name) for f in fields(RunSummary)},
            "events": [asdict(e) for e in summary.events],
            "limiters": dict(summary.limiters),
        },
        "monitor": {"e0": monitor.e0, "scale": monitor.scale, "body_energy": monitor.body_energy},
        # a deferred viscous half step (RK4Integrator.step) and the rebalancing of the split
        # step (solver.rebalancing) are part of the state
        "pending_viscous_s": integ.pending_viscous_s,
        "balance": balance,
        "observers": obs_meta,
    }
    return arrays, meta


def _check_fits(saved: Checkpoint, scene: Scene, observers: Sequence[Observer]) -> None:
    """The checkpoint must be of this scene's walls, bodies and observers."""
    kind = saved.arrays.get("particles.kind")
    n_ghost = int(np.count_nonzero(kind != KIND_FLUID)) if kind is not None else -1
    expected = len(scene.particles) - scene.particles.n_fluid
    names = [o["class"] for o in saved.meta.get("observers", [])]
    problem = None
    if n_ghost != expected:
        problem = f"it has {n_ghost} ghost particles, the scene {expected}"
    elif saved.meta.get("n_bodies") != len(scene.bodies):
        problem = f"it has {saved.meta.get('n_bodies')} rigid bodies, the scene {len(scene.bodies)}"
    elif names != [type(o).__name__ for o in observers]:
        problem = f"it has observers {names}, the run {[type(o).__name__ for o in observers]}"
    if problem:
        raise CheckpointError(f"checkpoint {saved.path} is of another scene: {problem}")


def _resume_state(
    saved: Checkpoint, observers: Sequence[Observer]
) -> tuple[RunSummary, float, int, set[int], list[np.ndarray], list[np.ndarray]]:
    """Summary, time, step, penetrated ids and body states and rates of the checkpoint; the
    observers take back their records."""
    meta, arrays = saved.meta, saved.arrays
    try:
        nb = int(meta["n_bodies"])
        body_states = [arrays[f"body{b}.state"] for b in range(nb)]
        body_rates = [arrays[f"body{b}.rate"] for b in range(nb)]
        for k, (o, om) in enumerate(zip(observers, meta["observers"], strict=True)):
            prefix = f"observer{k}."
            arr = {n[len(prefix) :]: a for n, a in arrays.items() if n.startswith(prefix)}
            o.restore({**om["state"], **arr})
        s = dict(meta["summary"])
        s["events"] = [Event(**e) for e in s["events"]]
        s["limiters"] = Counter(s["limiters"])
        summary = RunSummary(**s)
        penetrated = {int(i) for i in arrays["penetrated"]}
        return summary, float(meta["t"]), int(meta["step"]), penetrated, body_states, body_rates
    except (KeyError, TypeError, ValueError) as err:
        raise CheckpointError(f"checkpoint {saved.path} is incomplete: {err!r}") from err


def _particles_at_rebin(saved: Checkpoint) -> ParticleSet:
    """The saved particles, but at the positions their neighbour lists were built at.

    The integrator sorts and bins the particles it is given; at those positions they were
    already sorted (stable sort: the same order) and the rebuilt lists are the ones the
    interrupted run was using, so the resumed run repeats its sums in the same order.
    """
    a = saved.arrays
    try:
        arrays = {f.name: a[f"particles.{f.name}"].copy() for f in fields(ParticleSet)}
        arrays["x"], arrays["y"] = a["built.x"].copy(), a["built.y"].copy()
        return ParticleSet(**arrays)
    except (KeyError, ValueError) as err:
        raise CheckpointError(f"checkpoint {saved.path}: bad particle arrays: {err}") from err


def _resume_integrator(saved: Checkpoint, integ: RK4Integrator) -> None:
    """Every particle field and scratch array back to its saved value, and the bodies'
    body-frame geometry (recomputing it from the moved particles would round it off)."""
    a, pt, n = saved.arrays, integ.particles, integ.n_owned
    ids = a["particles.ids"]
    # the saved order, unless a periodic wrap moved a particle into the next cell
    by_id = np.argsort(ids)
    here = by_id[np.searchsorted(ids, pt.ids, sorter=by_id)]
    try:
        for f in fields(ParticleSet):
            getattr(pt, f.name)[:] = a[f"particles.{f.name}"][here]
        for name in Workspace._fields:
            getattr(integ.work, name)[:n] = a[f"work.{name}"][here]
        if integ.coupler is not None:
            nb = len(integ.coupler.bodies)
            integ.coupler.offsets = [a[f"body{b}.offsets"].copy() for b in range(nb)]
            integ.coupler.normals = [a[f"body{b}.normals"].copy() for b in range(nb)]
        integ.pending_viscous_s = float(saved.meta["pending_viscous_s"])
        if integ.balance is not None:
            names = integ.balance.FIELDS
            integ.balance.restore({k: a[f"balance.{k}"] for k in names}, saved.meta["balance"])
    except (KeyError, TypeError, ValueError) as err:
        raise CheckpointError(f"checkpoint {saved.path} is incomplete: {err!r}") from err


def _sample_times(observers: Sequence[Observer], t_end: float) -> np.ndarray:
    times = [np.asarray(o.times, dtype=float) for o in observers]
    allt = np.unique(np.concatenate(times)) if times else np.zeros(0)
    allt = allt[(allt >= 0.0) & (allt <= t_end + 1e-12)]
    if allt.size == 0 or abs(allt[-1] - t_end) > 1e-12:
        allt = np.append(allt, t_end)
    return allt


class _Progress:
    """The progress line. Rate and ETA are measured from the end of the first step, so the
    kernels' compile time on a cold cache (a minute or more) does not inflate the ETA."""

    def __init__(self, label: str, t_end: float, enabled: bool, every_s: float = 5.0) -> None:
        self.label, self.t_end, self.enabled, self.every_s = label, t_end, enabled, every_s
        self.start = time.perf_counter()
        self.last = self.start
        self.first: tuple[float, float, int] | None = None  # wall time, t and step after step 1

    def __call__(
        self, t: float, step: int, dt: float, limiter: str, n: int, force: bool = False
    ) -> None:
        now = time.perf_counter()
        if self.first is None and step >= 1:
            self.first = (now, t, step)
        if not self.enabled or (not force and now - self.last < self.every_s):
            return
        self.last = now
        el = now - self.start
        w0, t0, s0 = self.first or (now, t, step)
        run = now - w0
        eta = run * (self.t_end - t) / (t - t0) if t > t0 and run > 0 else float("nan")
        rate = n * (step - s0) / run if run > 0 else 0.0
        print(
            f"[{self.label}] t = {t:.4f}/{self.t_end:.4f} s  step {step}  dt = {dt:.3e} s "
            f"({limiter})  {rate:.3g} particle-steps/s  elapsed {el:.0f} s  ETA {eta:.0f} s",
            file=sys.stderr,
            flush=True,
        )


def _start(
    scene: Scene,
    observers: Sequence[Observer],
    checkpointing: Checkpointing | None,
    resume_from: str | os.PathLike[str] | Checkpoint | None,
) -> tuple[RunSummary, float, int, set[int], RK4Integrator, Checkpoint | None]:
    """Summary, time, step, penetrated ids and integrator at the run's start (or resumed)."""
    saved = (
        resume_from
        if isinstance(resume_from, Checkpoint) or resume_from is None
        else read_checkpoint(resume_from, checkpointing.tag if checkpointing else None)
    )
    if saved is not None:
        _check_fits(saved, scene, observers)
        summary, t, step, penetrated, body_states, body_rates = _resume_state(saved, observers)
        pt0 = _particles_at_rebin(saved)
    else:
        summary = RunSummary(
            n_fluid_initial=scene.particles.n_fluid,
            n_ghost=len(scene.particles) - scene.particles.n_fluid,
        )
        t, step = 0.0, 0
        penetrated = set()
        pt0 = scene.particles
        body_states = body_rates = None
    integ = RK4Integrator(
        pt0,
        scene.physics,
        scene.numerics,
        scene.bounds,
        scene.periodic,
        scene.phases,
        scene.walls,
        scene.shifting,
        scene.bodies,
        body_states,
        body_rates,
    )
    if saved is not None:
        _resume_integrator(saved, integ)
        # whoever holds the scene sees the resumed particles, also if the run fails
        scene.particles = integ.particles
    return summary, t, step, penetrated, integ, saved


class _Sampler:
    """Hands views to the observers whose sample times fall on ``now`` (and to ``on_sample``)
    and appends the conservation diagnostics to the history."""

    def __init__(
        self,
        integ: RK4Integrator,
        observers: Sequence[Observer],
        summary: RunSummary,
        on_sample: Callable[[ParticleView], None] | None,
    ) -> None:
        self.integ, self.observers, self.summary, self.on_sample = (
            integ,
            observers,
            summary,
            on_sample,
        )
        self.cursor = {id(o): 0 for o in observers}

    def __call__(self, now: float, step: int) -> None:
        integ, phy, num = self.integ, self.integ.physics, self.integ.numerics
        view = ParticleView.of(integ.particles, now, step, num)
        self.summary.history.append(
            {"t": now, **conservation(integ.particles, phy.gravity_m_s2, num.c0_m_s, num.eos_gamma)}
        )
        for o in self.observers:
            k = self.cursor[id(o)]
            ot = np.asarray(o.times, dtype=float)
            while k < len(ot) and ot[k] <= now + 1e-9:
                if abs(ot[k] - now) <= 1e-9:
                    o(view)
                k += 1
            self.cursor[id(o)] = k
        if self.on_sample is not None:
            self.on_sample(view)


def _record_bodies(
    summary: RunSummary, coupler: RigidCoupler, t_start: float, t: float, dt: float
) -> None:
    """The bodies' rows of the step and the stops within it."""
    summary.bodies.extend({"t": t_start, **row} for row in coupler.record)
    for name, frac in coupler.stop_fraction.items():
        summary.body_stop_t[name] = t_start + frac * dt
        summary.events.append(
            Event(t, "body_stopped", f"body {name!r} stopped at t = {t_start + frac * dt:.5f} s")
        )


def _deactivate_outside(scene: Scene, pt: ParticleSet, summary: RunSummary, t: float) -> bool:
    """Drop the fluid particles that left the bounds (SPEC §2.6); True if any did."""
    fluid = pt.kind == KIND_FLUID
    xmin, xmax, ymin, ymax = scene.bounds
    # periodic sides wrap at the next rebinning instead of deactivating
    outside = np.zeros_like(fluid)
    if not scene.periodic[0]:
        outside |= (pt.x < xmin) | (pt.x > xmax)
    if not scene.periodic[1]:
        outside |= (pt.y < ymin) | (pt.y > ymax)
    outside &= fluid
    if not outside.any():
        return False
    n_out = int(outside.sum())
    summary.n_deactivated += n_out
    message = (
        f"{n_out} particle(s) left the domain at t = {t:.4f} s and were "
        f"deactivated (first id {int(pt.ids[outside][0])}); "
        f"{summary.n_deactivated} so far"
    )
    summary.events.append(Event(t, "deactivated", message))
    pt.take(np.flatnonzero(~outside))
    return True


def _check_walls(
    scene: Scene,
    pt: ParticleSet,
    seg: np.ndarray,
    penetrated: set[int],
    summary: RunSummary,
    t: float,
    step: int,
    progress: bool,
) -> None:
    """Record fluid particles that passed through a wall (and stop if the numerics say so)."""
    num, phy = scene.numerics, scene.physics
    f_idx = np.flatnonzero(pt.kind == KIND_FLUID)
    sd = signed_distance_many(pt.x[f_idx], pt.y[f_idx], seg)
    if len(sd):
        summary.min_wall_distance = min(summary.min_wall_distance, float(sd.min()))
    inside = f_idx[sd < -num.wall_penetration_depth_dx * num.dx_m]
    new = [int(i) for i in inside if int(pt.ids[i]) not in penetrated]
    if not new:
        return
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
        what = "wall penetration (signed distance, m)"
        raise fail(pt, i0, what, float(sd.min()), t, step, phy, num, len(penetrated))
    if progress:
        print(f"[{scene.name}] WARNING: {msg}", file=sys.stderr, flush=True)


def _monitor(
    integ: RK4Integrator, saved: Checkpoint | None, times: np.ndarray, t: float
) -> tuple[CoupledEnergyMonitor, int, bool]:
    """Energy monitor (from the run's start), index of the next sample time and whether
    ``t`` itself is still to be sampled."""
    coupler, phy, num = integ.coupler, integ.physics, integ.numerics
    monitor = CoupledEnergyMonitor(integ.particles, phy, num, coupler.energy() if coupler else 0.0)
    if saved is not None:
        # the energy reference is the run's start, not the checkpoint's state
        mon = saved.meta["monitor"]
        monitor.e0, monitor.scale = mon["e0"], mon["scale"]
        monitor.body_energy = mon["body_energy"]
        # a checkpoint follows the samples of its step: every time up to t is done
        return monitor, int(np.searchsorted(times, t + 1e-12)), False
    k_next = int(np.searchsorted(times, t - 1e-12))
    return monitor, k_next, k_next < len(times) and abs(times[k_next] - t) <= 1e-12


def _after_step(
    scene: Scene,
    integ: RK4Integrator,
    monitor: CoupledEnergyMonitor,
    seg: np.ndarray,
    penetrated: set[int],
    summary: RunSummary,
    t: float,
    step: int,
    progress: bool,
) -> None:
    """The checks after a step (SPEC §4.4), deactivation, wall passage and rebinning."""
    pt, phy, num = integ.particles, scene.physics, scene.numerics
    summary.particle_steps += pt.n_fluid
    check_state(pt, t, step, phy, num, len(penetrated))
    if step % ENERGY_CHECK_EVERY == 0:
        monitor.check(pt, t, step, len(penetrated))
    rebin = integ.neighbours.is_stale(pt.x, pt.y)
    rebin = _deactivate_outside(scene, pt, summary, t) or rebin
    if len(seg):
        _check_walls(scene, pt, seg, penetrated, summary, t, step, progress)
    if rebin:
        integ.rebin()


def simulate(
    scene: Scene,
    t_end: float,
    observers: Sequence[Observer] = (),
    *,
    progress: bool = True,
    checkpointing: Checkpointing | None = None,
    resume_from: str | os.PathLike[str] | Checkpoint | None = None,
    on_sample: Callable[[ParticleView], None] | None = None,
) -> RunSummary:
    """Advance ``scene`` to ``t_end`` seconds, feeding observers at their sample times.

    ``resume_from`` (a checkpoint file or one read by :func:`read_checkpoint`) continues a run
    from its checkpoint: ``scene`` and ``observers`` must be built as for the original run, and
    the result equals the uninterrupted run's (the same steps in the same order). Raises
    :class:`CheckpointError` for a checkpoint that does not fit (``scene`` is then untouched,
    the observers may hold part of its records) and :class:`SimulationError` (with
    ``.summary`` attached) when a check fails.
    """
    if not (np.isfinite(t_end) and t_end >= 0.0):
        raise ConfigError(f"t_end must be a finite time >= 0 s, got {t_end}")
    observers = list(observers)
    if checkpointing is not None or resume_from is not None:
        _require_state(observers)
    summary, t, step, penetrated, integ, saved = _start(
        scene, observers, checkpointing, resume_from
    )
    num, phy, coupler = scene.numerics, scene.physics, integ.coupler
    seg = segment_table(scene.walls)
    times = _sample_times(observers, t_end)
    sample = _Sampler(integ, observers, summary, on_sample)
    prog = _Progress(scene.name, t_end, progress)
    wall0 = time.perf_counter() - summary.wall_s
    last_ckpt = time.perf_counter()
    ckpt_every = checkpointing.every_s if checkpointing is not None else float("inf")
    dt, limiter = 0.0, "-"
    try:
        check_state(integ.particles, t, step, phy, num)
        monitor, k_next, sample_now = _monitor(integ, saved, times, t)
        if sample_now:
            sample(t, step)
            k_next += 1
        while k_next < len(times):
            target = times[k_next]
            t_start = t
            dt, limiter = integ.step(target - t, defer_viscous=True)
            step += 1
            t += dt
            if limiter == "output" or abs(t - target) <= 1e-9 * max(1.0, target):
                t = target
            summary.limiters[limiter] += 1
            if coupler is not None:
                _record_bodies(summary, coupler, t_start, t, dt)
                monitor.body_energy = coupler.energy()
            _after_step(scene, integ, monitor, seg, penetrated, summary, t, step, progress)
            if t == target:
                integ.synchronise()
                sample(t, step)
                k_next += 1
            prog(t, step, dt, limiter, integ.particles.n_fluid)
            if time.perf_counter() - last_ckpt > ckpt_every:
                summary.t, summary.n_steps = t, step
                summary.wall_s = time.perf_counter() - wall0
                state = (integ, summary, monitor, observers, t, step, penetrated)
                payload = _checkpoint_payload(*state, checkpointing.tag)
                _write_checkpoint(checkpointing.path, *payload)
                last_ckpt = time.perf_counter()
    except SimulationError as err:
        summary.status = "unstable"
        summary.failure = err.info
        err.summary = _finish(scene, integ, summary, t, step, wall0)
        raise
    prog(t, step, dt, limiter, integ.particles.n_fluid, force=True)
    if coupler is not None:
        summary.bodies.extend({"t": t, **row} for row in coupler.rows(loads=False))
    _finish(scene, integ, summary, t, step, wall0)
    if summary.n_penetrated or summary.n_deactivated:
        summary.status = "warning"
    return summary


def _finish(
    scene: Scene, integ: RK4Integrator, summary: RunSummary, t: float, step: int, wall0: float
) -> RunSummary:
    """Hand the particles back to the scene and close the summary's time, steps and cost."""
    scene.particles = integ.particles
    summary.t, summary.n_steps = t, step
    summary.wall_s = time.perf_counter() - wall0
    return summary
