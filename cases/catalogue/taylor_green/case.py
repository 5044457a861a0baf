"""Taylor-Green vortex in a doubly periodic square (SPEC §6.4): a verification case.

Tests the viscous operator and the particle disorder that a decaying vortex produces. The
hyperbolic points strain the lattice (by e^{2 pi U t}: 3.5x by 0.2 s), and three things set an
error floor that no refinement removes, each measured at 50 x 50 (u L2 error at 0.2 s, kinetic
energy error at 0.5 s; closing note of the convergence work):

* the plain SPH divergence of Eq. 6 reads the uniform strain of a stretched lattice as a
  compression, so the mean density and pressure drift up (8x the dynamic pressure by 0.2 s)
  and the symmetric pressure term turns that offset into noise: 8 % / 50 %, every dx;
  ``velocity_divergence = "corrected"`` (kernel-gradient correction) removes it: 1.3 % / 12 %;
* the shifting of Eq. 31 at the paper's strength (0.5 U h dt) is too weak to re-order the
  lattice before it breaks up between 0.1 and 0.3 s; at the delta+-SPH strength (coefficient 4,
  cap 0.25 dx) 1.4 % / 0.6 %;
* the regularisation 0.01 h^2 of the viscous term lowers the viscosity by 1.5 % at every dx
  (``viscous_regularisation`` = 1e-4 here).

The validation matrix keeps the paper's scheme (no shifting, plain divergence) as the
contrast. The reference is the exact incompressible solution; the weakly-compressible start
sets the density from the exact pressure through the EOS. Velocities are compared at each
particle's own position, kinetic energy against ``exp(2bt)``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

from cases.analytic import taylor_green, taylor_green_kinetic_energy_ratio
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
from cases.metrics import error_norms
from cases.probes import Snapshots, sample_times
from solver.config import Phase, Physics
from solver.geometry import lattice_points
from solver.particles import make_particles
from solver.shifting import ShiftingParameters
from solver.simulation import Observer, RunSummary, Scene


class TaylorGreen(Case):
    name = "taylor-green"
    kind = "verification"
    title = "Taylor-Green vortex, Re = 100, doubly periodic (SPEC §6.4)"
    tiers = {
        "smoke": Tier(1.0 / 25, 0.5, "25 x 25 particles, to 0.5 s"),
        "standard": Tier(1.0 / 50, 1.0, "50 x 50, to 1 s (kinetic energy falls to 21 %)"),
        "paper": Tier(1.0 / 100, 1.0, "100 x 100"),
    }
    validation_matrix = ({}, {"shifting": False, "velocity_divergence": "plain"})
    spec = CaseSpec(
        convergence=ConvergenceStudy(
            dx={"standard": (1.0 / 25, 1.0 / 50, 1.0 / 100)},
            metrics=("u_l2_rel_max", "ke_relerr_max"),
            # Second order is what the operators give on a lattice that shifting keeps
            # near-regular (O(dx^2) truncation of the corrected divergence, the Laplacian and the
            # symmetric pressure term at fixed h/dx, with the lattice quadrature floor 8e-4 of the
            # viscous operator below the errors studied). The coarsest grid (25 per side) is
            # pre-asymptotic in the 0.2-0.3 s lattice transient, which can make the fitted order
            # exceed 2. The kinetic-energy error is the largest over time of a signed error whose
            # sign and time of maximum change with dx (at 25 per side it is the end of the run, at
            # 50 the 0.3 s transient), so its order is that of the velocity only up to that
            # switch: at least first order (measured 1.50).
            expected_order={
                "u_l2_rel_max": (1.5, 3.0, "second-order operators on a shifted lattice"),
                "ke_relerr_max": (1.0, 3.0, "maximum over time of a signed error: at least first"),
            },
        ),
        # Accuracy bound: 1.2 % velocity error at 0.1 s with the paper's settings (smoke tier),
        # about twice that.
        stability=StabilityStudy(
            accuracy=("u_l2_rel_t0.1", 0.03, "L2 velocity error at t = 0.1 s"),
            grids={
                "cfl": {"cfl": ["0.5", "1.25", "2.0", "2.5", "3.0"]},
                "c0": {"c0": ["5", "10", "20"]},
            },
        ),
    )

    def default_parameters(self) -> dict[str, Any]:
        return {
            "dx": 1.0 / 50,
            "t_end": 1.0,
            "L": 1.0,
            "U": 1.0,
            "nu": 0.01,
            "rho0": 1.0,
            "c0": 10.0,
            "cfl": 1.25,
            "viscous_integrator": "explicit",
            "viscous_split": "rebalanced",
            "viscous_regularisation": 1e-4,
            "h_over_dx": 2.0,
            "shifting": True,
            # delta+-SPH strength (Sun et al. 2017): dr = -CFL Ma (2h)^2 grad C, i.e. 4 in the
            # c U_max h dt of Eq. 31 (the paper's 0.5 is 8x weaker and lets the strained
            # lattice of the hyperbolic points break up between 0.1 and 0.3 s)
            "shifting_coefficient": 4.0,
            "shifting_max_dx": 0.25,
            "pressure_gradient": "symmetric",
            "velocity_divergence": "corrected",
            "delta": 0.1,
            "density_diffusion": "incremental_same_phase",
            "output_dt": 0.1,
        }

    def check(self, params: Mapping[str, Any]) -> None:
        n = params["L"] / params["dx"]
        if n < 10:
            raise CaseError(
                f"dx = {params['dx']} m is too coarse: the box holds {n:.1f} "
                "particles per side, at least 10 are needed"
            )
        if abs(round(n) - n) > 1e-9:
            raise CaseError("L must be a multiple of dx so that the lattice is periodic")

    def build(self, params: Mapping[str, Any]) -> Scene:
        dx, L = params["dx"], params["L"]
        pts = lattice_points(np.array([[0, 0], [L, 0], [L, L], [0, L]]), dx)
        u, v, p = taylor_green(
            pts[:, 0], pts[:, 1], 0.0, L=L, U=params["U"], nu=params["nu"], rho=params["rho0"]
        )
        rho = params["rho0"] + p / params["c0"] ** 2
        eta = params["nu"] * params["rho0"]
        pt = make_particles(
            pts,
            np.zeros(len(pts), int),
            np.array([params["rho0"]]),
            np.array([eta]),
            dx,
            np.zeros((0, 2)),
            np.zeros((0, 2)),
            rho_init=rho,
        )
        pt.u[:], pt.v[:] = u, v
        physics = Physics(
            density_diffusion=params["density_diffusion"],
            gravity_m_s2=(0.0, 0.0),
            shifting="one_step" if params["shifting"] else "off",
        )
        numerics = numerics_from(params)
        return Scene(
            pt,
            physics,
            numerics,
            [],
            (0.0, L, 0.0, L),
            [Phase("fluid", params["rho0"], eta)],
            name=self.name,
            periodic=(True, True),
            shifting=ShiftingParameters(
                coefficient=params["shifting_coefficient"], max_shift_dx=params["shifting_max_dx"]
            ),
        )

    def observers(self, params: Mapping[str, Any], scene: Scene) -> list[Observer]:
        return [Snapshots(sample_times(params["t_end"], params["output_dt"]))]

    def evaluate(
        self,
        params: Mapping[str, Any],
        scene: Scene,
        observers: list[Observer],
        summary: RunSummary,
    ) -> CaseOutput:
        (snaps,) = observers
        metrics: dict[str, float] = {}
        rows = []
        ke0 = None
        kw = {"L": params["L"], "U": params["U"], "nu": params["nu"], "rho": params["rho0"]}
        for t in sorted(snaps.frames):
            f = snaps.frames[t]
            x, y = f["x_m"].to_numpy(), f["y_m"].to_numpy()
            u, v = f["u_m_s"].to_numpy(), f["v_m_s"].to_numpy()
            ue, ve, _ = taylor_green(x, y, t, **kw)
            err = error_norms(np.hypot(u - ue, v - ve), np.zeros_like(u))
            ke = float(np.sum(u * u + v * v))
            ke0 = ke if ke0 is None else ke0
            ke_ratio = ke / ke0
            ke_exact = float(taylor_green_kinetic_energy_ratio(t, L=params["L"], nu=params["nu"]))
            scale = params["U"] * np.exp(-8 * np.pi**2 * params["nu"] * t / params["L"] ** 2)
            rows.append(
                {
                    "t_s": t,
                    "u_l2_rel": err.l2 / scale,
                    "u_linf_rel": err.linf / scale,
                    "ke_ratio": ke_ratio,
                    "ke_ratio_exact": ke_exact,
                }
            )
            if t > 0:
                metrics[f"u_l2_rel_t{t:g}"] = err.l2 / scale
                metrics[f"ke_relerr_t{t:g}"] = abs(ke_ratio / ke_exact - 1.0)
        frame = pd.DataFrame(rows)
        if len(frame) > 1:
            later = frame[frame["t_s"] > 0]
            metrics["u_l2_rel_max"] = float(later["u_l2_rel"].max())
            metrics["u_linf_rel_max"] = float(later["u_linf_rel"].max())
            metrics["ke_relerr_max"] = float(
                np.max(np.abs(later["ke_ratio"] / later["ke_ratio_exact"] - 1.0))
            )
            metrics["u_l2_rel_final"] = float(frame["u_l2_rel"].iloc[-1])
        return CaseOutput(
            metrics=metrics,
            tables={"decay": frame},
            reference={"kind": "exact Taylor-Green solution (SPEC §6.4)"},
        )
