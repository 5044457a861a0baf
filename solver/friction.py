"""Momentum-method friction boundary for granular particles (paper Eqs. 37-40, E9; SPEC §2.5).

Applied once per step after the RK4 update, to the predicted velocity ``u*`` of every granular
particle closer than ``d_ghost = h`` to a fixed wall that is still approaching it:
``J_n = min(2 beta' (1 - D), 2) m du_n`` removes (part of) the approach velocity, with
``beta' = d_ghost / max(delta_w, 0.1 dx)``, and the tangential impulse is the sticking one
``m du_t`` capped by Coulomb, ``mu_w |J_n|``. The cap 2 on the normal factor forbids energy
gain. Known limitation (SPEC §6.8): the friction is proportional to the approach impulse, so a
layer carried by the ghost pressure feels almost none of it.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .geometry import _signed_distance_point
from .particles import KIND_FLUID, ParticleArrays
from .state import StageConstants, Workspace


@njit(inline="always", fastmath=True, cache=True)
def friction_impulse(
    u: float,
    v: float,
    nx: float,
    ny: float,
    distance: float,
    d_ghost: float,
    dx: float,
    mu_w: float,
    d_loss: float,
) -> tuple[float, float]:
    """Velocity change ``(J_n + J_t)/m`` of one particle next to a fixed wall (Eqs. 37-40)."""
    un = u * nx + v * ny
    if un >= 0.0:
        return 0.0, 0.0
    # du = u_b - u* with u_b = 0
    dun_x = -un * nx
    dun_y = -un * ny
    dut_x = -u - dun_x
    dut_y = -v - dun_y
    beta = d_ghost / max(distance, 0.1 * dx)
    factor = min(2.0 * beta * (1.0 - d_loss), 2.0)
    jn_x = factor * dun_x
    jn_y = factor * dun_y
    jn = np.sqrt(jn_x * jn_x + jn_y * jn_y)
    jt = np.sqrt(dut_x * dut_x + dut_y * dut_y)
    if jt > mu_w * jn and jt > 0.0:
        scale = mu_w * jn / jt
        dut_x *= scale
        dut_y *= scale
    return jn_x + dut_x, jn_y + dut_y


@njit(parallel=True, fastmath=True, cache=True)
def apply_friction(
    pt: ParticleArrays,
    wk: Workspace,
    k: StageConstants,
    granular: np.ndarray,
    seg: np.ndarray,
    mu_w: float,
    d_loss: float,
    dt: float,
    n_owned: int,
) -> None:
    """Correct the velocities of granular particles near walls (``d_ghost = h``); the force
    ``(J_n + J_t)/dt`` goes to ``wk.friction_x, wk.friction_y``."""
    x = pt.x
    y = pt.y
    u = pt.u
    v = pt.v
    mass = pt.mass
    kind = pt.kind
    phase = pt.phase
    fx = wk.friction_x
    fy = wk.friction_y
    d_ghost = k.h
    dx = k.dx
    for i in prange(n_owned):
        fx[i] = 0.0
        fy[i] = 0.0
        if kind[i] != KIND_FLUID or not granular[phase[i]]:
            continue
        dist, k = _signed_distance_point(x[i], y[i], seg)
        if k < 0 or dist >= d_ghost:
            continue
        tx = seg[k, 2] - seg[k, 0]
        ty = seg[k, 3] - seg[k, 1]
        ll = np.sqrt(tx * tx + ty * ty)
        du, dv = friction_impulse(u[i], v[i], -ty / ll, tx / ll, dist, d_ghost, dx, mu_w, d_loss)
        u[i] += du
        v[i] += dv
        fx[i] = mass[i] * du / dt
        fy[i] = mass[i] * dv / dt
