"""Water at rest in a basin beside a 35 or 45 degree slope (SPEC §6.1, §2.1-2.2).

One water layer (1000 kg/m^3, 1e-3 Pa s) of depth d fills a basin whose left side is a straight
slope meeting a flat floor at the toe, closed on the right by a vertical end wall. Slope, floor
and end wall are one ghost polyline, so the case tests the slope ghost construction (§2.1) and
the ghost pressure of paper Eq. 36 on a slanted wall (§2.2). The reference is the exact
hydrostatic state of the weakly-compressible model itself (linear EOS, the particle set's mass,
the basin cross-section), sampled at the probes with the probes' own Shepard weights; the
incompressible ``p = rho g (d - y)`` is reported beside it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from cases.case import (
    Case,
    CaseError,
    CaseOutput,
    CaseSpec,
    ConvergenceStudy,
    StabilityStudy,
    Tier,
    numerics_from,
)
from cases.hydrostatic import Layer, TankHydrostatics
from cases.metrics import error_norms, probe_window_metrics, run_health_metrics
from cases.probes import PressureProbes, Snapshots, sample_times
from cases.scene_assembly import hydrostatic_start, padded_bounds
from solver.config import Numerics, Phase, Physics
from solver.geometry import Wall, build_ghosts, lattice_points, signed_distance
from solver.particles import make_particles
from solver.simulation import Observer, RunSummary, Scene

PROBES = ("Pmid", "Pslope", "Ptoe", "Pcorner")
# Depth and floor must each hold this many kernel supports (4 dx): a mid-depth probe then sees
# neither the floor nor the surface, and a probe 1.5 h off a wall (reaching 3.5 h) stays below
# the surface.
MIN_SUPPORTS = 2.5


class SlopeBasin(Case):
    name = "slope-basin"
    kind = "verification"
    title = "Water at rest in a basin beside a slope (SPEC §6.1: slope ghosts, Eq. 36)"
    tiers = {
        "smoke": Tier(0.02, 2.0, "coarse (10 rows), 2 s: seconds"),
        "standard": Tier(0.01, 3.0, "20 rows over the depth, 3 s"),
        "paper": Tier(0.005, 3.0, "40 rows over the depth, 3 s"),
    }
    variants = {"slope-35": {"slope_deg": 35.0}, "slope-45": {"slope_deg": 45.0}}
    # At rest the symmetric pressure term is exact for a linear pressure on the interior
    # lattice, so what is left comes from the boundaries: the free surface of a truncated
    # kernel and the slanted wall, which a Cartesian lattice meets 0.65-0.71 dx away, are each
    # represented to O(dx), and the spurious currents they drive scale with that pressure
    # error. First order is expected; above it, a coarse grid that is pre-asymptotic.
    spec = CaseSpec(
        convergence=ConvergenceStudy(
            dx={"standard": (0.02, 0.01, 0.005)},
            metrics=("particle_p_l2_rel_final", "max_speed_m_s"),
            expected_order={
                "particle_p_l2_rel_final": (0.7, 2.5, "O(dx) free surface and slanted wall"),
                "max_speed_m_s": (0.7, 2.5, "currents driven by the O(dx) boundary pressure error"),
            },
        ),
        # Accuracy bound: 1.0-1.6 % mid-depth pressure error with the paper's settings (smoke
        # tier), about twice that.
        stability=StabilityStudy(
            accuracy=("p_relerr_mean_Pmid", 0.03, "mean relative error at the mid-depth probe"),
            grids={
                "cfl": {"cfl": ["0.5", "1.25", "2.0", "2.5", "3.0"]},
                "slope": {"slope_deg": ["35", "45"]},
            },
        ),
    )
    validation_matrix = (
        {"slope_deg": 35.0, "initial_state": "hydrostatic"},
        {"slope_deg": 45.0, "initial_state": "hydrostatic"},
    )

    def default_parameters(self) -> dict[str, Any]:
        return {
            "dx": 0.01,
            "t_end": 3.0,
            "c0": 20.0,
            "cfl": 1.25,
            "viscous_integrator": "explicit",
            "viscous_split": "rebalanced",
            "eos_gamma": 1.0,
            "delta": 0.1,
            "density_diffusion": "incremental",
            "initial_state": "hydrostatic",
            "viscous_wall": "free_slip",
            "rho0": 1000.0,
            "eta": 1e-3,
            "depth": 0.2,
            "floor_length": 0.4,
            "slope_deg": 45.0,
            "freeboard": 0.1,
            "gravity": 9.81,
            "output_dt": 0.01,
            "snapshot_dt": 0.5,
            "metric_window_start": 1.0,
            "max_density_deviation": 0.1,
            "on_wall_penetration": "warn",
        }

    def check(self, params: Mapping[str, Any]) -> None:
        dx = params["dx"]
        for key in ("depth", "floor_length"):
            supports = params[key] / (4.0 * dx)
            if supports < MIN_SUPPORTS - 1e-9:
                raise CaseError(
                    f"dx = {dx} m is too coarse for the slope basin: {key} = {params[key]} m "
                    f"holds {supports:.2f} kernel supports (4 dx), at least {MIN_SUPPORTS} are "
                    f"needed (dx <= {params[key] / (4.0 * MIN_SUPPORTS):.4g} m)"
                )
        if params["initial_state"] not in ("rest", "hydrostatic"):
            raise CaseError(
                f"initial_state must be 'rest' or 'hydrostatic', got {params['initial_state']!r}"
            )
        # The exact reference integrates chord widths of a convex cross-section; a slope
        # between 0 and 90 degrees keeps the basin (slope, floor, end wall, top) convex.
        if not 0.0 < params["slope_deg"] < 90.0:
            raise CaseError(f"slope_deg must lie in (0, 90) degrees, got {params['slope_deg']}")
        if params["freeboard"] < 4.0 * dx:
            raise CaseError(
                f"freeboard = {params['freeboard']} m must be at least a kernel support "
                f"(4 dx = {4.0 * dx} m) so that the walls' ghosts reach above the surface"
            )
        for key in ("rho0", "c0", "gravity"):
            if not params[key] > 0.0:
                raise CaseError(f"{key} must be > 0, got {params[key]}")

    # Geometry and references -------------------------------------------------------------------
    @staticmethod
    def tank(params: Mapping[str, Any]) -> np.ndarray:
        """Slope top, toe (origin), floor end, end-wall top: the wall polyline (fluid on its
        left) and, closed by the top edge, the convex cross-section of the reference."""
        top = params["depth"] + params["freeboard"]
        run = top / math.tan(math.radians(params["slope_deg"]))
        length = params["floor_length"]
        return np.array([[-run, top], [0.0, 0.0], [length, 0.0], [length, top]])

    @staticmethod
    def water_area(params: Mapping[str, Any]) -> float:
        """Cross-section below the nominal surface ``y = d`` (m^2): floor strip plus the wedge."""
        d = params["depth"]
        return d * (params["floor_length"] + 0.5 * d / math.tan(math.radians(params["slope_deg"])))

    @staticmethod
    def numerics(params: Mapping[str, Any]) -> Numerics:
        return numerics_from(params)

    def hydrostatics(
        self, params: Mapping[str, Any], mass_kg_m: float, compressible: bool = True
    ) -> TankHydrostatics:
        """Exact equilibrium of ``mass_kg_m`` of water in the basin."""
        return TankHydrostatics(
            self.tank(params),
            [Layer(params["rho0"], mass_kg_m)],
            (0.0, -params["gravity"]),
            params["c0"] if compressible else math.inf,
            params["eos_gamma"],
        )

    def incompressible_pressure(self, params: Mapping[str, Any], xy: np.ndarray) -> np.ndarray:
        """``rho g (d - y)``, the textbook value reported beside the reference."""
        return params["rho0"] * params["gravity"] * (params["depth"] - np.asarray(xy)[:, 1])

    def probe_points(self, params: Mapping[str, Any]) -> dict[str, tuple[float, float]]:
        """Mid-depth above the floor centre; mid-depth 1.5 h off the slope; 1.5 h off both the
        slope and the floor at the toe (on the bisector); 1.5 h off the end wall and the floor.

        1.5 h puts ghosts inside the support of the particles the probe weights, so the probes
        read the wall's Eq. 36 pressure through the fluid; they move with h between tiers.
        """
        d, length = params["depth"], params["floor_length"]
        a = math.radians(params["slope_deg"])
        off = 1.5 * self.numerics(params).h_m
        half = 0.5 * (math.pi - a)  # half the fluid angle at the toe
        bisector = np.array([1.0 - math.cos(a), math.sin(a)])
        toe = bisector / np.linalg.norm(bisector) * off / math.sin(half)
        return {
            "Pmid": (0.5 * length, 0.5 * d),
            "Pslope": (-0.5 * d / math.tan(a) + off / math.sin(a), 0.5 * d),
            "Ptoe": (float(toe[0]), float(toe[1])),
            "Pcorner": (length - off, off),
        }

    def build(self, params: Mapping[str, Any]) -> Scene:
        dx, rho0, eta = params["dx"], params["rho0"], params["eta"]
        tank = self.tank(params)
        walls = [Wall(tank)]
        ghosts = build_ghosts(walls, dx)
        pts = lattice_points(tank, dx, walls)
        pts = pts[pts[:, 1] < params["depth"]]
        phase, rho_init = np.zeros(len(pts), dtype=int), None
        if params["initial_state"] == "hydrostatic":
            # Same particles and masses (rho0 dx^2), each moved down to the exact state's level
            # with its lattice mass below it (SPEC §5.1), at the density of its exact pressure;
            # the staircase along the slope leaves 1-3 % of the basin empty.
            pts, rho_init, _ = hydrostatic_start(
                pts,
                phase,
                np.array([rho0]),
                dx,
                lambda masses, compressible: self.hydrostatics(
                    params, float(masses[0]), compressible
                ),
            )
        particles = make_particles(
            pts,
            phase,
            np.array([rho0]),
            np.array([eta]),
            dx,
            ghosts.positions,
            ghosts.normals,
            ghost_volumes=ghosts.volumes,
            rho_init=rho_init,
        )
        physics = Physics(
            density_diffusion=params["density_diffusion"],
            viscous_wall=params["viscous_wall"],
            gravity_m_s2=(0.0, -params["gravity"]),
        )
        return Scene(
            particles,
            physics,
            self.numerics(params),
            walls,
            padded_bounds(tank, dx),
            [Phase("water", rho0, eta)],
            name=self.name,
        )

    def _exact_for_scene(self, params: Mapping[str, Any], scene: Scene) -> TankHydrostatics:
        pt = scene.particles
        return self.hydrostatics(params, float(pt.mass[pt.kind == 0].sum()))

    def observers(self, params: Mapping[str, Any], scene: Scene) -> list[Observer]:
        exact = self._exact_for_scene(params, scene)
        times = sample_times(params["t_end"], params["output_dt"])
        # Periodic snapshots keep a recent particle state even for a run its checks stop.
        n_snap = int(np.floor(params["t_end"] / params["snapshot_dt"]))
        snap_times = np.union1d(np.arange(n_snap + 1) * params["snapshot_dt"], [params["t_end"]])
        return [
            PressureProbes(self.probe_points(params), times, exact.pressure),
            Snapshots(snap_times),
        ]

    def evaluate(
        self,
        params: Mapping[str, Any],
        scene: Scene,
        observers: list[Observer],
        summary: RunSummary,
    ) -> CaseOutput:
        probes, snaps = observers
        exact = self._exact_for_scene(params, scene)
        frame = probes.frame()
        window = (params["metric_window_start"], params["t_end"])
        metrics: dict[str, float] = probe_window_metrics(frame, PROBES, window)
        tables = {"probes": frame}
        last = snaps.last()
        if last is not None and len(snaps.frames) > 1:
            xy = last[["x_m", "y_m"]].to_numpy()
            p_exact = exact.pressure(xy)
            last = last.assign(t_s=max(snaps.frames), p_exact_pa=p_exact)
            tables["particles_final"] = last
            # Area-weighted norms (volumes m / rho), so they do not depend on the particle count.
            vol = params["rho0"] * params["dx"] ** 2 / last["rho_kg_m3"].to_numpy()
            norms = error_norms(last["p_pa"].to_numpy(), p_exact, vol)
            for norm in ("l1", "l2", "linf"):
                metrics[f"particle_p_{norm}_pa_final"] = getattr(norms, norm)
                metrics[f"particle_p_{norm}_rel_final"] = getattr(norms, f"{norm}_rel")
            # Particles whose support reaches the slope ghosts: where Eq. 36 acts on the slant.
            slope = Wall(self.tank(params)[:2])
            near = signed_distance(xy, [slope]) < 2.0 * scene.numerics.h_m
            if near.any():
                near_norms = error_norms(last["p_pa"].to_numpy()[near], p_exact[near], vol[near])
                metrics["particle_p_linf_rel_near_slope_final"] = near_norms.linf_rel
            metrics["max_speed_m_s"] = float(np.max(np.hypot(last["u_m_s"], last["v_m_s"])))
        health, diagnostics = run_health_metrics(summary, params["dx"])
        metrics.update(health)
        if diagnostics is not None:
            tables["diagnostics"] = diagnostics
        pts = self.probe_points(params)
        probe_xy = np.array(list(pts.values()))
        reference: dict[str, Any] = {
            "kind": "exact weakly-compressible hydrostatic state (linear EOS, the particle set's "
            "mass, basin cross-section), Shepard-sampled like the probes",
            "probe_points_m": pts,
            "surface_level_m": exact.surface_level,
            "incompressible_surface_level_m": params["depth"],
            "particle_area_over_basin_area": exact.layers[0].mass_kg_m
            / (params["rho0"] * self.water_area(params)),
            "consistent_pa": dict(zip(PROBES, exact.pressure(probe_xy).tolist(), strict=True)),
            "incompressible_pa": dict(
                zip(PROBES, self.incompressible_pressure(params, probe_xy).tolist(), strict=True)
            ),
        }
        if len(frame):
            reference["consistent_sampled_t0_pa"] = {
                k: float(frame[f"p_ref_{k}_pa"].iloc[0]) for k in PROBES
            }
        return CaseOutput(metrics=metrics, tables=tables, reference=reference)
