"""Shape metrics of a slide against a digitised profile, on shapes with exact answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cases.slide_shape import model_shape, reference_shape, shape_errors


def flat(x):
    return np.zeros_like(x)


def slope(x):
    return -0.5 * x


def test_a_triangle_on_a_flat_bed():
    # thickness 1 - x on [0, 1]: area 1/2, centroid (1/3, 1/3) (a triangle's is the mean vertex)
    x = np.linspace(0.0, 1.0, 2001)
    shape = reference_shape(x, 1.0 - x, flat)
    assert shape.area_m2 == pytest.approx(0.5, rel=1e-6)
    assert shape.centroid_x_m == pytest.approx(1.0 / 3.0, rel=1e-5)
    assert shape.centroid_y_m == pytest.approx(1.0 / 3.0, rel=1e-5)
    assert (shape.front_x_m, shape.max_thickness_m) == (1.0, 1.0)


def test_the_bed_shifts_the_centroid_but_not_the_area():
    # the same thickness on a sloping bed: the area is unchanged, the centroid moves by the
    # thickness-weighted mean bed height, -0.5 * (1/3) = -1/6
    x = np.linspace(0.0, 1.0, 2001)
    shape = reference_shape(x, slope(x) + 1.0 - x, slope)
    assert shape.area_m2 == pytest.approx(0.5, rel=1e-6)
    assert shape.centroid_y_m == pytest.approx(1.0 / 3.0 - 1.0 / 6.0, abs=1e-6)


def test_the_model_front_is_the_last_point_thicker_than_the_threshold():
    # a thin runaway layer (2 mm) ahead of the slide is below a 4 mm threshold, above 1 mm; the
    # slide's own surface 0.1 (1 - x) is 5 mm thick at x = 0.95, where the thin layer begins
    x = np.linspace(-1.0, 2.0, 3001)
    y = np.where(x <= 1.0, 0.1 * (1.0 - x).clip(0.0), 0.0) + np.where(
        (x > 1.0) & (x < 1.5), 0.002, 0.0
    )
    y[(x > 0.95) & (x <= 1.0)] = 0.002
    assert model_shape(x, y, flat, h_min=0.004, x_range=(0.0, 1.0)).front_x_m == pytest.approx(
        0.95, abs=2e-3
    )
    assert model_shape(x, y, flat, h_min=0.001, x_range=(0.0, 1.0)).front_x_m == pytest.approx(
        1.499, abs=2e-3
    )


def test_errors_of_a_shifted_copy():
    # the same triangle moved 0.1 downslope: front error +0.1, same area, centroid 0.1 away
    x = np.linspace(-1.0, 2.0, 30001)
    ref_x = np.linspace(0.0, 1.0, 11)
    model = np.clip(1.1 - x, 0.0, None) * (x >= 0.1)
    e = shape_errors(
        model_shape(x, model, flat, h_min=1e-9, x_range=(0.0, 1.0)),
        reference_shape(ref_x, 1.0 - ref_x, flat),
    )
    assert e["front_err_m"] == pytest.approx(0.1, abs=2e-4)
    # over the reference's range the model lost the part beyond x = 1: area 0.5 - 0.1^2 / 2
    assert e["area_ratio"] == pytest.approx((0.5 - 0.005) / 0.5, rel=1e-3)
    assert e["max_thickness_err_m"] == pytest.approx(0.0, abs=1e-3)
    assert e["centroid_err_m"] > 0.0 and math.isfinite(e["centroid_err_m"])


def test_a_model_profile_must_cover_the_reference_range():
    x = np.linspace(0.0, 1.0, 11)
    with pytest.raises(ValueError, match="cover x"):
        model_shape(x, 1.0 - x, flat, h_min=0.0, x_range=(-0.5, 1.0))
