"""Poiseuille and Couette start-up against their exact and FE references (SPEC §6.2-6.3)."""

import math

import pytest

from cases.harness import run_case
from cases.registry import get_case


def run(tmp_path, name, tier="smoke", **sets):
    case = get_case(name)
    params = case.resolve(tier, sets={k: str(v) for k, v in sets.items()})
    return run_case(case, params, tmp_path / f"{name}-{params['dx']}", tier=tier, progress=False)


@pytest.mark.parametrize("name", ["poiseuille", "couette"])
def test_error_is_small_and_falls_under_refinement(tmp_path, name):
    # Band from what the method can do: the Morris Laplacian is second order on a lattice, the
    # no-slip ghost velocity first order at the wall, so the observed L2 order between L/10
    # and L/20 must lie in [0.7, 2.5] (measured 1.22 Poiseuille, 0.9 Couette). The absolute
    # error at the finer (L/20) resolution is bounded at 3 % (measured 1.5 % and 0.6 %).
    coarse = run(tmp_path, name)
    fine = run(tmp_path, name, dx=0.005)
    assert coarse["status"] == "ok" and fine["status"] == "ok"
    e_c, e_f = coarse["metrics"]["u_l2_rel_max"], fine["metrics"]["u_l2_rel_max"]
    order = math.log(e_c / e_f) / math.log(2.0)
    assert 0.7 < order < 2.5
    assert e_f < 0.03
    # The flow stays parallel. Rows sliding past each other leave a small lattice noise
    # (measured |v| = 4e-5 and 5e-5 of the velocity scale); a defect at the periodic seam
    # would show at the percent level.
    assert coarse["metrics"]["v_linf_rel_t0.2"] < 1e-3


def test_two_layer_poiseuille_against_the_fe_reference(tmp_path):
    res = run(tmp_path, "poiseuille", rho_upper=2000.0, eta_upper=2.5)
    assert res["reference"]["fe_observed_order"] == pytest.approx(3.0, abs=0.3)
    # measured 2.0 % at L/10 (interface and walls carry the error); bound 5 %
    assert res["metrics"]["u_l2_rel_max"] < 0.05


def test_taylor_green_early_decay_matches_the_exact_viscous_rate(tmp_path):
    # Before particle disorder sets in (no shifting yet) the decay follows exp(2bt): measured
    # velocity error 1.2 % and kinetic-energy error 0.7 % at t = 0.1 s on 25 x 25 particles.
    res = run(tmp_path, "taylor-green")
    assert res["metrics"]["u_l2_rel_t0.1"] < 0.03
    assert res["metrics"]["ke_relerr_t0.1"] < 0.02
