"""granular-column-collapse: a dry granular column released against a wall on a flat floor.

A rectangle of grains, length L0 along the floor and height H0 = a L0, stands against a vertical
wall at x = 0 and is released at t = 0 (no gate: the right face is free from the start). The
column's area ``column_area`` is the same at every aspect ratio a, so that every run holds the
same number of particles: H0 = sqrt(A a), L0 = sqrt(A / a). The material and numerics are those
of the dry granular slide (tajnesaei-dry: mu(I) with the same mu1, mu2, I0, grain size and bulk
density, no water phase, pore pressure or LES) and its default floor treatment: free-slip ghosts
with the momentum-method friction boundary (SPEC §2.5, §6.8); the ``no-slip-floor`` variant puts
the mu(I) stress on the floor instead. The Coulomb wall traction (``--set
friction_method=traction``) was measured and left off: with mu_w = mu1 (a = 0.5-4) and mu2
(a = 0.5) it runs further than the no-slip floor, itself beyond the band (docs/physics.md
§2.5). The references are the published run-out laws of 2-D collapses (``scaling_laws.py``,
``PROVENANCE.md``), and for small a the undisturbed top: the final height at the wall is H0.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from cases.case import WCSPH_VALIDITY, CaseError, CaseOutput, CaseSpec, StabilityStudy, Tier
from cases.catalogue.granular_column_collapse.scaling_laws import (
    band,
    band_margin,
    band_verdict,
)
from cases.catalogue.granular_slides import (
    GRAINS,
    GranularSlide,
    bulk_packing,
    rheology_reduction,
)
from cases.probes import contiguous_front
from cases.slide_shape import model_shape
from solver.geometry import Wall
from solver.simulation import Observer, RunSummary, Scene

ASPECT_RATIOS = (0.5, 1.0, 2.0, 4.0, 8.0)
SMOKE_ASPECT_RATIOS = (0.5, 2.0)
# the viscosity caps of the rest-time study (Pa s), at a = 2 (the default)
ETA_MAX_STUDY = (1.0e2, 1.0e3, 1.0e4, 1.0e5)
NO_SLIP = {"viscous_wall": "no_slip"}
# the rest criterion: the largest grain speed below this fraction of its peak
REST_FRACTION = 0.01


def column_size(params: Mapping[str, Any]) -> tuple[float, float]:
    """``(L0, H0)`` in m from the column area and the aspect ratio."""
    a, area = params["aspect_ratio"], params["column_area"]
    return math.sqrt(area / a), math.sqrt(area * a)


def floor_length(params: Mapping[str, Any]) -> float:
    """The floor from the wall to the end wall: room for ``floor_factor`` times the largest
    published run-out at this a, so that a run-out beyond the band still fits."""
    l0, _ = column_size(params)
    return l0 * (1.0 + params["floor_factor"] * band(params["aspect_ratio"])[1])


def rest_metrics(t: np.ndarray, speed: np.ndarray) -> dict[str, float]:
    """Peak grain speed, the first time after the peak that the largest speed falls below
    REST_FRACTION of it (NaN if never), and the largest speed at the end relative to the peak."""
    if not len(speed) or not float(np.max(speed)) > 0.0:
        return {
            "peak_speed_m_s": math.nan,
            "rest_time_1pct_peak_s": math.nan,
            "residual_speed_rel": math.nan,
        }
    k = int(np.argmax(speed))
    peak = float(speed[k])
    below = np.flatnonzero(speed[k:] < REST_FRACTION * peak)
    return {
        "peak_speed_m_s": peak,
        "rest_time_1pct_peak_s": float(t[k + below[0]]) if below.size else math.nan,
        "residual_speed_rel": float(speed[-1]) / peak,
    }


def flat_floor(x: Any) -> np.ndarray:
    """The floor's height (0) at ``x``: the bed of the profiles and of the deposit's shape."""
    return np.zeros_like(np.asarray(x, dtype=float))


def deposit_metrics(
    params: Mapping[str, Any],
    grains_x: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    y_initial: np.ndarray,
    h: float,
) -> dict[str, float]:
    """The final deposit of one run: its run-out against the band, and the height at the wall.

    The run-out front is the contiguous front of the grains (:func:`cases.probes.
    contiguous_front`, the front of the declared run-out series, with a gap of one kernel
    support 2h): grains that a gap wider than that separates from the mass are not its front.
    ``runout_profile_norm`` is the front of the final surface profile instead (the last x where
    it stands ``front_min_thickness`` above the floor, :func:`cases.slide_shape.model_shape`),
    which counts a detached sheet of grains too. ``y`` and ``y_initial`` are the final and
    initial surface profiles on ``x``."""
    a = params["aspect_ratio"]
    l0, h0 = column_size(params)
    front = contiguous_front(grains_x, 1, 2.0 * h)
    runout = (front - l0) / l0
    shape = model_shape(x, y, flat_floor, h_min=params["front_min_thickness"], x_range=(0.0, x[-1]))
    near_wall = x <= 0.5 * l0
    lo, hi = band(a)
    return {
        "runout_front_x_m": front,
        "runout_norm": runout,
        "runout_band_lo": lo,
        "runout_band_hi": hi,
        "runout_band_inside": band_verdict(runout, a),
        "runout_band_margin": band_margin(runout, a) if math.isfinite(runout) else math.nan,
        # within one kernel support of the end wall: the run-out is then a lower bound
        "runout_at_end_wall": float(front >= floor_length(params) - 2.0 * h),
        "runout_profile_front_x_m": shape.front_x_m,
        "runout_profile_norm": (shape.front_x_m - l0) / l0,
        "detached_grain_fraction": float(np.mean(grains_x > front)) if len(grains_x) else 0.0,
        "final_wall_height_m": float(y[near_wall].max()),
        "final_wall_height_ratio": float(y[near_wall].max()) / h0,
        # the surface detector's offset: the same reading of the initial column
        "initial_wall_height_ratio": float(y_initial[near_wall].max()) / h0,
        "final_max_height_ratio": shape.max_thickness_m / h0,
    }


class GranularColumnCollapse(GranularSlide):
    name = "granular-column-collapse"
    title = "Dry granular column collapse against a wall, a = H0/L0 in 0.5-8 (run-out laws)"
    regime = "dry"
    reference_note = (
        "Published 2-D run-out laws (Lube et al. 2005; Lajeunesse et al. 2005), no profile "
        "data: the run-out is judged against the band of their prefactors (PROVENANCE.md)."
    )
    # the initial profile measures the surface detector's own offset at the wall
    profile_times = (0.0,)
    snapshot_times = (0.0,)
    validation_matrix = tuple({"aspect_ratio": a} for a in ASPECT_RATIOS)
    variants = {
        **{f"eta-max-1e{round(math.log10(eta))}": {"eta_max": eta} for eta in ETA_MAX_STUDY},
        "no-slip-floor": NO_SLIP,
    }
    spec = CaseSpec(
        stability=StabilityStudy(
            accuracy=WCSPH_VALIDITY,
            base_sets={"t_end": "0.1"},
            grids={"eta_max": {"eta_max": [f"{eta:g}" for eta in ETA_MAX_STUDY]}},
        ),
    )
    tiers = {
        "smoke": Tier(
            0.004,
            0.6,
            "dx = 4 mm (A = 0.005 m2: 312 grains; a = 8 is 6 rows wide), to 0.6 s: seconds",
        ),
        "standard": Tier(0.0025, 1.0, "dx = 2.5 mm (800 grains; a = 8 is 10 rows wide), to 1 s"),
    }

    def matrix(self, tier: str) -> tuple[Mapping[str, Any], ...]:
        if tier == "smoke":
            return tuple({"aspect_ratio": a} for a in SMOKE_ASPECT_RATIOS)
        # both floors at every a, and the viscosity-cap study of the rest time at the default
        # a on the no-slip floor (on the free-slip floor the column slides to the end wall)
        no_slip = tuple({**run, **NO_SLIP} for run in self.validation_matrix)
        study = tuple({"eta_max": eta, **NO_SLIP} for eta in ETA_MAX_STUDY if eta != 1.0e3)
        return self.validation_matrix + no_slip + study

    def scene_parameters(self) -> dict[str, Any]:
        return {
            **self.common_parameters(),
            "dx": 0.002,
            "t_end": 1.2,
            "aspect_ratio": 2.0,
            "column_area": 0.005,
            "floor_factor": 3.0,
            "viscous_integrator": "rkl2",
            "water_depth": 0.0,
            "rho_bulk": 1500.0,
            "d_s": 0.8e-3,
            "front_min_thickness": 0.8e-3,
            "les": False,
        }

    def default_parameters(self) -> dict[str, Any]:
        # the model-form constants reduced at the column's own height (granular_slides)
        params = self.scene_parameters()
        slide = self.slide_params(params)
        return {**params, **rheology_reduction(slide, self.regime), **bulk_packing(slide)}

    # Geometry: the slide's helpers see a column of height H0 on a flat bed ------------------
    def slide_params(self, params: Mapping[str, Any]) -> dict[str, Any]:
        """The parameters with the derived geometry the shared granular-slide code reads."""
        l0, h0 = column_size(params)
        x_end = floor_length(params)
        top = 1.5 * h0
        return {
            **params,
            "slope_deg": 90.0,
            "gate_foot_y": 0.0,
            "pile_height": h0,
            "slope_top_y": top,
            "x_end": x_end,
            "end_wall": True,
            "tank_top_y": top,
            "profile_x": (0.0, x_end),
        }

    def bed(self, params: Mapping[str, Any]) -> Any:
        return flat_floor

    def pile(self, params: Mapping[str, Any]) -> np.ndarray:
        l0, h0 = column_size(params)
        return np.array([[0.0, 0.0], [l0, 0.0], [l0, h0], [0.0, h0]])

    def walls(self, params: Mapping[str, Any]) -> list[Wall]:
        """The back wall at x = 0, the floor and the end wall, one polyline."""
        p = self.slide_params(params)
        top, x_end = p["slope_top_y"], p["x_end"]
        return [Wall(np.array([[0.0, top], [0.0, 0.0], [x_end, 0.0], [x_end, top]]))]

    def grain_points(self, params: Mapping[str, Any]) -> np.ndarray:
        """Cartesian lattice ``((i + 1/2) dx, (j + 1/2) dx)`` filling the column."""
        dx = params["dx"]
        l0, h0 = column_size(params)
        nx, ny = int(round(l0 / dx)), int(round(h0 / dx))
        ii, jj = np.meshgrid(np.arange(nx) + 0.5, np.arange(ny) + 0.5, indexing="ij")
        return np.column_stack([ii.ravel() * dx, jj.ravel() * dx])

    def check(self, params: Mapping[str, Any]) -> None:
        dx = params["dx"]
        for key in ("aspect_ratio", "column_area", "c0", "eta_max", "m", "gravity", "rho_bulk"):
            if not (math.isfinite(params[key]) and params[key] > 0.0):
                raise CaseError(f"{key} must be a finite number > 0, got {params[key]}")
        if not params["floor_factor"] >= 1.0:
            raise CaseError(f"floor_factor must be >= 1, got {params['floor_factor']}")
        l0, h0 = column_size(params)
        rows = min(l0, h0) / dx
        if rows < 4.0:
            raise CaseError(
                f"dx = {dx} m is too coarse for {self.name} at a = {params['aspect_ratio']}: "
                f"the column ({l0:.4g} m x {h0:.4g} m) is {rows:.1f} particles across its "
                f"short side, at least 4 are needed (dx <= {min(l0, h0) / 4.0:.4g} m)"
            )

    def build(self, params: Mapping[str, Any]) -> Scene:
        return super().build(self.slide_params(params))

    def observers(self, params: Mapping[str, Any], scene: Scene) -> list[Observer]:
        return super().observers(self.slide_params(params), scene)

    def evaluate(
        self,
        params: Mapping[str, Any],
        scene: Scene,
        observers: list[Observer],
        summary: RunSummary,
    ) -> CaseOutput:
        p = self.slide_params(params)
        out = super().evaluate(p, scene, observers, summary)
        out.metrics.update(self.collapse_metrics(p, observers[0], out, scene.numerics.h_m))
        # the slides' area metric divides by their triangle; here the column's rectangle
        l0, h0 = column_size(p)
        for t, y in observers[0].profiles.items():
            area = float(np.trapezoid(y, observers[0].x))
            out.metrics[f"slide_area_rel_t{t:.4g}"] = area / (l0 * h0)
        out.reference.update(self.reference_band(p))
        return out

    def collapse_metrics(
        self, params: Mapping[str, Any], profiles: Any, out: CaseOutput, h: float
    ) -> dict[str, float]:
        """Run-out against the band, wall height, rest time and residual speed."""
        l0, h0 = column_size(params)
        metrics: dict[str, float] = {"column_length_m": l0, "column_height_m": h0}
        extent = out.tables["slide_extent"]
        metrics.update(rest_metrics(extent["t_s"].to_numpy(), extent["max_speed_m_s"].to_numpy()))
        final = [k for k in out.tables if k.startswith("particles_t")]
        if not profiles.profiles or not final:
            return metrics
        last = out.tables[max(final, key=lambda k: float(k[len("particles_t") :]))]
        grains_x = last["x_m"].to_numpy()[last["phase"].to_numpy() == GRAINS]
        t_last = max(profiles.profiles)
        first = profiles.profiles[min(profiles.profiles)]
        metrics.update(
            deposit_metrics(params, grains_x, profiles.x, profiles.profiles[t_last], first, h)
        )
        metrics["profile_time_s"] = float(t_last)
        return metrics

    def reference_band(self, params: Mapping[str, Any]) -> dict[str, Any]:
        lo, hi = band(params["aspect_ratio"])
        return {
            "runout_band": [lo, hi],
            "band": "smallest and largest published law at this a (scaling_laws.py)",
            "provenance": "cases/catalogue/granular_column_collapse/PROVENANCE.md",
        }
