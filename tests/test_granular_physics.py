"""Granular physics: mu(I) rheology, the viscosity pass, the friction boundary, pore pressure,
and small granular scenes (docs/physics.md §1.7-1.10, §2.5, §6.5-6.7).

Unit tests call the kernels directly on hand-made inputs; the scene tests run a periodic dry
layer on a tilted-gravity floor (SPEC §6.5-6.6, against the 1-D FE reference) and a submerged
layer at rest in a closed box (docs/physics.md §6.7).
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest

from cases.analytic import mu_i_viscosity
from cases.fem1d import MuILayer, mu_i_incline_transient
from solver.config import ConfigError, Granular, Numerics, Phase, Physics, PorePressure, ViscousWall
from solver.effective_viscosity import (
    T_ETA,
    T_GRANULAR,
    T_RHO_DRY,
    T_RHO_SUB,
    phase_table,
    update_viscosity,
)
from solver.friction import apply_friction, coulomb_wall_shear, friction_impulse, pair_wall_shear
from solver.geometry import Wall, build_ghosts, lattice_points, segment_table
from solver.integrator import RK4Integrator
from solver.neighbours import build_neighbour_list
from solver.particles import KIND_FLUID, KIND_GHOST, ParticleArrays, make_particles
from solver.pore_pressure import (
    fill_pore_pressure,
    hydrostatic_pore_density,
    local_water_surface,
)
from solver.rheology import regularised_viscosity
from solver.simulation import Scene, simulate
from solver.state import StageConstants, Workspace
from tests.conftest import lattice

MU1 = math.tan(math.radians(20.9))
MU2 = math.tan(math.radians(32.76))
I0 = 0.279
G = 9.81


def _mu(inertial: np.ndarray) -> np.ndarray:
    """mu(I) of docs/physics.md §1.8 (Eq. 25), written out independently of the solver."""
    return MU1 + (MU2 - MU1) / (I0 / inertial + 1.0)


# --- 1. Rheology (SPEC §1.8) -------------------------------------------------------------


def _eta(gdot, pe, *, m=100.0, eta_min=1e-3, eta_max=1e3, d_s=5e-4, rho_star=2500.0):
    return regularised_viscosity(gdot, pe, d_s, rho_star, MU1, MU2, I0, m, eta_min, eta_max)


def test_simple_shear_stress_is_mu_of_i_times_pe():
    # m = 1e6 s makes exp(-m gdot) = 0 for gdot >= 1e-2; eta stays in (0.038, 6.4e6) Pa s,
    # inside [1e-9, 1e9]: neither bound acts, so eta gdot = mu(I) p_e (docs/physics.md §1.1, E5)
    for gdot in (1e-2, 1.0, 1e2):
        for pe in (10.0, 1e3, 1e5):
            eta = _eta(gdot, pe, m=1e6, eta_min=1e-9, eta_max=1e9)
            inertial = gdot * 5e-4 * math.sqrt(2500.0 / pe)
            # round-off of a few flops (fastmath may reorder them)
            assert eta * gdot == pytest.approx(_mu(inertial) * pe, rel=1e-12)


def test_viscosity_has_a_finite_limit_at_zero_shear():
    m, pe, d_s, rho_star = 100.0, 300.0, 5e-4, 2500.0
    limit = MU1 * pe * m + (MU2 - MU1) * d_s * math.sqrt(rho_star * pe) / I0
    eta0 = _eta(0.0, pe, m=m, eta_max=1e9)
    assert np.isfinite(eta0)
    # gdot = 0 takes the limit branch exactly (only the order of the flops differs)
    assert eta0 == pytest.approx(limit, rel=1e-14)
    for gdot in (1e-4, 1e-7, 1e-9, 1.5e-10, 1e-12):
        # (1 - e^{-x})/x = 1 - x/2 + ... and 1/(I0 + I) = (1 - I/I0 + ...)/I0, so the relative
        # departure from the limit is below m gdot + I/I0 (I/I0 = 1e-6 gdot here)
        bound = m * gdot + gdot * d_s * math.sqrt(rho_star / pe) / I0 + 1e-15
        assert abs(_eta(gdot, pe, m=m, eta_max=1e9) / limit - 1.0) <= bound


def test_no_strength_without_pressure_and_the_cap_clips():
    for pe in (0.0, -250.0):
        assert _eta(1.0, pe, eta_min=2e-3) == 2e-3
        assert _eta(0.0, pe, eta_min=2e-3) == 2e-3
    # slow shear under load: the limit mu1 p m ~ 1e4 Pa s is clipped to the cap
    assert _eta(1e-3, 300.0, eta_max=10.0) == 10.0
    # fast shear under a tiny pressure: mu2 p/gdot ~ 6e-9 Pa s is lifted to eta_min
    assert _eta(1e3, 1e-5, eta_min=1e-3) == 1e-3


def test_reference_viscosity_delegates_to_the_solver_kernel():
    gd, pe = np.meshgrid([0.0, 1e-11, 1e-3, 0.5, 30.0, 1e3], [-5.0, 0.0, 1e-3, 50.0, 2e3, 1e5])
    kw = dict(d_s=5e-4, rho_star=2500.0, mu1=MU1, mu2=MU2, I0=I0, m=100.0)
    ref = mu_i_viscosity(gd, pe, **kw, eta_min=1e-3, eta_max=1e3)
    direct = np.vectorize(lambda g, p: _eta(g, p))(gd, pe)
    # the same kernel, inlined under different fastmath flags: last-bit differences only
    np.testing.assert_allclose(ref, direct, rtol=1e-13, atol=0.0)
    assert np.all(np.isfinite(ref))


def test_phase_table_carries_the_regime_constants():
    gran = Granular(d_s_m=4e-3, rho_grain_kg_m3=2500.0, regime="submerged", c_d=0.4)
    table = phase_table([Phase("water", 1000.0, 1e-3), Phase("grains", 1892.0, 1.0, gran)], 0)
    assert table[0, T_GRANULAR] == 0.0 and table[0, T_ETA] == 1e-3
    assert table[1, T_GRANULAR] == 1.0 and table[1, T_RHO_DRY] == 2500.0
    # submerged grains use rho* = c_d rho_w of the water phase (docs/physics.md §1.8)
    assert table[1, T_RHO_SUB] == pytest.approx(0.4 * 1000.0)


def test_a_water_phase_that_names_no_phase_is_a_config_error():
    gran = Granular(d_s_m=4e-3, rho_grain_kg_m3=2500.0, regime="submerged")
    phases = [Phase("water", 1000.0, 1e-3), Phase("grains", 1892.0, 1.0, gran)]
    pt = make_particles(
        np.array([[0.005, 0.005]]),
        np.array([1]),
        np.array([1000.0, 1892.0]),
        np.array([1e-3, 1.0]),
        0.01,
        np.zeros((0, 2)),
        np.zeros((0, 2)),
    )
    with pytest.raises(ConfigError, match="water_phase 2 names no phase"):
        RK4Integrator(
            pt,
            Physics(water_phase=2),
            Numerics(dx_m=0.01, c0_m_s=20.0),
            (0.0, 0.1, 0.0, 0.1),
            phases=phases,
        )
    with pytest.raises(ConfigError, match="need the ambient water"):
        RK4Integrator(
            pt,
            Physics(water_phase=-1),
            Numerics(dx_m=0.01, c0_m_s=20.0),
            (0.0, 0.1, 0.0, 0.1),
            phases=phases,
        )


# --- 2. The viscosity pass: strain rate, LES, p_e (SPEC §1.7-1.9) -------------------------

DX_PATCH = 0.01
GRAINS = Granular(d_s_m=5e-4, rho_grain_kg_m3=2500.0, m_s=1e6, eta_max_pa_s=1e9)


def _arrays(n: int, **given: np.ndarray) -> ParticleArrays:
    """A kernel bundle of n particles: the ``given`` arrays, zeros (fluid, phase 0) elsewhere."""
    dtypes = {"kind": np.int8, "wet": np.int8, "phase": np.int32, "body": np.int32}
    dtypes["ids"] = np.int64
    return ParticleArrays(
        *(
            np.ascontiguousarray(given[f]) if f in given else np.zeros(n, dtypes.get(f, float))
            for f in ParticleArrays._fields
        )
    )


def _constants(**values) -> StageConstants:
    """Stage constants of a plain scene with ``values`` replaced."""
    k = StageConstants.of(Physics(), Numerics(dx_m=DX_PATCH, c0_m_s=C0), 0.0, False, 0.0)
    return k._replace(**values)


def _viscosity_pass(
    velocity, phase: Phase, p: float, cs_l_squared: float = 0.0, shepard: bool = True
):
    """``update_viscosity`` on a 20x20 lattice patch (no ghosts) with u = velocity(x, y).

    Returns eta, gdot, pe and the mask of the interior particles (full kernel support).
    """
    pts = lattice(20, 20, DX_PATCH)
    x, y = pts[:, 0].copy(), pts[:, 1].copy()
    n = len(x)
    h = 2.0 * DX_PATCH
    u, v = velocity(x, y)
    nl = build_neighbour_list(x, y, (0.0, 0.2, 0.0, 0.2), 2.0 * h, 0.1)
    pt = _arrays(
        n,
        x=x,
        y=y,
        u=np.ascontiguousarray(u),
        v=np.ascontiguousarray(v),
        rho=np.full(n, phase.rho0_kg_m3),
        vol=np.full(n, DX_PATCH**2),
    )
    # every particle shows the pass its velocity in wk.uvx (walls.update_ghosts fills it)
    wk = Workspace.allocate(n)._replace(p=np.full(n, p), uvx=pt.u.copy(), uvy=pt.v.copy())
    k = _constants(h=h, water_phase=-1, cs_l_squared=cs_l_squared)
    table, weights = phase_table([phase], -1), np.zeros((2, n))
    update_viscosity(pt, wk, nl.csr, k, table, weights, n, shepard)
    out = {"eta": pt.eta, "gdot": pt.gdot, "pe": pt.pe, "phi_p": pt.phi_p}
    margin = 2.0 * h
    interior = (x > margin) & (x < 0.2 - margin) & (y > margin) & (y < 0.2 - margin)
    assert interior.sum() == 144
    return out["eta"], out["gdot"], out["pe"], interior


WATER = Phase("water", 1000.0, 1e-3)
SHEAR, STRAIN = 2.0, 1.5


def test_the_les_only_viscosity_pass_without_kernel_sums_writes_the_same_fields():
    # water with the LES and no water phase (the Heinrich wedge): the Shepard and fraction sums
    # feed no term there, and skipping them must leave eta, the shear rate and the effective
    # pressure unchanged to the last bit
    with_sums = _viscosity_pass(_simple_shear, WATER, 100.0, cs_l_squared=1e-6)
    without = _viscosity_pass(_simple_shear, WATER, 100.0, cs_l_squared=1e-6, shepard=False)
    for a, b in zip(with_sums[:3], without[:3], strict=True):
        np.testing.assert_array_equal(a, b)
    assert with_sums[1][with_sums[3]].min() > 0.0  # the patch is sheared: a real test


def _simple_shear(x, y):
    return SHEAR * y, 0.0 * x


def _pure_strain(x, y):
    return STRAIN * x, -STRAIN * y


def _rotation(x, y):
    return -SHEAR * y, SHEAR * x


@pytest.mark.parametrize(
    ("velocity", "expected"),
    [
        # simple shear: E = [[0, g/2], [g/2, 0]], sqrt(2 E:E) = |g|
        (_simple_shear, SHEAR),
        # pure strain: E = diag(a, -a), sqrt(2 E:E) = sqrt(4 a^2) = 2|a|
        (_pure_strain, 2.0 * STRAIN),
        # rigid rotation: E = 0
        (_rotation, 0.0),
    ],
    ids=["simple_shear", "pure_strain", "rotation"],
)
def test_shear_rate_of_linear_fields_is_exact(velocity, expected):
    _, gdot, _, interior = _viscosity_pass(velocity, WATER, 0.0)
    # L_i B_i = I makes the gradient exact for linear fields; what remains is the round-off
    # of ~50-term sums of O(|grad u|) terms (measured 3e-15)
    np.testing.assert_allclose(gdot[interior], expected, rtol=0.0, atol=1e-12 * SHEAR)
    # L_i also restores the truncated support at the patch edge (measured 9e-16 there)
    np.testing.assert_allclose(gdot[~interior], expected, rtol=0.0, atol=1e-12 * SHEAR)


def test_les_adds_the_eddy_viscosity():
    cs_l_squared = (0.12 * 4.0 * DX_PATCH) ** 2  # (C_s l)^2 with l = 2h = 4 dx (Eq. 20)
    eta_off, *_ = _viscosity_pass(_simple_shear, WATER, 0.0)
    eta_on, gdot, _, interior = _viscosity_pass(_simple_shear, WATER, 0.0, cs_l_squared)
    assert np.all(eta_off == WATER.eta_pa_s)
    mu_t = 1000.0 * cs_l_squared * SHEAR
    # gdot is exact to round-off (test above), and so is the product
    np.testing.assert_allclose(eta_on[interior] - WATER.eta_pa_s, mu_t, rtol=1e-9)
    assert np.all(eta_on >= eta_off)


def test_granular_particle_under_uniform_pressure():
    grains = Phase("grains", 1500.0, 1.0, GRAINS)
    p = 400.0
    eta, gdot, pe, interior = _viscosity_pass(_simple_shear, grains, p)
    # Shepard average of a constant, over every particle (no ghosts on the patch): round-off
    np.testing.assert_allclose(pe, p, rtol=1e-12)
    inertial = gdot[interior] * GRAINS.d_s_m * np.sqrt(GRAINS.rho_grain_kg_m3 / p)
    # m gdot = 2e6: Papanastasiou factor is 1; eta ~ 0.1 Pa s is far from both bounds
    np.testing.assert_allclose(eta[interior] * gdot[interior], _mu(inertial) * p, rtol=1e-9)
    np.testing.assert_allclose(eta[interior] * SHEAR, _mu(inertial) * p, rtol=1e-9)
    # negative pressure: no frictional strength (docs/physics.md §1.8), p_e clipped to 0
    eta_neg, _, pe_neg, _ = _viscosity_pass(_simple_shear, grains, -100.0)
    assert np.all(pe_neg == 0.0) and np.all(eta_neg == GRAINS.eta_min_pa_s)


# --- 3. Friction boundary (SPEC §2.5) ------------------------------------------------------

D_GHOST, DX_F = 0.004, 0.002  # d_ghost = h = 2 dx


def test_friction_normal_factor_from_plastic_to_elastic():
    # floor normal (0, 1); approach speed 0.3 m/s, no tangential motion
    for distance, factor in [
        (D_GHOST, 1.0),  # 2 beta' (1 - D) = 1 at delta_w = h: the approach is removed
        (D_GHOST / 1.5, 1.5),
        (D_GHOST / 2.0, 2.0),
        (D_GHOST / 4.0, 2.0),  # capped at 2 (elastic reversal)
        (0.0, 2.0),  # beta' uses max(delta_w, 0.1 dx): finite on the wall line
    ]:
        du, dv = friction_impulse(0.0, -0.3, 0.0, 1.0, distance, D_GHOST, DX_F, 0.5, 0.5)
        assert du == 0.0
        assert dv == pytest.approx(0.3 * factor, rel=1e-14)  # a few flops of round-off


def test_friction_leaves_receding_and_sliding_particles_alone():
    assert friction_impulse(0.2, 0.1, 0.0, 1.0, 0.001, D_GHOST, DX_F, 0.5, 0.5) == (0.0, 0.0)
    # tangential motion only: no approach, no impulse (the docs/physics.md §6.8 limitation)
    assert friction_impulse(0.2, 0.0, 0.0, 1.0, 0.001, D_GHOST, DX_F, 0.5, 0.5) == (0.0, 0.0)


def test_friction_tangential_stick_and_coulomb_cap():
    n = np.array([-math.sin(0.3), math.cos(0.3)])  # an inclined wall normal
    t = np.array([n[1], -n[0]])
    vel = -0.2 * n + 0.05 * t  # approach 0.2, slide 0.05 m/s
    d = 0.75 * D_GHOST  # normal factor 2 beta'(1 - D) = 4/3
    factor = 4.0 / 3.0
    # mu_w |J_n|/m = 0.5 * 4/3 * 0.2 = 0.133 >= 0.05: stick, the slip is removed entirely
    du = np.array(friction_impulse(*vel, *n, d, D_GHOST, DX_F, 0.5, 0.5))
    np.testing.assert_allclose(du @ n, 0.2 * factor, rtol=1e-13)
    np.testing.assert_allclose(du @ t, -0.05, rtol=1e-12)
    # mu_w |J_n|/m = 0.1 * 4/3 * 0.2 = 0.0267 < 0.05: Coulomb-capped, against the slip
    du = np.array(friction_impulse(*vel, *n, d, D_GHOST, DX_F, 0.1, 0.5))
    np.testing.assert_allclose(du @ n, 0.2 * factor, rtol=1e-13)
    np.testing.assert_allclose(du @ t, -0.1 * 0.2 * factor, rtol=1e-12)


def test_friction_never_adds_kinetic_energy():
    rng = np.random.default_rng(7)
    for _ in range(2000):
        u, v = rng.uniform(-1.0, 1.0, 2)
        a = rng.uniform(0.0, 2.0 * math.pi)
        distance = rng.uniform(-0.5, 1.5) * D_GHOST
        mu_w, d_loss = rng.uniform(0.0, 2.0), rng.uniform(0.0, 1.0)
        du, dv = friction_impulse(
            u, v, math.cos(a), math.sin(a), distance, D_GHOST, DX_F, mu_w, d_loss
        )
        # |u_n| can only shrink or reverse (factor <= 2) and |u_t| only shrink; D = 0 with the
        # cap is an exact elastic reversal, hence the round-off margin
        assert (u + du) ** 2 + (v + dv) ** 2 <= (u * u + v * v) * (1.0 + 1e-12)


def test_apply_friction_near_a_floor_writes_the_force():
    seg = segment_table([Wall(np.array([[0.0, 0.0], [1.0, 0.0]]))])  # normal (0, 1)
    # approaching grain, approaching water particle, receding grain, grain beyond d_ghost,
    # ghost below the wall
    x = np.array([0.1, 0.2, 0.3, 0.4, 0.5])
    y = np.array([0.5 * D_GHOST, 0.5 * D_GHOST, 0.5 * D_GHOST, 1.2 * D_GHOST, -0.001])
    u = np.array([0.04, 0.04, 0.04, 0.04, 0.04])
    v = np.array([-0.1, -0.1, 0.1, -0.1, -0.1])
    mass = np.array([4e-3, 4e-3, 4e-3, 4e-3, 0.0])
    kind = np.array([KIND_FLUID] * 4 + [KIND_GHOST], np.int8)
    phase = np.array([1, 0, 1, 1, -1], np.int32)
    granular = np.array([False, True])
    fx, fy = np.full(5, np.nan), np.full(5, np.nan)
    u1, v1 = u.copy(), v.copy()
    dt, mu_w = 1e-4, 0.3
    pt = _arrays(5, x=x, y=y, u=u1, v=v1, mass=mass, kind=kind, phase=phase)
    wk = Workspace.allocate(5)._replace(friction_x=fx, friction_y=fy)
    k = _constants(h=D_GHOST, dx=DX_F)
    apply_friction(pt, wk, k, granular, seg, mu_w, 0.5, dt, 5)
    du, dv = friction_impulse(u[0], v[0], 0.0, 1.0, y[0], D_GHOST, DX_F, mu_w, 0.5)
    # factor 2 at delta_w = h/2: v reverses; mu_w |J_n|/m = 0.06 > 0.04: sticks
    assert (du, dv) == pytest.approx((-0.04, 0.2), rel=1e-13)
    assert (u1[0], v1[0]) == pytest.approx((u[0] + du, v[0] + dv), rel=1e-14)
    assert (fx[0], fy[0]) == pytest.approx((mass[0] * du / dt, mass[0] * dv / dt), rel=1e-14)
    np.testing.assert_array_equal(u1[1:], u[1:])
    np.testing.assert_array_equal(v1[1:], v[1:])
    np.testing.assert_array_equal(fx[1:], 0.0)
    np.testing.assert_array_equal(fy[1:], 0.0)


def test_coulomb_wall_shear_sticks_below_the_cap_and_slips_at_it():
    # stick: the no-slip shear itself while |F| <= mu_w F_n
    assert coulomb_wall_shear(-0.2, 1.0, 0.3) == -0.2
    assert coulomb_wall_shear(0.3, 1.0, 0.3) == 0.3
    # slip: the cap mu_w F_n, with the sign of the stick shear
    assert coulomb_wall_shear(-5.0, 2.0, 0.3) == pytest.approx(-0.6, rel=1e-15)
    assert coulomb_wall_shear(5.0, 2.0, 0.3) == pytest.approx(0.6, rel=1e-15)
    # a pulling (negative) normal force carries no friction
    assert coulomb_wall_shear(5.0, -2.0, 0.3) == 0.0


def test_pair_wall_shear_replaces_the_configured_tangential_pair():
    c, fn, mu_w, uit, uwt, u_tilde = -3.0, 10.0, 0.5, 0.4, 0.1, 0.35
    stick = c * (uit - (2.0 * uwt - u_tilde))  # against a no-slip ghost: -1.95, below 5
    # free slip shows u~_t, no slip 2 u_w - u~_t; either way F_t - F_conf = stick - F_conf
    d_free = pair_wall_shear(c, fn, uit, u_tilde, uwt, ViscousWall.FREE_SLIP, mu_w)
    assert d_free == pytest.approx(stick - c * (uit - u_tilde), rel=1e-14)
    d_no = pair_wall_shear(c, fn, uit, 2.0 * uwt - u_tilde, uwt, ViscousWall.NO_SLIP, mu_w)
    assert d_no == pytest.approx(0.0, abs=1e-15)  # stuck on a no-slip wall: nothing changes
    # slipping: the pair carries -mu_w F_n in place of the configured shear
    d_slip = pair_wall_shear(c, 1.0, uit, u_tilde, uwt, ViscousWall.FREE_SLIP, mu_w)
    assert d_slip == pytest.approx(-0.5 - c * (uit - u_tilde), rel=1e-14)


# --- 4. Periodic dry layer on a tilted-gravity floor (SPEC §6.5-6.6) ---------------------

H_LAYER, DX_LAYER, RHO_LAYER, D_S, RHO_GRAIN = 0.02, 0.002, 1500.0, 0.5e-3, 2500.0
M_LAYER, ETA_MAX_LAYER = 100.0, 10.0


def _incline_scene(
    theta_deg: float,
    *,
    viscous_wall: str = "no_slip",
    friction_mu_w: float | None = None,
    m_s: float = M_LAYER,
    viscous_integrator: str = "explicit",
    friction_method: str = "momentum",
    eta_max: float = ETA_MAX_LAYER,
) -> Scene:
    """Dry layer H = 0.02 m on a floor y = 0, periodic in x, gravity tilted by theta.

    Hydrostatic start in the wall-normal direction (linear EOS, c0 = 20 m/s) with
    m = rho(0) dx^2; rho = phi0 rho_g = 1500 kg/m^3; no-slip ghosts unless told otherwise.
    """
    dx, H = DX_LAYER, H_LAYER
    lx = 20 * dx
    walls = [Wall(np.array([[0.0, 0.0], [lx, 0.0]]))]
    ghosts = build_ghosts(walls, dx)
    pts = lattice_points(np.array([[0, 0], [lx, 0], [lx, H], [0, H]]), dx, walls)
    theta = math.radians(theta_deg)
    gx, gy = G * math.sin(theta), -G * math.cos(theta)
    c0 = 20.0
    rho_init = RHO_LAYER + RHO_LAYER * (-gy) * (H - pts[:, 1]) / c0**2
    gran = Granular(
        d_s_m=D_S,
        rho_grain_kg_m3=RHO_GRAIN,
        regime="dry",
        m_s=m_s,
        eta_max_pa_s=eta_max,
    )
    pt = make_particles(
        pts,
        np.zeros(len(pts), int),
        np.array([RHO_LAYER]),
        np.array([1.0]),
        dx,
        ghosts.positions,
        ghosts.normals,
        ghost_volumes=ghosts.volumes,
        rho_init=rho_init,
        mass_from_initial_density=True,
    )
    physics = Physics(
        density_diffusion="incremental_same_phase",
        viscous_wall=viscous_wall,
        gravity_m_s2=(gx, gy),
        friction_mu_w=friction_mu_w,
        friction_method=friction_method,
    )
    numerics = Numerics(
        dx_m=dx, c0_m_s=c0, max_energy_growth=None, viscous_integrator=viscous_integrator
    )
    return Scene(
        pt,
        physics,
        numerics,
        walls,
        (0.0, lx, -6 * dx, H + 0.2),
        [Phase("grains", RHO_LAYER, 1.0, gran)],
        name="incline",
        periodic=(True, False),
    )


def test_evaluate_fills_the_granular_diagnostics_at_rest():
    scene = _incline_scene(18.0)
    integ = RK4Integrator(
        scene.particles,
        scene.physics,
        scene.numerics,
        scene.bounds,
        scene.periodic,
        scene.phases,
        scene.walls,
    )
    integ.evaluate(first_stage=True)
    pt = integ.particles
    f = pt.kind == KIND_FLUID
    y = pt.y[f]
    exact = RHO_LAYER * G * math.cos(math.radians(18.0)) * (H_LAYER - y)
    # at rest, with ghosts at rest: no shear anywhere, so the limit viscosity ~1e4 Pa s is capped
    assert np.all(pt.gdot[f] < 1e-12)
    assert np.all(pt.eta[f] == ETA_MAX_LAYER)
    np.testing.assert_allclose(pt.phi_p[f], 1.0, rtol=1e-14)  # a ratio of equal sums
    # Shepard p_e of the hydrostatic start where the support reaches no free surface: exact
    # (1e-13) in the bulk; measured 2.1e-5 at the first row, whose ghosts extrapolate by Eq. 36
    # with rho_f = rho0 + p/c0^2 while the start is linear in y with rho0
    deep = y < H_LAYER - 4 * DX_LAYER
    np.testing.assert_allclose(pt.pe[f][deep], exact[deep], rtol=1e-4)
    # near the surface the truncated average overestimates (top row: 30 against 14 Pa)
    assert np.all(pt.pe[f][~deep] >= exact[~deep])


T_SAMPLES = (0.05, 0.1)


@cache
def _incline_run(theta_deg: float) -> dict[float, tuple[np.ndarray, np.ndarray]]:
    """(y, u) of the fluid particles at T_SAMPLES."""
    record: dict[float, tuple[np.ndarray, np.ndarray]] = {}

    class Profiles:
        times = np.array(T_SAMPLES)

        def __call__(self, view):
            record[round(view.t, 9)] = (view.y, view.u)

    simulate(_incline_scene(theta_deg), T_SAMPLES[-1], [Profiles()], progress=False)
    return record


@cache
def _fe_reference(theta_deg: float):
    layer = MuILayer(
        H=H_LAYER,
        theta_rad=math.radians(theta_deg),
        phi0=RHO_LAYER / RHO_GRAIN,
        rho_g=RHO_GRAIN,
        d_s=D_S,
        mu1=MU1,
        mu2=MU2,
        I0=I0,
        m=M_LAYER,
        eta_min=1e-3,
        eta_max=ETA_MAX_LAYER,
    )
    return mu_i_incline_transient(layer, times=T_SAMPLES)


def _top_speeds(theta_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Mean top-row speed (SPH, FE at the same heights from the wall line y = 0) per time."""
    fe = _fe_reference(theta_deg)
    sph, ref = [], []
    for k, t in enumerate(T_SAMPLES):
        y, u = _incline_run(theta_deg)[t]
        top = y > H_LAYER - DX_LAYER
        sph.append(u[top].mean())
        ref.append(fe(y[top])[k].mean())
    return np.array(sph), np.array(ref)


