"""Error metrics shared by the benchmark cases and verification problems.

Profile metrics follow SPEC §5.0 (RMSE over the reference points only, three normalisations, a
curve distance for folded fronts); the probe time-series metrics follow SPEC §5.1 (mean/max error
over a window, settling time, drift); error norms and observed orders follow docs/physics.md §6.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from solver.simulation import RunSummary

FloatArray = NDArray[np.float64]
ProfileModel = Callable[[FloatArray], ArrayLike] | tuple[ArrayLike, ArrayLike]


@dataclass(frozen=True)
class ProfileErrors:
    """Agreement of a model profile with one reference profile (docs/physics.md §5.0)."""

    rmse_m: float
    nrmse_range: float
    nrmse_max: float
    curve_dist_m: float
    n_points: int


@dataclass(frozen=True)
class OrderEstimate:
    """Observed convergence order (SPEC §6): global least-squares fit and consecutive pairs."""

    order: float
    pairwise: tuple[float, ...]


@dataclass(frozen=True)
class RelativeErrorStats:
    """Mean and maximum of |value - ref| / |ref| over a time window (docs/physics.md §5.1)."""

    mean: float
    max: float


@dataclass(frozen=True)
class ErrorNorms:
    """L1, L2 and L-infinity error norms, absolute and relative to max|exact| (SPEC §6)."""

    l1: float
    l2: float
    linf: float
    l1_rel: float
    l2_rel: float
    linf_rel: float


def _vector(name: str, values: ArrayLike) -> FloatArray:
    arr = np.asarray(values, dtype=np.float64)
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D array, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = np.flatnonzero(~np.isfinite(arr))
        raise ValueError(f"{name} contains non-finite values at indices {bad.tolist()}")
    return arr


def _pair(
    a: ArrayLike, b: ArrayLike, names: tuple[str, str] = ("model", "ref")
) -> tuple[FloatArray, FloatArray]:
    first, second = _vector(names[0], a), _vector(names[1], b)
    if first.shape != second.shape:
        raise ValueError(
            f"{names[0]} and {names[1]} differ in length: {first.size} vs {second.size}"
        )
    return first, second


def rmse(model: ArrayLike, ref: ArrayLike) -> float:
    """Root-mean-square difference of paired samples (SPEC §5.0), in the units of the data."""
    m, r = _pair(model, ref)
    return float(np.sqrt(np.mean((m - r) ** 2)))


def nrmse_range(model: ArrayLike, ref: ArrayLike) -> float:
    """RMSE / (max ref - min ref), the primary normalisation of docs/physics.md §5.0."""
    m, r = _pair(model, ref)
    span = float(np.max(r) - np.min(r))
    if span == 0.0:
        raise ValueError("ref has zero range; NRMSE_range is undefined")
    return rmse(m, r) / span


def nrmse_max(model: ArrayLike, ref: ArrayLike) -> float:
    """RMSE / max|ref|, the alternative normalisation of docs/physics.md §5.0."""
    m, r = _pair(model, ref)
    peak = float(np.max(np.abs(r)))
    if peak == 0.0:
        raise ValueError("ref is identically zero; NRMSE_max is undefined")
    return rmse(m, r) / peak


def duplicate_mask(x: ArrayLike, y: ArrayLike) -> NDArray[np.bool_]:
    """True for every (x, y) row that exactly repeats an earlier row (docs/physics.md §5.0).

    SPEC §5.0 removes duplicates before the RMSE. Only exact repeats count: points that share x
    but differ in y (vertical faces, folds) are data.
    """
    frame = pd.DataFrame(
        {"x": np.asarray(x, dtype=np.float64), "y": np.asarray(y, dtype=np.float64)}
    )
    return frame.duplicated(keep="first").to_numpy()


def curve_distance(ref_points: ArrayLike, model_polyline: ArrayLike) -> float:
    """Mean distance from each reference point to the nearest point of a polyline (SPEC §5.0).

    Distances are to the segments, not to the vertices, so a coarsely sampled model curve is not
    penalised for where its vertices happen to fall. Used where a reference front folds and y(x)
    is not single-valued.
    """
    pts = np.asarray(ref_points, dtype=np.float64)
    poly = np.asarray(model_polyline, dtype=np.float64)
    for name, arr, least in (("ref_points", pts, 1), ("model_polyline", poly, 2)):
        if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] < least:
            raise ValueError(f"{name} must have shape (N, 2) with N >= {least}, got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} contains non-finite coordinates")
    a = poly[:-1]
    seg = poly[1:] - a
    seg_len2 = np.einsum("ij,ij->i", seg, seg)
    rel = pts[:, None, :] - a[None, :, :]
    # Zero-length segments (repeated vertices) reduce to their start point instead of dividing by 0.
    safe_len2 = np.where(seg_len2 > 0.0, seg_len2, 1.0)
    s = np.clip(np.einsum("pij,ij->pi", rel, seg) / safe_len2, 0.0, 1.0)
    s = np.where(seg_len2 > 0.0, s, 0.0)
    gap = rel - s[:, :, None] * seg[None, :, :]
    dist = np.sqrt(np.min(np.einsum("pij,pij->pi", gap, gap), axis=1))
    return float(np.mean(dist))


def _single_valued_samples(samples: tuple[ArrayLike, ArrayLike]) -> tuple[FloatArray, FloatArray]:
    xs = _vector("model x samples", samples[0])
    ys = _vector("model y samples", samples[1])
    if xs.shape != ys.shape:
        raise ValueError(f"model x and y samples differ in length: {xs.size} vs {ys.size}")
    order = np.argsort(xs, kind="stable")
    xs, ys = xs[order], ys[order]
    if xs.size < 2 or np.any(np.diff(xs) <= 0.0):
        raise ValueError(
            "model samples must hold at least 2 points with distinct x (y(x) single-valued)"
        )
    return xs, ys


def profile_errors(
    model: ProfileModel,
    ref_x: ArrayLike,
    ref_y: ArrayLike,
    *,
    curve_samples: int = 401,
) -> ProfileErrors:
    """Compare a model surface profile with a reference profile (docs/physics.md §5.0, §5.5a).

    ``model`` is either a vectorised callable Y(x) or a pair of sample arrays (x, y) that is
    linearly interpolated; samples must cover the reference x-range because extrapolating a
    profile would invent data. Exact duplicate reference points are dropped; everything is
    evaluated only over the reference's own x-range, since the digitised profiles stop above the
    bed and do not conserve area (§5.5a). ``curve_samples`` sets how finely a callable is sampled to
    build the polyline for the curve distance; sample pairs use their own vertices.
    """
    rx = _vector("ref_x", ref_x)
    ry = _vector("ref_y", ref_y)
    if rx.shape != ry.shape:
        raise ValueError(f"ref_x and ref_y differ in length: {rx.size} vs {ry.size}")
    keep = ~duplicate_mask(rx, ry)
    rx, ry = rx[keep], ry[keep]
    order = np.argsort(rx, kind="stable")
    rx, ry = rx[order], ry[order]
    lo, hi = float(rx[0]), float(rx[-1])

    if callable(model):
        if curve_samples < 2:
            raise ValueError(f"curve_samples must be >= 2, got {curve_samples}")
        y_at_ref = _vector("model(ref_x)", model(rx))
        cx = np.linspace(lo, hi, curve_samples)
        cy = _vector("model(curve x)", model(cx))
        if y_at_ref.shape != rx.shape or cy.shape != cx.shape:
            raise ValueError("the model callable must return one y per x")
    else:
        xs, ys = _single_valued_samples(model)
        if lo < xs[0] or hi > xs[-1]:
            raise ValueError(
                f"model samples cover x in [{xs[0]:.6g}, {xs[-1]:.6g}] but the reference spans "
                f"[{lo:.6g}, {hi:.6g}]"
            )
        y_at_ref = np.interp(rx, xs, ys)
        inside = (xs > lo) & (xs < hi)
        cx = np.concatenate(([lo], xs[inside], [hi]))
        cy = np.interp(cx, xs, ys)

    return ProfileErrors(
        rmse_m=rmse(y_at_ref, ry),
        nrmse_range=nrmse_range(y_at_ref, ry),
        nrmse_max=nrmse_max(y_at_ref, ry),
        curve_dist_m=curve_distance(np.column_stack((rx, ry)), np.column_stack((cx, cy))),
        n_points=int(rx.size),
    )


def observed_order(dx: ArrayLike, err: ArrayLike) -> OrderEstimate:
    """Observed order p of err ~ C dx^p (docs/physics.md §6 convergence protocol).

    ``order`` is the least-squares slope of log(err) against log(dx) over all resolutions;
    ``pairwise[k]`` = log(err_k / err_{k+1}) / log(dx_k / dx_{k+1}) in the order given, which
    shows where the error saturates.
    """
    h = np.asarray(dx, dtype=np.float64)
    e = np.asarray(err, dtype=np.float64)
    if h.ndim != 1 or h.shape != e.shape or h.size < 2:
        raise ValueError(
            f"dx and err must be 1-D of equal length >= 2, got {h.shape} and {e.shape}"
        )
    for name, arr in (("dx", h), ("err", e)):
        bad = np.flatnonzero(~(np.isfinite(arr) & (arr > 0.0)))
        if bad.size:
            raise ValueError(
                f"{name} must be finite and > 0 to take logarithms; bad entries at indices "
                f"{bad.tolist()}: {arr[bad].tolist()}"
            )
    if np.unique(h).size != h.size:
        raise ValueError(f"dx values must be distinct, got {h.tolist()}")
    log_h, log_e = np.log(h), np.log(e)
    slope = np.polyfit(log_h, log_e, 1)[0]
    pairwise = np.diff(log_e) / np.diff(log_h)
    return OrderEstimate(order=float(slope), pairwise=tuple(float(p) for p in pairwise))


@dataclass(frozen=True)
class RichardsonEstimate:
    """Three-grid estimate of a quantity of interest that has no exact value.

    ``order`` p from the successive differences, ``converged`` the Richardson extrapolation
    q_3 + (q_3 - q_2) / (r^p - 1), ``error_band`` |converged - q_3| (the discretisation error
    left in the finest value); ``monotone`` is False when the differences change sign, and
    then the other fields are NaN: the values are not in the asymptotic range. Differences that
    grow (order <= 0) give the order but no converged value or band.
    """

    order: float
    converged: float
    error_band: float
    differences: tuple[float, float]
    monotone: bool


def richardson(dx: ArrayLike, values: ArrayLike) -> RichardsonEstimate:
    """Observed order and converged value from three resolutions with a constant ratio.

    ``dx`` coarse to fine (dx_1 / dx_2 = dx_2 / dx_3 = r > 1), ``values`` the quantity at each.
    """
    h = np.asarray(dx, dtype=np.float64)
    q = np.asarray(values, dtype=np.float64)
    if h.shape != (3,) or q.shape != (3,) or not np.all(np.isfinite(q)):
        raise ValueError(f"richardson needs three finite values at three dx, got {q} at {h}")
    r = h[0] / h[1]
    if not (r > 1.0 and math.isclose(h[1] / h[2], r, rel_tol=1e-6)):
        raise ValueError(f"dx must shrink by a constant ratio, got {h.tolist()}")
    d1, d2 = float(q[0] - q[1]), float(q[1] - q[2])
    if d1 == 0.0 or d2 == 0.0 or d1 * d2 < 0.0:
        return RichardsonEstimate(math.nan, math.nan, math.nan, (d1, d2), False)
    p = math.log(abs(d1 / d2)) / math.log(r)
    if p <= 0.0:
        return RichardsonEstimate(p, math.nan, math.nan, (d1, d2), True)
    converged = float(q[2]) - d2 / (r**p - 1.0)
    return RichardsonEstimate(p, converged, abs(converged - float(q[2])), (d1, d2), True)


def _series(
    t: ArrayLike, value: ArrayLike, ref: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Validate a probe series; NaN values are kept so a failed probe shows up in the result."""
    times = _vector("t", t)
    if np.any(np.diff(times) <= 0.0):
        raise ValueError("t must be strictly increasing")
    vals = np.asarray(value, dtype=np.float64)
    if vals.shape != times.shape:
        raise ValueError(f"value must match t in shape: {vals.shape} vs {times.shape}")
    refs = np.broadcast_to(np.asarray(ref, dtype=np.float64), times.shape)
    if not np.all(np.isfinite(refs)):
        raise ValueError("ref must be finite")
    return times, vals, refs


