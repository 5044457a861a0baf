"""Heinrich (1992) rigid wedge sliding down a 45 degree slope into water (SPEC §5.2, §3).

A 0.5 x 0.5 m right-angled wedge (2000 kg/m^3) with its hypotenuse on the slope ``y = d - x``
starts 0.01 m below the still-water level of a 1 m deep tank, slides under gravity, Coulomb
friction mu_w and the hydrodynamic load, and stops when its lowest vertex reaches the floor
(0.49 m of vertical travel). The wedge is a rigid body of R particles coupled to the fluid at
every RK4 stage (:mod:`solver.rigid_coupling`), guided along the slope (1-DOF, SPEC §3 default)
or free in the plane with frictional contact on the walls (``motion = "planar"``). The start is
hydrostatic (SPEC §4.3). No digitised Heinrich record is available: the result gives the exact
no-fluid motion (SPEC §6.10) for comparison and compares with a CSV dropped into
``reference_data/heinrich1992/`` (columns ``t_s``, ``dy_m``) when there is one.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

from cases.case import (
    WCSPH_VALIDITY,
    Case,
    CaseError,
    CaseOutput,
    CaseSpec,
    StabilityStudy,
    Tier,
    numerics_from,
)
from cases.metrics import rmse, run_health_metrics
from cases.probes import Snapshots, WaveGauges, sample_times
from cases.references import ReferenceDataError, load_reference_csv, reference_root
from cases.scene_assembly import padded_bounds
from solver.config import Phase, Physics
from solver.geometry import Wall, aligned_origin, build_ghosts, lattice_points
from solver.rigid import ConstrainedSlide, PlanarContact, RigidBodySpec
from solver.rigid_coupling import make_particles_with_bodies, uncovered
from solver.simulation import Observer, RunSummary, Scene

SLOPE_T = np.array([1.0, -1.0]) / math.sqrt(2.0)  # downslope
SLOPE_N = np.array([1.0, 1.0]) / math.sqrt(2.0)  # out of the slope, into the water
PRESSURE_TIMES = (0.25, 0.5, 0.97, 1.4, 2.0, 2.5)  # seed Fig. 8
SURFACE_TIMES = (0.5, 1.0)  # seed Fig. 7
GAUGES = {"G1": 1.0, "G2": 2.0, "G3": 3.0}
REFERENCE_FOLDER = "heinrich1992"
# The planar model has no stop rule: the wedge counts as stopped once its lowest vertex is this
# close to the floor (far below dx, far above the contact solver's 1e-12 m tolerance).
PLANAR_STOP_TOLERANCE_M = 1e-6


def dry_slide(params: Mapping[str, Any]) -> tuple[float, float, float]:
    """No-fluid motion of SPEC §6.10: acceleration a = g (sin 45 - mu cos 45) (0 if it holds),
    stop time and speed at the stop (inf, 0 when it never starts)."""
    a = max(0.0, params["gravity"] * math.sqrt(0.5) * (1.0 - params["mu_w"]))
    if a == 0.0:
        return 0.0, math.inf, 0.0
    t_stop = math.sqrt(2.0 * params["stop_dy"] * math.sqrt(2.0) / a)
    return a, t_stop, a * t_stop


def dry_vertical_displacement(params: Mapping[str, Any], t: np.ndarray) -> np.ndarray:
    """Exact no-fluid vertical travel ``s sin 45`` with ``s = a t^2 / 2`` up to the stop."""
    a, t_stop, _ = dry_slide(params)
    tt = np.minimum(np.asarray(t, dtype=float), t_stop)
    return 0.5 * a * tt * tt * math.sqrt(0.5)


class HeinrichWedge(Case):
    name = "heinrich-wedge"
    kind = "validation"
    title = "Heinrich (1992) rigid wedge sliding into water on a 45 deg slope (SPEC §5.2)"
    tiers = {
        "smoke": Tier(0.04, 1.2, "dx = 0.04 m (12 wedge rows), to 1.2 s: a minute"),
        "standard": Tier(0.02, 2.5, "dx = 0.02 m, to 2.5 s"),
        "paper": Tier(0.01, 2.5, "the paper's dx = 0.01 m (about 37,000 particles)"),
    }
    variants = {
        "mu-0": {"mu_w": 0.0},
        "mu-0.1": {"mu_w": 0.1},
        "planar": {"motion": "planar"},
        "rho-1000": {"rho_body": 1000.0},
    }
    # The wedge: water and a rigid body (no granular phase), acoustic dt. No data to bound the
    # accuracy: the weakly compressible model's own validity |rho/rho0 - 1| <= 3 % (SPEC §1.4
    # sizes c0 for about 1 %; the default smoke point measures 1.0 %, half the c0 3.7 %).
    spec = CaseSpec(
        stability=StabilityStudy(
            accuracy=WCSPH_VALIDITY,
            base_sets={"t_end": "0.3"},
            grids={
                "cfl": {"cfl": ["0.5", "1.25", "2.5", "3.0"]},
                "c0": {"c0": ["20", "40", "80", "160"]},
                "density_ratio": {"rho_body": ["1000", "2000", "4000"]},
                "dx": {"dx": ["0.08", "0.04", "0.02"]},
            },
        ),
    )

    def matrix(self, tier: str) -> tuple[Mapping[str, Any], ...]:
        """At the smoke tier also the friction and motion-model variants (seconds each)."""
        extra = tuple(self.variants[k] for k in ("mu-0", "mu-0.1", "planar", "rho-1000"))
        return (*self.validation_matrix, *(extra if tier == "smoke" else ()))

    def default_parameters(self) -> dict[str, Any]:
        return {
            "dx": 0.01,
            "t_end": 2.5,
            "c0": 40.0,
            "cfl": 1.25,
            "eos_gamma": 1.0,
            "delta": 0.1,
            "density_diffusion": "incremental_same_phase",
            "viscous_wall": "free_slip",
            "les": True,
            "shifting": True,
            "gravity": 9.81,
            "rho_water": 1000.0,
            "eta_water": 1.0e-3,
            "depth": 1.0,
            "slope_top_y": 1.2,
            "x_end": 4.0,
            "tank_top_y": 1.2,
            "wedge_a": (0.01, 0.99),
            "wedge_b": (0.51, 0.99),
            "wedge_c": (0.51, 0.49),
            "rho_body": 2000.0,
            "mu_w": 0.045,
            "stop_dy": 0.49,
            "motion": "constrained",
            "lubricating_film": False,
            # lay the wedge's particles and the water columns on lattices aligned with its
            # vertical face x = x_C and top face y = y_B (outer rows dx/2 from each face)
            # instead of the global lattice, on which those faces move by up to dx/2 with dx
            "face_aligned": False,
            "output_dt": 0.01,
            "max_density_deviation": 0.1,
            "on_wall_penetration": "warn",
        }

    def check(self, params: Mapping[str, Any]) -> None:
        if params["motion"] not in ("constrained", "planar"):
            raise CaseError(f"motion must be 'constrained' or 'planar', got {params['motion']!r}")
        rows = float(np.ptp(self.wedge_polygon(params)[:, 1])) / params["dx"]
        if rows < 4.0:
            raise CaseError(
                f"dx = {params['dx']} m is too coarse for the wedge: it holds {rows:.1f} "
                "particle rows, at least 4 are needed"
            )
        for key in ("c0", "gravity", "rho_water", "rho_body", "depth"):
            if not params[key] > 0.0:
                raise CaseError(f"{key} must be > 0, got {params[key]}")
        if not params["mu_w"] >= 0.0:
            raise CaseError(f"mu_w must be >= 0, got {params['mu_w']}")
        if params["x_end"] <= params["depth"] + 8.0 * params["dx"]:
            raise CaseError(f"x_end = {params['x_end']} m leaves no floor beyond the toe")

    # Geometry ----------------------------------------------------------------------------
    @staticmethod
    def wedge_polygon(params: Mapping[str, Any]) -> np.ndarray:
        """A, C, B: counter-clockwise (hypotenuse A-C on the slope, vertical face C-B)."""
        return np.array([params["wedge_a"], params["wedge_c"], params["wedge_b"]], dtype=float)

    @staticmethod
    def walls(params: Mapping[str, Any]) -> list[Wall]:
        """Slope ``y = d - x`` from its top to the toe, floor, end wall (fluid on the left)."""
        d, top = params["depth"], params["slope_top_y"]
        vertices = [[d - top, top], [d, 0.0], [params["x_end"], 0.0]]
        vertices.append([params["x_end"], params["tank_top_y"]])
        return [Wall(np.array(vertices))]

    def body(self, params: Mapping[str, Any]) -> RigidBodySpec:
        if params["motion"] == "constrained":
            motion: ConstrainedSlide | PlanarContact = ConstrainedSlide(
                SLOPE_T, SLOPE_N, params["mu_w"], params["stop_dy"] * math.sqrt(2.0)
            )
        else:
            motion = PlanarContact(tuple(self.walls(params)), params["mu_w"], 0.5 * params["dx"])
        # the hypotenuse A-C (polygon edge 0-1) lies on the slope
        film = (0, 1) if params["lubricating_film"] else None
        origin = (0.0, 0.0)
        if params["face_aligned"]:
            dx = params["dx"]
            origin = (
                aligned_origin(params["wedge_c"][0], dx),
                aligned_origin(params["wedge_b"][1], dx),
            )
        return RigidBodySpec(
            "wedge",
            self.wedge_polygon(params),
            params["rho_body"],
            motion,
            film_face=film,
            lattice_origin=origin,
        )

    def water_points(self, params: Mapping[str, Any], body: RigidBodySpec) -> np.ndarray:
        """Lattice points below the SWL, dx/2 off the walls and off the wedge's particles."""
        d, dx = params["depth"], params["dx"]
        x_lo = -dx
        box = np.array([[x_lo, 0.0], [params["x_end"], 0.0], [params["x_end"], d], [x_lo, d]])
        origin = (aligned_origin(params["wedge_c"][0], dx) if params["face_aligned"] else 0.0, 0.0)
        pts = lattice_points(box, dx, self.walls(params), origin=origin)
        pts = pts[pts[:, 1] < d]
        return pts[uncovered(pts, [body], dx)]

    def build(self, params: Mapping[str, Any]) -> Scene:
        dx, c0, rho_w, g = params["dx"], params["c0"], params["rho_water"], params["gravity"]
        walls = self.walls(params)
        body = self.body(params)
        water = self.water_points(params, body)
        rho = rho_w + rho_w * g * (params["depth"] - water[:, 1]) / (c0 * c0)
        pt = make_particles_with_bodies(
            water,
            np.zeros(len(water), dtype=int),
            np.array([rho_w]),
            np.array([params["eta_water"]]),
            dx,
            build_ghosts(walls, dx),
            [body],
            rho_init=rho,
            mass_from_initial_density=True,
        )
        physics = Physics(
            density_diffusion=params["density_diffusion"],
            viscous_wall=params["viscous_wall"],
            gravity_m_s2=(0.0, -g),
            les=bool(params["les"]),
            shifting="one_step" if params["shifting"] else "off",
        )
        x0, x1, y0, y1 = padded_bounds(np.column_stack([pt.x, pt.y]), dx)
        return Scene(
            pt,
            physics,
            numerics_from(params),
            walls,
            (x0, x1, y0, y1 + 0.5),
            [Phase("water", rho_w, params["eta_water"])],
            name=self.name,
            bodies=[body],
        )

    # Observers and metrics -------------------------------------------------------------------
    def observers(self, params: Mapping[str, Any], scene: Scene) -> list[Observer]:
        dx, d, t_end = params["dx"], params["depth"], params["t_end"]
        every = sample_times(t_end, params["output_dt"])
        search = (0.0, params["tank_top_y"] + 0.3)
        xs = np.arange(0.0, params["x_end"] - 0.5 * dx, dx)
        along = {f"{x:.4f}": float(x) for x in xs}
        surface_times = np.array([t for t in SURFACE_TIMES if t <= t_end + 1e-12])
        return [
            Snapshots(np.array([t for t in PRESSURE_TIMES if t <= t_end + 1e-12])),
            WaveGauges(along, surface_times, d, search, 0.25 * dx),
            WaveGauges(GAUGES, every, d, search, 0.25 * dx),
        ]

    def history(self, params: Mapping[str, Any], summary: RunSummary) -> pd.DataFrame:
        """Wedge history: state, loads, vertical travel (of the centroid and of vertex C) and
        the exact no-fluid travel at the same times."""
        df = pd.DataFrame(summary.bodies)
        if df.empty:
            return df
        spec = self.body(params)
        c0 = spec.centroid
        off = np.asarray(params["wedge_c"]) - c0
        cos, sin = np.cos(df.angle_rad), np.sin(df.angle_rad)
        vertex_c_y = df.y_m + sin * off[0] + cos * off[1]
        return df.assign(
            dy_m=c0[1] - df.y_m,
            vertex_c_y_m=vertex_c_y,
            speed_m_s=np.hypot(df.u_m_s, df.v_m_s),
            dy_dry_exact_m=dry_vertical_displacement(params, df.t.to_numpy()),
        )

    def stop_time(
        self, params: Mapping[str, Any], summary: RunSummary, hist: pd.DataFrame
    ) -> float:
        """Exact stop of the guided wedge; first time vertex C is on the floor for planar."""
        if params["motion"] == "constrained":
            return float(summary.body_stop_t.get("wedge", math.nan))
        down = hist.vertex_c_y_m <= PLANAR_STOP_TOLERANCE_M
        return float(hist.t[down].iloc[0]) if down.any() else math.nan

    def reference_curve(self) -> Any:
        """The digitised Heinrich displacement record, or None when no file exists."""
        try:
            folder = reference_root() / REFERENCE_FOLDER
        except ReferenceDataError:
            return None
        files = sorted(folder.glob("*.csv")) if folder.is_dir() else []
        if not files:
            return None
        try:
            return load_reference_csv(files[0], x_col="t_s", y_col="dy_m", provenance=files[0].name)
        except ReferenceDataError as err:
            raise CaseError(f"{self.name}: {err}") from err

    def evaluate(
        self,
        params: Mapping[str, Any],
        scene: Scene,
        observers: list[Observer],
        summary: RunSummary,
    ) -> CaseOutput:
        snaps, along, gauges = observers
        tables: dict[str, pd.DataFrame] = {"gauges": gauges.frame()}
        for t, frame in snaps.frames.items():
            tables[f"particles_t{t:.4g}"] = frame
        profile = along.frame()
        surface = pd.DataFrame({"x_m": along.x})
        for k, t in enumerate(profile.t_s):
            surface[f"eta_t{t:.4g}_m"] = profile.iloc[k, 1:].to_numpy(dtype=float)
        tables["surface"] = surface
        hist = self.history(params, summary)
        tables["wedge"] = hist
        a_dry, t_dry, u_dry = dry_slide(params)
        metrics: dict[str, float] = {}
        notes: list[str] = []
        if len(hist):
            metrics["stop_time_s"] = self.stop_time(params, summary, hist)
            metrics["peak_speed_m_s"] = float(hist.speed_m_s.max())
            metrics["max_vertical_displacement_m"] = float(hist.dy_m.max())
            metrics["max_rotation_rad"] = float(hist.angle_rad.abs().max())
            metrics["peak_speed_over_dry"] = metrics["peak_speed_m_s"] / u_dry if u_dry else 0.0
            metrics["stop_time_over_dry"] = metrics["stop_time_s"] / t_dry
        reference: dict[str, Any] = {
            "note": (
                "No digitised Heinrich (1992) record is available; the seed reports a stop at "
                "about 0.97 s and two waves (qualitative). The exact no-fluid motion of SPEC "
                "§6.10 is given for comparison."
            ),
            "dry_exact": {
                "acceleration_m_s2": a_dry,
                "stop_time_s": t_dry,
                "peak_speed_m_s": u_dry,
                "max_vertical_displacement_m": params["stop_dy"] if a_dry > 0.0 else 0.0,
            },
            "seed_stop_time_s": 0.97,
        }
        curve = self.reference_curve()
        if curve is None:
            notes.append(
                f"no reference_data/{REFERENCE_FOLDER}/*.csv: no comparison with experiment"
            )
        elif len(hist):
            inside = (curve.x >= hist.t.iloc[0]) & (curve.x <= hist.t.iloc[-1])
            if inside.any():
                model = np.interp(curve.x[inside], hist.t, hist.dy_m)
                metrics["dy_rmse_m"] = rmse(model, curve.y[inside])
            reference["data"] = curve.provenance
        health, diagnostics = run_health_metrics(summary, params["dx"])
        metrics.update(health)
        if diagnostics is not None:
            tables["diagnostics"] = diagnostics
        metrics["n_body_particles"] = float(np.count_nonzero(scene.particles.body >= 0))
        return CaseOutput(metrics=metrics, tables=tables, reference=reference, notes=notes)
