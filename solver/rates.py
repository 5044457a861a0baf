"""One fused pass over the neighbours: continuity and momentum rates of every fluid particle.

The pair terms live in :mod:`solver.continuity`, :mod:`solver.momentum` and
:mod:`solver.density_diffusion`; fusing them keeps one neighbour traversal per RK stage (plus
the ghost pass and, at stage 1, the gradient pass of the corrected diffusion forms).

:func:`fluid_rates` gives the accelerations (Eq. 17), density rates (Eq. 6) and pore-water
density rates (SPEC §1.9b option A). With ``refresh_diffusion`` the diffusion term D_i (Eq. 6)
of the diffused ``wk.field`` is evaluated in the same pass and stored in ``wk.diffusion``, which
later stages reuse (frozen D). Ghost neighbours show ``(uw, vw)`` to continuity, ``(uvx, uvy)``
to viscosity and take the viscosity of i. With ``k.pore_a`` a wet grain's pore water shares the
mixture's volumetric strain, ``drho_w/dt = -rho_w div + D^w``, where D^w is the frozen
incremental diffusion of ``wk.field_w`` (delta-rho_w) over the ``pore_member`` particles
(water, wet grains, ghosts). Without ``k.explicit_viscosity`` the viscous term is left out (it
is then integrated separately, see :mod:`solver.super_time_stepping`); ``k.eps2`` regularises
its denominator (Eq. 17).

Kernel-gradient correction (L_i built in the same pass): with ``k.corrected_pressure`` the
pressure term is the difference form ``-L_i sum_j (p_j - p_i) grad_i W_ij V_j / rho_i`` instead
of the symmetric form of Eq. 17 (exact for a linear pressure, not momentum conserving); with
``k.corrected_divergence`` the velocity divergence of Eq. 6 is ``tr(L_i sum_j (u_j - u_i)
grad_i W_ij V_j)``, exact for a linear velocity on any arrangement, so a strained lattice no
longer reads a uniform strain as a compression.

The neighbour loop is written out in :func:`fluid_rates` itself: moved into an inlined helper
it gave the same bits but ran 5-10 % slower, and the ghost/fluid choice of the neighbour's
velocities moved into a helper changed the last bits of the results.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .config import DiffusionForm
from .continuity import divergence_pair
from .density_diffusion import diffusion_pair, diffusion_sets, includes, is_corrected
from .kernels import dw_over_r, separation
from .momentum import harmonic_viscosity, pressure_pair, viscous_pair
from .neighbours import Csr
from .particles import KIND_FLUID, ParticleArrays
from .renormalisation import add_moment, guarded_inverse
from .state import StageConstants, Workspace


@njit(inline="always", fastmath=True, cache=True)
def _diffusion_term(
    field: np.ndarray,
    grad_x: np.ndarray,
    grad_y: np.ndarray,
    i: int,
    j: int,
    rx: float,
    ry: float,
    fv: float,
    corrected: bool,
) -> float:
    """The pair (i, j) of a diffusion sum (Eq. 11) of ``field`` with gradients ``grad``."""
    gsx, gsy = grad_x[i] + grad_x[j], grad_y[i] + grad_y[j]
    return diffusion_pair(field[j] - field[i], gsx, gsy, rx, ry, fv, corrected)


@njit(inline="always", fastmath=True, cache=True)
def _neighbour_sums(
    pt: ParticleArrays,
    wk: Workspace,
    nl: Csr,
    k: StageConstants,
    i: int,
    correction: bool,
) -> tuple[float, ...]:
    """The pair sums of fluid particle i: pressure (symmetric and difference form), viscous,
    moment matrix, velocity gradient and divergence.

    The loop has no branch (fv is zero beyond the support; neighbours show the velocities of
    ``wk.ucx``/``wk.uvx`` whatever their kind), so LLVM vectorises it.
    """
    x, y, vol, eta, kind = pt.x, pt.y, pt.vol, pt.eta, pt.kind
    ucx, ucy, uvx, uvy, p = wk.ucx, wk.ucy, wk.uvx, wk.uvy, wk.p
    h, eps2 = k.h, k.eps2
    s2 = 4.0 * h * h
    explicit = 1.0 if k.explicit_viscosity else 0.0
    ui, vi, pi, etai = ucx[i], ucy[i], p[i], eta[i]
    psx = psy = vsx = vsy = gpx = gpy = b11 = b12 = b22 = 0.0
    sux = suy = svx = svy = div = 0.0
    for kk in range(nl.start[i], nl.start[i + 1]):
        j = nl.index[kk]
        rx, ry, r2 = separation(x, y, i, j)
        fv = dw_over_r(np.sqrt(r2), h) * vol[j] * (r2 < s2)
        fluid_j = kind[j] == KIND_FLUID
        if correction:
            b11, b12, b22 = add_moment(b11, b12, b22, rx, ry, fv)
            du, dv = (ucx[j] - ui) * fv, (ucy[j] - vi) * fv
            sux, suy, svx, svy = sux + du * rx, suy + du * ry, svx + dv * rx, svy + dv * ry
            dp = (p[j] - pi) * fv
            gpx, gpy = gpx + dp * rx, gpy + dp * ry
        div += divergence_pair(ucx[j] - ui, ucy[j] - vi, fv, rx, ry)
        px, py = pressure_pair(pi, p[j], fv, rx, ry)
        eta_h = harmonic_viscosity(etai, eta[j])
        etaij = eta_h if fluid_j else 2.0 * etai
        vx, vy = viscous_pair(etaij, fv, r2, eps2, ui - uvx[j], vi - uvy[j])
        psx, psy, vsx, vsy = psx + px, psy + py, vsx + explicit * vx, vsy + explicit * vy
    return psx, psy, vsx, vsy, gpx, gpy, b11, b12, b22, sux, suy, svx, svy, div


@njit(inline="always", fastmath=True, cache=True)
def _diffusion_sum(
    pt: ParticleArrays,
    nl: Csr,
    h: float,
    i: int,
    field: np.ndarray,
    grad_x: np.ndarray,
    grad_y: np.ndarray,
    weight: np.ndarray,
    ghost_form: bool,
    same_phase_form: bool,
    corrected: bool,
) -> float:
    """``sum_j psi_ij . grad_i W_ij V_j`` (Eq. 11) over the neighbours the form includes
    (:func:`solver.density_diffusion.includes`) and whose ``weight`` is 1.

    A loop of its own: folded into :func:`_neighbour_sums` it made that loop run at half speed
    (more live vector sums than registers), while this second traversal costs less.
    """
    x, y, vol, kind, phase = pt.x, pt.y, pt.vol, pt.kind, pt.phase
    s2 = 4.0 * h * h
    phase_i = phase[i]
    dsum = 0.0
    for kk in range(nl.start[i], nl.start[i + 1]):
        j = nl.index[kk]
        rx, ry, r2 = separation(x, y, i, j)
        take = includes(ghost_form, same_phase_form, kind[j] == KIND_FLUID, phase_i == phase[j])
        fv = dw_over_r(np.sqrt(r2), h) * vol[j] * ((r2 < s2) & take) * weight[j]
        dsum += _diffusion_term(field, grad_x, grad_y, i, j, rx, ry, fv, corrected)
    return dsum


@njit(parallel=True, fastmath=True, cache=True)
def fluid_rates(
    pt: ParticleArrays,
    wk: Workspace,
    nl: Csr,
    k: StageConstants,
    members: np.ndarray,
    pore_member: np.ndarray,
    refresh_diffusion: bool,
) -> None:
    """Rates ``wk.ax, ay, drho, drho_w`` (Eqs. 6, 17, §1.9b) and frozen D (module docstring).

    ``members`` weighs the neighbours of the density diffusion sum (the integrator's array of
    ones), ``pore_member`` those of the pore water's."""
    kind, wet, rho, rho_w = pt.kind, pt.wet, pt.rho, pt.rho_w
    diffusion = wk.diffusion  # written arrays one per line (see solver.state)
    diffusion_w = wk.diffusion_w
    ax = wk.ax
    ay = wk.ay
    drho = wk.drho
    drho_w = wk.drho_w
    gx, gy, delta, mode = k.gx, k.gy, k.delta, k.diffusion
    corrected_pressure, corrected_divergence = k.corrected_pressure, k.corrected_divergence
    diffuse = refresh_diffusion and mode != DiffusionForm.NONE and delta > 0.0
    h, dcoef = k.h, delta * k.h * k.c0
    field, grad_x, grad_y = wk.field, wk.grad_x, wk.grad_y
    field_w, pore_grad_x, pore_grad_y = wk.field_w, wk.pore_grad_x, wk.pore_grad_y
    corrected = is_corrected(mode)
    ghost_form, same_phase_form = diffusion_sets(mode)
    correction = corrected_pressure or corrected_divergence
    for i in prange(nl.start.shape[0] - 1):  # the owned particles
        if kind[i] != KIND_FLUID:
            continue
        pore_i = k.pore_a and wet[i] != 0
        diffuse_w = pore_i and refresh_diffusion and delta > 0.0
        # a constant flag at each call: the copy without the kernel-gradient correction
        # carries nine sums fewer
        if correction:
            sums = _neighbour_sums(pt, wk, nl, k, i, True)
        else:
            sums = _neighbour_sums(pt, wk, nl, k, i, False)
        psx, psy, vsx, vsy, gpx, gpy, b11, b12, b22, sux, suy, svx, svy, div = sums
        dsum = dsum_w = 0.0
        if diffuse:
            dsum = _diffusion_sum(
                pt, nl, h, i, field, grad_x, grad_y, members, ghost_form, same_phase_form, corrected
            )
        if diffuse_w:
            dsum_w = _diffusion_sum(
                pt, nl, h, i, field_w, pore_grad_x, pore_grad_y, pore_member, True, False, True
            )
        if pore_i and refresh_diffusion:
            diffusion_w[i] = dcoef * dsum_w
        drho_w[i] = -rho_w[i] * div + diffusion_w[i] if pore_i else 0.0
        if refresh_diffusion:
            diffusion[i] = dcoef * dsum if diffuse else 0.0
        fx, fy = vsx, vsy
        if correction:
            l11, l12, l22 = guarded_inverse(b11, b12, b22)
            if corrected_pressure:
                fx -= l11 * gpx + l12 * gpy
                fy -= l12 * gpx + l22 * gpy
            if corrected_divergence:
                div = l11 * sux + l12 * (suy + svx) + l22 * svy
        if not corrected_pressure:
            fx, fy = fx + psx, fy + psy
        inv_rho = 1.0 / rho[i]
        ax[i] = fx * inv_rho + gx
        ay[i] = fy * inv_rho + gy
        drho[i] = -rho[i] * div + diffusion[i]
