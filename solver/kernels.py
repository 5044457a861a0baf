"""Wendland C2 kernel in 2-D (SPEC §1.3, paper Eq. 5).

``W(r, h) = a_D (1 - q/2)^4 (1 + 2q)`` for ``q = r/h <= 2`` with ``a_D = 7 / (4 pi h^2)``.
The scalar functions are numba-inlined into the pair loops; the array versions serve tests and
Python-level sampling.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

ALPHA_2D = 7.0 / (4.0 * math.pi)


@njit(inline="always", fastmath=True, cache=True)
def w(r: float, h: float) -> float:
    """Kernel value W(r, h) (Eq. 5)."""
    q = r / h
    if q >= 2.0:
        return 0.0
    a = 1.0 - 0.5 * q
    a2 = a * a
    return ALPHA_2D / (h * h) * a2 * a2 * (1.0 + 2.0 * q)


@njit(inline="always", fastmath=True, cache=True)
def dw_over_r(r: float, h: float) -> float:
    """``W'(r)/r`` so that ``grad_i W_ij = dw_over_r * (r_i - r_j)``; finite at r = 0.

    ``W'(r) = -a_D (5 q / h)(1 - q/2)^3``, hence ``W'/r = -5 a_D (1 - q/2)^3 / h^2``.
    """
    q = r / h
    if q >= 2.0:
        return 0.0
    a = 1.0 - 0.5 * q
    return -5.0 * ALPHA_2D / (h * h * h * h) * a * a * a


def w_array(r: np.ndarray, h: float) -> np.ndarray:
    """Vectorised kernel value, for sampling and tests."""
    q = np.asarray(r, dtype=float) / h
    a = np.clip(1.0 - 0.5 * q, 0.0, None)
    return ALPHA_2D / (h * h) * a**4 * (1.0 + 2.0 * q)


def dw_array(r: np.ndarray, h: float) -> np.ndarray:
    """Vectorised radial derivative ``W'(r)``."""
    q = np.asarray(r, dtype=float) / h
    a = np.clip(1.0 - 0.5 * q, 0.0, None)
    return -ALPHA_2D / (h * h) * (5.0 * q / h) * a**3


@njit(inline="always", fastmath=True, cache=True)
def separation(x: np.ndarray, y: np.ndarray, i: int, j: int) -> tuple[float, float, float]:
    """``r_i - r_j`` and its squared length: the first lines of every pair loop.

    Written exactly as the loops wrote them, so the sums keep their floating-point order.
    """
    rx = x[i] - x[j]
    ry = y[i] - y[j]
    return rx, ry, rx * rx + ry * ry
