"""The per-stage viscosity pass: strain rate, effective pressure, rheology, LES (SPEC §1.7-1.10).

One traversal of the neighbours of every physical particle gathers what the viscosity needs:
the renormalisation matrix and velocity-gradient sums (Eqs. 22-23, ghosts showing their viscous
velocity), the Shepard averages of the total and pore-water pressures (Eq. 28, §1.9b; j = i
included, ghosts included) and the granular and water kernel fractions (Eq. 13, the wetting
rule). It then sets ``eta_i = eta_phys,i + mu_t,i``: the phase's Newtonian value or the
regularised mu(I) viscosity of a granular particle (Eq. 27), plus the LES eddy viscosity
(Eq. 20); a granular phase of another model form (solver.config.Rheology) takes its law from
solver.rheology_forms instead of mu(I). Scenes with neither granular phases nor LES skip the
pass.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numba import njit, prange

from .config import GranularRegime, Phase, Rheology
from .dilatancy import phi_eq_inertial, tan_psi
from .kernels import dw_over_r, separation, w
from .les import eddy_viscosity
from .neighbours import Csr
from .particles import KIND_FLUID, ParticleArrays
from .renormalisation import guarded_inverse
from .rheology import regularised_viscosity
from .rheology_forms import herschel_bulkley_viscosity, mu_j_viscosity, visco_inertial_viscosity
from .state import StageConstants, Workspace
from .strain_rate import shear_rate

# Columns of the per-phase table the kernel reads.
T_GRANULAR, T_REGIME, T_DS, T_RHO_DRY, T_RHO_SUB, T_MU1, T_MU2, T_I0, T_M, T_EMIN, T_EMAX, T_ETA = (
    range(12)
)
# The model form (solver.config.Rheology) and the constants of the forms besides mu(I).
T_FORM, T_TAU_Y, T_K_HB, T_N_HB, T_ETA_N, T_ETA_F, T_JMU1, T_JMU2, T_J0, T_PHIC, T_ALPHA = range(
    12, 23
)
# The dilatancy law of a mu(I) phase (solver.dilatancy): on (1), K, phi_c and b of phi_eq(I).
T_DIL, T_DK, T_DPHIC, T_DB = range(23, 27)
N_COLUMNS = 27


def phase_table(phases: Sequence[Phase], water_phase: int) -> np.ndarray:
    """Per-phase constants (rows: phases; columns T_*) for :func:`update_viscosity`.

    Submerged grains use ``rho* = c_d rho_w`` of the ambient water phase (SPEC §1.8).
    """
    rho_water = phases[water_phase].rho0_kg_m3 if water_phase >= 0 else 0.0
    table = np.zeros((max(len(phases), 1), N_COLUMNS))
    for k, ph in enumerate(phases):
        table[k, T_ETA] = ph.eta_pa_s
        g = ph.granular
        if g is None:
            continue
        table[k, :T_ETA] = (
            1.0,
            g.regime_code,
            g.d_s_m,
            g.rho_grain_kg_m3,
            g.c_d * rho_water,
            g.mu1,
            g.mu2,
            g.i0,
            g.m_s,
            g.eta_min_pa_s,
            g.eta_max_pa_s,
        )
        table[k, T_FORM:T_DIL] = (
            g.rheology_code,
            g.yield_stress_pa or 0.0,
            g.consistency_pa_sn or 0.0,
            g.flow_index,
            g.eta_newtonian_pa_s or 0.0,
            g.eta_fluid_pa_s,
            g.j_mu1,
            g.j_mu2,
            g.j0,
            g.phi_c,
            g.k_alpha,
        )
        if g.dilatancy:
            table[k, T_DIL:] = (1.0, g.dilatancy_k, g.dilatancy_phi_c, g.dilatancy_b)
    return table


@njit(inline="always", cache=True)
def is_submerged(regime: int, wet: int) -> bool:
    """Submerged regime (rho* = c_d rho_w, p_e net of pore pressure) for this grain."""
    return regime == GranularRegime.SUBMERGED or (regime == GranularRegime.WETTING and wet != 0)


@njit(inline="always", fastmath=True, cache=True)
def _form_viscosity(table: np.ndarray, ph: int, g: float, p_eff: float, rho_star: float) -> float:
    """eta_phys of a granular particle by a model form other than mu(I)
    (solver.config.Rheology), clipped to the phase's [eta_min, eta_max]; p_eff >= 0."""
    form = int(table[ph, T_FORM])
    if form == Rheology.HERSCHEL_BULKLEY:
        e = herschel_bulkley_viscosity(
            g, table[ph, T_TAU_Y], table[ph, T_K_HB], table[ph, T_N_HB], table[ph, T_M]
        )
    elif form == Rheology.NEWTONIAN:
        e = table[ph, T_ETA_N]
    elif form == Rheology.MU_J:
        e = mu_j_viscosity(
            g,
            p_eff,
            table[ph, T_ETA_F],
            table[ph, T_JMU1],
            table[ph, T_JMU2],
            table[ph, T_J0],
            table[ph, T_PHIC],
            table[ph, T_M],
        )
    else:
        e = visco_inertial_viscosity(
            g,
            p_eff,
            table[ph, T_ETA_F],
            table[ph, T_DS],
            rho_star,
            table[ph, T_JMU1],
            table[ph, T_JMU2],
            table[ph, T_J0],
            table[ph, T_PHIC],
            table[ph, T_ALPHA],
            table[ph, T_M],
        )
    return min(max(e, table[ph, T_EMIN]), table[ph, T_EMAX])


