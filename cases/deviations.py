"""Deviations from the paper, in one declared list (docs/physics.md §7).

Each entry names what the paper's text prescribes, what the suite does instead, why, and the
measurement behind the choice, plus a rule that tells from a run's recorded parameters whether
the run was made with it. The report draws the list as a section and names, in the summary, the
deviations each run ran with (:func:`of_run`). Describing runs only, this module reaches no run
(``cases.inputs.DRIVER_MODULES``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

GRANULAR = ("tajnesaei-dry", "grilli-submerged", "viroulet-subaerial")


@dataclass(frozen=True)
class Deviation:
    key: str
    title: str
    paper: str
    ours: str
    reason: str
    measured: str
    section: str  # where docs/physics.md explains it
    applies: Callable[[Mapping[str, Any]], bool]


def _p(run: Mapping[str, Any]) -> Mapping[str, Any]:
    return run.get("parameters") or {}


DEVIATIONS: tuple[Deviation, ...] = (
    Deviation(
        "same-phase-diffusion",
        "same-phase incremental density diffusion",
        "Eqs. 6-12 summed over the neighbours of all phases",
        "density_diffusion = incremental_same_phase: the particle's own phase and the ghosts",
        "at a density jump the exact density increment has a kink that the correction does not "
        "cancel, so the all-phase sum drives a slow interface pressure drift",
        "stratified column, all five forms from both starts: the same-phase form has the "
        "smallest probe errors and no drift (report section of the column)",
        "§1.5",
        lambda r: _p(r).get("density_diffusion") == "incremental_same_phase",
    ),
    Deviation(
        "rkl2-viscosity",
        "RKL2 super-time-stepping of the viscous term",
        "explicit viscosity inside RK4, the step limited by 0.125 h^2/nu (Eq. 34)",
        "viscous_integrator = rkl2, Strang-split around RK4 (the headline Grilli paper-tier run)",
        "at the paper's resolution and viscosity cap the explicit limit needs tens of times more "
        "steps than the acoustic one",
        "Grilli trade study: profile error and wall time of explicit and RKL2 at the same dx "
        "(report section 'Accuracy against cost')",
        "§4.1",
        lambda r: _p(r).get("viscous_integrator") in ("rkl2", "rkl2_merged"),
    ),
    Deviation(
        "free-surface-detector",
        "free-surface detector of Marrone et al. (2010)",
        "the detector of Wang et al. (2019) cited by the paper",
        "eigenvalue thresholds 0.2 / 0.75 and the scan-region test",
        "the cited detector could not be checked; Marrone's is documented and tested",
        "tests/test_shifting.py: a block's outer rows and a patch's rim are marked, a ghost "
        "floor removes the bottom row, a perfect lattice is not shifted",
        "§1.11",
        lambda r: bool(_p(r).get("shifting")),
    ),
    Deviation(
        "one-dof-wedge",
        "one-degree-of-freedom wedge with a stop rule",
        "free rigid-body motion with a momentum contact on the slope",
        "motion = constrained: Coulomb sliding along the slope, a plastic stop at the floor",
        "the contact reduces to Coulomb sliding for a guided wedge and is stiff in RK4",
        "tests/test_rigid_motion.py against the exact slide without fluid (§6.10); the planar "
        "variant is run as a cross-check",
        "§3",
        lambda r: r.get("case") == "heinrich-wedge" and _p(r).get("motion") == "constrained",
    ),
    Deviation(
        "lowered-eta-max",
        "viscosity cap below 1e3 Pa s in the cheap tiers",
        "no cap is given; the suite's default reading is 1e3 Pa s",
        "eta_max = 10 or 100 Pa s in the smoke (and the Tajnesaei standard) tiers",
        "the explicit viscous step scales with 1/eta_max: the default cap makes these tiers hours",
        "stability maps sweep eta_max from 1e1 to 1e5 Pa s; the trade studies give the error of "
        "each cap",
        "§1.8",
        lambda r: r.get("case") in GRANULAR and float(_p(r).get("eta_max", 1e3)) < 1e3,
    ),
    Deviation(
        "linear-eos",
        "linear equation of state",
        "gamma = 0.1 in Eq. 18",
        "eos_gamma = 1: p = c0^2 (rho - rho0)",
        "the paper's own ghost conversion delta rho = p/c0^2 is exact only for a linear law, and "
        "the incremental diffusion needs it for every particle and ghost (erratum E4)",
        "at c0 >= 10 u_max the laws differ by far less than the density variation of 1 %",
        "§1.4",
        lambda r: float(_p(r).get("eos_gamma", 1.0)) == 1.0,
    ),
    Deviation(
        "viscous-regularisation",
        "smaller regularisation of the viscous term",
        "r^2 + 0.01 h^2 in the denominator of Eq. 17",
        "viscous_regularisation = 1e-4 (eps in r^2 + eps h^2) in the verification flows",
        "eps h^2 is a fixed fraction of h: at h = 2 dx the paper's value lowers the discrete "
        "Laplacian by 1.5 % at every dx, a floor that no refinement at fixed h/dx removes",
        "lattice sum of the Morris term (tests/test_physics_terms.py): -1.5 % with 0.01, -0.09 % "
        "with 1e-4; Poiseuille L2 order 0.83 -> 2.17, Couette 1.07 -> 2.22 (standard study)",
        "§1.6",
        lambda r: float(_p(r).get("viscous_regularisation", 0.01)) != 0.01,
    ),
    Deviation(
        "corrected-divergence",
        "kernel-gradient-corrected velocity divergence",
        "the plain SPH divergence sum_j (u_j - u_i) . grad W V_j in Eq. 6",
        "velocity_divergence = corrected: the same sum with the renormalisation L_i (Taylor-Green)",
        "a strained lattice reads a uniform strain as a compression: in the Taylor-Green vortex "
        "the mean pressure drifts to 8x the dynamic pressure by 0.2 s and the lattice breaks up",
        "Taylor-Green 50 x 50: u L2 error at 0.2 s 8.0 % plain, 1.4 % corrected",
        "§1.5",
        lambda r: _p(r).get("velocity_divergence") == "corrected",
    ),
    Deviation(
        "strong-shifting",
        "particle shifting at the delta+-SPH strength",
        "Eq. 31 with 0.5 U_max h dt, |dr| capped at 0.1 dx",
        "shifting_coefficient = 4 (Sun et al. 2017: CFL Ma (2h)^2), cap 0.25 dx (Taylor-Green)",
        "at the paper's strength the shifting cannot re-order the lattice strained at the "
        "vortex's hyperbolic points before it breaks up between 0.1 and 0.3 s",
        "Taylor-Green 50 x 50, corrected divergence: kinetic-energy error at 0.5 s 12 % with 0.5, "
        "0.6 % with 4",
        "§1.11",
        lambda r: float(_p(r).get("shifting_coefficient", 0.5)) != 0.5,
    ),
)


def of_run(run: Mapping[str, Any]) -> list[str]:
    """Keys of the deviations a run was made with."""
    out = []
    for d in DEVIATIONS:
        try:
            if d.applies(run):
                out.append(d.key)
        except (TypeError, ValueError):
            continue
    return out
