"""Heinrich wedge case (docs/physics.md §5.2): geometry and particle counts, short coupled runs."""

import math

import numpy as np
import pytest

from cases.case import CaseError
from cases.catalogue.heinrich_wedge.case import HeinrichWedge, dry_slide
from cases.registry import CATALOGUE
from solver.simulation import simulate

CASE = HeinrichWedge()
T_SHORT = 0.2


def short_run(variant: str | None = None):
    params = CASE.resolve("smoke", variant=variant)
    params["t_end"] = T_SHORT
    scene = CASE.build(params)
    observers = CASE.observers(params, scene)
    summary = simulate(scene, T_SHORT, observers, progress=False)
    return params, CASE.evaluate(params, scene, observers, summary), summary


@pytest.fixture(scope="module")
def guided():
    return short_run()


def test_smoke_tier_builds_with_the_expected_particle_counts():
    assert CATALOGUE["heinrich-wedge"].name == "heinrich-wedge"
    params = CASE.resolve("smoke")
    pt = CASE.build(params).particles
    dx = params["dx"]
    # water area below the SWL: 3 m of floor plus the 0.5 m^2 slope triangle, less the wedge;
    # the dx/2 margins along walls and wedge cost a few lattice points (measured 2097 vs 2109)
    water = (3.0 + 0.5 - 0.125) / dx**2
    assert pt.n_fluid == pytest.approx(water, rel=0.02)
    # 4 ghost layers along slope (1.2 sqrt 2 m), floor (3 m) and end wall (1.2 m); corners
    # add a few (measured 608 vs 590)
    wall = ((pt.kind == 1) & (pt.body < 0)).sum()
    assert wall == pytest.approx(4 * (1.2 * math.sqrt(2) + 4.2) / dx, rel=0.05)
    # lattice points strictly inside the wedge: about its area / dx^2 = 78
    assert (pt.body == 0).sum() == pytest.approx(0.125 / dx**2, rel=0.1)
    fluid = pt.kind == 0
    assert pt.y[fluid].max() < params["depth"]
    # hydrostatic start: rho0 + rho0 g (d - y) / c0^2, masses rho dx^2
    rho = 1000.0 * (1.0 + 9.81 * (1.0 - pt.y[fluid]) / params["c0"] ** 2)
    np.testing.assert_allclose(pt.rho[fluid], rho, rtol=1e-12)
    np.testing.assert_allclose(pt.mass[fluid], rho * dx**2, rtol=1e-12)


def test_bad_parameters_are_rejected():
    with pytest.raises(CaseError, match="motion"):
        CASE.resolve("smoke", sets={"motion": "free"})
    with pytest.raises(CaseError, match="too coarse"):
        CASE.resolve("smoke", dx=0.2)


def test_short_run_slides_downslope_slower_than_without_water(guided):
    params, out, summary = guided
    hist = out.tables["wedge"]
    assert summary.status == "ok" and hist.t.iloc[-1] == pytest.approx(T_SHORT)
    a, _, _ = dry_slide(params)
    last = hist.iloc[-1]
    # moves down the slope (measured 0.034 m of vertical travel, 0.45 m/s at 0.2 s) ...
    assert last.dy_m > 0.5 * params["dx"]
    np.testing.assert_allclose(last.x_m - hist.x_m.iloc[0], last.dy_m, rtol=1e-12)
    # ... but well below the no-fluid motion (0.094 m, 1.32 m/s): the water resists
    assert last.speed_m_s < 0.5 * a * T_SHORT
    assert last.dy_m < 0.5 * last.dy_dry_exact_m
    assert out.metrics["peak_speed_m_s"] == pytest.approx(hist.speed_m_s.max())
    assert math.isnan(out.metrics["stop_time_s"])  # not stopped by 0.2 s
    assert {"wedge", "surface", "gauges"} <= set(out.tables)


