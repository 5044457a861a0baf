"""Tests of the 1-D finite-element references in cases.fem1d (docs/physics.md §6.2, §6.5, §6.6).

Error estimates used for the tolerances:

* P2 interpolation on an element of size h: ``|u - I_h u| <= h**3 |u'''|/(72 sqrt 3)``
  (``max |x (x - h/2)(x - h)| = h**3/(12 sqrt 3)``, divided by 3!). In 1-D the Galerkin error in
  the maximum norm is of that size (nodal values superconverge); we allow a factor 2.
* Time: each Fourier mode ``sin(n pi y/L)`` of the single-layer problem evolves independently,
  so the time-stepping error is the exact difference between the discrete amplification of the
  scheme and ``exp(-lam_n t)``, summed over the modes.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray
from skfem import BilinearForm, LinearForm, asm
from skfem.assembly.form.form import FormExtraParams
from skfem.element import DiscreteField

from cases.analytic import (
    bagnold_profile,
    creep_shear_rate,
    mu_i_viscosity,
    poiseuille_startup,
    two_layer_poiseuille_steady,
)
from cases.fem1d import (
    MuILayer,
    _LineP2,
    mu_i_incline_transient,
    mu_i_stress_tangent,
    observed_order,
    two_layer_poiseuille_transient,
)

FloatArray = NDArray[np.float64]

# Single fluid written as two identical layers; non-unit values so that scalings cannot cancel.
L, RHO, MU, F = 1.3, 1.2, 0.9, 2.0
NU = MU / RHO
TAU = L**2 / (np.pi**2 * NU)
SINGLE = {"a": 0.5 * L, "L": L, "rho1": RHO, "mu1": MU, "rho2": RHO, "mu2": MU, "F": F}
# Two fluids with contrasts in both density and viscosity; n_elements a/L integer for n = 8k.
TWO = {"a": 0.375, "L": 1.0, "rho1": 1.8, "mu1": 0.4, "rho2": 1.1, "mu2": 1.3, "F": 2.5}

MU1, MU2, I0 = np.tan(np.radians(20.9)), np.tan(np.radians(32.76)), 0.279
GRAINS = {"phi0": 0.6, "d_s": 5e-4, "mu1": MU1, "mu2": MU2, "I0": I0}
LAYER = {"H": 0.02, "rho_g": 2500.0, "eta_min": 1e-3, **GRAINS}
FLOWING = {"theta_rad": np.radians(25.0), "m": 100.0, "eta_max": 1e3, **LAYER}
FLOWING_LAYER = MuILayer(**FLOWING)


def test_banded_assembly_matches_skfem_asm() -> None:
    """The numpy assembly of fem1d reproduces scikit-fem's own ``asm`` on a graded mesh."""
    space = _LineP2(np.array([0.0, 0.1, 0.25, 0.3, 0.7, 1.0]))
    rng = np.random.default_rng(1)
    a, b = rng.uniform(0.5, 2.0, space.points.shape), rng.uniform(0.5, 2.0, space.points.shape)

    @BilinearForm
    def form(u: DiscreteField, v: DiscreteField, w: FormExtraParams) -> FloatArray:
        return w.a * u * v + w.b * u.grad[0] * v.grad[0]

    @LinearForm
    def load(v: DiscreteField, w: FormExtraParams) -> FloatArray:
        return w.a * v + w.b * v.grad[0]

    order = space.order
    reference = asm(form, space.basis, a=a, b=b).toarray()[np.ix_(order, order)]
    band = space.banded(a, b)
    dense = np.zeros_like(reference)
    for offset in range(-2, 3):
        diagonal = np.diagonal(reference, offset).copy()
        dense += np.diag(diagonal, offset)
        stored = band[2 - offset, max(offset, 0) : band.shape[1] + min(offset, 0)]
        assert np.allclose(stored, diagonal, rtol=1e-13, atol=1e-13)
    assert np.allclose(dense, reference, atol=1e-13)
    vector = asm(load, space.basis, a=a, b=b)[order]
    assert np.allclose(space.integrate(a, b), vector, rtol=1e-13, atol=1e-13)
    u = rng.normal(size=space.size)
    assert np.allclose(space.values(u), np.asarray(space.basis.interpolate(u[np.argsort(order)])))


