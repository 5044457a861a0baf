"""The shared set-up of the paper's three granular landslides (folders ``tajnesaei_dry/``,
``grilli_submerged/``, ``viroulet_subaerial/``).

All three share one geometry (SPEC §5.3-5.5): a straight slope ``y = y_A - tan(theta) x`` meets a
flat floor at the toe; the slide is the right triangle A (gate foot, on the slope), C (above A)
and B (on the slope, level with C) held by a vertical gate at x = 0, removed at t = 0 (or, for
grilli-submerged with ``gate = "moving"``, withdrawn into the slope: ``catalogue.moving_gate``).
Water, if any, fills the tank below the still-water level. Grains are seeded on a lattice
aligned with the slope (SPEC §2.1 step 4) so that their first row sits dx/2 off the slope
without a staircase gap; water points on the Cartesian lattice closer than dx/2 to a grain or
the walls are dropped. The start is hydrostatic by vertical integration through the layers
(SPEC §4.3), with the pore water of submerged grains hydrostatic too (§1.9b). Each case switches
on only the physics it needs (docs/physics.md §5.6): no water phase, pore pressure or LES in the
dry slide.
"""

from __future__ import annotations

import math
from abc import abstractmethod
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.path import Path

from cases.case import (
    Case,
    CaseError,
    CaseOutput,
    numerics_from,
)
from cases.catalogue.moving_gate import check_gate, gate_body
from cases.metrics import profile_errors, run_health_metrics
from cases.probes import SlideProfiles, Snapshots, WaveGauges
from cases.scene_assembly import padded_bounds
from cases.slide_shape import model_shape, reference_shape, shape_errors
from solver.config import RHEOLOGY_FORMS, Granular, Phase, Physics
from solver.effective_viscosity import smoothed_density
from solver.geometry import Wall, aligned_origin, build_ghosts, far_from, lattice_points
from solver.pore_pressure import hydrostatic_pore_density
from solver.rigid_coupling import make_particles_with_bodies, uncovered
from solver.simulation import Observer, RunSummary, Scene

WATER, GRAINS = 0, 1

# Stability grids. The explicit viscous step sets dt at the smoke cap, so the cfl grids use
# RKL2 (acoustic dt) to reach the acoustic limit; at large caps only RKL2 is affordable (the
# explicit step shrinks as 1/eta_max: 3e-8 s for the dry slide at 1e5 Pa s). The submerged and
# sub-aerial slides sweep the same caps from 2x coarser to their smoke dx. Short runs: the
# instabilities the grids look for show within tens of steps, and the Grilli metric needs the
# 0.17 s profile.
CAP_X_DX_SUBMERGED = {
    "eta_max": ["10", "1000", "100000"],
    "dx": ["0.016", "0.008"],
    "viscous_integrator": ["rkl2"],
}
CFL_RKL2 = {"cfl": ["0.5", "1.25", "2.5", "3.0"], "viscous_integrator": ["rkl2"]}
# Trade study (SPEC §4.2, §5.6; issue "Speed"): the viscosity cap and the viscous integrator at
# two resolutions, to 0.32 s so that the explicit points at 4 mm stay affordable. The reference
# is the finest explicit run at the largest cap, the closest to the uncapped rheology with the
# reference integrator.
CAP_X_INTEGRATOR = {
    "dx": (0.008, 0.004),
    "grid": {"eta_max": ["100.0", "1000.0", "10000.0"], "viscous_integrator": ["rkl2", "explicit"]},
    "reference": {"viscous_integrator": "explicit", "eta_max": "1000.0"},
}