def test_layer_below_the_critical_angle_creeps_at_the_cap_rate():
    theta = math.radians(18.0)  # tan 18 deg = 0.325 < mu1 = 0.382
    sph, ref = _top_speeds(18.0)
    # Measured SPH/FE - 1 at 0.05 / 0.1 s: +1.8 % / +2.4 % (eta = eta_max everywhere, so this is
    # the Newtonian viscous operator near the free surface and the no-slip ghosts)
    np.testing.assert_allclose(sph, ref, rtol=0.04)
    # Steady creep carried by the cap (SPEC §6.5): gdot = tan(theta) p/eta_max dominates the
    # Papanastasiou term -ln(1 - tan theta/mu1)/m = 0.019/s, so u(H) = rho g sin(theta) H^2
    # /(2 eta_max) = 0.091 m/s; FE reaches 98.3 % of it by 0.1 s, SPH 100.4 %
    creep = RHO_LAYER * G * math.sin(theta) * H_LAYER**2 / (2.0 * ETA_MAX_LAYER)
    assert sph[1] == pytest.approx(creep, rel=0.04)
    # settled: +14 % from 0.05 to 0.1 s (FE +13 %), against +78 % for the flowing layer at 35 deg
    assert sph[1] / sph[0] < 1.25
    # the whole profile follows the FE creep; measured max |u - u_FE| = 2.4 % of u_FE(H)
    y, u = _incline_run(18.0)[0.1]
    fe = _fe_reference(18.0)(y)[1]
    assert np.max(np.abs(u - fe)) <= 0.04 * ref[1]


