"""Prescribed body motion (solver.prescribed) and its case-file form."""

from __future__ import annotations

import numpy as np
import pytest

from cases.case import CaseError
from cases.harness import run_case
from cases.registry import get_case
from solver.config import ConfigError
from solver.prescribed import PrescribedMotion


def _path(t_end: float = 1.0) -> PrescribedMotion:
    # a uniformly accelerated, uniformly spinning path: x = t^2, y = -t^2 / 2, angle = 0.3 t
    t = np.linspace(0.0, t_end, 11)
    return PrescribedMotion(t, t * t + 5.0, -0.5 * t * t, 0.3 * t)


def test_a_quadratic_path_is_followed_exactly_with_its_derivatives():
    path = _path()
    pose = path.pose(np.array([0.37, 0.0, 0.0, 0.0]), None)
    # the first row is subtracted: the pose is relative to the start
    np.testing.assert_allclose(pose.translation, [0.37**2, -0.5 * 0.37**2], atol=1e-15)
    np.testing.assert_allclose(pose.velocity, [2 * 0.37, -0.37], atol=1e-14)
    assert pose.angle == pytest.approx(0.3 * 0.37, abs=1e-15)
    assert pose.omega == pytest.approx(0.3, abs=1e-14)
    rate = path.rates(np.array([0.37, 0.0, 0.0, 0.0]), np.zeros(2), 0.0, None, (0.0, -9.81))
    accel, alpha = path.acceleration(rate)
    np.testing.assert_allclose(accel, [2.0, -1.0], atol=1e-12)
    assert rate[0] == 1.0 and alpha == pytest.approx(0.0, abs=1e-12)


def test_beyond_its_table_the_body_holds_its_last_pose():
    pose = _path().pose(np.array([2.0, 0.0, 0.0, 0.0]), None)
    np.testing.assert_allclose(pose.translation, [1.0, -0.5], atol=1e-15)
    assert np.all(pose.velocity == 0.0) and pose.omega == 0.0


@pytest.mark.parametrize(
    ("t", "match"),
    [
        (np.array([0.1, 0.2, 0.3, 0.4]), "start at 0"),
        (np.array([0.0, 0.2, 0.2, 0.4]), "increase strictly"),
        (np.array([0.0, 0.1, 0.2]), "at least 4 rows"),
    ],
)
def test_a_bad_table_is_refused(t, match):
    with pytest.raises(ConfigError, match=match):
        PrescribedMotion(t, 0 * t, 0 * t, 0 * t)


def test_the_catalogue_case_follows_its_exact_path(tmp_path):
    # a quadratic path, which the cubic spline reproduces exactly: round-off only (measured
    # 2.2e-16 m and 4.9e-15 m/s); the bound is 1e-12, far below any error of the machinery
    case = get_case("prescribed-block-incline")
    result = run_case(case, case.resolve("smoke"), tmp_path / "run", tier="smoke", progress=False)
    m = result["metrics"]
    assert result["status"] == "ok"
    for key in (
        "body_displacement_max_abs_error_m",
        "body_speed_max_abs_error_m_s",
        "marker_travel_x_max_abs_error_m",
    ):
        assert m[key] < 1e-12, key
    # a run longer than its path is refused, naming the table's end
    with pytest.raises(CaseError, match=r"kinematics .* ends at t = 1 s, before t_end = 1.5 s"):
        case.resolve("smoke", sets={"t_end": "1.5"})
