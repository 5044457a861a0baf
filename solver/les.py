"""delta-LES eddy viscosity (paper Eq. 20; SPEC §1.7): ``mu_t = rho (C_s l)^2 gamma_dot``."""

from __future__ import annotations

from numba import njit


@njit(inline="always", fastmath=True, cache=True)
def eddy_viscosity(rho: float, gdot: float, cs_l_squared: float) -> float:
    """``rho (C_s l)^2 gamma_dot`` with ``cs_l_squared = (C_s l)^2``, l = 2h (Eq. 20)."""
    return rho * cs_l_squared * gdot
