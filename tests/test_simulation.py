"""The time loop: exact ballistics, degenerate particle counts, sampling, checks that stop."""

import numpy as np
import pytest

from solver.config import Numerics, Physics
from solver.diagnostics import SimulationError
from solver.particles import make_particles
from solver.simulation import Checkpointing, Scene, simulate
from tests.conftest import box_scene


class Recorder:
    def __init__(self, times):
        self.times = np.asarray(times, dtype=float)
        self.views = []

    def __call__(self, view):
        self.views.append(view)


def lone_particles(xy, dx=0.01, v0=(0.0, 0.0), bounds=(-10, 10, -10, 10)):
    pt = make_particles(
        np.asarray(xy, float).reshape(-1, 2),
        np.zeros(len(xy), int),
        np.array([1000.0]),
        np.array([1e-3]),
        dx,
        np.zeros((0, 2)),
        np.zeros((0, 2)),
    )
    pt.u[:], pt.v[:] = v0
    return Scene(pt, Physics(), Numerics(dx_m=dx, c0_m_s=20.0), [], bounds, [])


def test_single_particle_follows_the_parabola_exactly():
    # An isolated particle only feels g; RK4 integrates the quadratic trajectory exactly.
    scene = lone_particles([[0.0, 0.0]], v0=(1.0, 2.0))
    rec = Recorder([0.0, 0.1, 0.35])
    simulate(scene, 0.35, [rec], progress=False)
    assert [v.t for v in rec.views] == [0.0, 0.1, 0.35]  # sampled at the exact times
    for v in rec.views:
        assert v.x[0] == pytest.approx(1.0 * v.t, abs=1e-12)
        assert v.y[0] == pytest.approx(2.0 * v.t - 0.5 * 9.81 * v.t**2, abs=1e-12)


def test_zero_particles_and_two_far_apart_particles_run():
    empty = lone_particles(np.zeros((0, 2)))
    summary = simulate(empty, 0.01, progress=False)
    assert summary.n_steps > 0 and summary.status == "ok"
    simulate(lone_particles([[0.0, 0.0], [1.0, 1.0]]), 0.01, progress=False)


def test_particles_leaving_the_domain_are_deactivated_and_counted():
    scene = lone_particles([[0.0, 0.0], [0.0, 2.0]], bounds=(-1, 1, -0.1, 3))
    summary = simulate(scene, 0.5, progress=False)
    assert summary.n_deactivated == 1 and summary.status == "warning"
    assert "left the domain" in summary.events[0].message
    assert scene.particles.n_fluid == 1


def test_nan_stops_the_run_naming_particle_time_and_quantity():
    scene = box_scene(0.1, 0.05, 0.01)
    scene.particles.rho[3] = np.nan
    bad_id = int(scene.particles.ids[3])
    with pytest.raises(SimulationError) as err:
        simulate(scene, 0.01, progress=False)
    msg = str(err.value)
    assert "non-finite rho" in msg and f"particle {bad_id}" in msg and "t = 0.00000 s" in msg
    assert err.value.summary.status == "unstable"


def test_a_time_step_far_beyond_the_acoustic_limit_is_detected():
    # CFL 3 is above the RK4 stability interval (|lambda dt| <= 2.8) for the acoustic waves.
    scene = box_scene(0.2, 0.1, 0.01, hydrostatic=False, cfl=3.0)
    with pytest.raises(SimulationError) as err:
        simulate(scene, 1.0, progress=False)
    assert "acoustic stability range" in str(err.value)
    assert err.value.info.t < 1.0


def test_hydrostatic_box_stays_at_rest_at_cfl_half():
    scene = box_scene(0.2, 0.1, 0.01, cfl=0.5)
    summary = simulate(scene, 0.2, progress=False)
    assert summary.status == "ok"
    # at rest up to the start-up transient of the surface row: u << sqrt(g d) ~ 1 m/s
    assert np.hypot(scene.particles.u, scene.particles.v).max() < 0.05


def test_checkpoint_resume_reproduces_the_uninterrupted_run(tmp_path):
    ref = box_scene(0.1, 0.05, 0.01)
    simulate(ref, 0.05, progress=False)
    part = box_scene(0.1, 0.05, 0.01)
    ck = tmp_path / "run.ckpt"
    simulate(part, 0.02, progress=False, checkpointing=Checkpointing(str(ck), every_s=0.0))
    assert ck.exists()
    resumed = simulate(part, 0.05, resume_from=str(ck), progress=False)
    assert resumed.t == pytest.approx(0.05)
    # The first part's last step is cut short to land on 0.02 s, which the reference's steps
    # are not: truncation-level differences (a resume within the same run is bit for bit,
    # tests/test_checkpoint.py).
    a, b = ref.particles, part.particles
    np.testing.assert_allclose(np.sort(a.y), np.sort(b.y), rtol=0, atol=1e-12)
