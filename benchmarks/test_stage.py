"""pytest-benchmark timings of one RK4 stage and one RK4 step on the 120k workload."""

import pytest

from benchmarks.workload import build


@pytest.fixture(scope="module")
def integ():
    it = build()
    it.evaluate(first_stage=True)
    return it


def test_stage_with_diffusion_and_renormalisation(benchmark, integ):
    benchmark(integ.evaluate, True)


def test_stage_with_frozen_diffusion(benchmark, integ):
    benchmark(integ.evaluate, False)


def test_full_rk4_step(benchmark, integ):
    benchmark.pedantic(integ.step, args=(1e-9,), rounds=5, iterations=1)
