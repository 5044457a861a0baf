"""Runge-Kutta-Legendre super-time-stepping of the viscous term (RKL2; Meyer, Balsara & Aslam
2014), Strang-split from the RK4 step of the rest of the equations.

Stiff viscosity (a granular cap eta_max of 1e3 Pa s) limits the explicit step to
``0.125 h^2 / nu`` (Eq. 34), 30-170 times below the acoustic step (SPEC §4.2, §5.6). Here a step
of the acoustic/force limit is taken as ``V(dt/2) A(dt) V(dt/2)``: A is RK4 without the
viscous term (the post-step corrections follow), V advances
``du/dt = L(u)`` (the Morris viscous operator of Eq. 17, positions, densities and viscosities
frozen over the substep) by an s-stage RKL2 scheme, which is second-order and stable for
``tau <= dt_explicit (s^2 + s - 2)/4``. The stage count follows from the ratio of the substep to
the explicit viscous step. The splitting error is second order in dt; the frozen viscosity
makes the mu(I) nonlinearity lag by at most half a step. By default the split is rebalanced
(solver.rebalancing), so that a steady state of the full equations is one of the split step.
The option ``rkl2_merged`` merges, between sample times, the trailing half step with the next
leading one, ``V(dt_n/2) V(dt_(n+1)/2) -> V((dt_n + dt_(n+1))/2)`` (first-same-as-last,
:meth:`solver.integrator.RK4Integrator.step`): the same splitting with one viscosity pass and
one RKL2 sequence per step instead of two, but each substep twice as long, so that the RKL2
error of a substep and the lag of the frozen viscosity grow, and with the post-step
corrections (friction boundary, shifting) before the merged substep instead of after the
trailing half: measured in docs/performance.md.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from .kernels import dw_over_r, separation
from .momentum import harmonic_viscosity, viscous_pair
from .neighbours import Csr
from .particles import KIND_FLUID, ParticleArrays
from .state import StageConstants, Workspace


class Rkl2Arrays(NamedTuple):
    """Velocities of RKL2 stages 0, j-1 and j-2 and the viscous rates L(Y_0), L(Y_(j-1))."""

    u0: np.ndarray
    v0: np.ndarray
    u1: np.ndarray
    v1: np.ndarray
    u2: np.ndarray
    v2: np.ndarray
    l0x: np.ndarray
    l0y: np.ndarray
    l1x: np.ndarray
    l1y: np.ndarray

    @classmethod
    def allocate(cls, n: int, dtype: np.dtype | type = np.float64) -> Rkl2Arrays:
        return cls(*(np.zeros(n, dtype) for _ in cls._fields))


def rkl2_stages(tau: float, dt_explicit: float) -> int:
    """Smallest s >= 2 with ``tau <= dt_explicit (s^2 + s - 2) / 4``."""
    ratio = tau / dt_explicit
    s = math.ceil((-1.0 + math.sqrt(9.0 + 16.0 * ratio)) / 2.0 - 1e-12)
    return max(2, s)


def rkl2_coefficients(s: int) -> np.ndarray:
    """Rows j = 0..s of (mu_j, nu_j, mu~_j, gamma~_j) of RKL2 (Meyer et al. 2014, Eq. 16-17).

    ``b_0 = b_1 = b_2 = 1/3``, ``b_j = (j^2 + j - 2)/(2 j (j + 1))``, ``a_j = 1 - b_j``,
    ``w_1 = 4/(s^2 + s - 2)``; ``mu~_1 = b_1 w_1``; for j >= 2 ``mu_j = (2j - 1)/j b_j/b_(j-1)``,
    ``nu_j = -(j - 1)/j b_j/b_(j-2)``, ``mu~_j = mu_j w_1``, ``gamma~_j = -a_(j-1) mu~_j``.
    """
    b = np.array(
        [1.0 / 3.0 if j < 3 else (j * j + j - 2.0) / (2.0 * j * (j + 1.0)) for j in range(s + 1)]
    )
    a = 1.0 - b
    w1 = 4.0 / (s * s + s - 2.0)
    c = np.zeros((s + 1, 4))
    c[1, 2] = b[1] * w1
    for j in range(2, s + 1):
        mu = (2.0 * j - 1.0) / j * b[j] / b[j - 1]
        nu = -(j - 1.0) / j * b[j] / b[j - 2]
        c[j] = (mu, nu, mu * w1, -a[j - 1] * mu * w1)
    return c


@njit(parallel=True, fastmath=True, cache=True)
def viscous_pair_coefficients(
    pt: ParticleArrays,
    nl: Csr,
    k: StageConstants,
    coef: np.ndarray,
    n_owned: int,
) -> None:
    """``coef[kk] = eta_ij F_ij V_j r_ij^2 / (r_ij^2 + eps2)`` for every neighbour entry kk of
    a fluid particle: the Morris term of Eq. 17 (:func:`solver.momentum.viscous_pair`) without
    its velocity difference. Positions, volumes and viscosities are frozen over a viscous
    substep, so these are computed once per substep and every RKL2 stage is a sparse
    matrix-vector product (:func:`viscous_rates`): 2.5x faster per stage than recomputing the
    geometry. A ghost neighbour takes ``2 eta_i`` (the fused pass's choice)."""
    x = pt.x
    y = pt.y
    vol = pt.vol
    eta = pt.eta
    kind = pt.kind
    nstart = nl.start
    nindex = nl.index
    h = k.h
    eps2 = k.eps2
    s2 = 4.0 * h * h
    for i in prange(n_owned):
        if kind[i] != KIND_FLUID:
            continue
        etai = eta[i]
        # no branch in the pair loop (selects and products), so that LLVM vectorises it
        for kk in range(nstart[i], nstart[i + 1]):
            j = nindex[kk]
            rx, ry, r2 = separation(x, y, i, j)
            fv = dw_over_r(np.sqrt(r2), h) * vol[j] * (r2 < s2)
            eta_h = harmonic_viscosity(etai, eta[j])
            etaij = eta_h if kind[j] == KIND_FLUID else 2.0 * etai
            coef[kk] = viscous_pair(etaij, fv, r2, eps2, 1.0, 0.0)[0]


@njit(parallel=True, fastmath=True, cache=True)
def viscous_rates(
    pt: ParticleArrays,
    wk: Workspace,
    nl: Csr,
    coef: np.ndarray,
    ax: np.ndarray,
    ay: np.ndarray,
    n_owned: int,
) -> None:
    """The viscous acceleration alone (the viscous part of Eq. 17, as in the fused pass) from
    the pair coefficients of :func:`viscous_pair_coefficients`; every neighbour shows ``wk.uvx,
    wk.uvy`` (a ghost its viscous velocity, a fluid particle its own, as
    :func:`solver.walls.update_ghosts` leaves them). Vector sums add in another order than a
    scalar loop, so results differ from one in the last bits."""
    u = pt.u
    v = pt.v
    rho = pt.rho
    kind = pt.kind
    uvx = wk.uvx
    uvy = wk.uvy
    nstart = nl.start
    nindex = nl.index
    for i in prange(n_owned):
        if kind[i] != KIND_FLUID:
            continue
        fx = 0.0
        fy = 0.0
        ui, vi = u[i], v[i]
        for kk in range(nstart[i], nstart[i + 1]):
            j = nindex[kk]
            c = coef[kk]
            fx += c * (ui - uvx[j])
            fy += c * (vi - uvy[j])
        ax[i] = fx / rho[i]
        ay[i] = fy / rho[i]


@njit(parallel=True, fastmath=True, cache=True)
def rkl2_combine(
    coef: np.ndarray,
    tau: float,
    kind: np.ndarray,
    st: Rkl2Arrays,
    u: np.ndarray,
    v: np.ndarray,
    n_owned: int,
) -> None:
    """One RKL2 stage, written to (u, v):
    ``Y_j = mu Y_(j-1) + nu Y_(j-2) + (1 - mu - nu) Y_0 + tau (mu~ L(Y_(j-1)) + gamma~ L(Y_0))``
    with ``coef = (mu, nu, mu~, gamma~)`` (a row of :func:`rkl2_coefficients`), Y_(j-1) =
    (u1, v1) and Y_(j-2) = (u2, v2) of ``st``."""
    mu, nu, mu_t, gamma_t = coef[0], coef[1], coef[2], coef[3]
    u0 = st.u0
    v0 = st.v0
    u1 = st.u1
    v1 = st.v1
    u2 = st.u2
    v2 = st.v2
    l0x = st.l0x
    l0y = st.l0y
    l1x = st.l1x
    l1y = st.l1y
    c0 = 1.0 - mu - nu
    for i in prange(n_owned):
        if kind[i] != KIND_FLUID:
            continue
        u[i] = mu * u1[i] + nu * u2[i] + c0 * u0[i] + tau * (mu_t * l1x[i] + gamma_t * l0x[i])
        v[i] = mu * v1[i] + nu * v2[i] + c0 * v0[i] + tau * (mu_t * l1y[i] + gamma_t * l0y[i])