def test_layer_above_mu2_accelerates_like_the_fe_reference():
    sph, ref = _top_speeds(35.0)  # tan 35 deg = 0.700 > mu2 = 0.644
    # Measured top speed 0.178 / 0.317 m/s at 0.05 / 0.1 s: x1.78 (FE x1.74); a layer held by
    # friction or the cap settles (18 deg: x1.14)
    assert sph[1] / sph[0] > 1.5
    # Measured SPH/FE - 1 at 0.05 / 0.1 s: +4.5 % / +7.1 % (the SPH profile is slower near the
    # no-slip base, -37 % / -33 % at the first row, and steeper above); bound 10 %
    np.testing.assert_allclose(sph, ref, rtol=0.10)


# --- 5. Pore pressure (SPEC §1.9b, §6.7) -----------------------------------------------------

RHO_W, RHO_M, C0 = 1000.0, 1892.0, 20.0


def test_hydrostatic_pore_density():
    y = np.array([-0.1, 0.0, 0.25, 0.33, 0.5])
    rho_w = hydrostatic_pore_density(y, 0.33, RHO_W, G, C0)
    expected = RHO_W + RHO_W * G * np.array([0.43, 0.33, 0.08, 0.0, 0.0]) / C0**2
    np.testing.assert_allclose(rho_w, expected, rtol=1e-15)


