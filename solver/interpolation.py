"""Kernel interpolation of particle fields at arbitrary points (Shepard form, SPEC §5.0).

``f(r) = sum_j f_j W(|r - r_j|) V_j / sum_j W(|r - r_j|) V_j`` over a chosen particle subset.
Returned as explicit weights so that a probe can apply the *same* weights to the simulated field
and to an exact field evaluated at the particle positions.
"""

from __future__ import annotations

import numpy as np

from .kernels import w_array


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
