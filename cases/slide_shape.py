"""Definition-robust shape metrics of a granular slide against a digitised profile.

An NRMSE of a surface profile depends on a normalisation that the paper never states, and most
of it can come from a few points on a steep face, where a millimetre in x is centimetres in y.
The quantities here are lengths and ratios whose meaning does not hang on that choice: where
the front is, how much material lies above the bed, where its centre is and how thick it is.

Both shapes are the region between the bed and the surface, in vertical strips:

* the reference's (a digitised curve) over its own x-range, its front the last digitised point
  (the curves stop at the slide's leading edge, docs/physics.md §5.5a);
* the model's over the same x-range for the area, centroid and thickness, so that the two
  regions are compared over the same strips, and its front the largest x at which the surface
  stands more than ``h_min`` above the bed, over the whole profile (a layer thinner than
  ``h_min``, one grain diameter by default, is not yet the slide).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class SlideShape:
    """The region between the bed and a surface profile."""

    front_x_m: float
    area_m2: float
    centroid_x_m: float
    centroid_y_m: float
    max_thickness_m: float


def _strip_shape(x: FloatArray, bed: FloatArray, top: FloatArray, front_x_m: float) -> SlideShape:
    thick = np.clip(top - bed, 0.0, None)
    area = float(np.trapezoid(thick, x))
    if not area > 0.0:
        return SlideShape(front_x_m, 0.0, math.nan, math.nan, float(thick.max(initial=0.0)))
    return SlideShape(
        front_x_m=front_x_m,
        area_m2=area,
        centroid_x_m=float(np.trapezoid(x * thick, x) / area),
        centroid_y_m=float(np.trapezoid((bed + 0.5 * thick) * thick, x) / area),
        max_thickness_m=float(thick.max()),
    )


def reference_shape(
    ref_x: ArrayLike, ref_y: ArrayLike, bed: Callable[[FloatArray], FloatArray]
) -> SlideShape:
    """The digitised profile's shape over its own x-range; front = its largest x."""
    x, y = np.asarray(ref_x, dtype=float), np.asarray(ref_y, dtype=float)
    order = np.argsort(x, kind="stable")
    x, y = x[order], y[order]
    return _strip_shape(x, bed(x), y, float(x[-1]))


def model_shape(
    x: ArrayLike,
    y: ArrayLike,
    bed: Callable[[FloatArray], FloatArray],
    *,
    h_min: float,
    x_range: tuple[float, float],
) -> SlideShape:
    """The model profile's shape over ``x_range`` (its samples, ends interpolated); its front
    over all samples, the last x where the surface stands more than ``h_min`` above the bed."""
    xs, ys = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    lo, hi = x_range
    if lo < xs[0] or hi > xs[-1]:
        raise ValueError(
            f"model samples cover x in [{xs[0]:.6g}, {xs[-1]:.6g}] but the range is "
            f"[{lo:.6g}, {hi:.6g}]"
        )
    above = np.flatnonzero(ys - bed(xs) > h_min)
    front = float(xs[above[-1]]) if above.size else math.nan
    inside = (xs > lo) & (xs < hi)
    cx = np.concatenate(([lo], xs[inside], [hi]))
    return _strip_shape(cx, bed(cx), np.interp(cx, xs, ys), front)


def shape_errors(model: SlideShape, ref: SlideShape) -> dict[str, float]:
    """Front error (model - reference, negative = the model lags), area ratio (model /
    reference), centroid distance and maximum-thickness error (model - reference)."""
    return {
        "front_err_m": model.front_x_m - ref.front_x_m,
        "area_ratio": model.area_m2 / ref.area_m2 if ref.area_m2 > 0.0 else math.nan,
        "centroid_err_m": math.hypot(
            model.centroid_x_m - ref.centroid_x_m, model.centroid_y_m - ref.centroid_y_m
        ),
        "max_thickness_err_m": model.max_thickness_m - ref.max_thickness_m,
    }
