"""Prescribed rigid-body motion: a body moved along a given path, whatever the fluid does.

Many landslide-tsunami benchmarks give the slide's measured motion (time, position, angle) and
ask for the waves it makes; driving the body along that path separates the error of the wave
from the error of the body's motion. The path is a table of the displacement of the centroid
``(x(t) - x(0), y(t) - y(0))`` and the rotation ``angle(t) - angle(0)`` (absolute values are
fine: the first row is subtracted), interpolated by C2 cubic splines; the velocity and the
acceleration are the spline's own derivatives, so the moving ghosts of Eq. 36 see exactly the
kinematics of the pose they sit at (SPEC §3). The fluid's load on the body is recorded but moves
nothing.

The model follows the interface of :class:`solver.rigid.ConstrainedSlide`: its state is
``[t, 0, 0, 0]`` and its rate ``[1, a_x, a_y, alpha]``, so RK4 carries the time exactly through
the stages and each stage reads the acceleration at its own time.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from scipy.interpolate import CubicSpline

from .config import ConfigError
from .rigid import Pose, RigidBodySpec


@dataclass(frozen=True)
class PrescribedMotion:
    """Motion along the table ``t_s``, ``x_m``, ``y_m``, ``angle_rad`` (strictly increasing
    times from 0; at least 4 rows). Beyond the last time the body holds its last pose."""

    t_s: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    angle_rad: np.ndarray
    mu: float = 0.0  # no contact: kept for the reports that list every body's friction
    n_state: ClassVar[int] = 4
    _splines: tuple[CubicSpline, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        cols = [
            np.asarray(c, dtype=float).reshape(-1)
            for c in (self.t_s, self.x_m, self.y_m, self.angle_rad)
        ]
        t = cols[0]
        if len({len(c) for c in cols}) != 1 or len(t) < 4:
            raise ConfigError(
                f"prescribed motion needs columns of one length and at least 4 rows, got "
                f"{[len(c) for c in cols]}"
            )
        if not all(np.all(np.isfinite(c)) for c in cols):
            raise ConfigError("prescribed motion: every value must be finite")
        if t[0] != 0.0 or np.any(np.diff(t) <= 0.0):
            raise ConfigError(
                f"prescribed motion: times must start at 0 and increase strictly, got "
                f"t = {t[0]:g} first and {int(np.sum(np.diff(t) <= 0.0))} non-increasing steps"
            )
        for name, col in zip(("t_s", "x_m", "y_m", "angle_rad"), cols, strict=True):
            object.__setattr__(self, name, col)
        splines = tuple(CubicSpline(t, c - c[0], bc_type="not-a-knot") for c in cols[1:])
        object.__setattr__(self, "_splines", splines)

    @property
    def t_end(self) -> float:
        """The last time of the table (s)."""
        return float(self.t_s[-1])

    def _eval(self, t: float, order: int) -> np.ndarray:
        """x, y, angle (order 0) or their derivatives at ``t``, clamped to the table."""
        if t > self.t_end:
            return (
                np.array([float(s(self.t_end)) for s in self._splines])
                if order == 0
                else np.zeros(3)
            )
        return np.array([float(s(max(t, 0.0), order)) for s in self._splines])

    def initial_state(self, spec: RigidBodySpec) -> np.ndarray:
        return np.zeros(4)

    def rates(
        self,
        state: np.ndarray,
        force: np.ndarray,
        torque: float,
        spec: RigidBodySpec,
        gravity: np.ndarray | tuple[float, float],
    ) -> np.ndarray:
        """d[t, ., ., .]/dt: the clock and the acceleration the path has at ``t``."""
        return np.concatenate(([1.0], self._eval(float(state[0]), 2)))

    def after_step(self, state: np.ndarray, dt: float, spec: RigidBodySpec) -> np.ndarray:
        return np.array([state[0], 0.0, 0.0, 0.0])

    def pose(self, state: np.ndarray, spec: RigidBodySpec) -> Pose:
        t = float(state[0])
        q, dq = self._eval(t, 0), self._eval(t, 1)
        return Pose(q[:2].copy(), float(q[2]), dq[:2].copy(), float(dq[2]))

    def acceleration(self, rate: np.ndarray) -> tuple[np.ndarray, float]:
        """Centroid acceleration (2,) and angular acceleration from a :meth:`rates` result."""
        return np.asarray(rate[1:3], dtype=float).copy(), float(rate[3])
