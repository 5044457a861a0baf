"""Renormalisation matrix L_i (paper Eqs. 12, 23; SPEC §1.5).

``L_i = [sum_j (r_j - r_i) (x) grad_i W_ij V_j]^-1``; where the smaller eigenvalue of the
bracket is below ``LAMBDA_GUARD`` (isolated or splash particles) L_i = I.
"""

from __future__ import annotations

import numpy as np
from numba import njit

LAMBDA_GUARD = 0.1


@njit(inline="always", fastmath=True, cache=True)
def min_eigenvalue(b11: float, b12: float, b22: float) -> float:
    """Smaller eigenvalue of the symmetric 2x2 matrix [[b11, b12], [b12, b22]]."""
    half_tr = 0.5 * (b11 + b22)
    d = 0.5 * (b11 - b22)
    return half_tr - np.sqrt(d * d + b12 * b12)


@njit(inline="always", fastmath=True, cache=True)
def guarded_inverse(b11: float, b12: float, b22: float) -> tuple[float, float, float]:
    """(L11, L12, L22) of the inverse, or the identity when lambda_min < LAMBDA_GUARD."""
    if min_eigenvalue(b11, b12, b22) < LAMBDA_GUARD:
        return 1.0, 0.0, 1.0
    det = b11 * b22 - b12 * b12
    return b22 / det, -b12 / det, b11 / det
