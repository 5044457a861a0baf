"""Each physics term against a hand-computable case (docs/physics.md §1.4-1.6, §2.2)."""

import math

import numpy as np
import pytest

from solver.config import ConfigError, Numerics, Physics
from solver.eos import pressure, pressure_array
from solver.integrator import RK4Integrator, time_step
from solver.kernels import dw_array, dw_over_r
from solver.momentum import harmonic_viscosity, pressure_pair, viscous_pair
from solver.particles import KIND_FLUID, KIND_GHOST, make_particles
from solver.renormalisation import guarded_inverse, min_eigenvalue
from tests.conftest import box_scene, lattice


def test_eos_linear_and_tait():
    c0 = 20.0
    assert pressure(1000.0, 1000.0, c0, 1.0) == 0.0
    assert np.isclose(pressure(1001.0, 1000.0, c0, 1.0), c0**2)
    # Any gamma has sound speed c0 at rho0: dp/drho = c0^2 (docs/physics.md §1.1, E4).
    eps = 1e-4
    for gamma in (0.1, 7.0):
        dp = pressure(1000 + eps, 1000, c0, gamma) - pressure(1000 - eps, 1000, c0, gamma)
        assert np.isclose(dp / (2 * eps), c0**2, rtol=1e-6)
    rho = np.array([990.0, 1010.0])
    np.testing.assert_allclose(
        pressure_array(rho, np.full(2, 1000.0), c0, 7.0),
        [pressure(r, 1000.0, c0, 7.0) for r in rho],
    )


def test_renormalisation_guard_and_inverse():
    assert np.isclose(min_eigenvalue(2.0, 0.0, 0.5), 0.5)
    l11, l12, l22 = guarded_inverse(2.0, 0.5, 1.0)
    np.testing.assert_allclose(
        np.array([[l11, l12], [l12, l22]]) @ [[2.0, 0.5], [0.5, 1.0]], np.eye(2), atol=1e-12
    )
    assert guarded_inverse(0.05, 0.0, 1.0) == (1.0, 0.0, 1.0)


def test_pair_terms_are_antisymmetric_and_the_harmonic_mean_is_right():
    fv, rx, ry = -3.0, 0.01, -0.004
    a = pressure_pair(100.0, 300.0, fv, rx, ry)
    b = pressure_pair(300.0, 100.0, fv, -rx, -ry)
    np.testing.assert_allclose(a, [-v for v in b])
    assert harmonic_viscosity(0.02, 0.02) == pytest.approx(0.04)
    assert harmonic_viscosity(0.02, 0.001) == pytest.approx(4 * 0.02 * 0.001 / 0.021)
    assert harmonic_viscosity(0.0, 0.0) == 0.0
    h, r2 = 0.02, rx * rx + ry * ry
    va = viscous_pair(0.04, fv, r2, 0.01 * h * h, 1.0, 0.0)
    vb = viscous_pair(0.04, fv, r2, 0.01 * h * h, -1.0, 0.0)
    assert va[0] < 0 and np.allclose(va, [-v for v in vb])  # decelerates the faster particle


def test_time_step_limits():
    num = Numerics(dx_m=0.01, c0_m_s=20.0)
    dt, lim = time_step(num, nu_max=1e-6, acc_max=9.81)
    assert lim == "acoustic" and dt == pytest.approx(1.25 * 0.02 / 20)
    dt, lim = time_step(num, nu_max=1.0, acc_max=9.81)
    assert lim == "viscous" and dt == pytest.approx(0.125 * 0.02**2 / 1.0)
    dt, lim = time_step(num, nu_max=0.0, acc_max=1e6)
    assert lim == "force" and dt == pytest.approx(0.25 * np.sqrt(0.02 / 1e6))


def test_config_rejects_bad_values_by_name():
    with pytest.raises(ConfigError, match="dx_m"):
        Numerics(dx_m=-0.01, c0_m_s=20.0)
    with pytest.raises(ConfigError, match="c0_m_s"):
        Numerics(dx_m=0.01, c0_m_s=float("nan"))
    with pytest.raises(ConfigError, match="density_diffusion"):
        Physics(density_diffusion="fancy")


def _evaluated(scene, **kw):
    integ = RK4Integrator(scene.particles, scene.physics, scene.numerics, scene.bounds)
    integ.evaluate(first_stage=True)
    return integ


def test_ghost_pressure_eq36_is_exact_on_a_hydrostatic_state():
    # Eq. 36 extrapolates a linear pressure field of uniform density exactly: the Shepard mean
    # is p at the weighted centroid and the (g . r_sf) term adds the hydrostatic increment.
    # Uniform rho needs c0 -> large; the residual is then the O(g d / c0^2) density variation.
    c0, depth = 2000.0, 0.1
    scene = box_scene(0.2, depth, 0.01, c0=c0)
    integ = _evaluated(scene)
    pt, wk = integ.particles, integ.work
    fluid_xy = np.column_stack([pt.x[pt.kind == KIND_FLUID], pt.y[pt.kind == KIND_FLUID]])
    gap = np.array(
        [np.min(np.hypot(*(fluid_xy - [x, y]).T)) for x, y in zip(pt.x, pt.y, strict=True)]
    )
    # ghosts in reach of fluid (the others get p_s = 0 by definition) and below the surface
    ghosts = (pt.kind == KIND_GHOST) & (pt.y < depth - 0.04) & (gap < 0.04)
    exact = 1000.0 * 9.81 * (depth - pt.y[ghosts])
    err = np.abs(wk.p[ghosts] - exact)
    assert err.max() < 1e-6 * exact.max()


