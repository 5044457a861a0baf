"""Storage precision (Numerics.precision): float32 particle arrays, positions kept in float64."""

import numpy as np
import pytest

from cases.registry import get_case
from solver.config import ConfigError, Numerics
from solver.particles import KIND_FLUID, make_particles
from solver.simulation import simulate


def test_an_unknown_precision_is_refused_by_name():
    with pytest.raises(ConfigError, match="precision"):
        Numerics(dx_m=0.01, c0_m_s=10.0, precision="float16")


def test_cast_stores_all_but_the_positions_in_the_new_dtype():
    pt = make_particles(
        np.array([[0.0, 0.0], [0.01, 0.0]]),
        np.zeros(2, np.int32),
        np.array([1000.0]),
        np.array([1e-3]),
        0.01,
        np.array([[0.0, -0.01]]),
        np.array([[0.0, 1.0]]),
    )
    ints = {name: getattr(pt, name).dtype for name in ("phase", "kind", "ids", "body", "wet")}
    pt.cast(np.float32)
    assert pt.x.dtype == pt.y.dtype == np.float64
    assert pt.rho.dtype == pt.u.dtype == pt.mass.dtype == pt.vol.dtype == np.float32
    assert {name: getattr(pt, name).dtype for name in ints} == ints


def _poiseuille_smoke(precision: str):
    case = get_case("poiseuille")
    params = case.resolve("smoke", sets={"precision": precision})
    scene = case.build(params)
    summary = simulate(scene, params["t_end"], progress=False)
    pt = scene.particles
    fluid = pt.kind == KIND_FLUID
    return pt, pt.u[fluid][np.argsort(pt.ids[fluid])], summary.n_steps


def test_float32_storage_follows_the_float64_run_within_its_rounding():
    pt, u32, steps = _poiseuille_smoke("float32")
    _, u64, steps64 = _poiseuille_smoke("float64")
    assert pt.u.dtype == pt.rho.dtype == np.float32 and pt.x.dtype == np.float64
    assert steps == steps64
    # Each step stores the velocity in float32, a relative rounding of at most 2^-24; the
    # viscous start-up flow damps every perturbation, so the roundings at most add up over the
    # steps: |u32 - u64| <= n_steps 2^-24 max|u|. Measured: 0.05 of that bound (40 steps).
    bound = steps * 2.0**-24 * np.max(np.abs(u64))
    assert np.max(np.abs(u32 - u64)) <= bound