def _cn_time_error(t: float, dt: float, n_modes: int) -> float:
    """Max-norm bound of the Rannacher/Crank–Nicolson error of the single-layer series."""
    n = np.arange(1.0, 2.0 * n_modes, 2.0)
    amplitude = 4 * F * L**2 / (NU * np.pi**3 * n**3)
    lam = NU * (n * np.pi / L) ** 2
    steps = round(t / dt)
    z = lam * dt
    gain = (1 + z / 4) ** -4 * ((1 - z / 2) / (1 + z / 2)) ** (steps - 1)
    return float(np.sum(amplitude * np.abs(gain - np.exp(-lam * t))))


def _p2_space_error(t: float, h: float) -> float:
    """``h**3 max|u'''|/(72 sqrt 3)`` with ``|u'''| <= (4 F/nu) sum_odd exp(-lam_n t)``."""
    n = np.arange(1.0, 2001.0, 2.0)
    u3_max = 4 * F / NU * np.sum(np.exp(-NU * (n * np.pi / L) ** 2 * t))
    return h**3 * u3_max / (72 * np.sqrt(3.0))


def test_single_layer_matches_series_within_estimated_error() -> None:
    n_elements, dt = 32, 2e-3 * TAU
    times = np.array([0.05, 0.3, 1.5]) * TAU
    fe = two_layer_poiseuille_transient(**SINGLE, times=times, n_elements=n_elements, dt=dt)
    y = np.linspace(0.0, L, 1001)
    error = np.max(np.abs(fe(y) - poiseuille_startup(y, times[:, None], L=L, nu=NU, F=F)), axis=1)
    for t, e in zip(times, error, strict=True):
        tol = 2 * (_p2_space_error(t, L / n_elements) + _cn_time_error(t, dt, 2 * n_elements))
        assert e < tol
        # Not a vacuous tolerance: the estimate is within a factor 4 of the actual error.
        assert e > tol / 8
    # The Richardson estimate of the study is an honest size of the error.
    study = observed_order(
        two_layer_poiseuille_transient, **SINGLE, times=times[:1], n_elements=8, dt=dt
    )
    finest = two_layer_poiseuille_transient(**SINGLE, times=times[:1], n_elements=32, dt=dt / 4)
    exact = poiseuille_startup(y, times[0], L=L, nu=NU, F=F)
    actual = np.max(np.abs(finest(y)[0] - exact))
    assert study.error_estimate / 3 < actual < 3 * study.error_estimate


def test_fe_profiles_hit_requested_times_and_conditions() -> None:
    times = np.array([0.0, 0.013, 0.05, 0.2]) * TAU
    fe = two_layer_poiseuille_transient(**TWO, times=times, n_elements=16)
    assert np.array_equal(fe.times, times)
    values = fe(np.array([0.0, 0.2, 0.375, 0.9, 1.0]))
    assert values.shape == (4, 5)
    assert np.all(values[0] == 0.0)
    assert np.all(values[:, [0, -1]] == 0.0)
    assert np.all(np.diff(values[:, 2]) > 0.0)  # start-up from rest accelerates monotonically
    with pytest.raises(ValueError, match="strictly increasing"):
        two_layer_poiseuille_transient(**TWO, times=[0.2, 0.1])
    # Crank–Nicolson is one-step: any step sequence is fine; variable-step BDF2 refuses ratios > 2.
    two_layer_poiseuille_transient(**TWO, times=[0.1, 0.1001, 0.2], dt=0.01)
    with pytest.raises(ValueError, match="grow by more than 2x"):
        mu_i_incline_transient(FLOWING_LAYER, times=[0.1, 0.1001, 0.2], dt=0.01)


