"""Standing wave (docs/physics.md §6.9): gauges read the imposed surface; frequency near theory."""

import math

import numpy as np
import pytest

from cases.catalogue.standing_wave.case import StandingWave, zero_crossing_frequency
from cases.harness import run_case


def test_zero_crossing_frequency_of_a_known_signal():
    t = np.linspace(0, 5, 2001)
    assert math.isclose(zero_crossing_frequency(t, 0.3 * np.cos(4.2 * t)), 4.2, rel_tol=1e-4)


def test_smoke_wave_frequency_and_gauge(tmp_path):
    case = StandingWave()
    res = run_case(case, case.resolve("smoke"), tmp_path / "sw", tier="smoke", progress=False)
    m = res["metrics"]
    # the gauge at L/4 reads a cos(pi/4) = 7.07 mm at t = 0 to within its dx/20 sampling
    # plus the kernel-sum surface offset (measured 7.05 mm)
    assert abs(m["eta_initial_m"] - 0.01 * math.cos(math.pi / 4)) < 0.02 / 20
    # measured 2.3 % at dx = 0.02 m (compressibility and the coarse surface); bound 5 %
    assert m["omega_relerr"] < 0.05
    # the amplitude neither blows up nor dies within two periods (measured ratio 1.02)
    assert 0.8 < m["amplitude_ratio_last_first"] < 1.2
    # the mode's Lagrangian amplitude gives the frequency too, within the same 5 % bound
    assert m["omega_relerr_mode"] < 0.05


def test_damped_cosine_fit_recovers_frequency_decay_and_offset_at_any_phase():
    from cases.catalogue.standing_wave.case import fit_damped_cosine

    t = np.linspace(0, 4, 401)
    for phase in (0.0, -0.5 * math.pi, 2.0):
        s = 0.007 * np.exp(-0.02 * t) * np.cos(5.34 * t + phase) + 4e-4
        fit = fit_damped_cosine(t, s, 5.3)
        assert fit["omega"] == pytest.approx(5.34, rel=1e-8)
        assert fit["gamma"] == pytest.approx(0.02, rel=1e-6)
        assert fit["offset"] == pytest.approx(4e-4, rel=1e-6)
    # a signal starting at its zero crossing (the velocity start) is fitted as well
    s = 0.007 * np.sin(5.34 * t)
    assert fit_damped_cosine(t, s, 5.3)["omega"] == pytest.approx(5.34, rel=1e-8)
    # a mean that drifts by 1 mm over the record (the mode amplitude's settling): the fit with
    # the drift recovers omega and the drift; the fit without it is off by more than 1e-3
    s = 0.004 * np.cos(5.34 * t + 0.3) - 2.5e-4 * t
    fit = fit_damped_cosine(t, s, 5.3, drift=True)
    assert fit["omega"] == pytest.approx(5.34, rel=1e-8)
    assert fit["drift"] == pytest.approx(-2.5e-4, rel=1e-6)
    assert abs(fit_damped_cosine(t, s, 5.3)["omega"] / 5.34 - 1.0) > 1e-3


def test_the_fitted_decay_rate_does_not_move_with_the_last_bits_of_the_signal():
    # A self-referenced metric must move only when the solver does. With curve_fit's forward
    # differences and its default stopping step (1.5e-8) the fitted gamma of the standing
    # wave's smoke gauge moved by 1e-7 when the signal moved by 1e-15 of itself; with the exact
    # Jacobian and the fit run to its optimum, by 6e-12 (this noisy signal: 3e-12). Bound:
    # 1e-10, a tenth of the gate's absolute tolerance of 1e-9.
    from cases.catalogue.standing_wave.case import fit_damped_cosine

    rng = np.random.default_rng(0)
    t = np.linspace(0, 4, 401)
    s = 0.007 * np.exp(-0.002 * t) * np.cos(5.37 * t) + 2e-4 * rng.standard_normal(t.size)
    gamma = fit_damped_cosine(t, s, 5.3)["gamma"]
    for _ in range(5):
        moved = s * (1.0 + 1e-15 * rng.standard_normal(t.size))
        assert abs(fit_damped_cosine(t, moved, 5.3)["gamma"] - gamma) < 1e-10