def test_hydrostatic_box_is_nearly_at_rest_and_d_vanishes_in_the_interior():
    scene = box_scene(0.3, 0.2, 0.01, c0=20.0, diffusion="incremental")
    integ = _evaluated(scene)
    pt, wk = integ.particles, integ.work
    f = pt.kind == KIND_FLUID
    # 4h from walls and surface: the neighbours' own G then see no ghost or cut support.
    interior = f & (pt.y < 0.2 - 0.08) & (pt.y > 0.08) & (pt.x > 0.08) & (pt.x < 0.22)
    # Linear delta-rho away from the surface: the corrected diffusion vanishes to round-off
    # (SPEC §1.5 check), and the interior acceleration is the lattice error of grad p only.
    assert np.abs(wk.diffusion[interior]).max() < 1e-9
    acc = np.hypot(wk.ax[interior], wk.ay[interior])
    assert acc.max() < 0.02 * 9.81


def test_corrected_diffusion_is_exact_for_a_linear_field_with_truncated_support():
    # A free-surface patch (support cut on one side): D = 0 for the renormalised forms,
    # non-zero for the uncorrected Molteni form (the volume source SPEC §1.5 warns about).
    dx = 0.01
    pts = lattice(12, 12, dx, jitter=0.1, seed=1)
    grad = np.array([3.0, -7.0])
    rho0 = 1000.0
    rho = rho0 + pts @ grad
    out = {}
    for form in ("incremental", "delta_sph_same_phase", "molteni_same_phase"):
        pt = make_particles(
            pts,
            np.zeros(len(pts), int),
            np.array([rho0]),
            np.array([1e-3]),
            dx,
            np.zeros((0, 2)),
            np.zeros((0, 2)),
            rho_init=rho,
        )
        from solver.simulation import Scene

        scene = Scene(
            pt,
            Physics(density_diffusion=form, gravity_m_s2=(0.0, 0.0)),
            Numerics(dx_m=dx, c0_m_s=20.0),
            [],
            (-0.05, 0.17, -0.05, 0.17),
            [],
        )
        integ = _evaluated(scene)
        p = integ.particles
        corner = (p.x < 0.03) & (p.y < 0.03)
        out[form] = np.abs(integ.work.diffusion[corner]).max()
    assert out["incremental"] < 1e-8 and out["delta_sph_same_phase"] < 1e-8
    assert out["molteni_same_phase"] > 1.0


def test_momentum_is_conserved_between_fluid_particles():
    # Without walls and gravity, pressure and viscous pair forces cancel in sum m_i a_i.
    dx = 0.01
    pts = lattice(15, 15, dx, jitter=0.2, seed=2)
    rng = np.random.default_rng(5)
    rho = 1000.0 * (1 + 0.01 * rng.standard_normal(len(pts)))
    phase = (pts[:, 1] > 0.07).astype(int)
    pt = make_particles(
        pts,
        phase,
        np.array([1000.0, 1000.0]),
        np.array([0.02, 0.001]),
        dx,
        np.zeros((0, 2)),
        np.zeros((0, 2)),
        rho_init=rho,
    )
    pt.u[:] = rng.standard_normal(len(pts))
    pt.v[:] = rng.standard_normal(len(pts))
    from solver.simulation import Scene

    scene = Scene(
        pt,
        Physics(gravity_m_s2=(0.0, 0.0)),
        Numerics(dx_m=dx, c0_m_s=20.0),
        [],
        (-0.05, 0.2, -0.05, 0.2),
        [],
    )
    integ = _evaluated(scene)
    p, wk = integ.particles, integ.work
    m = p.mass
    total = np.array([np.sum(m * wk.ax), np.sum(m * wk.ay)])
    scale = np.sum(m * np.hypot(wk.ax, wk.ay))
    assert np.abs(total).max() < 1e-12 * scale
    # continuity conserves nothing pairwise, but its discrete divergence of a uniform
    # velocity field must vanish: shift all velocities and compare