def test_two_layer_tends_to_exact_steady_profile() -> None:
    """Long time limit is docs/physics.md §6.2's two-layer profile, which is in the P2 space: exact.

    The slowest decay rate is at least ``pi**2 min(mu)/(max(rho) L**2)`` (Rayleigh quotient), so
    at ``T = 30 max(rho) L**2/(pi**2 min(mu))`` the transient is below ``e^{-30} ~ 1e-13``.
    """
    T = (
        30
        * max(TWO["rho1"], TWO["rho2"])
        * TWO["L"] ** 2
        / (np.pi**2 * min(TWO["mu1"], TWO["mu2"]))
    )
    fe = two_layer_poiseuille_transient(**TWO, times=[T], n_elements=16, dt=T / 400)
    y = np.linspace(0.0, TWO["L"], 501)
    steady = two_layer_poiseuille_steady(y, **TWO)
    assert np.max(np.abs(fe(y)[0] - steady)) < 1e-11 * np.max(steady)


def test_two_layer_observed_orders() -> None:
    tau = TWO["rho1"] * TWO["L"] ** 2 / (np.pi**2 * TWO["mu1"])  # slowest layer's time scale
    # Tiny dt: the common time error cancels and the P2 spatial order, 3, remains, also with
    # the interface at a node (the solution is only piecewise smooth).
    space = observed_order(
        two_layer_poiseuille_transient,
        **TWO,
        times=[0.05 * tau, 0.3 * tau],
        n_elements=16,
        dt=1e-3,
        refine_dt=False,
    )
    assert 2.7 < space.order < 3.3
    # Coarse dt, dt halved with h: Crank–Nicolson's order 2 dominates P2's order 3.
    time = observed_order(
        two_layer_poiseuille_transient,
        **TWO,
        times=[0.3 * tau, tau],
        n_elements=16,
        dt=0.05 * tau,
    )
    assert 1.75 < time.order < 2.25


def test_mu_i_stress_tangent_is_derivative_of_stress() -> None:
    rheology = {"d_s": 5e-4, "rho_star": 2500.0, "mu1": MU1, "mu2": MU2, "I0": I0, "m": 100.0}
    rheology |= {"eta_min": 1e-3, "eta_max": 1e3}
    gamma_dot = np.geomspace(1e-4, 1e3, 40)[:, None]
    p = np.array([[0.0, 1e-3, 5.0, 80.0, 300.0, 3000.0]])
    step = 1e-6 * gamma_dot

    def stress(gd: FloatArray) -> FloatArray:
        return mu_i_viscosity(gd, p, **rheology) * gd

    fd = (stress(gamma_dot + step) - stress(gamma_dot - step)) / (2 * step)
    tangent = mu_i_stress_tangent(gamma_dot, p, **rheology)
    # Skip stencils that straddle the cap/floor kink; elsewhere the FD error is ~1e-12 relative.
    eta_lo, eta_hi = (
        mu_i_viscosity(g, p, **rheology) for g in (gamma_dot - step, gamma_dot + step)
    )
    smooth = (eta_lo >= 1e3) == (eta_hi >= 1e3)
    smooth &= (eta_lo <= 1e-3) == (eta_hi <= 1e-3)
    assert np.count_nonzero(~smooth) <= 6
    assert np.allclose(tangent[smooth], fd[smooth], rtol=1e-6)
    assert np.any(tangent == 1e3) and np.any(tangent == 1e-3) and np.any(tangent < 1.0)


def test_mu_i_long_time_limit_is_bagnold() -> None:
    """SPEC §6.5/6.6: with eta_max = 1e3 >> 1.5 Pa s the steady state is exactly Bagnold's.

    Spatial error estimate on the grading-2 mesh: ``s = H - z = H (1 - xi)**2`` gives elements
    ``h = 2 sqrt(H s)/n`` and ``|u'''| = (3/8) C s**-1.5`` for ``u = C (H**1.5 - s**1.5)``, so the
    interpolation error is uniform, ``8 * 3/8/(72 sqrt 3) u(H)/n**3 = 0.024 u(H)/n**3``.
    """
    n = 32
    fe = mu_i_incline_transient(FLOWING_LAYER, times=[40.0, 50.0], n_elements=n, dt=0.1)
    z = np.linspace(0.0, FLOWING["H"], 801)
    bagnold_args = {k: FLOWING[k] for k in ("H", "theta_rad", *GRAINS)}
    exact = bagnold_profile(z, **bagnold_args)
    u = fe(z)
    # The slowest transient decays by a factor ~300 per 10 s (measured), so the 40 -> 50 s
    # change bounds what is left at 50 s.
    assert np.max(np.abs(u[1] - u[0])) < 1e-9 * exact[-1]
    assert np.max(np.abs(u[1] - exact)) < 2 * 0.024 * exact[-1] / n**3