@njit(inline="always", fastmath=True, cache=True)
def _dilatancy(
    table: np.ndarray, ph: int, phi: float, g: float, p_eff: float, rho_star: float
) -> tuple[float, float]:
    """The friction shift tan(psi) and phi_eq(I) of a dilatancy phase (solver.dilatancy) at
    volume fraction phi. tan(psi) is floored at -mu1, so that mu(I) + tan(psi) >= 0. Without
    contact stress (p_e <= 0: I undefined) no shift, and phi_eq = phi holds phi."""
    if not p_eff > 0.0:
        return 0.0, phi
    inertial = g * table[ph, T_DS] * np.sqrt(rho_star / p_eff)
    eq = phi_eq_inertial(inertial, table[ph, T_DPHIC], table[ph, T_DB])
    return max(tan_psi(phi, eq, table[ph, T_DK]), -table[ph, T_MU1]), eq


@njit(inline="always", fastmath=True, cache=True)
def _granular_viscosity(
    table: np.ndarray, ph: int, wet: int, g: float, sw: float, sp: float, spp: float, phi: float
) -> tuple[float, float, float]:
    """eta_phys of a granular particle by its phase's model form (mu(I), Eq. 27, the default),
    its effective pressure p_e (Eq. 28, Terzaghi: net of the pore pressure when submerged)
    from the Shepard sums, and phi_eq of a dilatancy phase (0 otherwise): there mu(I) becomes
    ``mu(I) + tan(psi)`` of the volume fraction phi."""
    submerged = is_submerged(int(table[ph, T_REGIME]), wet)
    p_eff = (sp - spp) / sw if submerged else sp / sw
    p_eff = max(p_eff, 0.0)
    rho_star = table[ph, T_RHO_SUB] if submerged else table[ph, T_RHO_DRY]
    if int(table[ph, T_FORM]) != Rheology.MU_I:
        return _form_viscosity(table, ph, g, p_eff, rho_star), p_eff, 0.0
    mu1 = table[ph, T_MU1]
    mu2 = table[ph, T_MU2]
    eq = 0.0
    if table[ph, T_DIL] > 0.0:
        shift, eq = _dilatancy(table, ph, phi, g, p_eff, rho_star)
        mu1 += shift
        mu2 += shift
    e = regularised_viscosity(
        g,
        p_eff,
        table[ph, T_DS],
        rho_star,
        mu1,
        mu2,
        table[ph, T_I0],
        table[ph, T_M],
        table[ph, T_EMIN],
        table[ph, T_EMAX],
    )
    return e, p_eff, eq


@njit(inline="always", fastmath=True, cache=True)
def _velocity_gradient_sums(
    pt: ParticleArrays, wk: Workspace, nl: Csr, h: float, i: int
) -> tuple[float, float, float, float, float, float, float]:
    """The bracket B_i of L_i and ``sum_j (u_j - u_i) (x) grad_i W_ij V_j`` (Eqs. 22-23),
    ghosts showing their viscous velocity: ``wk.uvx`` (a fluid particle's own velocity there,
    walls.update_ghosts).

    Its own loop, without a branch, so that it vectorises (with the kernel sums in the same
    loop there were more live sums than vector registers and it ran scalar).
    """
    x, y, u, v, vol, uvx, uvy = pt.x, pt.y, pt.u, pt.v, pt.vol, wk.uvx, wk.uvy
    s2 = 4.0 * h * h
    ui, vi = u[i], v[i]
    b11 = b12 = b22 = t11 = t12 = t21 = t22 = 0.0
    for kk in range(nl.start[i], nl.start[i + 1]):
        j = nl.index[kk]
        rx, ry, r2 = separation(x, y, i, j)
        fv = dw_over_r(np.sqrt(r2), h) * vol[j] * (r2 < s2)
        b11 -= rx * rx * fv
        b12 -= rx * ry * fv
        b22 -= ry * ry * fv
        du = uvx[j] - ui
        dv = uvy[j] - vi
        t11 += du * rx * fv
        t12 += du * ry * fv
        t21 += dv * rx * fv
        t22 += dv * ry * fv
    return b11, b12, b22, t11, t12, t21, t22


