"""Tests of the exact solutions in cases.analytic (docs/physics.md §6.2–6.6, §6.9, §1.8).

Each PDE check evaluates a centred finite-difference residual. For a mode ``sin(k y) e^{-lam t}``
the second difference in y has relative error ``(k dy)**2/12`` and the central first
difference in t ``(lam dt)**2/6``, so the residual of a sine series is bounded by
``sum_n |a_n| e^{-lam_n t} (nu k_n**4 dy**2/12 + lam_n**3 dt**2/6)`` plus the round-off
``4 eps max|u|/dy**2`` of the second difference. Tolerances are twice that bound.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from numpy.typing import ArrayLike, NDArray

from cases.analytic import (
    bagnold_inertial_number,
    bagnold_profile,
    couette_startup,
    creep_shear_rate,
    mu_i_viscosity,
    poiseuille_startup,
    standing_wave_frequency,
    standing_wave_frequency_compressible,
    standing_wave_viscous_decay_rate,
    taylor_green,
    taylor_green_kinetic_energy_ratio,
    two_layer_poiseuille_steady,
)

FloatArray = NDArray[np.float64]
EPS = np.finfo(float).eps
MU1 = np.tan(np.radians(20.9))
MU2 = np.tan(np.radians(32.76))
I0 = 0.279
# Glass beads of SPEC §6.5/§6.6; rho_g = 2500 reproduces the quoted 1.5 Pa s and rho H^2/eta_max.
GRAINS = {"phi0": 0.6, "d_s": 5e-4, "mu1": MU1, "mu2": MU2, "I0": I0}
RHO_G = 2500.0

# Non-unit parameters so that a misplaced L, nu or F cannot cancel.
L, NU, F, U = 2.0, 0.5, 3.0, 1.5
TAU = L**2 / (np.pi**2 * NU)  # e-folding time of the slowest mode


def _fd_residual(
    func: Callable[[FloatArray, float], FloatArray], y: FloatArray, t: float, dy: float, dt: float
) -> FloatArray:
    """``u_t - nu u_yy`` by centred differences."""
    u_t = (func(y, t + dt) - func(y, t - dt)) / (2.0 * dt)
    u_yy = (func(y + dy, t) - 2.0 * func(y, t) + func(y - dy, t)) / dy**2
    return u_t - NU * u_yy


def _fd_bound(
    amplitudes: FloatArray, k: FloatArray, t: float, dy: float, dt: float, u_max: float
) -> float:
    lam = NU * k**2
    truncation = np.sum(
        np.abs(amplitudes) * np.exp(-lam * t) * (NU * k**4 * dy**2 / 12 + lam**3 * dt**2 / 6)
    )
    return float(2.0 * (truncation + 4.0 * EPS * u_max * NU / dy**2))


def poiseuille(y: ArrayLike, t: ArrayLike, **series: float) -> FloatArray:
    return poiseuille_startup(y, t, L=L, nu=NU, F=F, **series)


def couette(y: ArrayLike, t: ArrayLike, **series: float) -> FloatArray:
    return couette_startup(y, t, L=L, nu=NU, U=U, **series)


@pytest.mark.parametrize("t_over_tau", [0.05, 0.3, 2.0])
def test_poiseuille_satisfies_momentum_equation(t_over_tau: float) -> None:
    y = np.linspace(0.05, 0.95, 19) * L
    t, dy, dt = t_over_tau * TAU, 1e-3 * L, 1e-4 * TAU
    residual = _fd_residual(poiseuille, y, t, dy, dt) - F
    n = np.arange(1.0, 400.0, 2.0)
    amplitudes = 4 * F * L**2 / (NU * np.pi**3 * n**3)
    tol = _fd_bound(amplitudes, n * np.pi / L, t, dy, dt, F * L**2 / (8 * NU))
    assert np.max(np.abs(residual)) < tol


def test_poiseuille_initial_boundary_and_steady_state() -> None:
    y = np.linspace(0.0, L, 41)
    u_centre = F * L**2 / (8 * NU)
    # rtol bounds the truncated tail relative to the centre-line velocity, also at t = 0.
    assert np.max(np.abs(poiseuille(y, 0.0))) < 1e-10 * u_centre
    assert np.allclose(poiseuille(np.array([0.0, L]), np.array([[0.1], [1.0]]) * TAU), 0.0)
    steady = F * y * (L - y) / (2 * NU)
    # Slowest mode left at t = 40 tau: 4 F L^2/(nu pi^3) e^{-40}, ~1e-17 u_centre.
    assert np.allclose(poiseuille(y, 40 * TAU), steady, rtol=0, atol=1e-14 * u_centre)


@pytest.mark.parametrize("n_terms", [1, 3, 10])
@pytest.mark.parametrize("t_over_tau", [0.0, 1e-3, 0.01])
def test_poiseuille_truncation_bound(n_terms: int, t_over_tau: float) -> None:
    """Tail bound ``(8/pi^3) e^{-(N+2)^2 s}/N^2 u_centre`` for the odd modes n <= N.

    The reference (rtol 1e-9, error <= 1e-9 u_centre) is 1e4 times more accurate than the
    smallest bound tested; the error must also reach 5 % of the bound (the bound is not loose).
    """
    y = np.linspace(0.0, L, 201)
    t = t_over_tau * TAU
    reference = poiseuille(y, t, rtol=1e-9)
    error = np.max(np.abs(poiseuille(y, t, n_terms=n_terms) - reference))
    n_last = 2 * n_terms - 1
    s = np.pi**2 * NU * t / L**2
    bound = 8 / np.pi**3 * np.exp(-((n_last + 2) ** 2) * s) / n_last**2 * F * L**2 / (8 * NU)
    assert 0.05 * bound < error <= bound


@pytest.mark.parametrize("t_over_tau", [0.01, 0.2, 1.5])
def test_couette_satisfies_momentum_equation(t_over_tau: float) -> None:
    y = np.linspace(0.05, 0.95, 19) * L
    t, dy, dt = t_over_tau * TAU, 1e-3 * L, 1e-4 * TAU
    residual = _fd_residual(couette, y, t, dy, dt)
    n = np.arange(1.0, 2000.0)
    tol = _fd_bound(2 * U / (n * np.pi), n * np.pi / L, t, dy, dt, U)
    assert np.max(np.abs(residual)) < tol


def test_couette_initial_boundary_and_steady_state() -> None:
    y = np.linspace(0.0, L, 41)
    assert np.array_equal(couette(y, 0.0), np.where(y >= L, U, 0.0))
    # Early on only a layer of width ~ sqrt(nu t) near the moving wall has moved.
    early = couette(y, 1e-4 * TAU)
    assert np.max(np.abs(early[y < 0.5 * L])) < 1e-12 * U
    walls = couette(np.array([0.0, L]), np.array([[0.01], [1.0]]) * TAU)
    assert np.allclose(walls, [0.0, U], rtol=0, atol=1e-12)
    assert np.allclose(couette(y, 40 * TAU), U * y / L, rtol=0, atol=1e-14)


def test_couette_truncation_bound() -> None:
    """Tail bound ``(U/(pi s)) e^{-N^2 s}/N^2`` of the Couette series for N modes."""
    y = np.linspace(0.0, L, 201)
    t = 0.01 * TAU
    s = np.pi**2 * NU * t / L**2
    reference = couette(y, t, rtol=1e-14)
    for n_terms in (2, 5, 10):
        error = np.max(np.abs(couette(y, t, n_terms=n_terms) - reference))
        assert error <= U / (np.pi * s) * np.exp(-(n_terms**2) * s) / n_terms**2


TWO_LAYER = {"a": 0.7, "L": 2.0, "rho1": 1.8, "mu1": 0.4, "rho2": 1.1, "mu2": 1.3, "F": 2.5}


def _one_sided_slopes(y0: float, dy: float) -> tuple[float, float]:
    """Second-order one-sided derivatives below and above y0 (exact for quadratics)."""

    def u(y: float) -> float:
        return float(two_layer_poiseuille_steady(y, **TWO_LAYER))

    below = (3 * u(y0) - 4 * u(y0 - dy) + u(y0 - 2 * dy)) / (2 * dy)
    above = (-3 * u(y0) + 4 * u(y0 + dy) - u(y0 + 2 * dy)) / (2 * dy)
    return below, above


def test_two_layer_steady_interface_conditions_and_balance() -> None:
    p = TWO_LAYER
    a, length = p["a"], p["L"]
    dy = 1e-4
    # Each layer is a quadratic: the 3-point formulas are exact up to round-off ~ eps u/dy.
    u_scale = p["F"] * p["rho1"] * length**2 / min(p["mu1"], p["mu2"])
    tol = 100 * EPS * u_scale / dy
    below, above = _one_sided_slopes(a, dy)
    assert p["mu1"] * below == pytest.approx(p["mu2"] * above, abs=tol * p["mu2"])
    u_a = two_layer_poiseuille_steady(np.array([a - 1e-12, a, a + 1e-12]), **p)
    assert np.ptp(u_a) < 1e-10 * u_scale
    assert np.allclose(two_layer_poiseuille_steady(np.array([0.0, length]), **p), 0.0, atol=1e-14)
    # Momentum balance of the whole channel: wall shear stresses carry the body force.
    wall_low = p["mu1"] * _one_sided_slopes(0.0 + 2 * dy, dy)[0]
    wall_high = p["mu2"] * _one_sided_slopes(length - 2 * dy, dy)[1]
    # Slopes above are taken 2 dy inside the walls: correct by the exact curvature rho F/mu.
    wall_low += p["rho1"] * p["F"] * 2 * dy
    wall_high -= p["rho2"] * p["F"] * 2 * dy
    body = p["F"] * (p["rho1"] * a + p["rho2"] * (length - a))
    assert wall_low - wall_high == pytest.approx(body, rel=1e-8)
    # Inside each layer mu u'' = -rho F.
    for y0, rho, mu in ((0.3, p["rho1"], p["mu1"]), (1.5, p["rho2"], p["mu2"])):
        u3 = two_layer_poiseuille_steady(np.array([y0 - dy, y0, y0 + dy]), **p)
        curvature = (u3[0] - 2 * u3[1] + u3[2]) / dy**2
        assert mu * curvature == pytest.approx(-rho * p["F"], abs=100 * EPS * u_scale * mu / dy**2)


def test_two_layer_steady_reduces_to_single_fluid() -> None:
    y = np.linspace(0.0, L, 33)
    u = two_layer_poiseuille_steady(y, a=0.6, L=L, rho1=2.0, mu1=1.0, rho2=2.0, mu2=1.0, F=F)
    assert np.allclose(u, F * y * (L - y) / (2 * 0.5), rtol=1e-13, atol=1e-13)


def test_taylor_green_solves_navier_stokes() -> None:
    side, speed, nu, rho = 1.3, 0.7, 0.7 * 1.3 / 100, 1000.0  # Re = 100
    grid = np.linspace(0.0, side, 9)
    x, y = grid[:, None], grid[None, :]
    t, d, dt = 0.4, 1e-4, 1e-4

    def field(xx: ArrayLike, yy: ArrayLike, tt: float) -> tuple[FloatArray, ...]:
        return taylor_green(xx, yy, tt, L=side, U=speed, nu=nu, rho=rho)

    u, v, _ = field(x, y, t)
    ux = (field(x + d, y, t)[0] - field(x - d, y, t)[0]) / (2 * d)
    vy = (field(x, y + d, t)[1] - field(x, y - d, t)[1]) / (2 * d)
    # Centred differences: truncation k^3 U d^2/6 ~ 1e-7, round-off eps U/d ~ 2e-12.
    k = 2 * np.pi / side
    tol = 10 * (k**3 * speed * d**2 / 6 + EPS * speed / d)
    assert np.max(np.abs(ux + vy)) < tol
    for comp, (dx, dy) in ((0, (d, 0.0)), (1, (0.0, d))):
        q = field(x, y, t)[comp]
        q_t = (field(x, y, t + dt)[comp] - field(x, y, t - dt)[comp]) / (2 * dt)
        q_x = (field(x + d, y, t)[comp] - field(x - d, y, t)[comp]) / (2 * d)
        q_y = (field(x, y + d, t)[comp] - field(x, y - d, t)[comp]) / (2 * d)
        lap = (
            field(x + d, y, t)[comp]
            + field(x - d, y, t)[comp]
            + field(x, y + d, t)[comp]
            + field(x, y - d, t)[comp]
            - 4 * q
        ) / d**2
        p_grad = (field(x + dx, y + dy, t)[2] - field(x - dx, y - dy, t)[2]) / (2 * d)
        residual = q_t + u * q_x + v * q_y + p_grad / rho - nu * lap
        # Truncation (k d)^2/6 ~ 4e-8 of U^2 k dominates (round-off of the Laplacian,
        # 4 eps U nu/d^2, is 2e-10 of it); 1e-6 leaves a factor 20.
        assert np.max(np.abs(residual)) < 1e-6 * speed**2 * k


def test_taylor_green_kinetic_energy_decay_and_periodicity() -> None:
    side, speed, nu, rho = 1.0, 1.0, 0.01, 1.0
    n = 64
    grid = np.arange(n) * side / n  # periodic trapezoid rule: exact for these trig polynomials
    x, y = grid[:, None], grid[None, :]
    energies = []
    for t in (0.0, 0.5, 2.0):
        u, v, _ = taylor_green(x, y, t, L=side, U=speed, nu=nu, rho=rho)
        energies.append(np.mean(u**2 + v**2))
    ratio = taylor_green_kinetic_energy_ratio(np.array([0.5, 2.0]), L=side, nu=nu)
    assert np.allclose(np.array(energies[1:]) / energies[0], ratio, rtol=1e-12)
    assert energies[0] == pytest.approx(0.5 * speed**2, rel=1e-12)
    shifted = taylor_green(x + side, y - side, 0.5, L=side, U=speed, nu=nu, rho=rho)
    for a, b in zip(shifted, taylor_green(x, y, 0.5, L=side, U=speed, nu=nu, rho=rho), strict=True):
        assert np.allclose(a, b, atol=1e-12)


def test_bagnold_worked_example() -> None:
    """docs/physics.md §6.5: theta = 25 deg, phi0 = 0.6, d_s = 0.5 mm, H = 0.02 m."""
    theta, H = np.radians(25.0), 0.02
    assert bagnold_inertial_number(theta_rad=theta, mu1=MU1, mu2=MU2, I0=I0) == pytest.approx(
        0.133, abs=5e-4
    )
    u = bagnold_profile(np.array([0.0, H]), H=H, theta_rad=theta, **GRAINS)
    assert u[0] == 0.0
    assert u[1] == pytest.approx(1.16, abs=5e-3)
    dz = 1e-7
    u3 = bagnold_profile(np.array([0.0, dz, 2 * dz]), H=H, theta_rad=theta, **GRAINS)
    gamma_dot_base = (-3 * u3[0] + 4 * u3[1] - u3[2]) / (2 * dz)
    assert gamma_dot_base == pytest.approx(87.0, abs=0.5)


def test_bagnold_profile_balances_mu_i_stress() -> None:
    """Steady balance ``eta(gamma_dot, p) gamma_dot = rho g sin(theta) (H - z)`` with E5."""
    theta, H, g = np.radians(28.0), 0.03, 9.81
    rho = GRAINS["phi0"] * RHO_G
    z = np.linspace(0.0, 0.99 * H, 12)
    dz = 1e-7
    gamma_dot = (
        bagnold_profile(z + dz, H=H, theta_rad=theta, **GRAINS)
        - bagnold_profile(z - dz, H=H, theta_rad=theta, **GRAINS)
    ) / (2 * dz)
    p = rho * g * np.cos(theta) * (H - z)
    # m -> inf and no cap: the pure mu(I) law of docs/physics.md §1.8.
    eta = mu_i_viscosity(
        gamma_dot,
        p,
        d_s=GRAINS["d_s"],
        rho_star=RHO_G,
        mu1=MU1,
        mu2=MU2,
        I0=I0,
        m=1e12,
        eta_min=0.0,
        eta_max=np.inf,
    )
    # Central difference of (H - z)^1.5: relative error dz^2/(24 (H - z)^2) < 5e-9 here.
    assert np.allclose(eta * gamma_dot, rho * g * np.sin(theta) * (H - z), rtol=1e-7)


def test_bagnold_rejects_non_flowing_angles() -> None:
    for degrees in (18.0, 35.0):
        with pytest.raises(ValueError, match="no steady Bagnold"):
            bagnold_inertial_number(theta_rad=np.radians(degrees), mu1=MU1, mu2=MU2, I0=I0)


@pytest.mark.parametrize(("eta_max", "u_surface"), [(1e3, 9.5e-4), (1e6, 3.8e-4)])
def test_creep_matches_spec_examples(eta_max: float, u_surface: float) -> None:
    """docs/physics.md §6.5, theta = 18 deg, m = 100 s: u(H) = 9.5e-4 / 3.8e-4 m/s."""
    theta, H, g = np.radians(18.0), 0.02, 9.81
    rho = GRAINS["phi0"] * RHO_G
    depth = np.linspace(0.0, H, 200_001)
    p = rho * g * np.cos(theta) * depth
    rate = creep_shear_rate(p, theta_rad=theta, mu1=MU1, m=100.0, eta_max=eta_max)
    u_top = np.sum(0.5 * (rate[1:] + rate[:-1]) * np.diff(depth))
    assert u_top == pytest.approx(u_surface, abs=0.05e-4)


def test_creep_rate_balances_regularised_stress() -> None:
    """Where the cap acts the balance is exact; elsewhere up to the neglected (mu2-mu1) term."""
    theta, m = np.radians(18.0), 100.0
    p = np.geomspace(1.0, 1e4, 30)
    rate = creep_shear_rate(p, theta_rad=theta, mu1=MU1, m=m, eta_max=1e3)
    eta = mu_i_viscosity(
        rate,
        p,
        d_s=5e-4,
        rho_star=RHO_G,
        mu1=MU1,
        mu2=MU2,
        I0=I0,
        m=m,
        eta_min=1e-3,
        eta_max=1e3,
    )
    stress_error = eta * rate / (np.tan(theta) * p) - 1.0
    # Neglected (mu2-mu1) p I/(I0 + I) relative to tan(theta) p, with I = rate d_s sqrt(rho*/p).
    inertial = rate * 5e-4 * np.sqrt(RHO_G / p)
    neglected = (MU2 - MU1) * inertial / (I0 + inertial) / np.tan(theta)
    capped = eta >= 1e3
    assert np.any(capped)
    assert np.allclose(stress_error[capped], 0.0, atol=1e-12)
    assert np.allclose(stress_error[~capped], neglected[~capped], rtol=1e-2)


def test_standing_wave_limits() -> None:
    g, k = 9.81, np.array([0.5, 3.0])
    deep = standing_wave_frequency(k, d=50.0, g=g)
    assert np.allclose(deep, np.sqrt(g * k), rtol=1e-12)
    shallow = standing_wave_frequency(k, d=1e-4, g=g)
    assert np.allclose(shallow, k * np.sqrt(g * 1e-4), rtol=1e-6)
    # omega^2 = g k tanh(k d) at an intermediate depth, for mode 2 of a 1 m tank.
    k2 = 2 * np.pi / 1.0
    assert standing_wave_frequency(k2, d=0.15, g=g) ** 2 == pytest.approx(
        g * k2 * np.tanh(k2 * 0.15), rel=1e-14
    )
    assert standing_wave_viscous_decay_rate(k2, 1e-6) == pytest.approx(2e-6 * k2**2, rel=1e-14)


def test_compressible_standing_wave_against_a_shooting_solution() -> None:
    """The closed form of the weakly compressible dispersion relation against an independent
    integration of its ODE: ``c^2 Y'' - g Y' + (omega^2 - c^2 k^2) Y = 0`` from the bed
    (Y = 1, Y' = 0) must meet the surface condition ``omega^2 Y = g Y'`` at the root."""
    from scipy.integrate import solve_ivp

    g, k, d, c = 9.81, np.pi, 0.5, 22.0
    omega = standing_wave_frequency_compressible(k, d, c, g)

    def surface_residual(w: float) -> float:
        sol = solve_ivp(
            lambda _y, s: [s[1], (g * s[1] - (w * w - c * c * k * k) * s[0]) / (c * c)],
            (0.0, d),
            [1.0, 0.0],
            rtol=1e-12,
            atol=1e-14,
        )
        y_d, dy_d = sol.y[:, -1]
        return (w * w * y_d - g * dy_d) / (g * dy_d)

    assert abs(surface_residual(omega)) < 1e-8
    # a 1e-4 change of omega moves the residual by far more than that tolerance
    assert abs(surface_residual(omega * (1 + 1e-4))) > 1e-5
    # compressibility lowers the frequency (by 4.0e-4 here) and vanishes as c grows
    incompressible = float(standing_wave_frequency(k, d, g))
    assert omega / incompressible - 1 == pytest.approx(-4.04e-4, rel=0.01)
    assert standing_wave_frequency_compressible(k, d, 1e5, g) == pytest.approx(
        incompressible, rel=1e-8
    )


RHEOLOGY = {"d_s": 5e-4, "rho_star": RHO_G, "mu1": MU1, "mu2": MU2, "I0": I0}


def test_mu_i_viscosity_gives_coulomb_stress_in_simple_shear() -> None:
    """E5: with gamma_dot = du/dy, ``eta gamma_dot = mu(I) p_e`` (SPEC §1.8, §7 item 2)."""
    gamma_dot = np.geomspace(0.1, 1e3, 9)[:, None]
    p = np.geomspace(10.0, 1e4, 7)[None, :]
    eta = mu_i_viscosity(gamma_dot, p, m=1e9, eta_min=0.0, eta_max=np.inf, **RHEOLOGY)
    inertial = gamma_dot * RHEOLOGY["d_s"] * np.sqrt(RHO_G / p)
    mu_of_i = MU1 + (MU2 - MU1) / (I0 / inertial + 1)
    # Papanastasiou factor 1 - exp(-m gamma_dot) = 1 to round-off for m gamma_dot >= 1e8.
    assert eta.shape == (9, 7)
    assert np.allclose(eta * gamma_dot, mu_of_i * p, rtol=1e-14)


def test_mu_i_viscosity_low_shear_limit_and_clipping() -> None:
    p, m = 500.0, 100.0
    low_shear = MU1 * p * m + (MU2 - MU1) * 5e-4 * np.sqrt(RHO_G * p) / I0
    eta0 = mu_i_viscosity(0.0, p, m=m, eta_min=0.0, eta_max=np.inf, **RHEOLOGY)
    assert eta0 == pytest.approx(low_shear, rel=1e-15)
    # Continuity across the m gamma_dot = 1e-8 switch: the neglected term is m^2 gd/2 ~ 5e-9 m.
    switch = 1e-8 / m
    around = mu_i_viscosity(
        np.array([0.999, 1.001]) * switch, p, m=m, eta_min=0.0, eta_max=np.inf, **RHEOLOGY
    )
    assert np.allclose(around, low_shear, rtol=1e-8)
    clipped = mu_i_viscosity(
        np.array([0.0, 1e-3, 1e3, 1.0, 1.0]),
        np.array([p, p, 1e-6, 0.0, -5.0]),
        m=m,
        eta_min=1e-3,
        eta_max=1e3,
        **RHEOLOGY,
    )
    assert np.array_equal(clipped, [1e3, 1e3, 1e-3, 1e-3, 1e-3])
    assert np.all(np.isfinite(clipped))