def test_wedge_of_water_density_does_not_move():
    params, out, _ = short_run("rho-1000")
    hist = out.tables["wedge"]
    # Without water under the hypotenuse the load presses the wedge onto the slope and static
    # friction holds it; the coarse smoke lattice under-reads the lateral load (17 % at
    # dx = 0.04), so the wedge creeps in the first start-up pressure waves: measured 0.45 mm
    # (0.011 dx) by 0.2 s, against 34 mm for the 2000 kg/m^3 wedge
    assert hist.dy_m.max() < 0.025 * params["dx"]
    assert hist.speed_m_s.iloc[-1] < 1e-3


def test_guided_and_planar_wedges_agree_over_a_short_run(guided):
    _, out_c, _ = guided
    params, out_p, _ = short_run("planar")
    dy_c = out_c.tables["wedge"].dy_m.iloc[-1]
    hist_p = out_p.tables["wedge"]
    # measured 3.4 % more travel for the planar model: during the stages it is in free flight,
    # so Eq. 36 and the face velocities see its acceleration into the slope (removed only by
    # the post-step contact)
    assert hist_p.dy_m.iloc[-1] == pytest.approx(dy_c, rel=0.05)
    # it slides along the slope without tipping (measured 3e-7 rad)
    assert hist_p.angle_rad.abs().max() < 1e-4
    drift = (hist_p.x_m - hist_p.x_m.iloc[0]) - (hist_p.y_m.iloc[0] - hist_p.y_m)
    assert np.abs(drift).max() < 1e-3 * params["dx"]  # stays on the slope (measured 1.5e-7 m)


def test_a_displacement_record_dropped_into_reference_data_is_compared(
    guided, tmp_path, monkeypatch
):
    """A CSV in reference_data/heinrich1992/ (t_s, dy_m) is picked up and compared (RMSE).

    The file here is a test fixture written from the run itself plus a known offset, so the
    expected RMSE is that offset exactly; it is not experimental data.
    """
    params, out, summary = guided
    hist = out.tables["wedge"]
    folder = tmp_path / "heinrich1992"
    folder.mkdir()
    t = np.linspace(0.0, T_SHORT, 9)
    offset = 0.003
    dy = np.interp(t, hist.t, hist.dy_m) + offset
    (folder / "fixture.csv").write_text(
        "t_s,dy_m\n" + "".join(f"{float(a)!r},{float(b)!r}\n" for a, b in zip(t, dy, strict=True))
    )
    monkeypatch.setenv("LANDSLIDE_VV_REFERENCE_DATA", str(tmp_path))
    scene = CASE.build(params)
    observers = CASE.observers(params, scene)
    summary = simulate(scene, T_SHORT, observers, progress=False)
    compared = CASE.evaluate(params, scene, observers, summary)
    # same run, same interpolation: the RMSE is the offset to round-off
    assert compared.metrics["dy_rmse_m"] == pytest.approx(offset, rel=1e-9)
    assert "fixture.csv" in compared.reference["data"]


@pytest.mark.parametrize("dx", [0.04, 0.02])
def test_face_aligned_lattices_put_the_vertical_face_where_it_is(dx):
    """On the global lattice the wedge's vertical face x = 0.51 m falls between the outer R
    column and the first water column at 0.52 m (dx 0.04) and 0.50 m (dx 0.02): the wedge is
    1 cm wider or narrower than it is. With face_aligned both sit dx/2 from the face."""
    for aligned, expect in ((False, {0.04: 0.52, 0.02: 0.50}[dx]), (True, 0.51)):
        params = CASE.resolve("smoke", dx=dx, sets={"face_aligned": str(aligned)})
        pt = CASE.build(params).particles
        band = (pt.y > 0.6) & (pt.y < 0.9)
        outer = pt.x[(pt.body >= 0) & band].max()
        first = pt.x[(pt.kind == 0) & band & (pt.x > 0.45)].min()
        assert 0.5 * (outer + first) == pytest.approx(expect, abs=1e-9)
        if aligned:
            assert outer == pytest.approx(0.51 - dx / 2, abs=1e-9)
            assert first == pytest.approx(0.51 + dx / 2, abs=1e-9)
