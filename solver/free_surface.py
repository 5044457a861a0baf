"""Free-surface detection after Marrone et al. (2010) (SPEC §1.11 steps 1-3).

The neighbour set is that of one shifting step (``member``): ghosts belong to it, so a wall never
looks like a free surface, and in the granular step water does not, so the slide surface does.
Lists are built with a skin and reused, so every pair loop tests ``r_ij < 2h`` itself.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .kernels import dw_over_r
from .renormalisation import guarded_inverse, min_eigenvalue

FREE_SURFACE = 1
LAMBDA_FREE_SURFACE = 0.2
LAMBDA_INTERIOR = 0.75


@njit(inline="always", fastmath=True, cache=True)
def _scan_finds_neighbour(
    x: np.ndarray,
    y: np.ndarray,
    member: np.ndarray,
    nstart: np.ndarray,
    nindex: np.ndarray,
    i: int,
    s2: float,
    nxi: float,
    nyi: float,
    rs: float,
) -> bool:
    """Marrone's scan test: does a neighbour cover the region ahead of i along the normal?

    ``T = r_i + R_s n``; far neighbours (``r_ij >= sqrt(2) R_s``) count inside the disc of radius
    R_s around T, near ones inside the diamond ``|n.(r_j - T)| + |tau.(r_j - T)| < R_s``.
    """
    tx = x[i] + rs * nxi
    ty = y[i] + rs * nyi
    near2 = 2.0 * rs * rs
    for k in range(nstart[i], nstart[i + 1]):
        j = nindex[k]
        if not member[j]:
            continue
        rx = x[i] - x[j]
        ry = y[i] - y[j]
        r2 = rx * rx + ry * ry
        if r2 >= s2:
            continue
        ax = x[j] - tx
        ay = y[j] - ty
        if r2 >= near2:
            if ax * ax + ay * ay < rs * rs:
                return True
        elif abs(nxi * ax + nyi * ay) + abs(nyi * ax - nxi * ay) < rs:
            return True
    return False


@njit(parallel=True, fastmath=True, cache=True)
def detect_free_surface(
    x: np.ndarray,
    y: np.ndarray,
    vol: np.ndarray,
    active: np.ndarray,
    member: np.ndarray,
    nstart: np.ndarray,
    nindex: np.ndarray,
    h: float,
    lambda_free_surface: float = LAMBDA_FREE_SURFACE,
    lambda_interior: float = LAMBDA_INTERIOR,
) -> tuple[np.ndarray, np.ndarray]:
    """Free-surface flag (int8, 1 = free surface) and lambda_i of every active particle.

    ``lambda_i`` is the smaller eigenvalue of ``B_i = sum_j (r_j - r_i) (x) grad_i W_ij V_j``
    over member neighbours (SPEC §1.11 step 1; NaN where not classified). ``lambda <=
    lambda_free_surface`` is free surface, ``> lambda_interior`` interior; in between the normal
    ``n_i = -N(L_i sum_j grad_i W_ij V_j)`` (L_i the guarded inverse of B_i) feeds the scan test
    with ``R_s = 2h/3`` (step 2). Arrays cover every particle (periodic images included, which
    have no list and stay unclassified); ``nstart`` spans the owned ones.
    """
    n_total = x.shape[0]
    flag = np.zeros(n_total, dtype=np.int8)
    lam = np.full(n_total, np.nan)
    s2 = 4.0 * h * h
    rs = 2.0 * h / 3.0
    for i in prange(nstart.shape[0] - 1):
        if not active[i]:
            continue
        b11 = 0.0
        b12 = 0.0
        b22 = 0.0
        gx = 0.0
        gy = 0.0
        for k in range(nstart[i], nstart[i + 1]):
            j = nindex[k]
            if not member[j]:
                continue
            rx = x[i] - x[j]
            ry = y[i] - y[j]
            r2 = rx * rx + ry * ry
            if r2 >= s2:
                continue
            fv = dw_over_r(np.sqrt(r2), h) * vol[j]
            b11 -= rx * rx * fv
            b12 -= rx * ry * fv
            b22 -= ry * ry * fv
            gx += rx * fv
            gy += ry * fv
        li = min_eigenvalue(b11, b12, b22)
        lam[i] = li
        if li <= lambda_free_surface:
            flag[i] = FREE_SURFACE
            continue
        if li > lambda_interior:
            continue
        l11, l12, l22 = guarded_inverse(b11, b12, b22)
        mx = -(l11 * gx + l12 * gy)
        my = -(l12 * gx + l22 * gy)
        norm = math.sqrt(mx * mx + my * my)
        # A vanishing gradient sum means no side is open: there is no direction to scan.
        if norm == 0.0:
            continue
        if not _scan_finds_neighbour(x, y, member, nstart, nindex, i, s2, mx / norm, my / norm, rs):
            flag[i] = FREE_SURFACE
    return flag, lam


@njit(parallel=True, fastmath=True, cache=True)
def free_surface_distance(
    x: np.ndarray,
    y: np.ndarray,
    active: np.ndarray,
    member: np.ndarray,
    flag: np.ndarray,
    nstart: np.ndarray,
    nindex: np.ndarray,
    h: float,
) -> np.ndarray:
    """``l_i``: distance from each active i to the nearest free-surface member within 2h.

    SPEC §1.11 step 3; ``inf`` where none lies within 2h (and for inactive particles).
    """
    out = np.full(x.shape[0], np.inf)
    s2 = 4.0 * h * h
    for i in prange(nstart.shape[0] - 1):
        if not active[i]:
            continue
        best = s2
        found = False
        for k in range(nstart[i], nstart[i + 1]):
            j = nindex[k]
            if not member[j] or flag[j] != FREE_SURFACE:
                continue
            r2 = (x[i] - x[j]) ** 2 + (y[i] - y[j]) ** 2
            if r2 < best:
                best = r2
                found = True
        if found:
            out[i] = np.sqrt(best)
    return out
