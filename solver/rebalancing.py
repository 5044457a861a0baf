"""Rebalanced splitting of the viscous term (Speth, Green, MacNamara & Strang 2013, SIAM J.
Numer. Anal. 51, 3084): the split step that keeps the steady state of the unsplit equations.

The split step of :mod:`solver.super_time_stepping` advances ``du/dt = N(u) + L(u)`` as
``V A V`` (V: the viscous operator L by RKL2; A: RK4 of the rest, N). A steady state of the
full equations, ``N + L = 0``, is not one of the split step: each substep moves it, and the two
motions cancel only up to the splitting error. For a forced stiff diffusion that error is large
where ``nu |lambda| dt >~ 1``: with exact substeps the split fixed point of mode k is the exact
one times ``(z/2)/sinh(z/2)``, ``z = nu |lambda_k| dt``. Poiseuille's start-up at dx = 2.5 mm
and CFL 1.25 shows it as a Linf error of 0.018 against the explicit scheme's 0.004.

Rebalancing adds a constant acceleration c to V and subtracts it from A, ``V: du/dt = L(u) +
c``, ``A: du/dt = N(u) - c``, with c the half difference ``(N - L)/2`` measured from what the
substeps of the previous step did: ``c_new = (dA/dt_A - dV/tau_V)/2 + c_old``, dA the RK4
velocity increment over dt_A and dV the viscous ones over their total duration tau_V. At a
steady state both substeps then stand still, and elsewhere c only moves the splitting error,
which stays second order. The first step has c = 0 (Strang).

Everything is kept per particle id, so that it survives the re-sorting of the particles by cell
and the removal of deactivated ones.
"""

from __future__ import annotations

import numpy as np

from .particles import KIND_FLUID, ParticleSet


class SplitBalance:
    """The rebalancing accelerations c and the substep increments of the current step, by id."""

    FIELDS = ("cx", "cy", "dvx", "dvy", "dax", "day")

    def __init__(self, n_ids: int) -> None:
        for name in self.FIELDS:
            setattr(self, name, np.zeros(n_ids))
        self.tau_v = 0.0
        self.dt_a = 0.0

    def rates(self, pt: ParticleSet, n: int) -> tuple[np.ndarray, np.ndarray]:
        """c of the first ``n`` particles in their current order (0 for all but fluid ones)."""
        ids, fluid = pt.ids[:n], pt.kind[:n] == KIND_FLUID
        return self.cx[ids] * fluid, self.cy[ids] * fluid

    def add_viscous(self, pt: ParticleSet, n: int, u0: np.ndarray, v0: np.ndarray, tau: float):
        """Record a viscous substep of ``tau`` that moved the velocities from ``(u0, v0)``."""
        self._add(pt, n, u0, v0, self.dvx, self.dvy)
        self.tau_v += tau

    def add_rk4(self, pt: ParticleSet, n: int, u0: np.ndarray, v0: np.ndarray, dt: float):
        """Record the RK4 step of ``dt`` that moved the velocities from ``(u0, v0)``."""
        self._add(pt, n, u0, v0, self.dax, self.day)
        self.dt_a += dt

    @staticmethod
    def _add(pt, n, u0, v0, into_x, into_y) -> None:
        ids = pt.ids[:n]
        into_x[ids] += pt.u[:n] - u0
        into_y[ids] += pt.v[:n] - v0

    def finish_step(self) -> None:
        """``c_new = (dA/dt_A - dV/tau_V)/2 + c_old``; the increments start again from 0.

        A step without a viscous substep (no fluid) or without RK4 keeps c."""
        if self.tau_v > 0.0 and self.dt_a > 0.0:
            self.cx += 0.5 * (self.dax / self.dt_a - self.dvx / self.tau_v)
            self.cy += 0.5 * (self.day / self.dt_a - self.dvy / self.tau_v)
        for name in self.FIELDS[2:]:
            getattr(self, name)[:] = 0.0
        self.tau_v = self.dt_a = 0.0

    def state(self) -> tuple[dict[str, np.ndarray], dict[str, float]]:
        """Arrays and scalars a checkpoint keeps."""
        arrays = {name: getattr(self, name) for name in self.FIELDS}
        return arrays, {"tau_v": self.tau_v, "dt_a": self.dt_a}

    def restore(self, arrays: dict[str, np.ndarray], scalars: dict[str, float]) -> None:
        for name in self.FIELDS:
            setattr(self, name, np.array(arrays[name], dtype=np.float64))
        self.tau_v, self.dt_a = float(scalars["tau_v"]), float(scalars["dt_a"])
