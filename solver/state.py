"""What the integrator's kernels share: the scratch arrays and the constants of a scene.

:class:`Workspace` holds the per-particle scratch arrays (allocated once per particle count)
and :class:`StageConstants` the physical and numerical constants every stage reads, with the
option codes of :mod:`solver.config` as plain ints. Both are ``NamedTuple`` bundles, which numba
kernels take as one argument each (also with ``cache=True``).

A kernel takes the arrays it writes out of a bundle one per line (``ax = wk.ax``) before its
``prange`` loop: with numba 0.68, writes inside a ``prange`` loop to arrays unpacked from a
bundle in one tuple assignment (``ax, ay = wk.ax, wk.ay``; seen in ``fluid_rates``) were lost,
and so were writes through the bundle (``wk.ax[i] = ...``) in a minimal kernel. Arrays a kernel
only reads may be unpacked together.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .config import (
    Numerics,
    Physics,
    PorePressure,
    PressureGradient,
    VelocityDivergence,
    ViscousIntegrator,
)


class Workspace(NamedTuple):
    """Per-particle scratch arrays, allocated once per particle count (no allocation per step).

    ``p`` pressures (ghosts: Eq. 36); ``field`` the diffused field and ``grad`` its gradient G
    (ghosts: the hydrostatic one); ``uv`` the ghosts' viscous velocities; ``diffusion`` the
    frozen D_i; ``ax, ay, drho`` the rates; ``*0`` the state at the step's start and ``k*`` the
    RK4 sums; the ``pore``/``_w`` arrays the same for the pore water (SPEC §1.9b);
    ``water_fraction`` the water kernel fraction; ``friction`` the last friction force;
    ``phi_eq`` the steady volume fraction of the dilatancy law at the last viscosity pass
    (solver.dilatancy).
    """

    p: np.ndarray
    field: np.ndarray
    uvx: np.ndarray
    uvy: np.ndarray
    ucx: np.ndarray
    ucy: np.ndarray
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
    phi_eq: np.ndarray

    @classmethod
    def allocate(cls, n: int, dtype: np.dtype | type = np.float64) -> Workspace:
        """Zeros of ``dtype``; the step's start positions ``x0, y0`` in float64 always, as the
        positions themselves (Numerics.precision)."""
        return cls(*(np.zeros(n, np.float64 if f in ("x0", "y0") else dtype) for f in cls._fields))


class StageConstants(NamedTuple):
    """Constants of a scene that the kernels read (SI units; codes as ints of the enums).

    ``pore``: pore pressures are evolved (submerged or wetting grains and a water phase);
    ``pore_a``: with option A, whose pore-water density has a rate. ``explicit_viscosity``:
    the viscous term is in the RK4 rates (not super-time-stepped). ``cs_l_squared`` is
    ``(C_s l)^2`` of the LES (0 without it); ``g_abs`` is |g|; ``x_min`` the box's left side.
    """

    h: float
    c0: float
    gx: float
    gy: float
    g_abs: float
    delta: float
    eps2: float
    dx: float
    x_min: float
    diffusion: int
    viscous_wall: int
    water_phase: int
    rho_w0: float
    pore: bool
    pore_option: int
    pore_a: bool
    explicit_viscosity: bool
    corrected_pressure: bool
    corrected_divergence: bool
    cs_l_squared: float

    @classmethod
    def of(
        cls, physics: Physics, numerics: Numerics, x_min: float, pore: bool, rho_w0: float
    ) -> StageConstants:
        h = numerics.h_m
        gx, gy = physics.gravity_m_s2
        cs_l = physics.les_cs * 2.0 * h if physics.les else 0.0
        option = physics.pore_pressure_code
        return cls(
            h=float(h),
            c0=float(numerics.c0_m_s),
            gx=float(gx),
            gy=float(gy),
            g_abs=float(np.hypot(gx, gy)),
            delta=float(numerics.delta),
            eps2=float(numerics.viscous_eps2_m2),
            dx=float(numerics.dx_m),
            x_min=float(x_min),
            diffusion=int(physics.diffusion_code),
            viscous_wall=int(physics.viscous_wall_code),
            water_phase=physics.water_phase,
            rho_w0=float(rho_w0),
            pore=pore,
            pore_option=int(option),
            pore_a=pore and option == PorePressure.A,
            explicit_viscosity=numerics.viscous_integrator_code == ViscousIntegrator.EXPLICIT,
            corrected_pressure=numerics.pressure_gradient_code == PressureGradient.CORRECTED,
            corrected_divergence=(
                numerics.velocity_divergence_code == VelocityDivergence.CORRECTED
            ),
            cs_l_squared=float(cs_l * cs_l),
        )
