"""Density diffusion terms of the continuity equation (paper Eqs. 6-12; SPEC §1.5).

``D_i = delta h c0 sum_j psi_ij . grad_i W_ij V_j`` with
``psi_ij = 2 (f_j - f_i)(r_j - r_i)/r_ij^2 - (G_i + G_j)`` and ``G_i = L_i sum_j (f_j - f_i)
grad_i W_ij V_j``. The forms differ in the field f (delta-rho or rho), the neighbour set and
whether the renormalised correction G is used; :data:`solver.config.DIFFUSION_FORMS` names them.
Since ``grad_i W_ij = F (r_i - r_j)`` with ``F = W'/r``, the first term of ``psi . grad W`` is
``-2 (f_j - f_i) F`` and the second ``-F (G_i + G_j) . (r_i - r_j)``.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .config import DiffusionForm
from .kernels import dw_over_r, separation
from .neighbours import Csr
from .particles import KIND_FLUID, ParticleArrays
from .renormalisation import add_moment, guarded_inverse


@njit(inline="always", cache=True)
def diffusion_sets(mode: int) -> tuple[bool, bool]:
    """(ghosts take part, fluid neighbours only of the same phase): :func:`includes` as two
    loop-invariant flags, for pair loops without branches."""
    ghosts = mode in (DiffusionForm.INCREMENTAL, DiffusionForm.INCREMENTAL_SAME_PHASE)
    same_phase = mode in (
        DiffusionForm.INCREMENTAL_SAME_PHASE,
        DiffusionForm.MOLTENI_SAME_PHASE,
        DiffusionForm.DELTA_SPH_SAME_PHASE,
    )
    return ghosts, same_phase


@njit(inline="always", cache=True)
def includes(ghost_form: bool, same_phase_form: bool, fluid_j: bool, same_phase: bool) -> bool:
    """Whether neighbour j enters the diffusion sums of i, with the form's
    :func:`diffusion_sets`; written with ``&``/``|`` so that it is a select, not a branch."""
    return (fluid_j & (same_phase | (same_phase_form ^ True))) | (ghost_form & (fluid_j ^ True))


@njit(inline="always", cache=True)
def is_corrected(mode: int) -> bool:
    """Forms with the renormalised gradient correction G_i + G_j."""
    return mode in (
        DiffusionForm.INCREMENTAL,
        DiffusionForm.INCREMENTAL_SAME_PHASE,
        DiffusionForm.DELTA_SPH_SAME_PHASE,
    )


@njit(inline="always", cache=True)
def diffused_field(mode: int, kind_j: int, rho: float, rho0: float, p: float, c0: float) -> float:
    """delta-rho (ghosts: p_s / c0^2, Eqs. 9-10) for the incremental forms, rho otherwise."""
    if mode in (DiffusionForm.INCREMENTAL, DiffusionForm.INCREMENTAL_SAME_PHASE):
        if kind_j != KIND_FLUID:
            return p / (c0 * c0)
        return rho - rho0
    return rho


@njit(parallel=True, fastmath=True, cache=True)
def diffused_field_array(
    rho: np.ndarray,
    rho0: np.ndarray,
    p: np.ndarray,
    kind: np.ndarray,
    c0: float,
    mode: int,
    out: np.ndarray,
    n_owned: int,
) -> None:
    """The diffused field of every particle, once per stage, so pair loops only read it."""
    for i in prange(n_owned):
        out[i] = diffused_field(mode, kind[i], rho[i], rho0[i], p[i], c0)


@njit(parallel=True, fastmath=True, cache=True)
def diffusion_gradient(
    pt: ParticleArrays,
    nl: Csr,
    field: np.ndarray,
    member: np.ndarray,
    h: float,
    mode: int,
    grad_x: np.ndarray,
    grad_y: np.ndarray,
    n_owned: int,
) -> None:
    """Renormalised gradient G_i of the diffused field (Eq. 12) for every fluid member.

    Only particles with ``member`` set take part (all, for the density; water, wet grains and
    ghosts for the pore water of SPEC §1.9b). L_i is built over the same neighbour set as the
    sum, so that G is exact for a linear field even where the set is truncated (interface,
    wall).
    """
    x = pt.x
    y = pt.y
    vol = pt.vol
    phase = pt.phase
    kind = pt.kind
    nstart = nl.start
    nindex = nl.index
    s2 = 4.0 * h * h
    ghost_form, same_phase_form = diffusion_sets(mode)
    for i in prange(n_owned):
        if kind[i] != KIND_FLUID or not member[i]:
            continue
        fi = field[i]
        phase_i = phase[i]
        b11 = 0.0
        b12 = 0.0
        b22 = 0.0
        sx = 0.0
        sy = 0.0
        # no branch in the loop (products with 0/1 instead), so that it vectorises
        for k in range(nstart[i], nstart[i + 1]):
            j = nindex[k]
            rx, ry, r2 = separation(x, y, i, j)
            fluid_j = kind[j] == KIND_FLUID
            take = includes(ghost_form, same_phase_form, fluid_j, phase_i == phase[j])
            fv = dw_over_r(np.sqrt(r2), h) * vol[j] * ((r2 < s2) & take & (member[j] != 0))
            b11, b12, b22 = add_moment(b11, b12, b22, rx, ry, fv)
            df = field[j] - fi
            sx += df * rx * fv
            sy += df * ry * fv
        l11, l12, l22 = guarded_inverse(b11, b12, b22)
        grad_x[i] = l11 * sx + l12 * sy
        grad_y[i] = l12 * sx + l22 * sy


@njit(inline="always", fastmath=True, cache=True)
def diffusion_pair(
    df: float, gsum_x: float, gsum_y: float, rx: float, ry: float, fv: float, corrected: bool
) -> float:
    """``psi_ij . grad_i W_ij V_j`` (Eq. 11) with ``df = f_j - f_i``, ``gsum = G_i + G_j``."""
    # a product, not a branch, so that pair loops vectorise (x - 0.0 is x: the same bits)
    term = -2.0 * df - corrected * (gsum_x * rx + gsum_y * ry)
    return term * fv