@njit(inline="always", fastmath=True, cache=True)
def _kernel_sums(
    pt: ParticleArrays,
    wk: Workspace,
    nl: Csr,
    granular: np.ndarray,
    water: np.ndarray,
    h: float,
    i: int,
) -> tuple[float, float, float, float, float, float]:
    """Shepard sums (j = i and ghosts included) of 1, p and the pore pressure (Eq. 28, §1.9b),
    and the physical, granular and water kernel sums of the fractions (Eq. 13); ``granular``
    and ``water`` are the 0/1 weights of :func:`_fraction_weights`."""
    x, y, vol, kind, p, p_pore = pt.x, pt.y, pt.vol, pt.kind, wk.p, wk.p_pore
    s2 = 4.0 * h * h
    wv_self = w(0.0, h) * vol[i]
    sw = wv_self
    sp = p[i] * wv_self
    spp = p_pore[i] * wv_self
    phys = wv_self
    gran = wv_self * granular[i]
    wat = wv_self * water[i]
    for kk in range(nl.start[i], nl.start[i + 1]):
        j = nl.index[kk]
        r2 = separation(x, y, i, j)[2]
        wv = w(np.sqrt(r2), h) * vol[j] * (r2 < s2)
        phys += wv * (kind[j] == KIND_FLUID)
        gran += wv * granular[j]
        wat += wv * water[j]
        sw += wv
        sp += p[j] * wv
        spp += p_pore[j] * wv
    return sw, sp, spp, phys, gran, wat


@njit(parallel=True, fastmath=True, cache=True)
def _fraction_weights(
    kind: np.ndarray, phase: np.ndarray, table: np.ndarray, water_phase: int, weights: np.ndarray
) -> None:
    """``weights[0, j]`` 1 for a granular fluid particle, ``weights[1, j]`` 1 for a water one
    (0 otherwise): the kernel sums read these instead of the phase table of every neighbour,
    a gather of a gather that cost a fifth of their loop."""
    granular = weights[0]
    water = weights[1]
    for j in prange(len(kind)):
        fluid = kind[j] == KIND_FLUID
        is_granular = table[phase[j], T_GRANULAR] > 0.0
        granular[j] = fluid and is_granular
        water[j] = fluid and not is_granular and phase[j] == water_phase


@njit(parallel=True, fastmath=True, cache=True)
def update_viscosity(
    pt: ParticleArrays,
    wk: Workspace,
    nl: Csr,
    k: StageConstants,
    table: np.ndarray,
    weights: np.ndarray,
    n_owned: int,
    shepard: bool = True,
) -> None:
    """Set ``pt.eta`` (and the diagnostics gdot, pe, phi_p, ``wk.water_fraction``, and
    ``wk.phi_eq`` of the grains) of every fluid particle from the phase ``table``
    (:func:`phase_table`).

    ``wk.p_pore`` is the pressure that the pore-water average sees: the pore pressure of a wet
    grain, the pressure of a water particle, the pore ghost pressure of a ghost, 0 otherwise.
    ``shepard=False`` skips the kernel sums, for a scene with neither grains nor a water phase
    (a fluid with the LES only): there the pressures they average enter no viscosity and the
    fractions are exactly 0, which is what it writes. ``weights`` is scratch of shape
    ``(2, len(pt.kind))`` (:func:`_fraction_weights`).
    """
    # read-only arrays may be unpacked together; written ones one per line (solver.state)
    rho, kind, phase, wet = pt.rho, pt.kind, pt.phase, pt.wet
    eta = pt.eta
    gdot = pt.gdot
    pe = pt.pe
    phi_p = pt.phi_p
    phi_s = pt.phi_s
    water_fraction = wk.water_fraction
    phi_eq = wk.phi_eq
    h, water_phase, cs_l_squared = k.h, k.water_phase, k.cs_l_squared
    if shepard:
        _fraction_weights(kind, phase, table, water_phase, weights)
    granular, water_weight = weights[0], weights[1]
    for i in prange(n_owned):
        if kind[i] != KIND_FLUID:
            continue
        ph = phase[i]
        b11, b12, b22, t11, t12, t21, t22 = _velocity_gradient_sums(pt, wk, nl, h, i)
        if shepard:
            sw, sp, spp, phys, gran, water = _kernel_sums(pt, wk, nl, granular, water_weight, h, i)
        else:
            sw = sp = spp = gran = water = 0.0
            phys = 1.0
        l11, l12, l22 = guarded_inverse(b11, b12, b22)
        g = shear_rate(t11, t12, t21, t22, l11, l12, l22)
        gdot[i] = g
        phi_p[i] = gran / phys
        water_fraction[i] = water / phys
        e = table[ph, T_ETA]
        if table[ph, T_GRANULAR] > 0.0:
            e, pe[i], phi_eq[i] = _granular_viscosity(table, ph, wet[i], g, sw, sp, spp, phi_s[i])
        eta[i] = e + eddy_viscosity(rho[i], g, cs_l_squared)


def smoothed_density(
    phi_p: np.ndarray, phi0: float, rho_grain: float, rho_fluid: float
) -> np.ndarray:
    """Diagnostic mixture density ``phi_g rho_g + (1 - phi_g) rho_f``, ``phi_g = phi0 phi_p``
    (paper Eqs. 13-15; SPEC §1.10: output only, no term of the model uses it)."""
    phi_g = phi0 * np.asarray(phi_p)
    return phi_g * rho_grain + (1.0 - phi_g) * rho_fluid
