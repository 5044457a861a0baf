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


@njit(inline="always", fastmath=True, cache=True)
def add_moment(
    b11: float, b12: float, b22: float, rx: float, ry: float, fv: float
) -> tuple[float, float, float]:
    """One pair's term of ``B_i = sum_j (r_j - r_i) (x) grad_i W_ij V_j`` (Eqs. 12, 23).

    ``(rx, ry) = r_i - r_j`` and ``fv = W'/r V_j``, so the term is ``-r r^T fv``; shared by
    every pass that builds L_i, in the order the passes summed it.
    """
    return b11 - rx * rx * fv, b12 - rx * ry * fv, b22 - ry * ry * fv