def test_mu_i_observed_orders_graded_and_uniform() -> None:
    """SPEC §6.6: graded P2 gives order 3, uniform only 1.5 (u ~ (H - z)^1.5 at the surface)."""
    common = {"times": [0.2], "n_elements": 16, "dt": 2e-3, "refine_dt": False}
    graded = observed_order(mu_i_incline_transient, layer=FLOWING_LAYER, **common)
    uniform = observed_order(mu_i_incline_transient, layer=FLOWING_LAYER, grading=1.0, **common)
    assert 2.6 < graded.order < 3.4
    assert 1.2 < uniform.order < 1.8


def test_mu_i_bdf2_order_and_newton_effort() -> None:
    times = [0.01, 0.02, 0.05]
    study = observed_order(
        mu_i_incline_transient, layer=FLOWING_LAYER, times=times, n_elements=16, dt=1e-3
    )
    assert 1.8 < study.order < 2.4
    fe = mu_i_incline_transient(FLOWING_LAYER, times=times, n_elements=32, dt=5e-4)
    assert fe.newton_iterations <= 15
    surface = fe(FLOWING["H"])[:, 0]
    # Bounded by free fall down the slope and accelerating.
    assert np.all(np.diff(surface) > 0.0)
    assert np.all(surface < 9.81 * np.sin(FLOWING["theta_rad"]) * np.array(times))


@pytest.mark.parametrize("eta_max", [1e3, 1e6])
def test_mu_i_sub_critical_layer_reaches_creep(eta_max: float) -> None:
    """SPEC §6.5: theta = 18 deg < atan(mu1) creeps at the rate of analytic.creep_shear_rate.

    That rate neglects the (mu2 - mu1) term, which adds ``(mu2 - mu1) p c gamma_dot/I0`` to the
    stress (``c = d_s sqrt(rho*/p)``) where the cap is off, lowering the Papanastasiou rate by
    ``(mu2 - mu1) c gamma_dot e^{m gamma_dot}/(I0 mu1 m)``; its integral over depth is the
    expected deficit of the FE surface velocity. It grows like p^-1/2 near the surface.
    """
    theta, m, H = np.radians(18.0), 100.0, LAYER["H"]
    layer = MuILayer(**LAYER, theta_rad=theta, m=m, eta_max=eta_max)
    fe = mu_i_incline_transient(layer, times=[0.01, 0.02], n_elements=32)
    rho = LAYER["phi0"] * LAYER["rho_g"]
    depth = np.geomspace(1e-12, H, 20_001)
    p = rho * 9.81 * np.cos(theta) * depth
    rate = creep_shear_rate(p, theta_rad=theta, mu1=MU1, m=m, eta_max=eta_max)
    papanastasiou = rate > np.tan(theta) * p / eta_max
    c = LAYER["d_s"] * np.sqrt(LAYER["rho_g"] / p)
    deficit = np.where(papanastasiou, (MU2 - MU1) * c * rate * np.exp(m * rate) / (I0 * MU1 * m), 0)

    def integral(f: FloatArray) -> float:
        return float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(depth)))

    u_creep, expected_deficit = integral(rate), integral(deficit)
    surface = fe(H)[:, 0]
    assert abs(surface[1] - surface[0]) < 1e-6 * u_creep  # steady within 0.01 s
    assert u_creep - surface[1] == pytest.approx(expected_deficit, rel=0.3)