def test_local_water_surface():
    dx = 0.01
    x = np.array([0.005, 0.006, 0.015, 0.025, 0.5, -0.3, 0.035])
    y = np.array([0.095, 0.055, 0.045, 0.3, 0.03, 0.02, 0.8])
    water = np.array([True, True, True, False, True, True, False])
    # bin 0: highest of 0.095, 0.055 and the clipped x = -0.3 (0.02); bin 3: clipped x = 0.5;
    # bin 2: only a non-water particle; every top is the highest particle + dx/2
    surface = local_water_surface(x, y, water, 0.0, dx, 4)
    np.testing.assert_allclose(surface, [0.1, 0.05, -np.inf, 0.035], rtol=1e-15)  # y + dx/2


@pytest.mark.parametrize("option", list(PorePressure), ids=["A", "B", "C"])
def test_fill_pore_pressure_options(option):
    dx = 0.01
    # water (phase 0), two wet grains (phase 1), a dry grain, a wet grain in a bin without
    # water, a second fluid (phase 2), a ghost whose pore pressure update_ghosts owns, and a
    # wet grain above the local water surface
    x = np.array([0.005, 0.005, 0.015, 0.005, 0.025, 0.015, 0.005, 0.015])
    y = np.array([0.06, 0.02, 0.03, 0.02, 0.01, 0.03, -0.005, 0.07])
    p = np.array([400.0, 1500.0, 900.0, 1500.0, 700.0, 300.0, 0.0, 200.0])
    rho_w = np.array([0.0, 1000.5, 1000.25, 1000.5, 1000.125, 0.0, 0.0, 1000.0625])
    rho0 = np.array([RHO_W, RHO_M, RHO_M, RHO_M, RHO_M, 1200.0, 0.0, RHO_M])
    kind = np.array([KIND_FLUID] * 6 + [KIND_GHOST, KIND_FLUID], np.int8)
    phase = np.array([0, 1, 1, 1, 1, 2, -1, 1], np.int32)
    wet = np.array([0, 1, 1, 0, 1, 0, 0, 1], np.int8)
    granular = np.array([False, True, False])
    surface = np.array([0.1, 0.05, -np.inf])
    p_pore = np.full(8, 123.0)
    pt = _arrays(8, x=x, y=y, rho_w=rho_w, rho0=rho0, kind=kind, phase=phase, wet=wet)
    wk = Workspace.allocate(8)._replace(p=p, p_pore=p_pore)
    k = _constants(
        water_phase=0, rho_w0=RHO_W, c0=C0, g_abs=G, x_min=0.0, dx=dx, pore_option=int(option)
    )
    fill_pore_pressure(pt, wk, k, granular, surface, 8)
    wet_grains = [1, 2, 4, 7]
    if option == PorePressure.A:
        expected = C0**2 * (rho_w[wet_grains] - RHO_W)
    elif option == PorePressure.B:
        # hydrostatic below the local surface; none without water or above the surface
        expected = RHO_W * G * np.array([0.1 - 0.02, 0.05 - 0.03, 0.0, 0.0])
    else:
        expected = RHO_W / RHO_M * p[wet_grains]
    np.testing.assert_allclose(p_pore[wet_grains], expected, rtol=1e-14)
    assert p_pore[0] == 400.0  # water shows its own pressure
    assert p_pore[3] == 0.0 and p_pore[5] == 0.0  # dry grain, non-water fluid
    assert p_pore[6] == 123.0  # ghosts untouched