def _window(times: FloatArray, t_window: tuple[float, float], least: int) -> NDArray[np.bool_]:
    t0, t1 = t_window
    inside = (times >= t0) & (times <= t1)
    if np.count_nonzero(inside) < least:
        raise ValueError(f"fewer than {least} samples in the time window [{t0}, {t1}]")
    return inside


def relative_error_stats(
    t: ArrayLike, value: ArrayLike, ref: ArrayLike, t_window: tuple[float, float]
) -> RelativeErrorStats:
    """Mean and max of |value - ref| / |ref| for samples with t in the closed window (SPEC §5.1).

    ``ref`` is a scalar or one reference per sample. NaN values make both statistics NaN.
    """
    times, vals, refs = _series(t, value, ref)
    inside = _window(times, t_window, least=1)
    r = refs[inside]
    if np.any(r == 0.0):
        raise ValueError("ref is zero inside the window; the relative error is undefined")
    rel = np.abs(vals[inside] - r) / np.abs(r)
    return RelativeErrorStats(mean=float(np.mean(rel)), max=float(np.max(rel)))


def settle_time(t: ArrayLike, value: ArrayLike, ref: ArrayLike, rel_tol: float) -> float:
    """First sample time from which |value - ref| < rel_tol |ref| holds for every later sample.

    SPEC §5.1 settling time. Returns NaN if the last sample is outside the tolerance (the series
    never settles); a NaN value counts as outside.
    """
    if not rel_tol > 0.0:
        raise ValueError(f"rel_tol must be > 0, got {rel_tol}")
    times, vals, refs = _series(t, value, ref)
    within = np.abs(vals - refs) < rel_tol * np.abs(refs)
    if not within[-1]:
        return float("nan")
    outside = np.flatnonzero(~within)
    first = int(outside[-1]) + 1 if outside.size else 0
    return float(times[first])


