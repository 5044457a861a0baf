"""One fused pass over the neighbours: continuity and momentum rates of every fluid particle.

The pair terms live in :mod:`solver.continuity`, :mod:`solver.momentum` and
:mod:`solver.density_diffusion`; fusing them keeps one neighbour traversal per RK stage (plus
the ghost pass and, at stage 1, the gradient pass of the corrected diffusion forms).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .config import DiffusionForm
from .continuity import divergence_pair
from .density_diffusion import diffusion_pair, includes, is_corrected
from .kernels import dw_over_r, separation
from .momentum import harmonic_viscosity, pressure_pair, viscous_pair
from .neighbours import Csr
from .particles import KIND_FLUID, ParticleArrays
from .renormalisation import add_moment, guarded_inverse
from .state import StageConstants, Workspace


@njit(inline="always", fastmath=True, cache=True)
def _pair_sums(
    i: int,
    pt: ParticleArrays,
    wk: Workspace,
    nl: Csr,
    k: StageConstants,
    pore_member: np.ndarray,
    diffuse: bool,
    diffuse_w: bool,
) -> tuple:
    """The neighbour sums of i: forces (fx, fy), the corrected-pressure sum (gpx, gpy),
    B_i (b11, b12, b22), the velocity-gradient sums (sux, suy, svx, svy), the plain divergence
    and the diffusion sums of the density and of the pore water (Eqs. 6, 11, 17)."""
    # read-only here, so unpacked together (written arrays: one per line, see solver.state)
    x, y, u, v, vol, eta = pt.x, pt.y, pt.u, pt.v, pt.vol, pt.eta
    kind, phase, uw, vw, uvx, uvy = pt.kind, pt.phase, pt.uw, pt.vw, wk.uvx, wk.uvy
    p, field, grad_x, grad_y, field_w = wk.p, wk.field, wk.grad_x, wk.grad_y, wk.field_w
    pore_grad_x, pore_grad_y = wk.pore_grad_x, wk.pore_grad_y
    h, mode, eps2, viscous = k.h, k.diffusion, k.eps2, k.explicit_viscosity
    corrected_pressure, corrected_divergence = k.corrected_pressure, k.corrected_divergence
    s2 = 4.0 * h * h
    corrected_diffusion = is_corrected(mode)
    corrected = corrected_pressure or corrected_divergence
    ui, vi, pi, etai, fi, fwi = u[i], v[i], p[i], eta[i], field[i], field_w[i]
    fx = fy = gpx = gpy = b11 = b12 = b22 = 0.0
    sux = suy = svx = svy = div = dsum = dsum_w = 0.0
    for kk in range(nl.start[i], nl.start[i + 1]):
        j = nl.index[kk]
        rx, ry, r2 = separation(x, y, i, j)
        if r2 >= s2:
            continue
        fv = dw_over_r(np.sqrt(r2), h) * vol[j]
        if kind[j] == KIND_FLUID:
            ucx, ucy, uvj, vvj = u[j], v[j], u[j], v[j]
            etaij = harmonic_viscosity(etai, eta[j])
        else:
            ucx, ucy, uvj, vvj = uw[j], vw[j], uvx[j], uvy[j]
            etaij = 2.0 * etai
        if corrected:
            b11, b12, b22 = add_moment(b11, b12, b22, rx, ry, fv)
        if corrected_divergence:
            du = (ucx - ui) * fv
            dv = (ucy - vi) * fv
            sux += du * rx
            suy += du * ry
            svx += dv * rx
            svy += dv * ry
        else:
            div += divergence_pair(ucx - ui, ucy - vi, fv, rx, ry)
        if corrected_pressure:
            dp = (p[j] - pi) * fv
            gpx += dp * rx
            gpy += dp * ry
            px, py = 0.0, 0.0
        else:
            px, py = pressure_pair(pi, p[j], fv, rx, ry)
        if viscous:
            vx, vy = viscous_pair(etaij, fv, r2, eps2, ui - uvj, vi - vvj)
        else:
            vx, vy = 0.0, 0.0
        fx += px + vx
        fy += py + vy
        if diffuse and includes(mode, kind[j], phase[i], phase[j]):
            df, gsx, gsy = field[j] - fi, grad_x[i] + grad_x[j], grad_y[i] + grad_y[j]
            dsum += diffusion_pair(df, gsx, gsy, rx, ry, fv, corrected_diffusion)
        if diffuse_w and pore_member[j]:
            df, gsx = field_w[j] - fwi, pore_grad_x[i] + pore_grad_x[j]
            gsy = pore_grad_y[i] + pore_grad_y[j]
            dsum_w += diffusion_pair(df, gsx, gsy, rx, ry, fv, True)
    return fx, fy, gpx, gpy, b11, b12, b22, sux, suy, svx, svy, div, dsum, dsum_w


@njit(parallel=True, fastmath=True, cache=True)
def fluid_rates(
    pt: ParticleArrays,
    wk: Workspace,
    nl: Csr,
    k: StageConstants,
    pore_member: np.ndarray,
    refresh_diffusion: bool,
    n_owned: int,
) -> None:
    """Accelerations (Eq. 17), density rates (Eq. 6) and pore-water density rates (§1.9b A).

    With ``refresh_diffusion`` the diffusion term D_i (Eq. 6) of the diffused ``wk.field`` is
    evaluated in the same pass and stored in ``wk.diffusion``, which later stages reuse (frozen
    D). Ghost neighbours show ``(uw, vw)`` to continuity, ``(uvx, uvy)`` to viscosity and take
    the viscosity of i. With ``k.pore_a`` a wet grain's pore water shares the mixture's
    volumetric strain, ``drho_w/dt = -rho_w div + D^w``, where D^w is the frozen incremental
    diffusion of ``field_w`` (delta-rho_w) over the ``pore_member`` particles (water, wet
    grains, ghosts). Without ``k.explicit_viscosity`` the viscous term is left out (it is then
    integrated separately, see :mod:`solver.super_time_stepping`); ``k.eps2`` regularises its
    denominator (Eq. 17).

    Kernel-gradient correction (L_i built in the same pass): with ``k.corrected_pressure`` the
    pressure term is the difference form ``-L_i sum_j (p_j - p_i) grad_i W_ij V_j / rho_i``
    instead of the symmetric form of Eq. 17 (exact for a linear pressure, not momentum
    conserving); with ``k.corrected_divergence`` the velocity divergence of Eq. 6 is
    ``tr(L_i sum_j (u_j - u_i) grad_i W_ij V_j)``, exact for a linear velocity on any
    arrangement, so a strained lattice no longer reads a uniform strain as a compression.
    """
    kind = pt.kind
    wet = pt.wet
    rho = pt.rho
    rho_w = pt.rho_w
    diffusion = wk.diffusion
    diffusion_w = wk.diffusion_w
    ax = wk.ax
    ay = wk.ay
    drho = wk.drho
    drho_w = wk.drho_w
    gx, gy, delta, pore = k.gx, k.gy, k.delta, k.pore_a
    corrected_pressure, corrected_divergence = k.corrected_pressure, k.corrected_divergence
    diffuse = refresh_diffusion and k.diffusion != DiffusionForm.NONE and delta > 0.0
    corrected = corrected_pressure or corrected_divergence
    dcoef = delta * k.h * k.c0
    for i in prange(n_owned):
        if kind[i] != KIND_FLUID:
            continue
        pore_i = pore and wet[i] != 0
        diffuse_w = pore_i and refresh_diffusion and delta > 0.0
        fx, fy, gpx, gpy, b11, b12, b22, sux, suy, svx, svy, div, dsum, dsum_w = _pair_sums(
            i, pt, wk, nl, k, pore_member, diffuse, diffuse_w
        )
        if pore_i:
            if refresh_diffusion:
                diffusion_w[i] = dcoef * dsum_w
            drho_w[i] = -rho_w[i] * div + diffusion_w[i]
        else:
            drho_w[i] = 0.0
        if diffuse:
            diffusion[i] = dcoef * dsum
        elif refresh_diffusion:
            diffusion[i] = 0.0
        if corrected:
            l11, l12, l22 = guarded_inverse(b11, b12, b22)
            if corrected_pressure:
                fx -= l11 * gpx + l12 * gpy
                fy -= l12 * gpx + l22 * gpy
            if corrected_divergence:
                div = l11 * sux + l12 * (suy + svx) + l22 * svy
        inv_rho = 1.0 / rho[i]
        ax[i] = fx * inv_rho + gx
        ay[i] = fy * inv_rho + gy
        drho[i] = -rho[i] * div + diffusion[i]