H_G, H_W, DX_SUB, L_BOX = 0.04, 0.06, 0.005, 0.1
PE_SCALE = (RHO_M - RHO_W) * G * H_G  # p_e at the floor, 350 Pa


def _submerged_scene(delta: float) -> Scene:
    """Flat submerged granular layer under still water in a closed box (docs/physics.md §6.7).

    Hydrostatic start by layers (linear EOS), m = rho(0) dx^2, hydrostatic pore water.
    """
    dx, d = DX_SUB, H_G + H_W
    top = d + 5 * dx
    walls = [Wall(np.array([[0.0, top], [0.0, 0.0], [L_BOX, 0.0], [L_BOX, top]]))]
    ghosts = build_ghosts(walls, dx)
    pts = lattice_points(np.array([[0, 0], [L_BOX, 0], [L_BOX, d], [0, d]]), dx, walls)
    y = pts[:, 1]
    grain = y < H_G
    p = np.where(grain, RHO_W * G * H_W + RHO_M * G * (H_G - y), RHO_W * G * (d - y))
    rho0 = np.where(grain, RHO_M, RHO_W)
    pt = make_particles(
        pts,
        grain.astype(int),
        np.array([RHO_W, RHO_M]),
        np.array([1e-3, 1.0]),
        dx,
        ghosts.positions,
        ghosts.normals,
        ghost_volumes=ghosts.volumes,
        rho_init=rho0 + p / C0**2,
        mass_from_initial_density=True,
    )
    pt.rho_w[: len(pts)][grain] = hydrostatic_pore_density(y[grain], d, RHO_W, G, C0)
    # eta_max = 10 Pa s keeps the viscous step (0.125 h^2 rho/eta = 2.4e-3 s) above the
    # acoustic one (6.25e-4 s)
    gran = Granular(d_s_m=4e-3, rho_grain_kg_m3=2500.0, regime="submerged", eta_max_pa_s=10.0)
    return Scene(
        pt,
        Physics(water_phase=0, pore_pressure="A"),
        Numerics(dx_m=dx, c0_m_s=C0, delta=delta),
        walls,
        (-6 * dx, L_BOX + 6 * dx, -6 * dx, top + 6 * dx),
        [Phase("water", RHO_W, 1e-3), Phase("grains", RHO_M, 1.0, gran)],
        name="submerged_layer",
    )


