"""Kernel interpolation of particle fields at arbitrary points (Shepard form, SPEC §5.0).

``f(r) = sum_j f_j W(|r - r_j|) V_j / sum_j W(|r - r_j|) V_j`` over a chosen particle subset.
Returned as explicit weights so that a probe can apply the *same* weights to the simulated field
and to an exact field evaluated at the particle positions.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .kernels import w, w_array


def shepard_weights(
    points: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    vol: np.ndarray,
    h: float,
    mask: np.ndarray | None = None,
) -> list[tuple[np.ndarray, np.ndarray]]:
    """For each point, the indices of the particles within 2h and their normalised weights.

    A point with no particle in reach gets empty arrays (its interpolated value is NaN).
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    sel = np.arange(len(x)) if mask is None else np.flatnonzero(mask)
    xs, ys, vs = x[sel], y[sel], vol[sel]
    out = []
    for px, py in pts:
        r = np.hypot(xs - px, ys - py)
        near = np.flatnonzero(r < 2.0 * h)
        wv = w_array(r[near], h) * vs[near]
        total = wv.sum()
        out.append((sel[near], wv / total if total > 0.0 else wv))
    return out


def apply_weights(weights: list[tuple[np.ndarray, np.ndarray]], field: np.ndarray) -> np.ndarray:
    """Interpolated values of ``field`` at the points the weights were built for."""
    return np.array([float(np.dot(wv, field[idx])) if len(idx) else np.nan for idx, wv in weights])


def surface_height(
    x_gauge: float,
    x: np.ndarray,
    y: np.ndarray,
    vol: np.ndarray,
    h: float,
    y_lo: float,
    y_hi: float,
    resolution: float,
) -> float:
    """Highest y on the vertical line ``x = x_gauge`` where the kernel sum ``sum W V`` is 1/2.

    ``sum_j W(|(x, y) - r_j|) V_j`` is about 1 inside a fluid and 1/2 on its free surface
    (SPEC §5.0); it is sampled every ``resolution`` between ``y_lo`` and ``y_hi`` and the last
    downward crossing of 1/2 is located by linear interpolation. NaN when there is none.
    """
    near = np.flatnonzero(np.abs(x - x_gauge) < 2.0 * h)
    ys = np.arange(y_lo, y_hi + 0.5 * resolution, resolution)
    if len(near) == 0:
        return float("nan")
    order = np.argsort(y[near])
    idx = near[order]
    return _highest_half_crossing(
        np.ascontiguousarray(x[idx]),
        np.ascontiguousarray(y[idx]),
        np.ascontiguousarray(vol[idx]),
        x_gauge,
        h,
        ys,
        resolution,
    )


@njit(cache=True)
def _highest_half_crossing(
    x: np.ndarray,
    y: np.ndarray,
    vol: np.ndarray,
    x_gauge: float,
    h: float,
    ys: np.ndarray,
    resolution: float,
) -> float:
    """The top-down scan of :func:`surface_height` over particles sorted by y: each sample sums
    only the particles within 2h of it in y (a window that slides down with the samples), and
    the scan stops at the first downward crossing of 1/2 from the top, which is the last one.
    A probe sampled at every output time (a wave gauge) cost as much as a fifth of a small
    scene's run as the dense samples x particles matrix this replaces."""
    support = 2.0 * h
    n = x.shape[0]
    hi = n  # particles [lo, hi) lie within 2h of the current sample in y
    lo = n
    c_above = 0.0
    for k in range(ys.shape[0] - 1, -1, -1):
        yk = ys[k]
        while hi > 0 and y[hi - 1] >= yk + support:
            hi -= 1
        lo = min(lo, hi)
        while lo > 0 and y[lo - 1] > yk - support:
            lo -= 1
        c = 0.0
        for j in range(lo, hi):
            c += w(np.hypot(x[j] - x_gauge, y[j] - yk), h) * vol[j]
        if k < ys.shape[0] - 1 and c >= 0.5 and c_above < 0.5:
            return yk + (c - 0.5) / (c - c_above) * resolution
        c_above = c
    return np.nan