def drift_rate(
    t: ArrayLike, value: ArrayLike, ref: ArrayLike, t_window: tuple[float, float]
) -> float:
    """Least-squares slope of (value - ref) over the window, in value units per s (SPEC §5.1)."""
    times, vals, refs = _series(t, value, ref)
    inside = _window(times, t_window, least=2)
    tw = times[inside]
    ew = vals[inside] - refs[inside]
    tc = tw - np.mean(tw)
    return float(np.sum(tc * (ew - np.mean(ew))) / np.sum(tc * tc))


def error_norms(
    numerical: ArrayLike, exact: ArrayLike, weights: ArrayLike | None = None
) -> ErrorNorms:
    """L1, L2, L-infinity norms of numerical - exact (docs/physics.md §6), optionally weighted.

    L1 and L2 are weighted means (sum w|e| / sum w and sqrt(sum w e^2 / sum w)), so they do not grow
    with the domain size or particle count and, unweighted, L2 equals the RMSE. Weights are, e.g.,
    particle volumes; a zero weight removes a point from all three norms. The relative norms
    divide by max|exact|; they are NaN when exact is identically zero (e.g. a velocity at rest),
    where only the absolute norms mean anything.
    """
    num, ex = _pair(numerical, exact, ("numerical", "exact"))
    if weights is None:
        w = np.ones_like(ex)
    else:
        w = _vector("weights", weights)
        if w.shape != ex.shape:
            raise ValueError(f"weights must match exact in length: {w.size} vs {ex.size}")
        if np.any(w < 0.0) or not np.sum(w) > 0.0:
            raise ValueError("weights must be non-negative with a positive sum")
    err = np.abs(num - ex)
    l1 = float(np.sum(w * err) / np.sum(w))
    l2 = float(np.sqrt(np.sum(w * err**2) / np.sum(w)))
    linf = float(np.max(err[w > 0.0]))
    scale = float(np.max(np.abs(ex[w > 0.0])))
    inv = 1.0 / scale if scale > 0.0 else float("nan")
    return ErrorNorms(
        l1=l1, l2=l2, linf=linf, l1_rel=l1 * inv, l2_rel=l2 * inv, linf_rel=linf * inv
    )


