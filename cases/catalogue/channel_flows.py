"""The shared set-up of the channel-flow verification cases (folders ``poiseuille/`` and
``couette/``): flows periodic in x between flat walls (SPEC §6.2, §6.3).

* ``poiseuille``: body-force start-up between no-slip walls, against the exact series; with
  ``eta_upper``/``rho_upper`` different from the lower layer it is the two-layer start-up with
  a viscosity and density contrast, against a scikit-fem P2 / Crank-Nicolson reference (whose
  own grid convergence is reported), which tends to the analytic two-layer steady profile.
* ``couette``: the upper wall moves at U from t = 0, against the exact series.

The reference is evaluated at every particle's own position (no interpolation), so the error
norms measure the solver's velocity, not a sampling of it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import pandas as pd

from cases.case import (
    Case,
    CaseError,
    CaseOutput,
    CaseSpec,
    ConvergenceStudy,
    StabilityStudy,
    Tier,
    TradeStudy,
    numerics_from,
)
from cases.metrics import error_norms
from cases.probes import Snapshots
from solver.config import Phase, Physics
from solver.geometry import Wall, build_ghosts, lattice_points
from solver.particles import KIND_GHOST
from solver.rigid_coupling import make_particles_with_bodies
from solver.simulation import Observer, RunSummary, Scene

PROFILE_TIMES = (0.05, 0.1, 0.2, 0.5)


class ChannelFlow(Case):
    """Shared set-up: a periodic strip of height ``L`` with no-slip ghost walls."""

    kind = "verification"
    tiers = {
        "smoke": Tier(0.01, 0.2, "L/10, to 0.2 s: seconds"),
        "standard": Tier(0.005, 0.5, "L/20, to 0.5 s (near steady)"),
        "paper": Tier(0.0025, 0.5, "L/40"),
    }
    spec = CaseSpec(
        convergence=ConvergenceStudy(
            # resolutions of the convergence study that `validate` runs at each tier (L = 0.1 m)
            dx={
                "smoke": (0.01, 0.005),
                "standard": (0.01, 0.005, 0.0025),
                "paper": (0.01, 0.005, 0.0025, 0.00125),
            },
            metrics=("u_l2_rel_max", "u_linf_rel_max"),
            # The Morris Laplacian's truncation error on the lattice is O(dx^2) at fixed h/dx:
            # second order in the interior. Its regularisation 0.01 h^2 (Eq. 17) is a fixed
            # fraction of h and lowered the operator by 1.5 % at every dx, which was the floor of
            # these studies (orders 0.44 / 0.58 on the finest pair); with 1e-4 what remains is the
            # lattice quadrature error of the kernel's second moment, 8e-4 of the operator at
            # h/dx = 2, below the errors studied. The parallel flow keeps the lattice regular and
            # the density uniform, so neither the compressibility nor the diffusion enters. The
            # no-slip ghost velocity (2 u_w - Shepard mean) is not exact for a curved profile: it
            # perturbs the Laplacian only within h of the wall, where the Dirichlet Green's
            # function is itself O(h), so the interior sees O(h^2) (L2 measured 2.0-2.3 from L/10
            # to L/40); the largest error sits in the wall rows and converges between first and
            # second order (measured 1.3-2.2).
            expected_order={
                "u_l2_rel_max": (1.5, 2.5, "second-order Laplacian, wall error confined to h"),
                "u_linf_rel_max": (1.0, 2.5, "largest error in the wall rows"),
            },
        ),
        # The channels are viscous-step limited (cfl does not set dt): c0 and delta are the
        # knobs. Accuracy bound: 2.5 % Poiseuille and 1.1 % Couette velocity L2 at L/10 with the
        # paper's settings (smoke tier); the bound is about twice that.
        stability=StabilityStudy(
            accuracy=("u_l2_rel_max", 0.05, "largest L2 velocity error over the profile times"),
            grids={"c0": {"c0": ["1", "2", "4", "8"]}, "delta": {"delta": ["0", "0.1", "0.2"]}},
        ),
        # storage precision against cost (Numerics.precision): the error against the exact
        # profile, where the float32 rounding of u (6e-8 relative) lies far below the spatial
        # error, so any difference the study finds is the scheme's sensitivity to it
        trade=TradeStudy(
            grid={"precision": ["float64", "float32"]},
            dx=(0.01, 0.005, 0.0025),
            reference={"precision": "float64"},
        ),
        trade_metrics=("u_l2_rel_max", "u_linf_rel_max"),
    )

    def default_parameters(self) -> dict[str, Any]:
        return {
            "dx": 0.005,
            "t_end": 0.5,
            "L": 0.1,
            "length_x": 0.1,
            "rho_lower": 1000.0,
            "eta_lower": 10.0,
            "rho_upper": 1000.0,
            "eta_upper": 10.0,
            "interface": 0.05,
            "body_force": 0.8,
            "wall_speed": 0.0,
            "c0": 2.0,
            "cfl": 1.25,
            "viscous_integrator": "explicit",
            "viscous_split": "rebalanced",
            "precision": "float64",
            "viscous_regularisation": 1e-4,
            "h_over_dx": 2.0,
            "delta": 0.1,
            "density_diffusion": "incremental_same_phase",
        }

    def check(self, params: Mapping[str, Any]) -> None:
        dx = params["dx"]
        if params["L"] / dx < 8.0:
            raise CaseError(
                f"dx = {dx} m is too coarse for the channel: L = {params['L']} m "
                "holds fewer than 8 particles across (two kernel supports)"
            )
        if params["length_x"] / dx < 9.0:
            raise CaseError(
                f"length_x = {params['length_x']} m must hold at least 9 particles "
                "(periodic images need more than two list radii)"
            )
        if abs(round(params["length_x"] / dx) * dx - params["length_x"]) > 1e-9:
            raise CaseError("length_x must be a multiple of dx so that the lattice is periodic")

    def build(self, params: Mapping[str, Any]) -> Scene:
        dx, L, lx = params["dx"], params["L"], params["length_x"]
        walls = [Wall(np.array([[0.0, 0.0], [lx, 0.0]])), Wall(np.array([[lx, L], [0.0, L]]))]
        ghosts = build_ghosts(walls, dx, params["h_over_dx"])
        pts = lattice_points(np.array([[0, 0], [lx, 0], [lx, L], [0, L]]), dx, walls)
        phase = (pts[:, 1] >= params["interface"]).astype(int)
        rho0 = np.array([params["rho_lower"], params["rho_upper"]])
        eta = np.array([params["eta_lower"], params["eta_upper"]])
        pt = make_particles_with_bodies(pts, phase, rho0, eta, dx, ghosts, ())
        pt.uw[(pt.kind == KIND_GHOST) & (pt.y > L)] = params["wall_speed"]
        physics = Physics(
            density_diffusion=params["density_diffusion"],
            viscous_wall="no_slip",
            gravity_m_s2=(params["body_force"], 0.0),
        )
        numerics = numerics_from(params, max_energy_growth=None)
        margin = 6.0 * dx
        return Scene(
            pt,
            physics,
            numerics,
            walls,
            (0.0, lx, -margin, L + margin),
            [Phase("lower", rho0[0], eta[0]), Phase("upper", rho0[1], eta[1])],
            name=self.name,
            periodic=(True, False),
        )

    def observers(self, params: Mapping[str, Any], scene: Scene) -> list[Observer]:
        times = [t for t in PROFILE_TIMES if t <= params["t_end"] + 1e-12]
        return [Snapshots(np.union1d(times, [params["t_end"]]))]

    def reference(
        self, params: Mapping[str, Any], times: np.ndarray
    ) -> tuple[Callable[[np.ndarray, int], np.ndarray], dict[str, Any]]:
        """``u_ref(y, k)`` at ``times[k]`` and a description of the reference."""
        raise NotImplementedError

    def velocity_scale(self, params: Mapping[str, Any]) -> float:
        """Normalisation of the velocity errors (the largest steady velocity)."""
        raise NotImplementedError

    def evaluate(
        self,
        params: Mapping[str, Any],
        scene: Scene,
        observers: list[Observer],
        summary: RunSummary,
    ) -> CaseOutput:
        (snaps,) = observers
        times = np.array(sorted(snaps.frames))
        metrics: dict[str, float] = {}
        tables = {}
        reference: dict[str, Any] = {}
        rows = []
        scale = self.velocity_scale(params)
        if len(times):
            u_ref_at, reference = self.reference(params, times)
        for k, t in enumerate(times):
            f = snaps.frames[t]
            y, u = f["y_m"].to_numpy(), f["u_m_s"].to_numpy()
            u_ref = u_ref_at(y, k)
            norms = error_norms(u, u_ref)
            tag = f"t{t:g}"
            metrics[f"u_l1_rel_{tag}"] = norms.l1 / scale
            metrics[f"u_l2_rel_{tag}"] = norms.l2 / scale
            metrics[f"u_linf_rel_{tag}"] = norms.linf / scale
            metrics[f"v_linf_rel_{tag}"] = float(np.max(np.abs(f["v_m_s"]))) / scale
            rows.append(f.assign(t_s=t, u_exact_m_s=u_ref).sort_values("y_m"))
        if rows:
            tables["profiles"] = pd.concat(rows, ignore_index=True)
            for norm in ("l1", "l2", "linf"):
                metrics[f"u_{norm}_rel_max"] = max(metrics[f"u_{norm}_rel_t{t:g}"] for t in times)
        metrics["n_wall_penetrations"] = float(summary.n_penetrated)
        return CaseOutput(metrics=metrics, tables=tables, reference=reference)
