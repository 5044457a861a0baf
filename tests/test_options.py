"""Option strings and their integer codes (solver.config enums) agree."""

from __future__ import annotations

import pytest

from solver import config
from solver.config import Numerics, Physics


@pytest.mark.parametrize(
    ("choices", "enum", "upper"),
    [
        (config.DIFFUSION_FORMS, config.DiffusionForm, False),
        (config.VISCOUS_WALLS, config.ViscousWall, False),
        (config.GRANULAR_REGIMES, config.GranularRegime, False),
        (config.PORE_PRESSURE_OPTIONS, config.PorePressure, True),
    ],
)
def test_option_codes_are_the_enum_values(choices, enum, upper) -> None:
    assert choices == {(m.name if upper else m.name.lower()): int(m) for m in enum}


def test_settings_give_enum_members() -> None:
    phy = Physics(density_diffusion="molteni", pore_pressure="B", shifting="two_step")
    num = Numerics(dx_m=0.01, c0_m_s=10.0, viscous_integrator="rkl2", pressure_gradient="corrected")
    assert phy.diffusion_code is config.DiffusionForm.MOLTENI
    assert phy.pore_pressure_code is config.PorePressure.B
    assert phy.shifting_code is config.Shifting.TWO_STEP
    assert phy.viscous_wall_code is config.ViscousWall.FREE_SLIP
    assert num.viscous_integrator_code is config.ViscousIntegrator.RKL2
    assert num.pressure_gradient_code is config.PressureGradient.CORRECTED
    assert num.velocity_divergence_code is config.VelocityDivergence.PLAIN
    assert config.SHIFTING_MODES == ("off", "one_step", "two_step")