def probe_window_metrics(
    frame: pd.DataFrame,
    names: Sequence[str],
    window: tuple[float, float],
    *,
    settle_tolerance: float | None = None,
    stopped: bool = False,
) -> dict[str, float]:
    """The pressure-probe metrics (docs/physics.md §5.1) of a probe table with ``p_<name>_pa`` and
    ``p_ref_<name>_pa`` columns: ``p_relerr_mean_/max_<name>``, ``p_drift_pa_s_<name>``,
    ``p_mean_/p_ref_mean_<name>_pa`` over ``window``, and ``settle_time_<name>`` when a
    tolerance is given (NaN for a ``stopped`` run, which never settled)."""
    t = frame["t_s"].to_numpy()
    in_window = (t >= window[0]) & (t <= window[1])
    out: dict[str, float] = {}
    for name in names:
        p = frame[f"p_{name}_pa"].to_numpy()
        ref = frame[f"p_ref_{name}_pa"].to_numpy()
        if np.count_nonzero(in_window) >= 2:
            stats = relative_error_stats(t, p, ref, window)
            out[f"p_relerr_mean_{name}"] = stats.mean
            out[f"p_relerr_max_{name}"] = stats.max
            out[f"p_drift_pa_s_{name}"] = drift_rate(t, p, ref, window)
            out[f"p_mean_{name}_pa"] = float(np.mean(p[in_window]))
            out[f"p_ref_mean_{name}_pa"] = float(np.mean(ref[in_window]))
        if settle_tolerance is not None:
            out[f"settle_time_{name}"] = (
                math.nan if stopped else settle_time(t, p, ref, settle_tolerance)
            )
    return out


def run_health_metrics(
    summary: RunSummary, dx: float
) -> tuple[dict[str, float], pd.DataFrame | None]:
    """Conservation and wall metrics of any run, and its diagnostics table (SPEC §4.4)."""
    out: dict[str, float] = {
        "n_wall_penetrations": float(summary.n_penetrated),
        "n_deactivated": float(summary.n_deactivated),
        "min_wall_distance_dx": summary.min_wall_distance / dx,
    }
    if not summary.history:
        return out, None
    h0, h1 = summary.history[0], summary.history[-1]
    out["mass_rel_change"] = (h1["mass_kg_m"] - h0["mass_kg_m"]) / h0["mass_kg_m"]
    out["max_density_deviation"] = max(h["max_density_deviation"] for h in summary.history)
    return out, pd.DataFrame(summary.history)