def _run_submerged(delta: float) -> tuple[float, Scene, dict[int, tuple[float, float]]]:
    """Largest interior |p_e - exact|/PE_SCALE over t = 0.025..0.2 s, the final scene and the
    initial (rho, rho_w) of each grain by id."""
    scene = _submerged_scene(delta)
    pt = scene.particles
    grains = np.flatnonzero((pt.kind == KIND_FLUID) & (pt.phase == 1))
    start = {int(pt.ids[i]): (pt.rho[i], pt.rho_w[i]) for i in grains}
    errors = []

    class EffectivePressure:
        times = np.round(np.arange(1, 9) * 0.025, 9)

        def __call__(self, view):
            g = view.phase == 1
            # below the layer top by 2h, where the Shepard average sees no water particle
            inside = g & (view.y < H_G - 4 * DX_SUB)
            exact = (RHO_M - RHO_W) * G * (H_G - view.y[inside])
            errors.append(np.max(np.abs(view.pe[inside] - exact)) / PE_SCALE)

    summary = simulate(scene, 0.2, [EffectivePressure()], progress=False)
    assert summary.status == "ok" and len(errors) == 8
    return max(errors), scene, start


def test_submerged_layer_at_rest_without_diffusion():
    error, scene, start = _run_submerged(delta=0.0)
    # Measured 2.8 % of (rho_0m - rho_w) g H_g: the acoustic start-up transient (repeating every
    # 0.075 s in these samples) moves p_e of the whole layer by up to +-9.8 Pa
    assert error < 0.04
    pt = scene.particles
    grains = np.flatnonzero((pt.kind == KIND_FLUID) & (pt.phase == 1))
    rho_0 = np.array([start[int(k)][0] for k in pt.ids[grains]])
    rho_w0 = np.array([start[int(k)][1] for k in pt.ids[grains]])
    # option A without diffusion: rho_w and rho share the divergence, and RK4 is linear in
    # them, so rho_w/rho_w(0) = rho/rho(0); measured 2e-15 after 320 steps (round-off)
    np.testing.assert_allclose(pt.rho_w[grains] / rho_w0, pt.rho[grains] / rho_0, rtol=1e-12)
    assert np.max(np.abs(pt.rho[grains] / rho_0 - 1.0)) > 1e-6  # the layer did move