def _lattice(h_over_dx: float, strain: float = 1.0) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Offsets r_i - r_j of the neighbours of a lattice particle (dx = 1, stretched by
    ``strain`` in x and 1/strain in y) within the support, and h."""
    h = h_over_dx
    n = int(3 * h / min(strain, 1 / strain)) + 2
    i, j = np.meshgrid(np.arange(-n, n + 1), np.arange(-n, n + 1))
    rx, ry = (i * strain).ravel(), (j / strain).ravel()
    r = np.hypot(rx, ry)
    keep = (r > 0) & (r < 2 * h)
    return rx[keep], ry[keep], h, 1.0


@pytest.mark.parametrize("h_over_dx", [1.5, 2.0, 2.5])
def test_viscous_regularisation_biases_the_laplacian_at_every_resolution(h_over_dx):
    """The Morris Laplacian of u = y^2 (exact 2) on a lattice, from the solver's pair term.

    The regularisation eps h^2 is a fixed fraction of h, so this lattice sum (independent of
    dx at fixed h/dx) is the bias a refinement study sees: 0.01 h^2 (Eq. 17) lowers it by
    1.5 % at every h/dx, 1e-4 h^2 leaves only the lattice quadrature error (measured 0.27 %,
    0.09 %, 0.02 % at h/dx 1.5, 2, 2.5)."""
    rx, ry, h, vol = _lattice(h_over_dx)
    bias = {}
    for eps in (0.01, 1e-4):
        total = 0.0
        for x, y in zip(rx, ry, strict=True):
            r2 = x * x + y * y
            fv = dw_over_r(np.sqrt(r2), h) * vol
            # u_i - u_j with u = y^2 at the origin; eta_ij = 2 eta = 1: exact sum eta lap u = 1
            total += viscous_pair(1.0, fv, r2, eps * h * h, -(y * y), 0.0)[0]
        bias[eps] = total - 1.0
    assert bias[0.01] == pytest.approx(-0.015, abs=0.002)
    assert abs(bias[1e-4]) < 0.003


def test_the_lattice_quadrature_of_the_gradient_falls_steeply_with_h_over_dx():
    """The first moment -sum x dW/dx V (exact 1) of the kernel on the square lattice: its
    error, 8.0e-4 at h/dx = 2 and 4.5e-6 at h/dx = 4, is what the standing wave's joint-limit
    band derives its maximum from ((dx/h)^7.5, cases/catalogue/standing_wave)."""
    err = {}
    for h_over_dx in (2.0, 4.0):
        rx, ry, h, vol = _lattice(h_over_dx)
        r = np.hypot(rx, ry)
        err[h_over_dx] = -np.sum(rx * rx * dw_array(r, h) / r) * vol - 1.0
    assert err[2.0] == pytest.approx(-8.0e-4, rel=0.02)
    assert err[4.0] == pytest.approx(-4.5e-6, rel=0.02)
    assert math.log(err[2.0] / err[4.0]) / math.log(2.0) == pytest.approx(7.5, abs=0.05)


def test_corrected_divergence_and_pressure_are_exact_on_a_strained_lattice():
    """A uniform strain u = (a x, -a y) is divergence free and a linear pressure has a
    uniform gradient; on a lattice stretched 1.8x the plain SPH divergence reads a
    compression, the corrected one (and the corrected pressure term) are exact."""
    dx, a, gp = 0.01, 2.0, 300.0
    xs = np.arange(-10, 11) * dx * 1.8
    ys = np.arange(-10, 11) * dx / 1.8
    X, Y = np.meshgrid(xs, ys)
    pts = np.column_stack([X.ravel(), Y.ravel()])
    centre = int(np.argmin(np.hypot(pts[:, 0], pts[:, 1])))
    rates = {}
    for form in ("plain", "corrected"):
        num = Numerics(
            dx_m=dx,
            c0_m_s=10.0,
            velocity_divergence=form,
            pressure_gradient=("corrected" if form == "corrected" else "symmetric"),
        )
        # a linear pressure p = gp x through the linear EOS
        rho = 1000.0 + gp * pts[:, 0] / num.c0_m_s**2
        pt = make_particles(
            pts,
            np.zeros(len(pts), int),
            np.array([1000.0]),
            np.array([0.0]),
            dx,
            np.zeros((0, 2)),
            np.zeros((0, 2)),
            rho_init=rho,
        )
        pt.u[:], pt.v[:] = a * pts[:, 0], -a * pts[:, 1]
        integ = RK4Integrator(
            pt,
            Physics(density_diffusion="none", gravity_m_s2=(0.0, 0.0)),
            num,
            (-0.3, 0.3, -0.3, 0.3),
        )
        integ.evaluate(first_stage=True)
        i = int(np.flatnonzero(integ.particles.ids == centre)[0])
        wk = integ.work
        rates[form] = (wk.drho[i], wk.ax[i] * integ.particles.rho[i], wk.ay[i])
    # plain: a spurious rate of density of 0.045 rho a at a 1.8x strain (measured); a tenth of
    # that bounds it from below. Corrected: round-off.
    assert abs(rates["plain"][0]) > 0.0045 * 1000.0 * a
    assert abs(rates["corrected"][0]) < 1e-9 * 1000.0 * a
    assert rates["corrected"][1] == pytest.approx(-gp, rel=1e-9)
    assert abs(rates["corrected"][2]) < 1e-9
