"""One fused pass over the neighbours: continuity and momentum rates of every fluid particle.

The pair terms live in :mod:`solver.continuity`, :mod:`solver.momentum` and
:mod:`solver.density_diffusion`; fusing them keeps one neighbour traversal per RK stage (plus
the ghost pass and, at stage 1, the gradient pass of the corrected diffusion forms).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .continuity import divergence_pair
from .density_diffusion import NONE, diffusion_pair, includes, is_corrected
from .kernels import dw_over_r
from .momentum import harmonic_viscosity, pressure_pair, viscous_pair
from .particles import KIND_FLUID
from .renormalisation import guarded_inverse


@njit(parallel=True, fastmath=True, cache=True)
def fluid_rates(
    x: np.ndarray,
    y: np.ndarray,
    u: np.ndarray,
    v: np.ndarray,
    rho: np.ndarray,
    field: np.ndarray,
    p: np.ndarray,
    vol: np.ndarray,
    eta: np.ndarray,
    phase: np.ndarray,
    kind: np.ndarray,
    uw: np.ndarray,
    vw: np.ndarray,
    uvx: np.ndarray,
    uvy: np.ndarray,
    grad_x: np.ndarray,
    grad_y: np.ndarray,
    nstart: np.ndarray,
    nindex: np.ndarray,
    h: float,
    gx: float,
    gy: float,
    c0: float,
    delta: float,
    mode: int,
    refresh_diffusion: bool,
    diffusion: np.ndarray,
    ax: np.ndarray,
    ay: np.ndarray,
    drho: np.ndarray,
    pore: bool,
    wet: np.ndarray,
    pore_member: np.ndarray,
    field_w: np.ndarray,
    pore_grad_x: np.ndarray,
    pore_grad_y: np.ndarray,
    diffusion_w: np.ndarray,
    rho_w: np.ndarray,
    drho_w: np.ndarray,
    viscous: bool,
    eps2: float,
    corrected_pressure: bool,
    corrected_divergence: bool,
    n_owned: int,
) -> None:
    """Accelerations (Eq. 17), density rates (Eq. 6) and pore-water density rates (§1.9b A).

    With ``refresh_diffusion`` the diffusion term D_i (Eq. 6) of the diffused ``field`` is
    evaluated in the same pass and stored in ``diffusion``, which later stages reuse (frozen D).
    Ghost neighbours show ``(uw, vw)`` to continuity, ``(uvx, uvy)`` to viscosity and take the
    viscosity of i. With ``pore`` a wet grain's pore water shares the mixture's volumetric
    strain, ``drho_w/dt = -rho_w div + D^w``, where D^w is the frozen incremental diffusion of
    ``field_w`` (delta-rho_w) over the pore members (water, wet grains, ghosts). Without
    ``viscous`` the viscous term is left out (it is then integrated separately, see
    :mod:`solver.super_time_stepping`); ``eps2`` regularises its denominator (Eq. 17).

    Kernel-gradient correction (L_i built in the same pass): with ``corrected_pressure`` the
    pressure term is the difference form ``-L_i sum_j (p_j - p_i) grad_i W_ij V_j / rho_i``
    instead of the symmetric form of Eq. 17 (exact for a linear pressure, not momentum
    conserving); with ``corrected_divergence`` the velocity divergence of Eq. 6 is
    ``tr(L_i sum_j (u_j - u_i) grad_i W_ij V_j)``, exact for a linear velocity on any
    arrangement, so a strained lattice no longer reads a uniform strain as a compression.
    """
    s2 = 4.0 * h * h
    diffuse = refresh_diffusion and mode != NONE and delta > 0.0
    corrected_diffusion = is_corrected(mode)
    corrected = corrected_pressure or corrected_divergence
    dcoef = delta * h * c0
    for i in prange(n_owned):
        if kind[i] != KIND_FLUID:
            continue
        pore_i = pore and wet[i] != 0
        diffuse_w = pore_i and refresh_diffusion and delta > 0.0
        fwi = field_w[i]
        dsum_w = 0.0
        ui = u[i]
        vi = v[i]
        pi = p[i]
        etai = eta[i]
        fi = field[i]
        fx = 0.0
        fy = 0.0
        gpx = 0.0
        gpy = 0.0
        b11 = 0.0
        b12 = 0.0
        b22 = 0.0
        sux = 0.0
        suy = 0.0
        svx = 0.0
        svy = 0.0
        div = 0.0
        dsum = 0.0
        for k in range(nstart[i], nstart[i + 1]):
            j = nindex[k]
            rx = x[i] - x[j]
            ry = y[i] - y[j]
            r2 = rx * rx + ry * ry
            if r2 >= s2:
                continue
            fv = dw_over_r(np.sqrt(r2), h) * vol[j]
            if kind[j] == KIND_FLUID:
                ucx = u[j]
                ucy = v[j]
                uvj = u[j]
                vvj = v[j]
                etaij = harmonic_viscosity(etai, eta[j])
            else:
                ucx = uw[j]
                ucy = vw[j]
                uvj = uvx[j]
                vvj = uvy[j]
                etaij = 2.0 * etai
            if corrected:
                b11 -= rx * rx * fv
                b12 -= rx * ry * fv
                b22 -= ry * ry * fv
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
                dsum += diffusion_pair(
                    field[j] - fi,
                    grad_x[i] + grad_x[j],
                    grad_y[i] + grad_y[j],
                    rx,
                    ry,
                    fv,
                    corrected_diffusion,
                )
            if diffuse_w and pore_member[j]:
                dsum_w += diffusion_pair(
                    field_w[j] - fwi,
                    pore_grad_x[i] + pore_grad_x[j],
                    pore_grad_y[i] + pore_grad_y[j],
                    rx,
                    ry,
                    fv,
                    True,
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