def test_submerged_layer_at_rest_with_diffusion():
    error, _, _ = _run_submerged(delta=0.1)
    # Measured 5.8 % (20 Pa, by 0.2 s; it levels off at 5-6 % up to 0.5 s): with delta = 0.1 the
    # pore water drains 13 Pa below hydrostatic while the total pressure rises 5 Pa; bound 8 %
    assert error < 0.08


def test_friction_boundary_supplies_little_basal_friction_to_a_sliding_plug():
    """SPEC 6.8b with the paper's momentum method (``friction_method = "momentum"``, still the
    default): a near-rigid granular plug (eta = eta_max everywhere: m so large that the
    regularised viscosity always exceeds the cap) on free-slip ghosts, mu_w = 0.3 on a 30 deg
    incline. Coulomb sliding would accelerate it at g (sin - mu cos) = 2.36 m/s^2; the friction
    impulse is proportional to the approach impulse, which the ghost pressure keeps near zero,
    so the plug slides almost freely (g sin = 4.9 m/s^2). The test documents the limitation of
    that method, it does not hide it; the traction method (tests below) supplies the friction.
    Measured with eta_max = 1e3 as well: 4.904 m/s^2 here, and 3.353 m/s^2 = g sin 20 deg on
    20 deg with mu_w = tan 30 deg, where the plug should stay at rest."""
    theta = math.radians(30.0)
    scene = _incline_scene(
        30.0,
        viscous_wall="free_slip",
        friction_mu_w=0.3,
        m_s=1e9,
        viscous_integrator="rkl2",
        friction_method="momentum",
    )

    class Mean:
        times = np.array([0.02, 0.06])

        def __init__(self):
            self.u = {}

        def __call__(self, view):
            self.u[view.t] = float(np.mean(view.u))

    obs = Mean()
    simulate(scene, 0.06, [obs], progress=False)
    accel = (obs.u[0.06] - obs.u[0.02]) / 0.04
    coulomb = G * (math.sin(theta) - 0.3 * math.cos(theta))
    frictionless = G * math.sin(theta)
    supplied = (frictionless - accel) / (frictionless - coulomb)
    # measured: accel 4.904 m/s^2 = g sin(theta), i.e. none of the Coulomb friction (the
    # plug never approaches the wall); the bound says "far less than half", which is what the
    # limitation means for the slides, and allows for round-off below zero
    assert -0.05 <= supplied < 0.5


