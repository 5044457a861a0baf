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

from .config import ViscousWall
from .kernels import separation, w
from .neighbours import Csr
from .particles import KIND_FLUID, ParticleArrays
from .state import StageConstants, Workspace


@njit(inline="always", fastmath=True, cache=True)
def viscous_ghost_velocity(
    ut: float, vt: float, uw: float, vw: float, nx: float, ny: float, mode: int
) -> tuple[float, float]:
    """Velocity a ghost shows the viscous and strain terms (SPEC §2.3).

    Free slip mirrors the normal part of the interpolated relative velocity and keeps its
    tangential part; no slip mirrors all of it (Adami et al. 2012).
    """
    if mode == ViscousWall.NO_SLIP:
        return 2.0 * uw - ut, 2.0 * vw - vt
    un = (ut - uw) * nx + (vt - vw) * ny
    return ut - 2.0 * un * nx, vt - 2.0 * un * ny


@njit(parallel=True, fastmath=True, cache=True)
def update_ghosts(
    pt: ParticleArrays, wk: Workspace, nl: Csr, k: StageConstants, n_owned: int
) -> None:
    """Ghost pressure (Eq. 36), viscous velocity and hydrostatic delta-rho gradient.

    Writes ``wk.p`` and ``wk.uvx, wk.uvy`` of the ghosts, and for every particle the velocity
    it shows to continuity (``wk.ucx, wk.ucy``: the wall's for a ghost) and to viscosity
    (``wk.uvx, wk.uvy``: its own for a fluid particle); ``wk.grad`` receives
    ``G_s = rho_bar_s (g - a_s) / c0^2`` (SPEC §1.5: the gradient Eq. 36 assumes), which the
    incremental diffusion uses for ghost neighbours. With ``k.pore`` the ghost pore pressure
    goes to ``wk.p_pore`` and its gradient ``rho_w0 (g - a_s)/c0^2`` to ``wk.pore_grad``.
    """
    # read arrays unpacked together; written ones one per line (see solver.state)
    x, y, u, v, rho, kind, phase, wet = pt.x, pt.y, pt.u, pt.v, pt.rho, pt.kind, pt.phase, pt.wet
    nx, ny, uw, vw, awx, awy = pt.nx, pt.ny, pt.uw, pt.vw, pt.awx, pt.awy
    p = wk.p
    uvx = wk.uvx
    uvy = wk.uvy
    ucx = wk.ucx
    ucy = wk.ucy
    grad_x = wk.grad_x
    grad_y = wk.grad_y
    p_pore = wk.p_pore
    pore_grad_x = wk.pore_grad_x
    pore_grad_y = wk.pore_grad_y
    nstart, nindex = nl.start, nl.index
    h, gx, gy, c0, mode, pore = k.h, k.gx, k.gy, k.c0, k.viscous_wall, k.pore
    water_phase, rho_w0 = k.water_phase, k.rho_w0
    s2 = 4.0 * h * h
    for s in prange(n_owned):
        if kind[s] == KIND_FLUID:
            # the velocities a fluid particle shows its neighbours are its own: pair loops
            # then read one array for either kind of neighbour and need no branch
            ucx[s], ucy[s], uvx[s], uvy[s] = u[s], v[s], u[s], v[s]
            continue
        ucx[s], ucy[s] = uw[s], vw[s]
        sw = sp = srx = sry = su = sv = srho = 0.0
        pw = pp = prx = pry = 0.0
        for kk in range(nstart[s], nstart[s + 1]):
            f = nindex[kk]
            if kind[f] != KIND_FLUID:
                continue
            rx, ry, r2 = separation(x, y, s, f)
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
