"""The dilatancy law with pore-pressure feedback (solver.dilatancy): each term against its closed
form, its place in the viscosity pass and the post-step, and the switch in solver.config, the
Python granular slides and a TOML phase."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from cases.declarative import CaseFileError, load_case_file
from cases.registry import get_case
from solver.config import ConfigError, Granular, Phase, Physics
from solver.dilatancy import (
    advance_packing,
    contracted_pore_density,
    phi_eq_inertial,
    relaxed_fraction,
    tan_psi,
)
from solver.effective_viscosity import _granular_viscosity, phase_table
from solver.particles import ParticleArrays
from solver.rheology import regularised_viscosity
from solver.state import Workspace

GRANULAR_FILE = Path(__file__).parent / "data" / "toml_case" / "submerged_layer.toml"
K, PHI_C, B = 4.09, 0.6, 0.31
D_S, RHO_GRAIN = 4.0e-3, 2500.0
# Round-off only: each term is a few flops on numbers of order one, good to 1.1e-16 relative
# each, under fastmath; 1e-12 is ~1000x that.
RTOL = 1e-12


def test_phi_eq_and_the_sign_of_tan_psi() -> None:
    for inertial in (0.0, 0.01, 0.1, 1.0):
        eq = phi_eq_inertial(inertial, PHI_C, B)
        assert eq == pytest.approx(PHI_C / (1.0 + B * inertial), rel=RTOL)
        # denser than the steady state dilates (tan psi > 0), looser contracts
        assert tan_psi(eq + 0.02, eq, K) == pytest.approx(K * 0.02, rel=1e-10)
        assert tan_psi(eq - 0.02, eq, K) < 0.0
        assert tan_psi(eq, eq, K) == 0.0


def _forward_euler(phi: float, eq: float, gdot: float, t: float, n: int) -> float:
    """``dphi/dt = -phi K (phi - phi_eq) gamma_dot`` (Pailha & Pouliquen 2009) by n Euler steps."""
    dt = t / n
    for _ in range(n):
        phi -= dt * phi * K * (phi - eq) * gdot
    return phi


@pytest.mark.parametrize("phi0", [0.55, 0.62])
def test_phi_relaxes_at_constant_shear_rate_to_phi_eq(phi0: float) -> None:
    eq, gdot = 0.58, 20.0
    rate = K * gdot * eq  # the relaxation rate of 1/phi (module docstring)
    for t in (0.001, 0.01, 0.05):
        exact = relaxed_fraction(phi0, eq, K, gdot, t)
        # the Euler error is first order: 2e5 steps of a 0.05 s relaxation (rate 47/s) leave
        # about rate^2 t dt / 2 ~ 1e-6 relative; 1e-5 is its bound with margin
        assert exact == pytest.approx(_forward_euler(phi0, eq, gdot, t, 200_000), rel=1e-5)
        assert min(phi0, eq) <= exact <= max(phi0, eq)
        # the closed form by hand: 1/phi relaxes exponentially to 1/phi_eq
        by_hand = 1.0 / (1.0 / eq + (1.0 / phi0 - 1.0 / eq) * math.exp(-rate * t))
        assert exact == pytest.approx(by_hand, rel=RTOL)
    # exact over any split of a constant-rate interval, and at phi_eq after many e-foldings
    half = relaxed_fraction(relaxed_fraction(phi0, eq, K, gdot, 0.01), eq, K, gdot, 0.01)
    assert half == pytest.approx(relaxed_fraction(phi0, eq, K, gdot, 0.02), rel=RTOL)
    assert relaxed_fraction(phi0, eq, K, gdot, 40.0 / rate) == pytest.approx(eq, rel=1e-15)
    # no shear, no change
    assert relaxed_fraction(phi0, eq, K, 0.0, 1.0) == phi0


def test_contraction_raises_the_pore_pressure_and_keeps_the_pore_water() -> None:
    rho_w = 1002.0
    denser = contracted_pore_density(rho_w, 0.58, 0.59)
    looser = contracted_pore_density(rho_w, 0.58, 0.57)
    assert denser > rho_w > looser
    # the pore water's mass in a fixed mixture volume, (1 - phi) rho_w, is kept
    for new, phi in ((denser, 0.59), (looser, 0.57)):
        assert (1.0 - phi) * new == pytest.approx((1.0 - 0.58) * rho_w, rel=RTOL)


def _grains(phi_0: float = 0.595, **kw) -> Granular:
    return Granular(
        D_S,
        RHO_GRAIN,
        dilatancy=True,
        phi_0=phi_0,
        m_s=1e6,
        eta_min_pa_s=1e-9,
        eta_max_pa_s=1e12,
        **kw,
    )


def test_the_viscosity_carries_mu_of_i_plus_tan_psi() -> None:
    gran = _grains()
    table = phase_table([Phase("grains", 1892.0, 1.0, gran)], -1)
    rho_star = RHO_GRAIN  # dry grain
    for gdot, pe, phi in ((1.0, 100.0, 0.62), (10.0, 500.0, 0.55), (30.0, 50.0, 0.595)):
        eta, p_eff, eq = _granular_viscosity(table, 0, 0, gdot, 1.0, pe, 0.0, phi)
        inertial = gdot * D_S * math.sqrt(rho_star / pe)
        assert p_eff == pe
        assert eq == pytest.approx(PHI_C / (1.0 + B * inertial), rel=RTOL)
        mu = gran.mu1 + (gran.mu2 - gran.mu1) / (gran.i0 / inertial + 1.0)
        # m = 1e6 s: the Papanastasiou factor is 1/gamma_dot to exp(-1e6) (none at these rates)
        assert eta * gdot == pytest.approx((mu + K * (phi - eq)) * pe, rel=1e-10)
    # a very loose grain: tan psi floored at -mu1, so mu(I) + tan psi >= 0
    eta, _, eq = _granular_viscosity(table, 0, 0, 10.0, 1.0, 500.0, 0.2, 0.3)
    assert K * (0.3 - eq) < -gran.mu1
    shifted = regularised_viscosity(
        10.0, 500.0, D_S, rho_star, 0.0, gran.mu2 - gran.mu1, gran.i0, 1e6, 1e-9, 1e12
    )
    assert eta == pytest.approx(shifted, rel=RTOL)
    # no contact stress: no shift and phi held (phi_eq = phi)
    assert _granular_viscosity(table, 0, 0, 10.0, 1.0, -5.0, 0.0, 0.6)[1:] == (0.0, 0.6)


def test_without_the_law_the_viscosity_is_mu_of_i() -> None:
    plain = Granular(D_S, RHO_GRAIN, m_s=1e6, eta_min_pa_s=1e-9, eta_max_pa_s=1e12)
    table = phase_table([Phase("grains", 1892.0, 1.0, plain)], -1)
    eta, _, eq = _granular_viscosity(table, 0, 0, 10.0, 1.0, 500.0, 0.0, 0.7)
    expected = regularised_viscosity(
        10.0, 500.0, D_S, RHO_GRAIN, plain.mu1, plain.mu2, plain.i0, 1e6, 1e-9, 1e12
    )
    assert (eta, eq) == (expected, 0.0)


def _bundle(**given: np.ndarray) -> ParticleArrays:
    n = len(next(iter(given.values())))
    dtypes = {"kind": np.int8, "wet": np.int8, "phase": np.int32, "body": np.int32}
    dtypes["ids"] = np.int64
    return ParticleArrays(
        *(
            np.ascontiguousarray(given[f]) if f in given else np.zeros(n, dtypes.get(f, float))
            for f in ParticleArrays._fields
        )
    )


def test_the_post_step_advances_phi_and_the_wet_grains_pore_water() -> None:
    # particles: a wet loose grain, a dry loose grain, a wet grain of a phase without the law
    phase = np.array([0, 0, 1], np.int32)
    wet = np.array([1, 0, 1], np.int8)
    gdot = np.full(3, 20.0)

    def grains() -> ParticleArrays:
        # fresh arrays: the kernel writes phi_s and rho_w in place
        return _bundle(
            phase=phase, wet=wet, phi_s=np.full(3, 0.55), rho_w=np.full(3, 1001.0), gdot=gdot
        )

    pt = grains()
    wk = Workspace.allocate(3)._replace(phi_eq=np.full(3, 0.58))
    k_of_phase = np.array([K, 0.0])
    pore = np.array([True, False])
    dt = 1e-3
    advance_packing(pt, wk, k_of_phase, pore, True, dt, 3)
    new = relaxed_fraction(0.55, 0.58, K, 20.0, dt)
    assert new > 0.55  # the loose packing contracts
    np.testing.assert_array_equal(pt.phi_s, [new, new, 0.55])
    np.testing.assert_array_equal(
        pt.rho_w, [contracted_pore_density(1001.0, 0.55, new), 1001.0, 1001.0]
    )
    # the friction-only law (dilatancy_pore false) or no evolved pore water: phi alone moves
    for pore_of_phase, pore_a in ((np.array([False, False]), True), (pore, False)):
        pt = grains()
        advance_packing(pt, wk, k_of_phase, pore_of_phase, pore_a, dt, 3)
        np.testing.assert_array_equal(pt.rho_w, 1001.0)
        assert pt.phi_s[0] == new


def test_the_law_needs_mu_i_and_a_packing() -> None:
    with pytest.raises(ConfigError, match="needs rheology 'mu_i'"):
        Granular(D_S, RHO_GRAIN, dilatancy=True, phi_0=0.6, rheology="mu_j")
    with pytest.raises(ConfigError, match=r"phi_0 must lie in \(0, 1\), got None"):
        Granular(D_S, RHO_GRAIN, dilatancy=True)
    with pytest.raises(ConfigError, match="dilatancy_k must be"):
        Granular(D_S, RHO_GRAIN, dilatancy=True, phi_0=0.6, dilatancy_k=0.0)
    # off by default: no packing needed, and the phase table has no law
    table = phase_table([Phase("grains", 1892.0, 1.0, Granular(D_S, RHO_GRAIN))], -1)
    assert not np.any(table[0, 23:])


def test_the_integrator_starts_phi_at_phi_0_and_keeps_a_carried_one() -> None:
    from solver.config import Numerics
    from solver.integrator import RK4Integrator
    from solver.particles import make_particles

    xy = np.array([[0.05, 0.05], [0.06, 0.05]])
    phases = [Phase("grains", 1892.0, 1.0, _grains(phi_0=0.57))]
    pt = make_particles(xy, np.zeros(2), [1892.0], [1.0], 0.01, np.zeros((0, 2)), np.zeros((0, 2)))
    pt.phi_s[1] = 0.6  # as a resumed run carries it
    it = RK4Integrator(
        pt, Physics(), Numerics(dx_m=0.01, c0_m_s=20.0), (0.0, 0.1, 0.0, 0.1), phases=phases
    )
    by_id = it.particles.phi_s[np.argsort(it.particles.ids)]
    np.testing.assert_array_equal(by_id, [0.57, 0.6])
    assert it.has_dilatancy and list(it.dilatancy_k) == [K]


def test_grilli_takes_the_law_with_the_bulk_packing() -> None:
    case = get_case("grilli-submerged")
    params = case.resolve("smoke")
    # (rho_bulk - rho_w)/(rho_grain - rho_w) of Grilli et al.'s 1892 kg/m^3 beads
    assert params["phi_0"] == pytest.approx(892.0 / 1500.0, rel=RTOL)
    assert case.phases(params)[1].granular.dilatancy is False
    gran = case.phases(case.resolve("smoke", sets={"dilatancy": "true", "phi_0": "0.555"}))[1]
    assert (gran.granular.dilatancy, gran.granular.phi_0) == (True, 0.555)


def _edited(tmp_path: Path, keys: str) -> Path:
    text = GRANULAR_FILE.read_text()
    old = "eta_min = 2.0e-3\n"
    assert text.count(old) == 1
    path = tmp_path / "dilatancy.toml"
    path.write_text(text.replace(old, old + keys, 1))
    return path


def test_toml_granular_phase_takes_the_law(tmp_path: Path) -> None:
    keys = "dilatancy = true\nphi_0 = 0.57\ndilatancy_k = 3.0\ndilatancy_pore = false\n"
    case = load_case_file(_edited(tmp_path, keys))
    params = case.resolve("smoke")
    gran = case.build(params).phases[1].granular
    assert (gran.dilatancy, gran.phi_0, gran.dilatancy_k, gran.dilatancy_pore) == (
        True,
        0.57,
        3.0,
        False,
    )
    assert (gran.dilatancy_phi_c, gran.dilatancy_b) == (PHI_C, B)
    with pytest.raises(CaseFileError, match=r"missing required key 'phases\.sand\.phi_0'"):
        load_case_file(_edited(tmp_path, "dilatancy = true\n"))


def test_report_model_form_table_takes_the_dilatancy_runs(tmp_path: Path) -> None:
    from reports.figures.granular_slides import _model_form_section, rheology_form_groups

    def run(variant: str, front: float, **params) -> dict:
        return {
            "variant": variant,
            "parameters": {"rheology": "mu_i", **params},
            "metrics": {"front_err_m_t0.47": front},
            "dx": 0.008,
            "status": "ok",
            "wall_s": 1.0,
            "files": {},
            "_dir": str(tmp_path),
        }

    law = {"dilatancy": True, "phi_0": 0.555}
    runs = [
        run("viscous_integrator=rkl2", -0.105),
        run("dilatancy=True,phi_0=0.555,viscous_integrator=rkl2", -0.05, **law),
        run(
            "dilatancy=True,dilatancy_pore=False,viscous_integrator=rkl2",
            -0.1,
            **{**law, "phi_0": 0.595, "dilatancy_pore": False},
        ),
        # the bound of no contact friction sits in the same table
        run(
            "eta_newtonian=0.001,rheology=newtonian,viscous_integrator=rkl2",
            -0.089,
            rheology="newtonian",
            eta_newtonian=0.001,
        ),
    ]
    assert list(rheology_form_groups(runs)) == ["viscous_integrator=rkl2"]
    page = _model_form_section(runs)
    assert "this suite: mu_i + dilatancy (phi_0 = 0.555)" in page
    assert "this suite: mu_i + dilatancy (phi_0 = 0.595, friction only)" in page
    assert page.count("this suite: mu_i") == 3  # the plain mu(I) run and the two laws
    assert "this suite: newtonian (eta_N = 0.001 Pa s)" in page
