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
    # Band from what the method can do: the Morris Laplacian is second order on a lattice and
    # the wall error stays within h of the wall (the case's expected_order), so the observed L2
    # order between L/10 and L/20 must lie in [1.5, 2.5] (measured 2.15 Poiseuille, 2.28
    # Couette; with the paper's 0.01 h^2 regularisation it was 1.22 and 0.9, the 1.5 % floor).
    # The error at L/20 is bounded at 1 % (measured 0.45 % and 0.19 %).
    coarse = run(tmp_path, name)
    fine = run(tmp_path, name, dx=0.005)
    assert coarse["status"] == "ok" and fine["status"] == "ok"
    e_c, e_f = coarse["metrics"]["u_l2_rel_max"], fine["metrics"]["u_l2_rel_max"]
    order = math.log(e_c / e_f) / math.log(2.0)
    assert 1.5 < order < 2.5
    assert e_f < 0.01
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
    # Before the strained lattice breaks up the decay follows exp(2bt) with either scheme:
    # measured velocity error 0.5 % (corrected divergence, delta+ shifting) and 1.2 % (the
    # paper's scheme), kinetic-energy error 0.3 % and 0.4 % at t = 0.1 s on 25 x 25 particles.
    res = run(tmp_path, "taylor-green")
    assert res["metrics"]["u_l2_rel_t0.1"] < 0.03
    assert res["metrics"]["ke_relerr_t0.1"] < 0.02


def test_taylor_green_shifting_and_corrected_divergence_remove_the_disorder_floor(tmp_path):
    # On 25 x 25 particles to 0.5 s the paper's scheme (no shifting, plain divergence) loses
    # 34 % of the kinetic energy to the broken-up lattice (u L2 error 31 % at 0.3 s); with the
    # corrected divergence and delta+ shifting the errors are 0.5 % and 3.0 % (measured).
    # Bounds halfway in log between the two: the test fails if either remedy stops working.
    good = run(tmp_path, "taylor-green")["metrics"]
    paper = run(tmp_path, "taylor-green", shifting=False, velocity_divergence="plain")["metrics"]
    assert paper["ke_relerr_max"] > 0.1 and paper["u_l2_rel_max"] > 0.1
    assert good["ke_relerr_max"] < 0.03 and good["u_l2_rel_max"] < 0.1
