"""The free-surface height of a vertical gauge line (solver.interpolation.surface_height)."""

import numpy as np
import pytest

from solver.interpolation import surface_height
from solver.kernels import w_array

DX = 0.01
H = 2.0 * DX


def _dense(x_gauge, x, y, vol, y_lo, y_hi, resolution):
    """The definition, sample by sample: ``sum W V`` on every sample of the line, and the
    last downward crossing of 1/2, linearly interpolated."""
    ys = np.arange(y_lo, y_hi + 0.5 * resolution, resolution)
    c = np.array([np.sum(w_array(np.hypot(x - x_gauge, y - yk), H) * vol) for yk in ys])
    down = np.flatnonzero((c[:-1] >= 0.5) & (c[1:] < 0.5))
    if not len(down):
        return np.nan
    k = down[-1]
    return ys[k] + (c[k] - 0.5) / (c[k] - c[k + 1]) * resolution


def _wavy_tank(seed=1):
    rng = np.random.default_rng(seed)
    gx, gy = np.meshgrid(np.arange(100) * DX, np.arange(40) * DX, indexing="ij")
    x = gx.ravel() + rng.uniform(-0.2, 0.2, gx.size) * DX
    y = gy.ravel() + rng.uniform(-0.2, 0.2, gx.size) * DX
    wet = y < 0.3 + 0.05 * np.sin(6.0 * x)
    return x[wet], y[wet], np.full(np.count_nonzero(wet), DX * DX)


@pytest.mark.parametrize("x_gauge", [0.05, 0.31, 0.5, 0.77])
def test_the_windowed_scan_finds_the_dense_definition_s_height(x_gauge):
    # the scan sums each sample over the particles within 2h of it, in another order than the
    # dense sum: the heights agree to rounding (sums of about 50 terms near 1, over a
    # difference of about 0.05 between samples: 1e-13 of the 0.5 mm spacing, bound 1e-12 m)
    x, y, vol = _wavy_tank()
    got = surface_height(x_gauge, x, y, vol, H, -0.05, 0.6, DX / 20)
    want = _dense(x_gauge, x, y, vol, -0.05, 0.6, DX / 20)
    assert 0.2 < want < 0.4
    assert got == pytest.approx(want, abs=1e-12)


def test_a_line_without_particles_or_without_a_crossing_has_no_height():
    x, y, vol = _wavy_tank()
    assert np.isnan(surface_height(5.0, x, y, vol, H, -0.05, 0.6, DX / 20))
    # samples only above the water: the kernel sum never falls through 1/2
    assert np.isnan(surface_height(0.5, x, y, vol, H, 0.5, 0.6, DX / 20))
