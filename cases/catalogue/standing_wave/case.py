"""Small-amplitude standing wave in a closed tank (SPEC §6.9): a verification case.

Mode n of a tank of length L and depth d, started at its largest displacement
``eta = a cos(k x)`` with the linear-theory pressure and zero velocity. The measured angular
frequency is compared with ``omega^2 = g k tanh(k d)`` and the measured amplitude decay rate
is reported beside the viscous rate ``2 nu k^2`` (free-slip walls; the numerical damping of
the density diffusion is expected to dominate it). Gauges use the shared free-surface
detection of :class:`cases.probes.WaveGauges`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from scipy.optimize import curve_fit

from cases.analytic import (
    standing_wave_frequency,
    standing_wave_frequency_compressible,
    standing_wave_viscous_decay_rate,
)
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
from cases.probes import ModeAmplitude, WaveGauges, sample_times
from solver.config import Phase, Physics
from solver.geometry import Wall, build_ghosts, ghost_layers_for, lattice_points
from solver.particles import make_particles
from solver.simulation import Observer, RunSummary, Scene


def zero_crossing_frequency(t: np.ndarray, s: np.ndarray) -> float:
    """Angular frequency from the mean spacing of the sign changes of ``s`` (linear interp.)."""
    ok = np.isfinite(s)
    t, s = t[ok], s[ok]
    k = np.flatnonzero(np.sign(s[:-1]) * np.sign(s[1:]) < 0)
    if len(k) < 3:
        return math.nan
    tc = t[k] - s[k] * (t[k + 1] - t[k]) / (s[k + 1] - s[k])
    return math.pi / float(np.mean(np.diff(tc)))


# Levenberg-Marquardt run to the optimum, not stopped at its default relative step of 1.5e-8
TIGHT = {"xtol": 1e-14, "ftol": 1e-14}


def fit_damped_cosine(
    t: np.ndarray, s: np.ndarray, omega_guess: float, *, drift: bool = False
) -> dict[str, float]:
    """Least-squares fit of ``A e^{-gamma t} cos(omega t + phi) + c (+ c1 t)`` to a signal.

    Unlike the spacing of zero crossings, the fit uses every sample and takes the mean offset
    ``c`` (the settled surface) apart from the oscillation, so an offset does not bias omega.
    With ``drift`` the offset may also move linearly in time (``c1``, key ``drift``): over a
    few periods a slow drift left out of the model is read partly as a change of frequency.
    NaN entries when the fit does not converge.
    """
    ok = np.isfinite(s)
    t, s = t[ok], s[ok]
    keys = ("omega", "gamma", "amplitude", "offset", "drift")
    nan = dict.fromkeys(keys, math.nan)
    if len(t) < 8 or not np.ptp(s) > 0.0:
        return nan

    def model(tt: np.ndarray, a: float, g: float, w: float, ph: float, *c: float) -> np.ndarray:
        return a * np.exp(-g * tt) * np.cos(w * tt + ph) + c[0] + (c[1] * tt if drift else 0.0)

    # the exact Jacobian, and the fit run to its optimum (TIGHT): with curve_fit's forward
    # differences and default stop the fitted gamma moved by 1e-7 when the signal moved by
    # 1e-15 of itself, so the metric measured the optimiser's stopping point, not the solver
    # (now 6e-12, tests/test_standing_wave.py)
    def jacobian(tt: np.ndarray, a: float, g: float, w: float, ph: float, *c: float) -> np.ndarray:
        e = np.exp(-g * tt)
        cos, sin = e * np.cos(w * tt + ph), e * np.sin(w * tt + ph)
        columns = [cos, -tt * a * cos, -tt * a * sin, -a * sin, np.ones_like(tt)]
        return np.column_stack(columns + [tt] * drift)

    # the start may be at any phase of the oscillation: start from four phases, keep the best
    best, best_cost = None, math.inf
    half_range = 0.5 * float(np.ptp(s))
    for phase in (0.0, 0.5 * math.pi, math.pi, 1.5 * math.pi):
        start = [half_range, 0.0, omega_guess, phase, float(np.mean(s))] + [0.0] * drift
        try:
            p, _ = curve_fit(model, t, s, p0=start, jac=jacobian, maxfev=20000, **TIGHT)
        except RuntimeError:
            continue
        cost = float(np.sum((model(t, *p) - s) ** 2))
        if cost < best_cost:
            best, best_cost = p, cost
    if best is None:
        return nan
    a, g, w, _, c = (float(v) for v in best[:5])
    return {
        "omega": abs(w),
        "gamma": g,
        "amplitude": abs(a),
        "offset": c,
        "drift": float(best[5]) if drift else 0.0,
    }


def peak_decay_rate(t: np.ndarray, s: np.ndarray, omega: float) -> tuple[float, float]:
    """Exponential decay rate of the half-period extrema of |s| and last/first amplitude."""
    if not math.isfinite(omega):
        return math.nan, math.nan
    half = math.pi / omega
    peaks = []
    for k in range(int(t[-1] / half) + 1):
        sel = (t >= k * half - 0.25 * half) & (t < k * half + 0.25 * half) & np.isfinite(s)
        if sel.any():
            i = np.flatnonzero(sel)[np.argmax(np.abs(s[sel]))]
            peaks.append((t[i], abs(s[i])))
    if len(peaks) < 3:
        return math.nan, math.nan
    tp, ap = np.array(peaks).T
    rate = -np.polyfit(tp, np.log(ap), 1)[0]
    return float(rate), float(ap[-1] / ap[0])


class StandingWave(Case):
    name = "standing-wave"
    kind = "verification"
    title = "Small-amplitude standing wave: dispersion and decay (SPEC §6.9)"
    tiers = {
        "smoke": Tier(0.02, 2.5, "dx = 0.02 m, two periods"),
        "standard": Tier(0.01, 4.0, "dx = 0.01 m, three periods"),
        "paper": Tier(0.005, 4.0, "dx = 0.005 m"),
    }
    # The frequency of the first mode, fitted to its Lagrangian amplitude (no surface
    # detection), against the model's own linear theory (weak compressibility included:
    # -4.0e-4 at c0 = 22 m/s; finite amplitude, Tadjbakhsh & Keller: about -1e-4). At a fixed
    # h/dx = 2 the error stalls near +0.5 % at every dx (gauge fit 0.67 / 0.52 / 0.51 % at dx
    # 0.02 / 0.01 / 0.005 m): a property of the h = 2 dx neighbourhood, not of dx, since at
    # dx = 0.02 m the antisymmetric gauge pair reads +1.3 / +0.85 / +0.03 % at h/dx = 1.5 / 2 /
    # 2.5 (docs/error-budget.md).
    # So the study takes the joint limit, h ~ dx^(1/2) (h/dx 2, 2.83, 4), in which SPH
    # converges (Quinlan, Basa & Lastiwka 2006; Colagrossi et al. 2013 find the same for the
    # damping of standing waves). Band: the kernel's smoothing error O(h^2) is O(dx) there
    # (order 1, the minimum); the neighbour-count error falls as the lattice quadrature of the
    # kernel's moments, 8.0e-4 at h/dx = 2 and 4.5e-6 at h/dx = 4 (Wendland C2 on the square
    # lattice), i.e. as (dx/h)^7.5 and so as dx^3.7 here (the maximum, rounded up to 4).
    # dx = 0.04 m is left out: the 10 mm amplitude is a quarter spacing.
    spec = CaseSpec(
        convergence=ConvergenceStudy(
            dx={"standard": (0.02, 0.01, 0.005), "paper": (0.01, 0.005, 0.0025)},
            metrics=("omega_relerr_mode",),
            expected_order={
                "omega_relerr_mode": (
                    1.0,
                    4.0,
                    "h ~ dx^(1/2): O(h^2) smoothing is O(dx); the quadrature error of the "
                    "kernel's moments, (dx/h)^7.5, is O(dx^3.7)",
                )
            },
            h_exponent=0.5,
        ),
        # Accuracy bound: 2.3 % frequency error with the paper's settings (smoke tier), about
        # twice that.
        stability=StabilityStudy(
            accuracy=("omega_relerr", 0.05, "relative error of the angular frequency"),
            grids={
                "cfl": {"cfl": ["0.5", "1.25", "2.0", "2.5", "3.0"]},
                "c0": {"c0": ["11", "22", "44"]},
            },
        ),
    )

    def default_parameters(self) -> dict[str, Any]:
        return {
            "dx": 0.01,
            "t_end": 4.0,
            "length": 1.0,
            "depth": 0.5,
            "amplitude": 0.01,
            "mode": 1,
            "rho0": 1000.0,
            "eta": 1e-3,
            "c0": 22.0,
            "cfl": 1.25,
            "h_over_dx": 2.0,
            "viscous_integrator": "explicit",
            "viscous_split": "rebalanced",
            "delta": 0.1,
            "density_diffusion": "incremental",
            "gravity": 9.81,
            "output_dt": 0.01,
            # "displaced": at the largest displacement, the lattice stretched column by column;
            # "velocity": flat surface on the unstretched lattice, moving with the linear
            # wave's velocity field (a quarter period later)
            "initial_state": "displaced",
        }

    def check(self, params: Mapping[str, Any]) -> None:
        if params["initial_state"] not in ("displaced", "velocity"):
            raise CaseError(
                f"initial_state must be 'displaced' or 'velocity', got {params['initial_state']!r}"
            )
        if params["depth"] / params["dx"] < 10:
            raise CaseError(
                f"dx = {params['dx']} m is too coarse for depth {params['depth']} m "
                "(fewer than 10 particles deep)"
            )
        if params["amplitude"] < 2 * params["dx"] / 20:
            raise CaseError("amplitude is below the gauge's resolution (dx/20 per side)")

    def _k(self, params: Mapping[str, Any]) -> float:
        return params["mode"] * math.pi / params["length"]

    def build(self, params: Mapping[str, Any]) -> Scene:
        dx, L, d, a, g = (params[k] for k in ("dx", "length", "depth", "amplitude", "gravity"))
        k = self._k(params)
        top = d + 0.2 * d
        walls = [Wall(np.array([[0.0, top], [0.0, 0.0], [L, 0.0], [L, top]]))]
        ghosts = build_ghosts(walls, dx, params["h_over_dx"])
        # Still-water lattice stretched column by column to the displaced surface: a surface
        # displacement below dx cannot be drawn by whole rows, a stretch can.
        pts = lattice_points(np.array([[0, 0], [L, 0], [L, d], [0, d]]), dx, walls)
        displaced = params["initial_state"] == "displaced"
        stretch = 1.0 + (a * np.cos(k * pts[:, 0]) / d if displaced else 0.0)
        pts[:, 1] *= stretch
        yp = pts[:, 1] - d
        # linear standing wave at its largest displacement: zero velocity, this pressure; or a
        # quarter period later: flat surface, hydrostatic pressure, u = grad phi with
        # phi = (a g / omega) cos(kx) cosh(ky) / cosh(kd), so that eta = a sin(omega t) cos(kx)
        wave = a * np.cos(k * pts[:, 0]) * np.cosh(k * (yp + d)) / np.cosh(k * d)
        p = params["rho0"] * g * ((wave if displaced else 0.0) - yp)
        rho = params["rho0"] + p / params["c0"] ** 2
        pt = make_particles(
            pts,
            np.zeros(len(pts), int),
            np.array([params["rho0"]]),
            np.array([params["eta"]]),
            dx,
            ghosts.positions,
            ghosts.normals,
            ghost_volumes=ghosts.volumes,
            rho_init=rho,
            mass_from_initial_density=True,
        )
        fluid = slice(0, len(pts))
        pt.mass[fluid] *= stretch
        pt.vol[fluid] *= stretch
        if not displaced:
            omega = float(standing_wave_frequency(k, d, g))
            amp = a * g * k / (omega * np.cosh(k * d))
            x, y = pts[:, 0], pts[:, 1]
            pt.u[fluid] = -amp * np.sin(k * x) * np.cosh(k * y)
            pt.v[fluid] = amp * np.cos(k * x) * np.sinh(k * y)
        physics = Physics(density_diffusion=params["density_diffusion"], gravity_m_s2=(0.0, -g))
        numerics = numerics_from(params)
        m = (ghost_layers_for(params["h_over_dx"]) + 2) * dx
        return Scene(
            pt,
            physics,
            numerics,
            walls,
            (-m, L + m, -m, top + m),
            [Phase("water", params["rho0"], params["eta"])],
            name=self.name,
        )

    def observers(self, params: Mapping[str, Any], scene: Scene) -> list[Observer]:
        L, d, a = params["length"], params["depth"], params["amplitude"]
        gauges = {"G_quarter": 0.25 * L, "G_three_quarter": 0.75 * L}
        times = sample_times(params["t_end"], params["output_dt"])
        return [
            WaveGauges(
                gauges,
                times,
                d,
                (d - 5 * a - 4 * params["dx"], d + 5 * a + 4 * params["dx"]),
                params["dx"] / 20,
            ),
            ModeAmplitude(self._k(params), times),
        ]

    def evaluate(
        self,
        params: Mapping[str, Any],
        scene: Scene,
        observers: list[Observer],
        summary: RunSummary,
    ) -> CaseOutput:
        gauges, mode = observers
        frame = gauges.frame()
        k = self._k(params)
        omega_th = float(standing_wave_frequency(k, params["depth"], params["gravity"]))
        nu = params["eta"] / params["rho0"]
        metrics: dict[str, float] = {
            "omega_theory_rad_s": omega_th,
            "viscous_decay_rate_per_s": float(standing_wave_viscous_decay_rate(k, nu)),
        }
        t = frame["t_s"].to_numpy()
        sig = frame["eta_G_quarter_m"].to_numpy()
        omega = zero_crossing_frequency(t, sig)
        metrics["omega_rad_s"] = omega
        metrics["omega_relerr"] = abs(omega / omega_th - 1.0)
        # the model's own linear theory (weak compressibility at this c0) and the fitted signal
        omega_model = standing_wave_frequency_compressible(
            k, params["depth"], params["c0"], params["gravity"]
        )
        fit = fit_damped_cosine(t, sig, omega_th)
        metrics["omega_model_rad_s"] = omega_model
        metrics["omega_fit_rad_s"] = fit["omega"]
        metrics["omega_relerr_model"] = abs(fit["omega"] / omega_model - 1.0)
        metrics["decay_rate_fit_per_s"] = fit["gamma"]
        metrics["surface_offset_m"] = fit["offset"]
        rate, ratio = peak_decay_rate(t, sig, omega)
        metrics["decay_rate_per_s"] = rate
        metrics["amplitude_ratio_last_first"] = ratio
        metrics["eta_initial_m"] = float(sig[0]) if len(sig) else math.nan
        # The same fit to the mode's Lagrangian amplitude, the cos(kx)-weighted mean vertical
        # displacement of every particle: no surface detection (whose reading on a sloping
        # surface adds a 2 omega signal of the same sign at both gauges, a bias of the fitted
        # omega of up to 2e-3 over these few periods) and no other mode of the tank. Its mean
        # drifts slowly as the particles settle (by 0.2-1 mm over 4 s), so the fit takes a
        # linear drift: without it the frequency at dx = 0.01 m, h/dx = 2.83 reads 6.4e-3
        # off instead of 7.4e-4 (residual 268 um instead of 37 um).
        modal = mode.frame()
        fit_mode = fit_damped_cosine(
            modal["t_s"].to_numpy(), modal["mode_amplitude_m"].to_numpy(), omega_th, drift=True
        )
        metrics["omega_mode_fit_rad_s"] = fit_mode["omega"]
        metrics["omega_relerr_mode"] = abs(fit_mode["omega"] / omega_model - 1.0)
        metrics["decay_rate_mode_per_s"] = fit_mode["gamma"]
        metrics["mode_drift_m_s"] = fit_mode["drift"]
        if summary.history:
            e = [h["kinetic_j_m"] + h["potential_j_m"] for h in summary.history]
            metrics["mechanical_energy_change_j_m"] = e[-1] - e[0]
        return CaseOutput(
            metrics=metrics,
            tables={"gauges": frame, "mode": modal},
            reference={"kind": "linear standing-wave theory (SPEC §6.9)", "omega_rad_s": omega_th},
        )
