"""Wendland C2 kernel (docs/physics.md §1.3): normalisation, gradient, support, lattice moments."""

import numpy as np
from scipy.integrate import quad

from solver.kernels import ALPHA_2D, dw_array, dw_over_r, w, w_array
from tests.conftest import lattice


def test_normalisation_integral_is_one():
    # int W dA = 2 pi int_0^2h W r dr; quad is accurate to ~1e-12 on this polynomial.
    h = 0.37
    val, _ = quad(lambda r: w_array(np.array([r]), h)[0] * 2 * np.pi * r, 0, 2 * h)
    assert abs(val - 1.0) < 1e-10


def test_derivative_matches_finite_difference():
    # Central differences with step 1e-6 h have O(1e-12) truncation error on this smooth kernel.
    h = 0.02
    r = np.linspace(0.01, 1.99, 50) * h
    eps = 1e-6 * h
    fd = (w_array(r + eps, h) - w_array(r - eps, h)) / (2 * eps)
    np.testing.assert_allclose(dw_array(r, h), fd, rtol=1e-6, atol=1e-9 * abs(fd).max())


def test_scalar_and_array_versions_agree_and_support_is_compact():
    h = 0.02
    for q in (0.0, 0.3, 1.0, 1.7, 1.999, 2.0, 2.5):
        r = q * h
        assert np.isclose(w(r, h), w_array(np.array([r]), h)[0], rtol=1e-13, atol=0)
        if r > 0:
            assert np.isclose(dw_over_r(r, h) * r, dw_array(np.array([r]), h)[0], rtol=1e-12)
    assert w(2.0 * h, h) == 0.0 and dw_over_r(2.1 * h, h) == 0.0
    assert np.isclose(w(0.0, h), ALPHA_2D / h**2)
    assert np.isclose(w(h * 0.5, h), ALPHA_2D / h**2 * 0.6328, rtol=1e-4)  # SPEC: W(dx)


def test_lattice_moments_are_identity():
    # On a regular lattice with h = 2 dx the discrete sums reproduce the continuous moments
    # sum W V = 1 and sum (r_j - r_i) (x) grad W V = I up to the lattice quadrature error of
    # this kernel at h/dx = 2, measured as 1.2e-3 and 8.0e-4; the bound 2e-3 sits above both
    # and far below the O(1) error of a wrong normalisation or sign.
    dx, h = 0.01, 0.02
    pts = lattice(21, 21, dx)
    i = 10 * 21 + 10
    d = pts - pts[i]
    r = np.hypot(d[:, 0], d[:, 1])
    assert abs(np.sum(w_array(r, h)) * dx * dx - 1.0) < 2e-3
    with np.errstate(invalid="ignore", divide="ignore"):
        f = np.where(r > 0, dw_array(r, h) / r, 0.0)
    grad = -d * f[:, None]  # grad_i W_ij = F (r_i - r_j)
    b = (d[:, :, None] * grad[:, None, :]).sum(axis=0) * dx * dx
    np.testing.assert_allclose(b, np.eye(2), atol=2e-3)