class _MeanSpeed:
    """Mean down-slope speed of the fluid particles at the given times."""

    def __init__(self, times: tuple[float, ...]) -> None:
        self.times = np.array(times)
        self.u: dict[float, float] = {}

    def __call__(self, view) -> None:
        self.u[round(view.t, 9)] = float(np.mean(view.u))


def _traction_plug(theta_deg: float, mu_w: float, eta_max: float, integrator: str, times):
    """The plug of SPEC 6.8b with the traction method; mean speeds at ``times``."""
    scene = _incline_scene(
        theta_deg,
        viscous_wall="free_slip",
        friction_mu_w=mu_w,
        m_s=1e9,
        viscous_integrator=integrator,
        friction_method="traction",
        eta_max=eta_max,
    )
    obs = _MeanSpeed(times)
    summary = simulate(scene, times[-1], [obs], progress=False)
    assert summary.status == "ok"
    return obs.u, scene


def test_traction_friction_holds_a_plug_below_its_friction_angle():
    """SPEC 6.8b, traction method: 20 deg with mu_w = tan 30 deg (tan 20 = 0.36 < 0.58). The
    wall holds the plug like a no-slip viscous wall, so it creeps at the rate of its cap
    eta_max = 1e3 Pa s and no faster; the momentum method lets it slide at g sin 20 deg
    (3.35 m/s^2: 0.335 m/s by 0.1 s)."""
    theta = math.radians(20.0)
    u, scene = _traction_plug(20.0, math.tan(math.radians(30.0)), 1.0e3, "rkl2", (0.05, 0.1))
    # Bound, derived: the steady no-slip creep of the layer, mean of the parabolic profile,
    # rho g sin(theta) H^2 / (3 eta_max) = 6.7e-4 m/s (reached after H^2/nu = 6e-4 s), plus
    # the Strang splitting offset of the RKL2 step: the A step adds g sin(theta) dt = 8.4e-4
    # m/s before the viscous half step takes it back, dt = cfl h / c0 = 2.5e-4 s. Measured
    # 8.3e-4 m/s at 0.05 and 0.1 s (bound 1.5e-3 m/s).
    dt = scene.numerics.cfl * scene.numerics.h_m / scene.numerics.c0_m_s
    creep = RHO_LAYER * G * math.sin(theta) * H_LAYER**2 / (3.0 * 1.0e3)
    bound = creep + G * math.sin(theta) * dt
    assert 0.0 < u[0.05] < bound
    assert 0.0 < u[0.1] < bound
    # settled: no acceleration (a slipping plug would gain 0.17 m/s over these 0.05 s); measured
    # -0.4 % from 0.05 to 0.1 s (the creep still slowing); bound +1 %
    assert u[0.1] <= 1.01 * u[0.05]


@pytest.mark.parametrize(("integrator", "eta_max"), [("explicit", 10.0), ("rkl2", 1.0e3)])
def test_traction_friction_slides_a_plug_at_the_coulomb_acceleration(integrator, eta_max):
    """SPEC 6.8b, traction method: 30 deg with mu_w = 0.3 (tan 30 = 0.58 > 0.3): every pair
    slips, the wall carries mu_w times its normal load M g cos(theta), and the plug's mean
    acceleration is g (sin - mu_w cos) = 2.356 m/s^2, with the viscous term in the RK4 rates
    (eta_max = 10 Pa s, explicit) or super-time-stepped (eta_max = 1e3, RKL2)."""
    theta = math.radians(30.0)
    u, _ = _traction_plug(30.0, 0.3, eta_max, integrator, (0.02, 0.06))
    accel = (u[0.06] - u[0.02]) / 0.04
    exact = G * (math.sin(theta) - 0.3 * math.cos(theta))
    # Measured +0.08 % (explicit, eta_max 10) and +0.07 % (RKL2, eta_max 1e3); the mean
    # acceleration is exactly (M g sin - wall shear)/M, so what is left is the normal load's
    # acoustic ringing over the window, the normal contact impulse kept after the step and pairs
    # whose normal force turns negative. Bound 0.5 %: 6 times the larger, and 0.5 % of the
    # friction (0.5 % of a = 0.012 m/s^2, against mu_w g cos = 2.55 m/s^2); the momentum method
    # is off by +108 %.
    assert accel == pytest.approx(exact, rel=0.005)