class GranularSlide(Case):
    """Common set-up, observers and metrics; subclasses give the numbers of their experiment."""

    kind = "validation"
    regime: str = "dry"
    gauges: Mapping[str, float] = {}
    profile_times: tuple[float, ...] = ()
    snapshot_times: tuple[float, ...] = ()
    reference_note: str = ""

    def common_parameters(self) -> dict[str, Any]:
        return {
            "c0": 20.0,
            "cfl": 1.25,
            "eos_gamma": 1.0,
            "delta": 0.1,
            "density_diffusion": "incremental_same_phase",
            "viscous_wall": "free_slip",
            "gravity": 9.81,
            "rho_grain": 2500.0,
            "mu1": math.tan(math.radians(20.9)),
            "mu2": math.tan(math.radians(32.76)),
            "i0": 0.279,
            "c_d": 0.4,
            "m": 100.0,
            "eta_max": 1.0e3,
            "eta_min": 1.0e-3,
            "mu_w": 0.005,
            "friction": True,
            "friction_method": "momentum",
            "shifting": True,
            "les": True,
            "pore_pressure": "A",
            "rho_water": 1000.0,
            "eta_water": 1.0e-3,
            "time_shift": 0.0,
            "output_dt": 0.01,
            "viscous_integrator": "explicit",
            "viscous_split": "rebalanced",
            "precision": "float64",
            "max_density_deviation": 0.1,
            "on_wall_penetration": "warn",
            # the granular model form (solver.config.RHEOLOGY_FORMS, solver.rheology_forms) and
            # the constants of mu(J) and mu(K) (Boyer et al. 2011; Trulsson et al. 2012, alpha);
            # the Herschel-Bulkley and Newtonian constants: rheology_reduction below
            "rheology": "mu_i",
            "j_mu1": 0.32,
            "j_mu2": 0.7,
            "j0": 0.005,
            "phi_c": 0.585,
            "k_alpha": 0.635,
            # the dilatancy law of mu(I) (solver.dilatancy: K, phi_eq(I) = phi_c/(1 + b I), the
            # sources there), off by default; phi_0 defaults to the bulk density's packing
            # (bulk_packing below)
            "dilatancy": False,
            "dilatancy_k": 4.09,
            "dilatancy_phi_c": 0.6,
            "dilatancy_b": 0.31,
            "dilatancy_pore": True,
        }

    @abstractmethod
    def scene_parameters(self) -> dict[str, Any]:
        """The case's values (common_parameters and its experiment's numbers)."""

    def default_parameters(self) -> dict[str, Any]:
        params = self.scene_parameters()
        return {**params, **rheology_reduction(params, self.regime), **bulk_packing(params)}

    # Geometry --------------------------------------------------------------------------------
    @staticmethod
    def tan_slope(params: Mapping[str, Any]) -> float:
        return math.tan(math.radians(params["slope_deg"]))

    def bed(self, params: Mapping[str, Any]) -> Any:
        y_a, tan = params["gate_foot_y"], self.tan_slope(params)
        return lambda x: np.maximum(y_a - tan * np.asarray(x, dtype=float), 0.0)

    def pile(self, params: Mapping[str, Any]) -> np.ndarray:
        """Triangle A, C, B (counter-clockwise)."""
        y_a, height = params["gate_foot_y"], params["pile_height"]
        b_x = -height / self.tan_slope(params)
        return np.array([[0.0, y_a], [0.0, y_a + height], [b_x, y_a + height]])

    def walls(self, params: Mapping[str, Any]) -> list[Wall]:
        """Slope from its top to the toe, floor, and the end wall if there is one."""
        y_a, top, tan = params["gate_foot_y"], params["slope_top_y"], self.tan_slope(params)
        toe = y_a / tan
        vertices = [[(y_a - top) / tan, top], [toe, 0.0], [params["x_end"], 0.0]]
        if params["end_wall"]:
            vertices.append([params["x_end"], params["tank_top_y"]])
        return [Wall(np.array(vertices))]

    def check(self, params: Mapping[str, Any]) -> None:
        dx = params["dx"]
        rows = params["pile_height"] / dx
        if rows < 4.0:
            raise CaseError(
                f"dx = {dx} m is too coarse for {self.name}: the slide ({params['pile_height']} m "
                f"high) holds {rows:.1f} particle rows, at least 4 are needed "
                f"(dx <= {params['pile_height'] / 4.0:.4g} m)"
            )
        for key in ("c0", "eta_max", "m", "gravity", "rho_bulk"):
            if not params[key] > 0.0:
                raise CaseError(f"{key} must be > 0, got {params[key]}")
        if params["x_end"] <= params["gate_foot_y"] / self.tan_slope(params) + 8.0 * dx:
            raise CaseError(f"x_end = {params['x_end']} m leaves no floor beyond the toe")
        if params["rheology"] not in RHEOLOGY_FORMS:
            raise CaseError(
                f"rheology={params['rheology']!r} is unknown for {self.name}; expected one of "
                f"{sorted(RHEOLOGY_FORMS)}"
            )
        check_gate(params)

    def grain_points(self, params: Mapping[str, Any]) -> np.ndarray:
        """Slope-aligned lattice inside the pile: rows parallel to the slope, first at dx/2."""
        dx, pile = params["dx"], self.pile(params)
        a = math.radians(params["slope_deg"])
        t = np.array([math.cos(a), -math.sin(a)])
        n = np.array([math.sin(a), math.cos(a)])
        origin = pile[0]
        span = float(np.ptp(pile, axis=0).max()) * 2.0
        k = np.arange(-int(span / dx) - 2, int(span / dx) + 2) + 0.5
        ii, jj = np.meshgrid(k, k[k > 0], indexing="ij")
        pts = origin + ii.reshape(-1, 1) * dx * t + jj.reshape(-1, 1) * dx * n
        return pts[Path(pile).contains_points(pts)]

    def water_points(self, params: Mapping[str, Any], grains: np.ndarray) -> np.ndarray:
        d, dx = params["water_depth"], params["dx"]
        if d is None or d <= 0.0:
            return np.zeros((0, 2))
        walls = self.walls(params)
        x_lo = (params["gate_foot_y"] - d) / self.tan_slope(params) - dx
        box = np.array([[x_lo, 0.0], [params["x_end"], 0.0], [params["x_end"], d], [x_lo, d]])
        # the tank's length need not be a multiple of dx (Grilli 5.459 m at 4 mm)
        pts = lattice_points(box, dx, walls, origin=(aligned_origin(params["x_end"], dx), 0.0))
        pts = pts[pts[:, 1] < d]
        if len(grains):
            inside = Path(self.pile(params)).contains_points(pts)
            pts = pts[~inside & far_from(pts, grains, 0.5 * dx)]
        return pts

    def initial_pressure(
        self, params: Mapping[str, Any], xy: np.ndarray, grain: bool
    ) -> np.ndarray:
        """Hydrostatic total pressure by vertical integration (docs/physics.md §4.3)."""
        g, d = params["gravity"], params["water_depth"] or 0.0
        y = xy[:, 1]
        if not grain:
            return params["rho_water"] * g * np.maximum(d - y, 0.0)
        top = params["gate_foot_y"] + params["pile_height"]
        water_above = params["rho_water"] * g * max(d - top, 0.0) if d else 0.0
        return water_above + params["rho_bulk"] * g * np.maximum(top - y, 0.0)

    def phases(self, params: Mapping[str, Any]) -> list[Phase]:
        granular = Granular(
            d_s_m=params["d_s"],
            rho_grain_kg_m3=params["rho_grain"],
            regime=self.regime,
            mu1=params["mu1"],
            mu2=params["mu2"],
            i0=params["i0"],
            c_d=params["c_d"],
            m_s=params["m"],
            eta_max_pa_s=params["eta_max"],
            eta_min_pa_s=params["eta_min"],
            rheology=params["rheology"],
            yield_stress_pa=params["hb_tau_y"],
            consistency_pa_sn=params["hb_k"],
            flow_index=params["hb_n"],
            eta_newtonian_pa_s=params["eta_newtonian"],
            eta_fluid_pa_s=params["eta_water"],
            **{k: params[k] for k in ("j_mu1", "j_mu2", "j0", "phi_c", "k_alpha")},
            **{k: params[k] for k in DILATANCY_KEYS},
        )
        return [
            Phase("water", params["rho_water"], params["eta_water"]),
            Phase("grains", params["rho_bulk"], params["eta_max"], granular),
        ]

    def has_water(self, params: Mapping[str, Any]) -> bool:
        return bool(params["water_depth"])

    def build(self, params: Mapping[str, Any]) -> Scene:
        dx, c0 = params["dx"], params["c0"]
        walls = self.walls(params)
        ghosts = build_ghosts(walls, dx)
        gate = gate_body(params, self.tan_slope(params))  # None: removed at t = 0
        bodies = [gate] if gate is not None else []
        grains = self.grain_points(params)
        if bodies:
            grains = grains[uncovered(grains, bodies, dx)]
        water = self.water_points(params, grains)
        if bodies:
            water = water[uncovered(water, bodies, dx)]
        pts = np.vstack([water, grains])
        phase = np.r_[np.full(len(water), WATER), np.full(len(grains), GRAINS)]
        p0 = np.r_[
            self.initial_pressure(params, water, False), self.initial_pressure(params, grains, True)
        ]
        phases = self.phases(params)
        rho0 = np.array([ph.rho0_kg_m3 for ph in phases])
        eta = np.array([ph.eta_pa_s for ph in phases])
        rho_init = rho0[phase] + p0 / (c0 * c0)
        pt = make_particles_with_bodies(
            pts, phase, rho0, eta, dx, ghosts, bodies, rho_init, mass_from_initial_density=True
        )
        wet_water = self.has_water(params)
        if wet_water:
            is_grain = np.r_[phase == GRAINS, np.zeros(len(pt) - len(phase), bool)]
            pt.rho_w[is_grain] = params["rho_water"]
            if self.regime == "submerged":
                pt.rho_w[is_grain] = hydrostatic_pore_density(
                    pt.y[is_grain],
                    params["water_depth"],
                    params["rho_water"],
                    params["gravity"],
                    c0,
                )
        physics = Physics(
            density_diffusion=params["density_diffusion"],
            viscous_wall=params["viscous_wall"],
            gravity_m_s2=(0.0, -params["gravity"]),
            les=bool(params["les"]) and wet_water,
            water_phase=WATER if wet_water else -1,
            pore_pressure=params["pore_pressure"],
            friction_mu_w=params["mu_w"] if params["friction"] else None,
            friction_method=params["friction_method"],
            shifting=("two_step" if wet_water else "one_step") if params["shifting"] else "off",
            still_water_level_m=params["water_depth"] if wet_water else None,
        )
        # The slide releases potential energy into motion against a dissipative rheology; the
        # energy check bounds growth of the total, which friction and shifting only lower.
        numerics = numerics_from(params)
        x0, x1, y0, y1 = padded_bounds(np.vstack([pts, ghosts.positions]), dx)
        x_max = params["x_end"] if not params["end_wall"] else x1
        top = max(y1, params["slope_top_y"]) + 0.2
        return Scene(
            pt,
            physics,
            numerics,
            walls,
            (x0, x_max, y0, top),
            phases,
            name=self.name,
            bodies=bodies,
        )

    # Observers and metrics -------------------------------------------------------------------
    def model_profile_times(self, params: Mapping[str, Any]) -> np.ndarray:
        shifts = {0.0, float(params["time_shift"])}
        times = {round(t + s, 10) for t in self.profile_times for s in shifts}
        times.add(float(params["t_end"]))  # the "Final" profile
        return np.array(sorted(t for t in times if t <= params["t_end"] + 1e-12))

    def observers(self, params: Mapping[str, Any], scene: Scene) -> list[Observer]:
        dx = params["dx"]
        x = np.arange(params["profile_x"][0], params["profile_x"][1] + 1e-12, 0.5 * dx)
        n = int(round(params["t_end"] / params["output_dt"]))
        every = np.linspace(0.0, n * params["output_dt"], n + 1)
        top = params["gate_foot_y"] + params["pile_height"] + 0.1
        observers: list[Observer] = [
            SlideProfiles(
                x,
                self.model_profile_times(params),
                (GRAINS,),
                self.bed(params),
                (0.0, top),
                0.25 * dx,
                every,
            ),
            Snapshots(
                np.union1d(
                    [t for t in self.snapshot_times if t <= params["t_end"] + 1e-12],
                    [params["t_end"]],
                )
            ),
        ]
        if self.has_water(params):
            inside = {k: v for k, v in self.gauges.items() if v < params["x_end"] - 4.0 * dx}
            observers.append(
                WaveGauges(
                    inside,
                    every,
                    params["water_depth"],
                    (0.0, params["water_depth"] + 0.2),
                    0.25 * dx,
                )
            )
        return observers

    def reference_profiles(self) -> dict[str, Any]:
        """Digitised profiles keyed by time label (none where no data exist)."""
        return {}

    def evaluate(
        self,
        params: Mapping[str, Any],
        scene: Scene,
        observers: list[Observer],
        summary: RunSummary,
    ) -> CaseOutput:
        profiles, snaps = observers[0], observers[1]
        metrics: dict[str, float] = {}
        tables: dict[str, pd.DataFrame] = {
            "profiles": profiles.frame(),
            "slide_extent": profiles.extent_frame(),
        }
        notes: list[str] = []
        if len(observers) > 2:
            tables["gauges"] = observers[2].frame()
        # Eqs. 13-15: phi0 from the bulk density, pores filled with water (or air in a dry
        # slide), as the diagnostic smoothed density
        rho_f = params["rho_water"] if self.has_water(params) else 0.0
        phi0 = bulk_packing(params)["phi_0"]
        for t, frame in snaps.frames.items():
            tables[f"particles_t{t:.4g}"] = frame.assign(
                rho_smoothed_kg_m3=smoothed_density(
                    frame["phi_p"].to_numpy(), phi0, params["rho_grain"], rho_f
                )
            )
        area0 = 0.5 * params["pile_height"] ** 2 / self.tan_slope(params)
        bed_of = self.bed(params)
        bed = bed_of(profiles.x)
        span = (float(profiles.x[0]), float(profiles.x[-1]))
        for t, y in profiles.profiles.items():
            metrics[f"slide_area_rel_t{t:.4g}"] = float(np.trapezoid(y - bed, profiles.x) / area0)
            # the model's own shape, with or without data (cases.slide_shape)
            shape = model_shape(
                profiles.x, y, bed_of, h_min=params["front_min_thickness"], x_range=span
            )
            metrics[f"front_x_m_t{t:.4g}"] = shape.front_x_m
            metrics[f"centroid_x_m_t{t:.4g}"] = shape.centroid_x_m
            metrics[f"centroid_y_m_t{t:.4g}"] = shape.centroid_y_m
            metrics[f"max_thickness_m_t{t:.4g}"] = shape.max_thickness_m
        metrics.update(extent_metrics(tables["slide_extent"], params))
        refs = self.reference_profiles()
        scores, comparisons, provenance = compare_profiles(
            profiles.x, profiles.profiles, refs, params, bed=self.bed(params)
        )
        metrics.update(scores)
        reference = {"note": self.reference_note, **provenance}
        if comparisons:
            tables["profile_errors"] = pd.DataFrame(comparisons)
        elif not refs:
            notes.append(self.reference_note)
        health, diagnostics = run_health_metrics(summary, params["dx"])
        metrics.update(health)
        metrics["n_grains"] = float(np.count_nonzero(scene.particles.phase == GRAINS))
        metrics["slide_mass_kg_m"] = float(
            scene.particles.mass[scene.particles.phase == GRAINS].sum()
        )
        if diagnostics is not None:
            tables["diagnostics"] = diagnostics
        limiters = dict(summary.limiters)
        if limiters:
            metrics["steps_viscous_fraction"] = limiters.get("viscous", 0) / max(
                1, sum(limiters.values())
            )
        return CaseOutput(metrics=metrics, tables=tables, reference=reference, notes=notes)


