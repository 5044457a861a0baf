"""Equation of state (SPEC §1.4, paper Eqs. 18-19 with errata E2-E4).

``p = (rho0 c0^2 / gamma) ((rho / rho0)^gamma - 1)``; the default gamma = 1 is the linear law
``p = c0^2 (rho - rho0)`` that makes ``delta rho = p / c0^2`` exact for particles and ghosts.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .particles import KIND_FLUID


@njit(inline="always", fastmath=True, cache=True)
def pressure(rho: float, rho0: float, c0: float, gamma: float) -> float:
    """Pressure of one particle (Eq. 18, E2/E3: B = rho0 c0^2 / gamma)."""
    if gamma == 1.0:
        return c0 * c0 * (rho - rho0)
    return rho0 * c0 * c0 / gamma * ((rho / rho0) ** gamma - 1.0)


def pressure_array(rho: np.ndarray, rho0: np.ndarray, c0: float, gamma: float) -> np.ndarray:
    """Vectorised pressure, for sampling outside the time loop."""
    if gamma == 1.0:
        return c0 * c0 * (rho - rho0)
    return rho0 * c0 * c0 / gamma * ((rho / rho0) ** gamma - 1.0)


@njit(parallel=True, fastmath=True, cache=True)
def update_pressure_and_volume(
    rho: np.ndarray,
    rho0: np.ndarray,
    mass: np.ndarray,
    kind: np.ndarray,
    c0: float,
    gamma: float,
    p: np.ndarray,
    vol: np.ndarray,
    n_owned: int,
) -> None:
    """Pressure and volume m/rho of every fluid particle; ghosts keep theirs."""
    for i in prange(n_owned):
        if kind[i] == KIND_FLUID:
            p[i] = pressure(rho[i], rho0[i], c0, gamma)
            vol[i] = mass[i] / rho[i]
