"""Granular rheology model forms (solver.rheology_forms, dispatched in solver.effective_viscosity):
simple-shear stress against each closed-form law, the cap, zero pressure, the choice of the form
by name (solver.config, the Python granular cases and a TOML phase)."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from cases.case import CaseError
from cases.declarative import CaseFileError, load_case_file
from cases.harness import run_case
from cases.registry import get_case
from solver.config import RHEOLOGY_FORMS, ConfigError, Granular, Phase
from solver.effective_viscosity import _granular_viscosity, phase_table
from solver.rheology import regularised_viscosity

GRANULAR_FILE = Path(__file__).parent / "data" / "toml_case" / "submerged_layer.toml"
D_S, RHO_GRAIN = 4.0e-3, 2500.0
# A wide clip so that no point of the shear tests is capped, and m so large that the
# Papanastasiou factor is exact: its relative error on the yield term is exp(-m gamma_dot),
# exp(-1e5) = 0 in double precision at the smallest rate tested (0.1 1/s).
WIDE = {"eta_min_pa_s": 1e-9, "eta_max_pa_s": 1e12, "m_s": 1e6}
RATES = (0.1, 1.0, 10.0, 100.0)
PRESSURES = (10.0, 100.0, 1000.0)
# Round-off only: each law is a dozen flops, each good to 1.1e-16 relative, rearranged from the
# closed form (J p_e / gamma_dot -> eta_f, ...) and under fastmath; 1e-12 is ~100x that.
RTOL = 1e-12
HB = {"yield_stress_pa": 50.0, "consistency_pa_sn": 2.0}


def eta_of(gran: Granular, gdot: float, pe: float) -> float:
    """The viscosity the effective-viscosity pass gives a dry grain with these gamma_dot, p_e
    (Shepard sums of one particle: p_e = sp / sw), by the body of its loop."""
    table = phase_table([Phase("grains", 1500.0, 1.0, gran)], -1)
    eta, p_eff, phi_eq = _granular_viscosity(table, 0, 0, gdot, 1.0, pe, 0.0, 0.0)
    assert p_eff == max(pe, 0.0)
    assert phi_eq == 0.0
    return eta


def grains(rheology: str, **kw: float) -> Granular:
    return Granular(D_S, RHO_GRAIN, rheology=rheology, **{**WIDE, **kw})


def mu_j_closed(j: float, g: Granular) -> float:
    """Boyer, Guazzelli & Pouliquen (2011): mu(J) = mu1 + (mu2 - mu1)/(1 + J0/J) + J +
    5/2 phi_c J^(1/2)."""
    return g.j_mu1 + (g.j_mu2 - g.j_mu1) / (1.0 + g.j0 / j) + j + 2.5 * g.phi_c * math.sqrt(j)


@pytest.mark.parametrize("gdot", RATES)
@pytest.mark.parametrize("pe", PRESSURES)
def test_simple_shear_stress_is_the_closed_form_law(gdot: float, pe: float) -> None:
    mu_i = grains("mu_i")
    inertial = gdot * D_S * math.sqrt(RHO_GRAIN / pe)
    tau_mu_i = (mu_i.mu1 + (mu_i.mu2 - mu_i.mu1) / (1.0 + mu_i.i0 / inertial)) * pe
    assert eta_of(mu_i, gdot, pe) * gdot == pytest.approx(tau_mu_i, rel=RTOL)
    for n in (0.5, 1.0, 1.5):
        hb = grains("herschel_bulkley", flow_index=n, **HB)
        tau_hb = 50.0 + 2.0 * gdot**n
        assert eta_of(hb, gdot, pe) * gdot == pytest.approx(tau_hb, rel=RTOL)
    newt = grains("newtonian", eta_newtonian_pa_s=3.0)
    assert eta_of(newt, gdot, pe) * gdot == pytest.approx(3.0 * gdot, rel=RTOL)
    mu_j = grains("mu_j", eta_fluid_pa_s=1e-3)
    j = 1e-3 * gdot / pe
    assert eta_of(mu_j, gdot, pe) * gdot == pytest.approx(mu_j_closed(j, mu_j) * pe, rel=RTOL)
    vi = grains("visco_inertial", eta_fluid_pa_s=1e-3)
    k = j + vi.k_alpha * inertial**2
    # Trulsson et al. (2012): the contact part in K, the hydrodynamic part in J
    mu_k = vi.j_mu1 + (vi.j_mu2 - vi.j_mu1) / (1.0 + vi.j0 / k) + j + 2.5 * vi.phi_c * math.sqrt(j)
    assert eta_of(vi, gdot, pe) * gdot == pytest.approx(mu_k * pe, rel=RTOL)


def test_default_form_is_the_mu_i_function() -> None:
    # Inlined into the pass under fastmath, LLVM may order the flops of regularised_viscosity
    # differently from the function compiled alone: measured at most 3.2e-16 relative (2 ulp).
    # That the default runs are bit-identical to before the forms existed is checked on whole
    # runs (the smoke gate, and test_a_short_run_resets_the_viscosity_by_the_form), not here.
    gran = Granular(D_S, RHO_GRAIN)
    assert gran.rheology == "mu_i"
    for gdot in (0.0, 1e-9, *RATES):
        for pe in (-5.0, 0.0, *PRESSURES):
            direct = regularised_viscosity(
                gdot, max(pe, 0.0), D_S, RHO_GRAIN, gran.mu1, gran.mu2, gran.i0, 100.0, 1e-3, 1e3
            )
            assert eta_of(gran, gdot, pe) == pytest.approx(direct, rel=1e-15, abs=0.0)


def test_visco_inertial_without_inertia_is_mu_j() -> None:
    mu_j = grains("mu_j", eta_fluid_pa_s=2e-3)
    vi = grains("visco_inertial", eta_fluid_pa_s=2e-3, k_alpha=1e-300)
    for gdot in RATES:
        for pe in PRESSURES:
            assert eta_of(vi, gdot, pe) == pytest.approx(eta_of(mu_j, gdot, pe), rel=RTOL)


def test_every_form_is_clipped_to_the_cap() -> None:
    # at rest the yield and hydrodynamic terms are large (mu1 p_e m, K g^(n-1), sqrt(1/g)):
    # the cap holds them; a tiny Newtonian value is raised to eta_min
    cap = {"eta_min_pa_s": 0.5, "eta_max_pa_s": 10.0}
    forms = {
        "mu_i": {},
        "herschel_bulkley": {**HB, "flow_index": 0.5},
        "newtonian": {"eta_newtonian_pa_s": 50.0},
        "mu_j": {},
        "visco_inertial": {},
    }
    assert set(forms) == set(RHEOLOGY_FORMS)
    for form, kw in forms.items():
        gran = Granular(D_S, RHO_GRAIN, rheology=form, **cap, **kw)
        assert eta_of(gran, 0.0, 1000.0) == 10.0, form
        assert eta_of(gran, 1e-12, 1000.0) == 10.0, form
    low = Granular(D_S, RHO_GRAIN, rheology="newtonian", eta_newtonian_pa_s=0.01, **cap)
    assert eta_of(low, 1.0, 100.0) == 0.5


def test_zero_pressure_behaviour_of_each_form() -> None:
    # mu(I): no frictional strength, eta_min; mu(J), mu(K): J infinite, the contact terms vanish
    # and the suspension shears as its fluid (eta_f); HB and Newtonian do not see the pressure
    for pe in (0.0, -10.0):
        assert eta_of(grains("mu_i"), 1.0, pe) == WIDE["eta_min_pa_s"]
        assert eta_of(grains("mu_j", eta_fluid_pa_s=2e-3), 1.0, pe) == 2e-3
        assert eta_of(grains("visco_inertial", eta_fluid_pa_s=2e-3), 1.0, pe) == 2e-3
        hb = grains("herschel_bulkley", **HB)
        assert eta_of(hb, 1.0, pe) == eta_of(hb, 1.0, 1000.0)
        assert eta_of(grains("newtonian", eta_newtonian_pa_s=3.0), 1.0, pe) == 3.0
    # and continuously so: at p_e -> 0+ mu(J)'s viscosity tends to eta_f; the excess at
    # p_e = 1e-16 Pa is the hydrodynamic 5/2 phi_c sqrt(eta_f p_e / g) = 6.5e-10 Pa s (3.3e-7
    # relative; the contact terms are ~1e-16 there)
    tiny = eta_of(grains("mu_j", eta_fluid_pa_s=2e-3), 1.0, 1e-16)
    assert tiny == pytest.approx(2e-3, rel=1e-6)


def test_unknown_or_incomplete_form_is_a_clear_error() -> None:
    with pytest.raises(ConfigError, match=r"rheology='bingham' is unknown; expected one of \["):
        Granular(D_S, RHO_GRAIN, rheology="bingham")
    with pytest.raises(ConfigError, match="herschel_bulkley' needs a finite yield_stress_pa"):
        Granular(D_S, RHO_GRAIN, rheology="herschel_bulkley", consistency_pa_sn=1.0)
    with pytest.raises(ConfigError, match="consistency_pa_sn must be a finite number > 0"):
        Granular(D_S, RHO_GRAIN, rheology="herschel_bulkley", yield_stress_pa=1.0)
    with pytest.raises(ConfigError, match="eta_newtonian_pa_s must be a finite number > 0"):
        Granular(D_S, RHO_GRAIN, rheology="newtonian")
    case = get_case("grilli-submerged")
    names = ", ".join(repr(n) for n in sorted(RHEOLOGY_FORMS))
    with pytest.raises(CaseError, match=r"rheology='bingham' is unknown.*" + re.escape(names)):
        case.resolve("smoke", sets={"rheology": "bingham"})


@pytest.mark.parametrize("form", sorted(RHEOLOGY_FORMS))
def test_python_granular_cases_pick_the_form(form: str) -> None:
    for name in ("grilli-submerged", "tajnesaei-dry", "viroulet-subaerial"):
        case = get_case(name)
        params = case.resolve("smoke", sets={"rheology": form})
        gran = case.phases(params)[1].granular
        assert gran.rheology == form
        # the reduced Bingham constants of the case (granular_slides.rheology_reduction)
        assert (gran.yield_stress_pa, gran.flow_index) == (params["hb_tau_y"], 1.0)
        assert gran.eta_fluid_pa_s == params["eta_water"]


def test_grilli_reduced_constants() -> None:
    # granular_slides.rheology_reduction, by hand: p = 892 * 9.81 * 0.046 = 402.5 Pa,
    # tau_y = tan(20.9 deg) p, K = (tan 32.76 - tan 20.9) 4e-3 sqrt(400 p)/0.279,
    # rate = sqrt(9.81 * 892/1892/0.092)
    params = get_case("grilli-submerged").resolve("smoke")
    p = 892.0 * 9.81 * 0.046
    tau_y = math.tan(math.radians(20.9)) * p
    k = (math.tan(math.radians(32.76)) - math.tan(math.radians(20.9))) * 4e-3
    k *= math.sqrt(400.0 * p) / 0.279
    rate = math.sqrt(9.81 * 892.0 / 1892.0 / 0.092)
    assert params["hb_tau_y"] == pytest.approx(tau_y, rel=1e-12)
    assert params["hb_k"] == pytest.approx(k, rel=1e-12)
    assert params["eta_newtonian"] == pytest.approx(tau_y / rate + k, rel=1e-12)


TOML_FORM_KEYS = {
    "mu_i": "",
    "herschel_bulkley": "tau_y = 20.0\nk_hb = 0.5\nn_hb = 0.8\n",
    "newtonian": "eta_n = 0.3\n",
    "mu_j": "eta_fluid = 2.0e-3\nj0 = 0.004\n",
    "visco_inertial": "eta_fluid = 2.0e-3\nk_alpha = 0.5\n",
}


def edited(tmp_path: Path, old: str, new: str) -> Path:
    text = GRANULAR_FILE.read_text()
    assert text.count(old) == 1, old
    path = tmp_path / "forms.toml"
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize("form", sorted(RHEOLOGY_FORMS))
def test_toml_granular_phase_picks_each_form(form: str, tmp_path: Path) -> None:
    keys = f'rheology = "{form}"\n' + TOML_FORM_KEYS[form]
    case = load_case_file(edited(tmp_path, "eta_min = 2.0e-3\n", "eta_min = 2.0e-3\n" + keys))
    params = case.resolve("smoke")
    assert params["rheology_sand"] == form
    phases = case.build(params).phases
    gran = phases[1].granular
    assert gran.rheology == form
    expected = {
        "herschel_bulkley": {"yield_stress_pa": 20.0, "consistency_pa_sn": 0.5, "flow_index": 0.8},
        "newtonian": {"eta_newtonian_pa_s": 0.3},
        "mu_j": {"eta_fluid_pa_s": 2e-3, "j0": 0.004},
        "visco_inertial": {"eta_fluid_pa_s": 2e-3, "k_alpha": 0.5},
    }.get(form, {})
    assert {k: getattr(gran, k) for k in expected} == expected
    table = phase_table(phases, 0)
    assert np.all(np.isfinite(table))


def test_toml_form_errors_name_the_key(tmp_path: Path) -> None:
    bad = edited(tmp_path, "eta_min = 2.0e-3\n", 'eta_min = 2.0e-3\nrheology = "bingham"\n')
    with pytest.raises(CaseFileError, match=r"phases\.sand\.rheology.*'herschel_bulkley'"):
        load_case_file(bad)
    missing = edited(
        tmp_path, "eta_min = 2.0e-3\n", 'eta_min = 2.0e-3\nrheology = "herschel_bulkley"\n'
    )
    with pytest.raises(CaseFileError, match=r"missing required key 'phases\.sand\.tau_y'"):
        load_case_file(missing)
    # a --set to a form whose constants the file lacks: the solver's message, with the phase
    case = load_case_file(edited(tmp_path, "eta_min = 2.0e-3\n", "eta_min = 2.0e-3\n"))
    with pytest.raises(CaseError, match=r"phases\.sand .*eta_newtonian_pa_s"):
        case.resolve("smoke", sets={"rheology_sand": "newtonian"})


def test_a_short_run_resets_the_viscosity_by_the_form(tmp_path: Path) -> None:
    """The form reaches a run: a dry slide (no LES) with the Newtonian form ends with every
    grain at eta_N exactly; the default run keeps mu(I) viscosities."""
    case = get_case("tajnesaei-dry")
    # below the smoke tier's cap of 10 Pa s (the case's reduced eta_N, 14 Pa s, is clipped there)
    sets = {"rheology": "newtonian", "eta_newtonian": "5.0", "t_end": "0.02"}
    params = case.resolve("smoke", sets=sets)
    res = run_case(case, params, tmp_path / "n", tier="smoke", progress=False)
    assert res["status"] == "ok"
    final = pd.read_csv(tmp_path / "n" / "particles_t0.02.csv")
    grains = final[final["phase"] == 1]
    assert np.all(grains["eta_pa_s"] == 5.0)
    base = run_case(
        case,
        case.resolve("smoke", sets={"t_end": "0.02"}),
        tmp_path / "d",
        tier="smoke",
        progress=False,
    )
    assert base["status"] == "ok"
    eta = pd.read_csv(tmp_path / "d" / "particles_t0.02.csv").query("phase == 1")["eta_pa_s"]
    assert eta.nunique() > 1


def test_report_model_form_table_groups_runs_by_form(tmp_path: Path) -> None:
    from reports.figures.granular_slides import PAPER_GRILLI_NRMSE, _model_form_section

    def run(form: str, variant: str, front: float) -> dict:
        metrics = {"front_err_m_t0.47": front, "nrmse_range_t0.17": 0.1}
        params = {"rheology": form}
        return {
            "variant": variant,
            "parameters": params,
            "metrics": metrics,
            "dx": 0.008,
            "status": "ok",
            "wall_s": 1.0,
            "files": {},
            "_dir": str(tmp_path),
        }

    runs = [
        run("mu_i", "viscous_integrator=rkl2", -0.012),
        run("mu_j", "rheology=mu_j,viscous_integrator=rkl2", 0.034),
        run("mu_i", "default", 0.0),  # alone in its group: no table for it
    ]
    page = _model_form_section(runs)
    assert page.count("<table>") == 1
    assert "this suite: mu_i" in page and "this suite: mu_j" in page
    assert "-12" in page and "34" in page  # front errors in mm
    for a, b in PAPER_GRILLI_NRMSE.values():
        assert f"{a:.4g}" in page and f"{b:.4g}" in page
