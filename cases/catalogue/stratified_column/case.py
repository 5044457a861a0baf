"""Two-phase hydrostatic stratified column (paper §4.1, SPEC §5.1, after Krimi et al. 2018).

Fluid 1 (upper, 1000 kg/m^3, 0.02 Pa s) over fluid 2 (lower, 2000 kg/m^3, 0.001 Pa s) in a
0.6 x 0.45 m tank. The reference is the exact hydrostatic state of the weakly-compressible model
itself (linear EOS per phase, particle masses fixed), sampled at the probes with the probes' own
Shepard weights; the incompressible values are reported beside it.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np
from scipy.optimize import OptimizeWarning, curve_fit

from cases.analytic import TwoLayerModes
from cases.case import (
    Case,
    CaseError,
    CaseOutput,
    CaseSpec,
    StabilityStudy,
    Tier,
    TradeStudy,
    numerics_from,
)
from cases.hydrostatic import Layer, TankHydrostatics, move_to_levels
from cases.metrics import probe_window_metrics, run_health_metrics
from cases.probes import ModeAmplitude, PressureProbes, Snapshots, sample_times
from cases.scene_assembly import padded_bounds, tilted_gravity
from solver.config import DIFFUSION_FORMS, Phase, Physics
from solver.geometry import Wall, build_ghosts, lattice_points
from solver.rigid_coupling import make_particles_with_bodies
from solver.simulation import Observer, RunSummary, Scene

DIFFUSION_FORMS_ON = [form for form in DIFFUSION_FORMS if form != "none"]

PROBES = ("P1", "Pint", "P2")
# The paper's Fig. 4 comparison runs every diffusion form from both initial states.
MATRIX = tuple(
    {"density_diffusion": form, "initial_state": start}
    for form in DIFFUSION_FORMS
    if form != "none"
    for start in ("rest", "hydrostatic")
)


class StratifiedColumn(Case):
    name = "stratified-column"
    kind = "validation"
    title = "Two-phase hydrostatic stratified column (paper §4.1, Fig. 4)"
    tiers = {
        "smoke": Tier(0.02, 4.0, "coarse, 4 s: seconds"),
        "standard": Tier(0.01, 10.0, "paper resolution, the paper's 10 s"),
        "paper": Tier(0.01, 10.0, "as in the paper (dx = 0.01 m, 10 s)"),
        "long": Tier(0.01, 100.0, "100 s drift run"),
    }
    variants = {
        "density-ratio-10": {"rho_upper": 100.0, "rho_lower": 1000.0},
        "density-ratio-100": {"rho_upper": 10.0, "rho_lower": 1000.0},
        "density-ratio-1000": {"rho_upper": 1.0, "rho_lower": 1000.0},
        "tilted-gravity-30": {"gravity_tilt_deg": 30.0, "tank_height": 0.65},
        # Rayleigh-Taylor from the exact (unstable) equilibrium: the seeded mode is the only
        # driver. From p = 0 the start-up transient of heavy-over-light gains energy
        # numerically (about 4e-4 M g H by 0.1 s) and the energy check stops it.
        "inverted": {
            "rho_upper": 2000.0,
            "eta_upper": 0.001,
            "rho_lower": 1000.0,
            "eta_lower": 0.02,
            "interface_perturbation": 0.01,
            "initial_state": "hydrostatic",
        },
        "c0-x2": {"c0": 40.0},
        "no-diffusion": {"delta": 0.0},
    }
    validation_matrix = MATRIX
    # Accuracy bound of the stability maps: at the smoke tier (dx = 0.02 m) the paper's
    # settings (cfl 1.25, c0 20 m/s) started from the hydrostatic state leave a mean error at P2
    # over [2, t_end] s of about 0.3 % (0.33 % with the paper's incremental term, 0.29 % with
    # incremental_same_phase); started from rest, the settle transient alone leaves 2.7-5 %.
    # 3 % is ten times the error of the paper's point and three times the worst healthy point
    # of the default sweep (0.06-1.1 %: c0 = 10 m/s, delta = 0.2, density ratio 10), yet below
    # every broken one (5 % for molteni at equal densities, 6-26 % above the acoustic limit,
    # 41 % without diffusion), so no class flips on run-to-run noise. It is a coarse-tier bound,
    # to be re-derived from measured values before a sweep at the standard tier. The
    # hydrostatic start of every point removes the settle transient, so a point's error
    # measures the swept setting. The smoke tier's 4 s are kept (not cut to the 2.5 s the
    # metric window would allow) because the traditional baseline's bottom rows first cross the
    # wall at about 3.4 s. Cost: the number of steps scales as c0 / cfl, so the costly low-cfl,
    # high-c0 corner is left out of the 2-D grid; the 1-D cfl grid reaches down to 0.25 at the
    # paper's c0 and brackets the linear RK4 limit (2.49). Measured: 55 points, 49 runs,
    # 4.7e7 particle-steps, 330 s on the 2-core machine (one numba thread).
    spec = CaseSpec(
        stability=StabilityStudy(
            accuracy=("p_relerr_mean_P2", 0.03, "mean relative error at P2 over [2, t_end] s"),
            base_sets={"initial_state": "hydrostatic"},
            grids={
                "cfl": {
                    "cfl": ["0.25", "0.5", "1.0", "1.25", "1.5", "2.0", "2.25", "2.5", "3.0", "4.0"]
                },
                "cfl_x_c0": {"cfl": ["1.0", "2.0", "2.5", "3.0"], "c0": ["10", "20", "40", "80"]},
                "density_ratio_x_diffusion": {
                    "rho_upper": ["1000", "100", "10", "1"],
                    "rho_lower": ["1000"],
                    "density_diffusion": DIFFUSION_FORMS_ON,
                },
                "diffusion": {"density_diffusion": DIFFUSION_FORMS_ON},
                "delta": {"delta": ["0", "0.05", "0.1", "0.2"]},
            },
        ),
        # storage precision against cost (Numerics.precision): hydrostatic pressure errors
        # against the exact column; a float32 density of 1000 kg/m3 resolves 6e-5 kg/m3, so
        # density increments per step below that are rounded away (what the study measures)
        trade=TradeStudy(
            grid={"precision": ["float64", "float32"]},
            dx=(0.02, 0.01),
            reference={"precision": "float64"},
        ),
        trade_metrics=(
            "p_relerr_mean_P1",
            "p_relerr_mean_Pint",
            "p_relerr_mean_P2",
            "particle_p_l2_rel_final",
            "mass_rel_change",
        ),
    )

    def default_parameters(self) -> dict[str, Any]:
        return {
            "dx": 0.01,
            "t_end": 10.0,
            "c0": 20.0,
            "cfl": 1.25,
            "viscous_integrator": "explicit",
            "viscous_split": "rebalanced",
            "precision": "float64",
            "eos_gamma": 1.0,
            "delta": 0.1,
            "density_diffusion": "incremental",
            "initial_state": "rest",
            "viscous_wall": "free_slip",
            "rho_upper": 1000.0,
            "eta_upper": 0.02,
            "depth_upper": 0.2,
            "rho_lower": 2000.0,
            "eta_lower": 0.001,
            "depth_lower": 0.2,
            "tank_width": 0.6,
            "tank_height": 0.45,
            "gravity": 9.81,
            "gravity_tilt_deg": 0.0,
            "interface_perturbation": 0.0,
            "output_dt": 0.01,
            "snapshot_dt": 0.5,
            "metric_window_start": 2.0,
            "settle_tolerance": 0.02,
            "max_density_deviation": 0.1,
            "on_wall_penetration": "warn",
        }

    def check(self, params: Mapping[str, Any]) -> None:
        dx = params["dx"]
        for key in ("depth_upper", "depth_lower"):
            rows = params[key] / dx
            if rows < 4.0:
                raise CaseError(
                    f"dx = {dx} m is too coarse for the stratified column: {key} = "
                    f"{params[key]} m holds {rows:.1f} particle rows, at least 4 (= 2h/dx) "
                    "are needed for a kernel support inside each layer"
                )
        if params["initial_state"] not in ("rest", "hydrostatic"):
            raise CaseError(
                f"initial_state must be 'rest' or 'hydrostatic', got {params['initial_state']!r}"
            )
        if params["depth_upper"] + params["depth_lower"] >= params["tank_height"]:
            raise CaseError("the two layers do not fit below tank_height")
        for key in ("rho_upper", "rho_lower", "c0", "tank_width", "gravity"):
            if not params[key] > 0.0:
                raise CaseError(f"{key} must be > 0, got {params[key]}")

    # Geometry and references -------------------------------------------------------------------
    @staticmethod
    def _gravity(params: Mapping[str, Any]) -> tuple[float, float]:
        return tilted_gravity(params["gravity"], params["gravity_tilt_deg"])

    @staticmethod
    def _tank(params: Mapping[str, Any]) -> np.ndarray:
        w, h = params["tank_width"], params["tank_height"]
        return np.array([[0.0, 0.0], [w, 0.0], [w, h], [0.0, h]])

    def hydrostatics(
        self, params: Mapping[str, Any], masses: tuple[float, float], compressible: bool = True
    ) -> TankHydrostatics:
        """Exact equilibrium for layer masses (lower, upper) in kg/m."""
        layers = [Layer(params["rho_lower"], masses[0]), Layer(params["rho_upper"], masses[1])]
        return TankHydrostatics(
            self._tank(params),
            layers,
            self._gravity(params),
            params["c0"] if compressible else math.inf,
            params["eos_gamma"],
        )

    def probe_points(self, params: Mapping[str, Any]) -> dict[str, tuple[float, float]]:
        x = 0.5 * params["tank_width"]
        lo, up = params["depth_lower"], params["depth_upper"]
        return {"P1": (x, lo + 0.5 * up), "Pint": (x, lo), "P2": (x, 0.5 * lo)}

    def _lattice_masses(self, params: Mapping[str, Any]) -> tuple[float, float]:
        area = params["tank_width"]
        return (
            params["rho_lower"] * area * params["depth_lower"],
            params["rho_upper"] * area * params["depth_upper"],
        )

    def build(self, params: Mapping[str, Any]) -> Scene:
        dx = params["dx"]
        w, h = params["tank_width"], params["tank_height"]
        walls = [Wall(np.array([[0.0, h], [0.0, 0.0], [w, 0.0], [w, h]]))]
        ghosts = build_ghosts(walls, dx)
        pts = lattice_points(self._tank(params), dx, walls)
        # Levels of the incompressible layered state place the lattice (tilted g included).
        inc = self.hydrostatics(params, self._lattice_masses(params), compressible=False)
        zeta = inc.height(pts)
        pts, zeta = pts[zeta < inc.surface_level], zeta[zeta < inc.surface_level]
        bump = params["interface_perturbation"] * np.cos(2.0 * np.pi * pts[:, 0] / w)
        phase = np.where(zeta < inc.interface_levels[0] + bump, 0, 1)
        rho0 = np.array([params["rho_lower"], params["rho_upper"]])
        eta = np.array([params["eta_lower"], params["eta_upper"]])
        rho_init = None
        if params["initial_state"] == "hydrostatic":
            # Same particles and masses, each moved down to where the mass below it equals
            # its lattice mass coordinate (SPEC §5.1), at the density of its exact pressure.
            exact = self.hydrostatics(params, self.layer_masses(phase, rho0, dx))
            pts = move_to_levels(pts, inc, exact)
            rho_init = exact.density(pts, rho0[phase])
        particles = make_particles_with_bodies(
            pts, phase, rho0, eta, dx, ghosts, (), rho_init=rho_init
        )
        physics = Physics(
            density_diffusion=params["density_diffusion"],
            viscous_wall=params["viscous_wall"],
            gravity_m_s2=self._gravity(params),
        )
        numerics = numerics_from(params)
        return Scene(
            particles,
            physics,
            numerics,
            walls,
            padded_bounds(self._tank(params), dx),
            [Phase("fluid 2 (lower)", rho0[0], eta[0]), Phase("fluid 1 (upper)", rho0[1], eta[1])],
            name=self.name,
        )

    @staticmethod
    def layer_masses(phase: np.ndarray, rho0: np.ndarray, dx: float) -> tuple[float, float]:
        """Mass per unit depth of each phase in the particle set (masses rho0 dx^2)."""
        return (
            float(np.sum(phase == 0) * rho0[0] * dx * dx),
            float(np.sum(phase == 1) * rho0[1] * dx * dx),
        )

    def _exact_for_scene(self, params: Mapping[str, Any], scene: Scene) -> TankHydrostatics:
        pt = scene.particles
        fluid = pt.kind == 0
        masses = (
            float(pt.mass[fluid & (pt.phase == 0)].sum()),
            float(pt.mass[fluid & (pt.phase == 1)].sum()),
        )
        return self.hydrostatics(params, masses)

    def observers(self, params: Mapping[str, Any], scene: Scene) -> list[Observer]:
        exact = self._exact_for_scene(params, scene)
        times = sample_times(params["t_end"], params["output_dt"])
        # Periodic snapshots keep a recent particle state even for a run its checks stop.
        n_snap = int(np.floor(params["t_end"] / params["snapshot_dt"]))
        snap_times = np.union1d(np.arange(n_snap + 1) * params["snapshot_dt"], [params["t_end"]])
        observers: list[Observer] = [
            PressureProbes(self.probe_points(params), times, exact.pressure),
            Snapshots(snap_times),
        ]
        if params["interface_perturbation"] > 0.0:
            observers.append(ModeAmplitude(self._mode_k(params), times))
        return observers

    @staticmethod
    def _mode_k(params: Mapping[str, Any]) -> float:
        """Wavenumber of the seeded interface mode cos(2 pi x / W)."""
        return 2.0 * np.pi / params["tank_width"]

    def rayleigh_taylor_rates(self, params: Mapping[str, Any]) -> tuple[float, float, float]:
        """Inviscid growth rates of the seeded mode: sqrt(A g k) (deep layers), the finite-depth
        rigid-lid value sqrt(g k (rho_u - rho_l) / (rho_l coth(k h_l) + rho_u coth(k h_u))),
        and the column's own linear value (two layers under a free surface, TwoLayerModes)."""
        k, g = self._mode_k(params), params["gravity"]
        ru, rl = params["rho_upper"], params["rho_lower"]
        atwood = (ru - rl) / (ru + rl)
        deep = math.sqrt(max(atwood, 0.0) * g * k)
        coth = lambda z: 1.0 / math.tanh(z)  # noqa: E731
        finite = math.sqrt(
            max(g * k * (ru - rl), 0.0)
            / (rl * coth(k * params["depth_lower"]) + ru * coth(k * params["depth_upper"]))
        )
        return deep, finite, self._interface_modes(params).growth_rate

    def _interface_modes(self, params: Mapping[str, Any]) -> TwoLayerModes:
        return TwoLayerModes(
            k=self._mode_k(params),
            g=params["gravity"],
            rho_lower=params["rho_lower"],
            h_lower=params["depth_lower"],
            rho_upper=params["rho_upper"],
            h_upper=params["depth_upper"],
        )

    def evaluate(
        self,
        params: Mapping[str, Any],
        scene: Scene,
        observers: list[Observer],
        summary: RunSummary,
    ) -> CaseOutput:
        probes, snaps = observers[:2]
        exact = self._exact_for_scene(params, scene)
        inc = self.hydrostatics(params, self._lattice_masses(params), compressible=False)
        pts = self.probe_points(params)
        frame = probes.frame()
        window = (params["metric_window_start"], params["t_end"])
        metrics: dict[str, float] = probe_window_metrics(
            frame,
            PROBES,
            window,
            settle_tolerance=params["settle_tolerance"],
            stopped=summary.status == "unstable",
        )
        tables = {"probes": frame}
        last = snaps.last()
        if last is not None and len(snaps.frames) > 1:
            xy = last[["x_m", "y_m"]].to_numpy()
            p_exact = exact.pressure(xy)
            last = last.assign(t_s=max(snaps.frames), p_exact_pa=p_exact)
            tables["particles_final"] = last
            scale = float(np.max(np.abs(p_exact)))
            err = last["p_pa"].to_numpy() - p_exact
            metrics["particle_p_l2_rel_final"] = float(np.sqrt(np.mean(err**2)) / scale)
            near_bottom = xy[:, 1] < 2.0 * scene.numerics.h_m
            metrics["particle_p_maxerr_bottom_rel_final"] = (
                float(np.max(np.abs(err[near_bottom])) / scale) if near_bottom.any() else math.nan
            )
            first = snaps.frames[min(snaps.frames)]
            up0 = first[first["phase"] == 1]
            up1 = last[last["phase"] == 1]
            ids = np.intersect1d(up0["id"], up1["id"])
            metrics["upper_centroid_drop_m"] = float(
                up0.set_index("id").loc[ids, "y_m"].mean()
                - up1.set_index("id").loc[ids, "y_m"].mean()
            )
        health, diagnostics = run_health_metrics(summary, params["dx"])
        metrics.update(health)
        if diagnostics is not None:
            tables["diagnostics"] = diagnostics
        if len(observers) > 2:
            metrics.update(self._rt_metrics(params, observers[2]))
            tables["mode_amplitude"] = observers[2].frame()
        probe_xy = np.array(list(pts.values()))
        reference = {
            "kind": "exact weakly-compressible hydrostatic state (linear EOS, fixed masses), "
            "Shepard-sampled like the probes",
            "probe_points_m": pts,
            "surface_level_m": exact.surface_level,
            "interface_level_m": exact.interface_levels[0],
            "consistent_pa": dict(zip(PROBES, exact.pressure(probe_xy).tolist(), strict=True)),
            "incompressible_pa": dict(zip(PROBES, inc.pressure(probe_xy).tolist(), strict=True)),
        }
        if len(frame):
            reference["consistent_sampled_t0_pa"] = {
                k: float(frame[f"p_ref_{k}_pa"].iloc[0]) for k in PROBES
            }
        return CaseOutput(metrics=metrics, tables=tables, reference=reference)

    def _rt_metrics(self, params: Mapping[str, Any], mode: ModeAmplitude) -> dict[str, float]:
        """Growth rate of the seeded mode against the exact linear solution of the column.

        The seeded interface starts two modes (TwoLayerModes): the Rayleigh-Taylor pair and a
        surface wave whose t^2 start is about 12 % of the early amplitude. The observer's
        Lagrangian amplitude of the exact solution, sampled on the run's own initial particles,
        is sum_m a_m W_m (T_m(t) - 1) with W_m the mass- and cos^2-weighted mean of the mode
        shape over the particles and a_m from the seeded amplitude of the lattice's own phase
        staircase. The growth rate is the one free parameter of T_RT = cosh(s t), fitted over
        s t <= 1.5 (k a below about 0.25, linear). A cosh-only fit with a free scale, which
        ignores the wave, reads about 40 % low at dx = 0.01 m on the same run.
        """
        deep, finite, linear = self.rayleigh_taylor_rates(params)
        out = {
            "rt_growth_rate_theory_per_s": deep,
            "rt_growth_rate_finite_depth_per_s": finite,
            "rt_growth_rate_linear_theory_per_s": linear,
        }
        t, a = np.array(mode.t), np.array(mode.a)
        sel = (t > 0.0) & (t <= 1.5 / linear) if linear > 0 else np.zeros_like(t, bool)
        if np.count_nonzero(sel) < 5:
            return {**out, "rt_growth_rate_per_s": math.nan}
        modes = self._interface_modes(params)
        pt = self.build(params).particles
        fluid = pt.kind == 0
        x0, y0, lower = pt.x[fluid], pt.y[fluid], pt.phase[fluid] == 0
        weight = pt.mass[fluid] * np.cos(mode.k * x0) ** 2
        # interface height per lattice column from its count of lower-phase particles
        dx = params["dx"]
        cols, inverse = np.unique(np.floor(x0 / dx).astype(int), return_inverse=True)
        height = np.bincount(inverse, weights=lower.astype(float)) * dx
        xc = (cols + 0.5) * dx
        a0 = float(np.sum((height - height.mean()) * np.cos(mode.k * xc)))
        a0 /= float(np.sum(np.cos(mode.k * xc) ** 2))
        out["rt_seeded_amplitude_m"] = a0
        # A bump under half a row seeds nothing on the lattice (dx = 0.02 m with the 0.01 m
        # seed): there is no mode to fit, and a fit would return its start value, the theory.
        if abs(a0) < 0.25 * params["interface_perturbation"]:
            return {**out, "rt_growth_rate_per_s": math.nan}
        (lam_rt, lam_wave), amps = modes.roots, modes.seeded_amplitudes(a0)
        w_rt, w_wave = (
            float(np.sum(weight * modes.shape(lam, y0)) / np.sum(weight))
            for lam in (lam_rt, lam_wave)
        )
        wave = amps[1] * w_wave * (modes.time_factor(lam_wave, t) - 1.0)

        def model(tt: np.ndarray, s: float) -> np.ndarray:
            return amps[0] * w_rt * (np.cosh(s * tt) - 1.0) + wave[sel]

        try:
            with warnings.catch_warnings():
                warnings.simplefilter("error", OptimizeWarning)
                (rate,), _ = curve_fit(model, t[sel], a[sel], p0=(linear,))
        except (RuntimeError, OptimizeWarning):
            rate = math.nan
        exact = amps[0] * w_rt * (modes.time_factor(lam_rt, t) - 1.0) + wave
        out["rt_growth_rate_per_s"] = float(abs(rate))
        out["rt_growth_rate_relerr"] = float(abs(abs(rate) / deep - 1.0))
        out["rt_growth_rate_relerr_linear"] = float(abs(abs(rate) / linear - 1.0))
        out["rt_amplitude_relerr_max"] = float(
            np.max(np.abs(a[sel] - exact[sel])) / np.max(np.abs(exact[sel]))
        )
        return out