# The Granular fields of the dilatancy law, each a parameter of the same name.
DILATANCY_KEYS = (
    "dilatancy",
    "phi_0",
    "dilatancy_k",
    "dilatancy_phi_c",
    "dilatancy_b",
    "dilatancy_pore",
)


def bulk_packing(params: Mapping[str, Any]) -> dict[str, float]:
    """``phi_0``: the grains' volume fraction of the bulk density, pores filled with water (air
    in a dry slide): ``(rho_bulk - rho_f)/(rho_grain - rho_f)`` (Eqs. 13-15). The default
    initial packing of the dilatancy law; Grilli: (1892 - 1000)/(2500 - 1000) = 0.595."""
    rho_f = params["rho_water"] if params["water_depth"] else 0.0
    return {"phi_0": (params["rho_bulk"] - rho_f) / (params["rho_grain"] - rho_f)}


def rheology_reduction(params: Mapping[str, Any], regime: str) -> dict[str, float]:
    """Herschel-Bulkley and Newtonian constants of the slide, reduced from its own mu(I)
    constants (not fitted to any data, and fixed at the defaults: a ``--set`` of mu1 leaves them).

    The paper compares with a Herschel-Bulkley model of Tajnesaei et al. [8] and a Newtonian
    one of Grilli et al. [99] without giving their values, and those papers were not at hand
    offline, so the suite derives both from the case's mu(I) at the pile's mid-depth effective
    pressure ``p = (rho_bulk - rho_f) g H/2`` (H the pile height; rho_f the water for
    submerged grains, 0 for dry and wetting ones, which start dry). For I << I0 the regularised
    law is ``tau = mu1 p + (mu2 - mu1) d_s sqrt(rho* p)/I0 gamma_dot``: Herschel-Bulkley with
    n = 1 (Bingham), ``tau_y = mu1 p``, ``K = (mu2 - mu1) d_s sqrt(rho* p)/I0``. The Newtonian
    viscosity carries that stress at the slide's shear rate ``sqrt(g'/H)``
    (``g' = g (rho_bulk - rho_f)/rho_bulk``): ``eta_N = tau_y/sqrt(g'/H) + K``. Grilli
    submerged: p = 402 Pa, I = 0.03 at that rate (<< I0 = 0.279), tau_y = 154 Pa,
    K = 1.5 Pa s, eta_N = 23 Pa s.
    """
    submerged = regime == "submerged"
    rho_f = params["rho_water"] if submerged else 0.0
    height, g = params["pile_height"], params["gravity"]
    p_mid = (params["rho_bulk"] - rho_f) * g * 0.5 * height
    rho_star = params["c_d"] * params["rho_water"] if submerged else params["rho_grain"]
    tau_y = params["mu1"] * p_mid
    consistency = (params["mu2"] - params["mu1"]) * params["d_s"] * math.sqrt(rho_star * p_mid)
    consistency /= params["i0"]
    rate = math.sqrt(g * (params["rho_bulk"] - rho_f) / params["rho_bulk"] / height)
    return {
        "hb_tau_y": tau_y,
        "hb_k": consistency,
        "hb_n": 1.0,
        "eta_newtonian": tau_y / rate + consistency,
    }


