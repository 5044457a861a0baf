"""Periodic sides: images give every particle its periodic neighbours, and the physics sees
no seam (momentum conserved, a uniform state stays uniform)."""

import numpy as np

from solver.config import Numerics, Physics
from solver.integrator import RK4Integrator
from solver.particles import make_particles
from tests.conftest import lattice


def periodic_integrator(pts, rho=None, vel=None, periodic=(True, True), box=0.15):
    dx = 0.01
    pt = make_particles(
        pts,
        np.zeros(len(pts), int),
        np.array([1000.0]),
        np.array([0.01]),
        dx,
        np.zeros((0, 2)),
        np.zeros((0, 2)),
        rho_init=rho,
    )
    if vel is not None:
        pt.u[:], pt.v[:] = vel
    return RK4Integrator(
        pt,
        Physics(gravity_m_s2=(0.0, 0.0)),
        Numerics(dx_m=dx, c0_m_s=20.0),
        (0.0, box, 0.0, box),
        periodic,
    )


def test_images_supply_exactly_the_periodic_neighbours():
    pts = lattice(15, 15, 0.01, jitter=0.2, seed=4)
    integ = periodic_integrator(pts)
    full, nl, n = integ.full, integ.neighbours, integ.n_owned
    support = integ.numerics.support_m
    for i in range(0, n, 7):
        js = nl.index[nl.start[i] : nl.start[i + 1]]
        d = np.hypot(full.x[i] - full.x[js], full.y[i] - full.y[js])
        got = sorted(integ.origin[j - n] if j >= n else j for j in js[d < support])
        dxp = (full.x[:n] - full.x[i] + 0.075) % 0.15 - 0.075
        dyp = (full.y[:n] - full.y[i] + 0.075) % 0.15 - 0.075
        want = sorted(np.flatnonzero((np.hypot(dxp, dyp) < support) & (np.arange(n) != i)))
        assert got == want


def test_uniform_state_stays_uniform_and_momentum_is_conserved():
    pts = lattice(15, 15, 0.01)
    integ = periodic_integrator(pts, vel=(0.3, -0.2))
    integ.evaluate(first_stage=True)
    n = integ.n_owned
    # a uniform moving lattice is an exact steady state across the seams
    assert np.abs(integ.work.ax[:n]).max() < 1e-9 and np.abs(integ.work.drho[:n]).max() < 1e-9
    rng = np.random.default_rng(1)
    integ2 = periodic_integrator(
        lattice(15, 15, 0.01, jitter=0.2, seed=2),
        rho=1000 * (1 + 0.01 * rng.standard_normal(225)),
        vel=(rng.standard_normal(225), rng.standard_normal(225)),
    )
    integ2.evaluate(first_stage=True)
    m, wk = integ2.particles.mass, integ2.work
    total = np.array([np.sum(m * wk.ax[:n]), np.sum(m * wk.ay[:n])])
    assert np.abs(total).max() < 1e-12 * np.sum(m * np.hypot(wk.ax[:n], wk.ay[:n]))


def test_particles_wrap_instead_of_leaving():
    from solver.simulation import Scene, simulate

    pts = lattice(15, 15, 0.01)
    pt = make_particles(
        pts,
        np.zeros(len(pts), int),
        np.array([1000.0]),
        np.array([0.01]),
        0.01,
        np.zeros((0, 2)),
        np.zeros((0, 2)),
    )
    pt.u[:] = 1.0
    scene = Scene(
        pt,
        Physics(gravity_m_s2=(0.0, 0.0)),
        Numerics(dx_m=0.01, c0_m_s=20.0),
        [],
        (0.0, 0.15, 0.0, 0.15),
        [],
        periodic=(True, True),
    )
    summary = simulate(scene, 0.2, progress=False)
    assert summary.n_deactivated == 0 and scene.particles.n_fluid == 225
    assert scene.particles.x.min() >= -0.01 and scene.particles.x.max() <= 0.16
