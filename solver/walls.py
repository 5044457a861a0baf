"""Fixed ghost (dummy) wall particles: pressure by paper Eq. 36 and velocities (SPEC §2.2-2.3).

``p_s = [sum_f p_f W_sf + (g - a_s) . sum_f rho_f r_sf W_sf] / sum_f W_sf`` with
``r_sf = r_s - r_f`` (erratum E14: a dot product); ``a_s = 0`` for fixed walls and the rigid
body's acceleration at the ghost for the particles of a moving body (SPEC §3). With submerged
grains the same extrapolation of the pore-water pressure (``p_f -> p_pw,f``, ``rho_f -> rho_w0``,
over water and wet grains) gives the ghosts' pore pressure (SPEC §2.2, §1.9b).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .kernels import w
from .particles import KIND_FLUID, KIND_GHOST

FREE_SLIP = 0
NO_SLIP = 1


@njit(inline="always", fastmath=True, cache=True)
def viscous_ghost_velocity(
    ut: float, vt: float, uw: float, vw: float, nx: float, ny: float, mode: int
) -> tuple[float, float]:
    """Velocity a ghost shows the viscous and strain terms (SPEC §2.3).

    Free slip mirrors the normal part of the interpolated relative velocity and keeps its
    tangential part; no slip mirrors all of it (Adami et al. 2012).
    """
    if mode == NO_SLIP:
        return 2.0 * uw - ut, 2.0 * vw - vt
    un = (ut - uw) * nx + (vt - vw) * ny
    return ut - 2.0 * un * nx, vt - 2.0 * un * ny


@njit(parallel=True, fastmath=True, cache=True)
def update_ghosts(
    x: np.ndarray,
    y: np.ndarray,
    u: np.ndarray,
    v: np.ndarray,
    rho: np.ndarray,
    p: np.ndarray,
    kind: np.ndarray,
    nx: np.ndarray,
    ny: np.ndarray,
    uw: np.ndarray,
    vw: np.ndarray,
    awx: np.ndarray,
    awy: np.ndarray,
    nstart: np.ndarray,
    nindex: np.ndarray,
    h: float,
    gx: float,
    gy: float,
    c0: float,
    mode: int,
    uvx: np.ndarray,
    uvy: np.ndarray,
    grad_x: np.ndarray,
    grad_y: np.ndarray,
    pore: bool,
    phase: np.ndarray,
    wet: np.ndarray,
    water_phase: int,
    rho_w0: float,
    p_pore: np.ndarray,
    pore_grad_x: np.ndarray,
    pore_grad_y: np.ndarray,
    n_owned: int,
) -> None:
    """Ghost pressure (Eq. 36), viscous velocity and hydrostatic delta-rho gradient.

    ``grad`` receives ``G_s = rho_bar_s (g - a_s) / c0^2`` (SPEC §1.5: the gradient Eq. 36
    assumes), which the incremental diffusion uses for ghost neighbours. With ``pore`` the
    ghost pore pressure goes to ``p_pore`` and its gradient ``rho_w0 (g - a_s)/c0^2`` to
    ``pore_grad``.
    """
    s2 = 4.0 * h * h
    for s in prange(n_owned):
        if kind[s] != KIND_GHOST:
            continue
        sw = 0.0
        sp = 0.0
        srx = 0.0
        sry = 0.0
        su = 0.0
        sv = 0.0
        srho = 0.0
        pw = 0.0
        pp = 0.0
        prx = 0.0
        pry = 0.0
        for k in range(nstart[s], nstart[s + 1]):
            f = nindex[k]
            if kind[f] != KIND_FLUID:
                continue
            rx = x[s] - x[f]
            ry = y[s] - y[f]
            r2 = rx * rx + ry * ry
            if r2 >= s2:
                continue
            wsf = w(np.sqrt(r2), h)
            sw += wsf
            sp += p[f] * wsf
            srx += rho[f] * rx * wsf
            sry += rho[f] * ry * wsf
            su += u[f] * wsf
            sv += v[f] * wsf
            srho += rho[f] * wsf
            if pore and (phase[f] == water_phase or wet[f] != 0):
                pw += wsf
                pp += p_pore[f] * wsf
                prx += rx * wsf
                pry += ry * wsf
        ex = gx - awx[s]
        ey = gy - awy[s]
        if pore:
            p_pore[s] = (pp + rho_w0 * (ex * prx + ey * pry)) / pw if pw > 0.0 else 0.0
            pore_grad_x[s] = rho_w0 * ex / (c0 * c0)
            pore_grad_y[s] = rho_w0 * ey / (c0 * c0)
        if sw > 0.0:
            p[s] = (sp + ex * srx + ey * sry) / sw
            ut = su / sw
            vt = sv / sw
            rbar = srho / sw
        else:
            p[s] = 0.0
            ut = uw[s]
            vt = vw[s]
            rbar = 0.0
        uvx[s], uvy[s] = viscous_ghost_velocity(ut, vt, uw[s], vw[s], nx[s], ny[s], mode)
        grad_x[s] = rbar * ex / (c0 * c0)
        grad_y[s] = rbar * ey / (c0 * c0)
