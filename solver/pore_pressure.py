"""Pore-water pressure of submerged grains and the wetting switch (SPEC §1.9b).

Every granular particle carries a pore-water density ``rho_w`` and a ``wet`` flag. The pore
pressure ``p_pw`` of a wet grain follows one of three options: A (default) evolves ``rho_w``
with the mixture's volumetric strain plus the frozen incremental diffusion (in the fused rate
pass) and reads ``p_pw = c0^2 (rho_w - rho_w0)``; B takes the hydrostatic pressure below the
local water surface; C the literal ``p_pw = (rho_w0/rho_0i) p_i``. Terzaghi's effective pressure
``p_e = <p> - <p_pw>`` is formed in :mod:`solver.effective_viscosity`.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .config import PorePressure
from .kernels import w
from .neighbours import Csr
from .particles import KIND_FLUID, ParticleArrays
from .state import StageConstants, Workspace


def hydrostatic_pore_density(
    y: np.ndarray, still_water_level: float, rho_w0: float, g: float, c0: float
) -> np.ndarray:
    """Initial ``rho_w = rho_w0 + rho_w0 g (d_SWL - y)^+ / c0^2`` (SPEC §1.9b, linear EOS)."""
    return rho_w0 + rho_w0 * g * np.maximum(still_water_level - np.asarray(y), 0.0) / (c0 * c0)


def local_water_surface(
    x: np.ndarray, y: np.ndarray, is_water: np.ndarray, x0: float, dx: float, n_bins: int
) -> np.ndarray:
    """Water surface height per x-bin of width dx from x0: highest water particle + dx/2.

    Bins without water get -inf (no pore pressure from option B there).
    """
    top = np.full(n_bins, -np.inf)
    k = np.clip(((x[is_water] - x0) / dx).astype(np.int64), 0, n_bins - 1)
    np.maximum.at(top, k, y[is_water] + 0.5 * dx)
    return top


@njit(parallel=True, fastmath=True, cache=True)
def fill_pore_pressure(
    pt: ParticleArrays,
    wk: Workspace,
    k: StageConstants,
    granular: np.ndarray,
    surface: np.ndarray,
    n_owned: int,
) -> None:
    """The pressure the pore-water averages see, per physical particle (ghosts: update_ghosts).

    Water particles show their own pressure (the pore water connects to the ambient water),
    wet grains their pore pressure by the option ``k.pore_option``, dry grains and other
    phases zero; written to ``wk.p_pore``. ``granular[phase]`` flags the granular phases;
    ``surface`` is the water surface per x-bin of width dx from ``k.x_min`` (option B).
    """
    x = pt.x
    y = pt.y
    rho_w = pt.rho_w
    rho0 = pt.rho0
    kind = pt.kind
    phase = pt.phase
    wet = pt.wet
    p = wk.p
    p_pore = wk.p_pore
    option, water_phase, rho_w0, c0, g = k.pore_option, k.water_phase, k.rho_w0, k.c0, k.g_abs
    x0, dx = k.x_min, k.dx
    nb = surface.size
    for i in prange(n_owned):
        if kind[i] != KIND_FLUID:
            continue
        ph = phase[i]
        if ph == water_phase:
            p_pore[i] = p[i]
        elif granular[ph] and wet[i] != 0:
            if option == PorePressure.A:
                p_pore[i] = c0 * c0 * (rho_w[i] - rho_w0)
            elif option == PorePressure.C:
                p_pore[i] = rho_w0 / rho0[i] * p[i]
            else:
                k = min(max(int((x[i] - x0) / dx), 0), nb - 1)
                p_pore[i] = rho_w0 * g * max(surface[k] - y[i], 0.0)
        else:
            p_pore[i] = 0.0


@njit(cache=True)
def wet_grains(
    candidates: np.ndarray, pt: ParticleArrays, wk: Workspace, nl: Csr, k: StageConstants
) -> None:
    """Switch grains to wet and start their pore water (SPEC §1.9b wetting rule).

    ``p_pw`` starts as the Shepard average of the neighbouring water pressures, or
    ``(rho_w0/rho_0i) max(p_i, 0)`` with no water neighbour; ``rho_w = rho_w0 + p_pw/c0^2``.
    Pressures from ``wk.p``; sets ``pt.rho_w`` and ``pt.wet`` of the ``candidates``.
    """
    x = pt.x
    y = pt.y
    vol = pt.vol
    rho0 = pt.rho0
    kind = pt.kind
    phase = pt.phase
    rho_w = pt.rho_w
    wet = pt.wet
    p = wk.p
    nstart = nl.start
    nindex = nl.index
    h, water_phase, rho_w0, c0 = k.h, k.water_phase, k.rho_w0, k.c0
    s2 = 4.0 * h * h
    for i in candidates:
        sw = 0.0
        sp = 0.0
        for kk in range(nstart[i], nstart[i + 1]):
            j = nindex[kk]
            if kind[j] != KIND_FLUID or phase[j] != water_phase:
                continue
            r2 = (x[i] - x[j]) ** 2 + (y[i] - y[j]) ** 2
            if r2 >= s2:
                continue
            wv = w(np.sqrt(r2), h) * vol[j]
            sw += wv
            sp += p[j] * wv
        p_pw = sp / sw if sw > 0.0 else rho_w0 / rho0[i] * max(p[i], 0.0)
        rho_w[i] = rho_w0 + p_pw / (c0 * c0)
        wet[i] = 1


@njit(parallel=True, fastmath=True, cache=True)
def pore_field(
    pt: ParticleArrays, wk: Workspace, k: StageConstants, member: np.ndarray, n_owned: int
) -> None:
    """delta-rho_w that the pore-water diffusion D^w smooths, and who takes part (SPEC §1.9b).

    Wet grains: ``rho_w - rho_w0``; water: ``rho - rho0``; ghosts: ``p_pw,s / c0^2``; into
    ``wk.field_w``, with ``member`` set for those that take part.
    """
    rho = pt.rho
    rho0 = pt.rho0
    rho_w = pt.rho_w
    kind = pt.kind
    phase = pt.phase
    wet = pt.wet
    p_pore = wk.p_pore
    field_w = wk.field_w
    water_phase, rho_w0, c0 = k.water_phase, k.rho_w0, k.c0
    for i in prange(n_owned):
        if kind[i] != KIND_FLUID:
            member[i] = 1
            field_w[i] = p_pore[i] / (c0 * c0)
        elif phase[i] == water_phase:
            member[i] = 1
            field_w[i] = rho[i] - rho0[i]
        elif wet[i] != 0:
            member[i] = 1
            field_w[i] = rho_w[i] - rho_w0
        else:
            member[i] = 0
            field_w[i] = 0.0
