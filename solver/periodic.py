"""Periodic boundaries by image particles appended after the owned ones.

At every rebinning the owned positions are wrapped into the box and each particle within the
neighbour-list radius of a periodic side gets an image shifted by the period (corner images
when both directions are periodic). Images carry copies of their origin's fields, refreshed
before each pass that reads them; pair loops then need no periodic logic at all.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange


def wrap(v: np.ndarray, lo: float, hi: float) -> None:
    """Map coordinates into [lo, hi) in place."""
    v[:] = lo + np.mod(v - lo, hi - lo)


def image_sources(
    x: np.ndarray,
    y: np.ndarray,
    bounds: tuple[float, float, float, float],
    periodic: tuple[bool, bool],
    radius: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Origins and shifts (sx, sy) of every image needed within ``radius`` of a periodic side."""
    xmin, xmax, ymin, ymax = bounds
    lx, ly = xmax - xmin, ymax - ymin
    sx_opts = [0.0]
    sy_opts = [0.0]
    if periodic[0]:
        if 2.0 * radius > lx:
            raise ValueError(f"periodic length {lx} m is shorter than two kernel radii")
        sx_opts += [lx, -lx]
    if periodic[1]:
        if 2.0 * radius > ly:
            raise ValueError(f"periodic length {ly} m is shorter than two kernel radii")
        sy_opts += [ly, -ly]
    origins, shx, shy = [], [], []
    for sx in sx_opts:
        near_x = (
            np.ones(len(x), bool)
            if sx == 0.0
            else (x < xmin + radius if sx > 0.0 else x >= xmax - radius)
        )
        for sy in sy_opts:
            if sx == 0.0 and sy == 0.0:
                continue
            near_y = (
                np.ones(len(y), bool)
                if sy == 0.0
                else (y < ymin + radius if sy > 0.0 else y >= ymax - radius)
            )
            idx = np.flatnonzero(near_x & near_y)
            origins.append(idx)
            shx.append(np.full(len(idx), sx))
            shy.append(np.full(len(idx), sy))
    if not origins:
        return np.zeros(0, np.int64), np.zeros(0), np.zeros(0)
    return np.concatenate(origins), np.concatenate(shx), np.concatenate(shy)


@njit(parallel=True, cache=True)
def refresh_positions(
    x: np.ndarray, y: np.ndarray, origin: np.ndarray, sx: np.ndarray, sy: np.ndarray, n_owned: int
) -> None:
    """Images sit at their origin plus the period shift."""
    for k in prange(origin.shape[0]):
        x[n_owned + k] = x[origin[k]] + sx[k]
        y[n_owned + k] = y[origin[k]] + sy[k]


@njit(parallel=True, cache=True)
def refresh_field(a: np.ndarray, origin: np.ndarray, n_owned: int) -> None:
    """Images take their origin's value of one field."""
    for k in prange(origin.shape[0]):
        a[n_owned + k] = a[origin[k]]
