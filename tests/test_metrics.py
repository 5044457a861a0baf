"""Tests of cases.metrics against hand-computed values (docs/physics.md §5.0, §5.1, §6)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cases.metrics import (
    curve_distance,
    drift_rate,
    duplicate_mask,
    error_norms,
    nrmse_max,
    nrmse_range,
    observed_order,
    profile_errors,
    relative_error_stats,
    rmse,
    settle_time,
)

# Differences 1, 0, -2 -> RMSE sqrt(5/3); the range is 8 but max|ref| comes from the negative end.
MODEL = [-4.0, 0.0, 1.0]
REF = [-5.0, 0.0, 3.0]


def test_rmse_and_normalisations_by_hand() -> None:
    expected = math.sqrt(5.0 / 3.0)
    assert rmse(MODEL, REF) == pytest.approx(expected, rel=1e-15)
    assert nrmse_range(MODEL, REF) == pytest.approx(expected / 8.0, rel=1e-15)
    assert nrmse_max(MODEL, REF) == pytest.approx(expected / 5.0, rel=1e-15)


@pytest.mark.parametrize("func", [rmse, nrmse_range, nrmse_max])
def test_rmse_family_rejects_bad_input(func) -> None:
    with pytest.raises(ValueError, match="differ in length"):
        func([1.0, 2.0], [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="non-finite"):
        func([1.0, np.nan], [1.0, 2.0])


def test_normalisations_reject_degenerate_reference() -> None:
    with pytest.raises(ValueError, match="zero range"):
        nrmse_range([1.0, 2.0], [3.0, 3.0])
    with pytest.raises(ValueError, match="identically zero"):
        nrmse_max([1.0, 2.0], [0.0, 0.0])


def test_duplicate_mask_flags_only_exact_repeats() -> None:
    x = [0.0, 1.0, 1.0, 1.0, 0.0]
    y = [0.0, 2.0, 3.0, 2.0, 0.0]
    assert duplicate_mask(x, y).tolist() == [False, False, False, True, True]


def test_curve_distance_measures_to_segments_not_vertices() -> None:
    # (5, 3) is 3 from the segment interior but sqrt(34) from either vertex; (13, 4) lies past
    # the end, so its nearest point is the end vertex at distance 5.
    polyline = [(0.0, 0.0), (10.0, 0.0)]
    assert curve_distance([(5.0, 3.0), (13.0, 4.0)], polyline) == pytest.approx(4.0, rel=1e-15)


def test_curve_distance_picks_nearest_segment_of_a_bent_line() -> None:
    polyline = [(0.0, 0.0), (2.0, 0.0), (2.0, 2.0)]
    points = [(1.0, 0.5), (3.0, 1.0), (2.0, 3.0)]
    # 0.5 to the first segment, 1 to the second, 1 to the end vertex.
    assert curve_distance(points, polyline) == pytest.approx(2.5 / 3.0, rel=1e-15)


def test_curve_distance_tolerates_repeated_vertex() -> None:
    polyline = [(0.0, 0.0), (0.0, 0.0), (4.0, 0.0)]
    assert curve_distance([(2.0, 1.0)], polyline) == pytest.approx(1.0, rel=1e-15)


def test_curve_distance_rejects_single_vertex() -> None:
    with pytest.raises(ValueError, match="model_polyline"):
        curve_distance([(0.0, 0.0)], [(1.0, 1.0)])


# Reference on y = 2x at x = 0..4 (given unsorted, with one exact duplicate); model y = 2x + 0.05.
REF_X = np.array([3.0, 0.0, 1.0, 4.0, 2.0, 1.0])
REF_Y = 2.0 * REF_X
OFFSET = 0.05
# Perpendicular distance to the model line is c/sqrt(5), with its foot 2c/5 to the left in x.
# At x = 0 that foot lies outside the reference range, so the clipped curve's end (0, c) is
# nearest instead, at distance c.
EXPECTED_CURVE = (4.0 * OFFSET / math.sqrt(5.0) + OFFSET) / 5.0


def _check_offset_line(result) -> None:
    assert result.n_points == 5
    assert result.rmse_m == pytest.approx(OFFSET, rel=1e-12)
    assert result.nrmse_range == pytest.approx(OFFSET / 8.0, rel=1e-12)
    assert result.nrmse_max == pytest.approx(OFFSET / 8.0, rel=1e-12)
    assert result.curve_dist_m == pytest.approx(EXPECTED_CURVE, rel=1e-9)


def test_profile_errors_with_callable_model() -> None:
    _check_offset_line(profile_errors(lambda x: 2.0 * x + OFFSET, REF_X, REF_Y))


def test_profile_errors_with_sampled_model() -> None:
    xs = np.array([5.0, -1.0, 2.5])
    _check_offset_line(profile_errors((xs, 2.0 * xs + OFFSET), REF_X, REF_Y))


def test_profile_errors_interpolates_samples_between_vertices() -> None:
    # Tent through (0, 0), (1, 1), (2, 0): its interpolant is 0.5 at x = 0.5 and 1.5, where the
    # reference is 0, and matches the reference at x = 1.
    samples = ([0.0, 1.0, 2.0], [0.0, 1.0, 0.0])
    result = profile_errors(samples, [0.5, 1.0, 1.5], [0.0, 1.0, 0.0])
    assert result.rmse_m == pytest.approx(math.sqrt(0.5 / 3.0), rel=1e-12)


def test_profile_errors_refuses_to_extrapolate_samples() -> None:
    with pytest.raises(ValueError, match="reference spans"):
        profile_errors(([0.5, 4.0], [1.0, 8.0]), REF_X, REF_Y)


def test_profile_errors_rejects_multivalued_samples() -> None:
    with pytest.raises(ValueError, match="single-valued"):
        profile_errors(([0.0, 2.0, 2.0, 4.0], [0.0, 4.0, 5.0, 8.0]), REF_X, REF_Y)


def test_observed_order_recovers_power_law() -> None:
    dx = np.array([0.08, 0.04, 0.02, 0.01])
    result = observed_order(dx, 3.0 * dx**2)
    assert result.order == pytest.approx(2.0, abs=1e-12)
    assert result.pairwise == pytest.approx((2.0, 2.0, 2.0), abs=1e-12)


def test_observed_order_fit_differs_from_pairs_when_order_changes() -> None:
    # log2 coordinates: x = 2, 1, 0 and y = 3, 1, 0 -> pairs 2 and 1, least-squares slope 3/2.
    result = observed_order([0.4, 0.2, 0.1], [4e-2, 1e-2, 5e-3])
    assert result.pairwise == pytest.approx((2.0, 1.0), rel=1e-12)
    assert result.order == pytest.approx(1.5, rel=1e-12)


@pytest.mark.parametrize(
    ("dx", "err", "message"),
    [
        ([0.2, 0.1], [1e-3, 0.0], r"err must be finite and > 0.*indices \[1\]"),
        ([0.2, 0.1], [np.nan, 1e-3], r"err must be finite and > 0.*indices \[0\]"),
        ([0.2, -0.1], [1e-2, 1e-3], r"dx must be finite and > 0"),
        ([0.2, 0.2], [1e-2, 1e-3], "distinct"),
        ([0.2], [1e-2], "length >= 2"),
        ([0.2, 0.1], [1e-2, 1e-3, 1e-4], "equal length"),
    ],
)
def test_observed_order_rejects_unusable_data(dx, err, message) -> None:
    with pytest.raises(ValueError, match=message):
        observed_order(dx, err)


T = np.linspace(0.0, 10.0, 1001)


def test_relative_error_stats_over_closed_window() -> None:
    t = [0.0, 1.0, 2.0, 3.0, 4.0]
    value = [2000.0, 1010.0, 980.0, 1030.0, 5000.0]
    stats = relative_error_stats(t, value, 1000.0, (1.0, 3.0))
    assert stats.mean == pytest.approx(0.02, rel=1e-12)
    assert stats.max == pytest.approx(0.03, rel=1e-12)
    negative = relative_error_stats(t, -np.asarray(value), -1000.0, (1.0, 3.0))
    assert negative.mean == pytest.approx(0.02, rel=1e-12)


def test_relative_error_stats_rejects_zero_ref_and_empty_window() -> None:
    with pytest.raises(ValueError, match="zero"):
        relative_error_stats([0.0, 1.0], [1.0, 1.0], [1.0, 0.0], (0.0, 1.0))
    with pytest.raises(ValueError, match="window"):
        relative_error_stats([0.0, 1.0], [1.0, 1.0], 1.0, (2.0, 3.0))


def test_settle_time_of_exponential_decay() -> None:
    # 0.1 exp(-t) < 0.02 from t > ln 5 = 1.609, i.e. from the sample t = 1.61.
    value = 100.0 * (1.0 + 0.1 * np.exp(-T))
    assert settle_time(T, value, 100.0, 0.02) == pytest.approx(1.61, abs=1e-12)


def test_settle_time_restarts_after_a_late_excursion() -> None:
    value = 100.0 * (1.0 + 0.1 * np.exp(-T))
    value[500] = 103.0
    assert settle_time(T, value, np.full_like(T, 100.0), 0.02) == pytest.approx(5.01, abs=1e-12)


def test_settle_time_when_settled_from_start_and_never() -> None:
    assert settle_time(T, np.full_like(T, 100.5), 100.0, 0.02) == 0.0
    assert math.isnan(settle_time(T, 100.0 + T, 100.0, 0.02))
    ends_nan = np.full_like(T, 100.0)
    ends_nan[-1] = np.nan
    assert math.isnan(settle_time(T, ends_nan, 100.0, 0.02))


def test_drift_rate_ignores_samples_outside_window() -> None:
    ref = 1000.0 + 50.0 * np.sin(T)
    value = ref + np.where(T < 2.0, 1e3 * T, 7.0 + 3.0 * T)
    assert drift_rate(T, value, ref, (2.0, 10.0)) == pytest.approx(3.0, rel=1e-10)


def test_time_series_require_increasing_time() -> None:
    with pytest.raises(ValueError, match="strictly increasing"):
        drift_rate([0.0, 2.0, 1.0], [1.0, 2.0, 3.0], 0.0, (0.0, 2.0))


def test_error_norms_by_hand() -> None:
    # |e| = 0, 1, 2, 6 and max|exact| = 2.
    norms = error_norms([1.0, 2.0, 3.0, 4.0], [1.0, 1.0, 1.0, -2.0])
    assert (norms.l1, norms.l2, norms.linf) == pytest.approx((2.25, math.sqrt(41.0 / 4.0), 6.0))
    assert (norms.l1_rel, norms.l2_rel, norms.linf_rel) == pytest.approx(
        (1.125, math.sqrt(41.0 / 4.0) / 2.0, 3.0)
    )


def test_weighted_error_norms_drop_zero_weight_points() -> None:
    norms = error_norms([1.0, 2.0, 3.0, 4.0], [1.0, 1.0, 1.0, -2.0], weights=[1.0, 1.0, 2.0, 0.0])
    assert (norms.l1, norms.l2, norms.linf) == pytest.approx((1.25, 1.5, 2.0))
    assert norms.linf_rel == pytest.approx(2.0)


def test_error_norms_relative_undefined_for_zero_exact() -> None:
    norms = error_norms([0.1, -0.1], [0.0, 0.0])
    assert norms.linf == pytest.approx(0.1)
    assert math.isnan(norms.l2_rel)
    with pytest.raises(ValueError, match="non-negative"):
        error_norms([1.0], [1.0], weights=[-1.0])


def test_richardson_recovers_order_and_limit_of_a_power_law():
    from cases.metrics import richardson

    dx = [0.04, 0.02, 0.01]
    est = richardson(dx, [1.0 + 3.0 * h**1.5 for h in dx])
    assert est.monotone and est.order == pytest.approx(1.5, rel=1e-10)
    assert est.converged == pytest.approx(1.0, abs=1e-12)
    assert est.error_band == pytest.approx(3.0 * 0.01**1.5, rel=1e-9)
    # differences that change sign are not in the asymptotic range: no estimate
    wandering = richardson(dx, [1.023, 0.918, 1.046])
    assert not wandering.monotone and math.isnan(wandering.order)
    # growing differences of one sign: an order below zero and no converged value
    growing = richardson(dx, [0.959, 0.979, 1.046])
    assert growing.monotone and growing.order < 0 and math.isnan(growing.converged)
    with pytest.raises(ValueError, match="constant ratio"):
        richardson([0.04, 0.02, 0.005], [1.0, 2.0, 3.0])
