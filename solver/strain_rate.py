"""Renormalised strain rate and shear rate (paper Eqs. 21-22; SPEC §1.7, erratum E5).

``E_i = 1/2 sum_j [(u_j - u_i) (x) L_i grad_i W_ij + L_i grad_i W_ij (x) (u_j - u_i)] V_j``.
With ``T = sum_j (u_j - u_i) (x) grad_i W_ij V_j`` and L symmetric, the velocity gradient is
``A = T L`` and ``E = (A + A^T)/2``, exact for a linear velocity field. ``gamma_dot =
sqrt(2 E:E)``, which is |du/dy| in simple shear.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(inline="always", fastmath=True, cache=True)
def shear_rate(
    t11: float,
    t12: float,
    t21: float,
    t22: float,
    l11: float,
    l12: float,
    l22: float,
) -> float:
    """``sqrt(2 E:E)`` with ``E = sym(T L)`` (Eqs. 21-22); ``t_ab = sum du_a (grad W)_b V``."""
    a11 = t11 * l11 + t12 * l12
    a12 = t11 * l12 + t12 * l22
    a21 = t21 * l11 + t22 * l12
    a22 = t21 * l12 + t22 * l22
    e12 = 0.5 * (a12 + a21)
    return np.sqrt(2.0 * (a11 * a11 + a22 * a22 + 2.0 * e12 * e12))