def extent_metrics(extent: pd.DataFrame, params: Mapping[str, Any]) -> dict[str, float]:
    """Front, tail, grain speeds and rest time from the slide-extent series."""
    if not len(extent):
        return {}
    speed = extent["max_speed_m_s"]
    # SPEC §5.3 "Final": the first time every grain is slower than 0.01 sqrt(g h0)
    rest = (speed < 0.01 * math.sqrt(params["gravity"] * params["pile_height"])) & (
        extent["t_s"] > 0.0
    )
    return {
        "front_x_m_final": float(extent["front_x_m"].iloc[-1]),
        "tail_x_m_final": float(extent["tail_x_m"].iloc[-1]),
        "max_grain_speed_m_s": float(speed.max()),
        "max_grain_speed_final_m_s": float(speed.iloc[-1]),
        "rest_time_s": float(extent["t_s"][rest].iloc[0]) if rest.any() else math.nan,
    }


def compare_profiles(
    x: np.ndarray,
    surfaces: Mapping[float, np.ndarray],
    refs: Mapping[str, Any],
    params: Mapping[str, Any],
    *,
    bed: Callable[[np.ndarray], np.ndarray],
) -> tuple[dict[str, float], list[dict[str, Any]], dict[str, Any]]:
    """Each digitised profile against the model's surface at its time (``surfaces``: time ->
    surface height on ``x``), and at its time plus the case's ``time_shift``: the error
    metrics, one table row per comparison, and the provenance of each reference curve.

    Beside the paper's NRMSE (its normalisation unstated, so all four are given: RMSE over the
    reference's y-range, its maximum, its x-range, and the curve distance over the y-range) come
    the definition-robust shape errors of :mod:`cases.slide_shape`, with the front threshold
    ``front_min_thickness``."""
    metrics: dict[str, float] = {}
    rows: list[dict[str, Any]] = []
    provenance: dict[str, Any] = {}
    for label, curve in refs.items():
        t_text = label.split("_")[0]
        t_exp, suffix = float(t_text), label[len(t_text) :]
        for shift in sorted({0.0, float(params["time_shift"])}):
            t_model = round(t_exp + shift, 10)
            got = [t for t in surfaces if abs(t - t_model) <= 1e-9]
            if not got:
                continue
            err = profile_errors((x, surfaces[got[0]]), curve.x, curve.y)
            tag = f"t{t_text}{suffix}" + (f"_shift{shift:g}" if shift else "")
            metrics[f"nrmse_range_{tag}"] = err.nrmse_range
            metrics[f"nrmse_max_{tag}"] = err.nrmse_max
            metrics[f"rmse_m_{tag}"] = err.rmse_m
            metrics[f"curve_dist_m_{tag}"] = err.curve_dist_m
            readings = {
                "nrmse_xrange": err.rmse_m / float(np.ptp(curve.x)),
                "curve_nrmse_range": err.curve_dist_m / float(np.ptp(curve.y)),
            }
            metrics.update({f"{name}_{tag}": value for name, value in readings.items()})
            shape = shape_errors(
                model_shape(
                    x,
                    surfaces[got[0]],
                    bed,
                    h_min=params["front_min_thickness"],
                    x_range=(float(curve.x.min()), float(curve.x.max())),
                ),
                reference_shape(curve.x, curve.y, bed),
            )
            metrics.update({f"{name}_{tag}": value for name, value in shape.items()})
            rows.append(
                {
                    "reference": label,
                    "t_exp_s": t_exp,
                    "t_model_s": t_model,
                    "shift_s": shift,
                    "nrmse_range": err.nrmse_range,
                    "nrmse_max": err.nrmse_max,
                    "rmse_m": err.rmse_m,
                    "curve_dist_m": err.curve_dist_m,
                    "n_points": err.n_points,
                    **readings,
                    **shape,
                }
            )
        provenance[label] = curve.provenance
    return metrics, rows, {"profiles": provenance}
