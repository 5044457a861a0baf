"""Pair term of the continuity equation (paper Eq. 6; SPEC §1.5, erratum E1).

``drho_i/dt = -rho_i sum_j (u_j - u_i) . grad_i W_ij V_j + D_i``; ghosts show the wall velocity.
"""

from __future__ import annotations

from numba import njit


@njit(inline="always", fastmath=True, cache=True)
def divergence_pair(du: float, dv: float, fv: float, rx: float, ry: float) -> float:
    """``(u_j - u_i) . grad_i W_ij V_j`` with ``du = u_j - u_i`` and ``fv = (W'/r) V_j``."""
    return (du * rx + dv * ry) * fv
