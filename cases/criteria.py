"""Acceptance criteria as data, in one place, and the verdict of each run against them.

Every criterion names a case (``"*"``: every case), a metric of ``result.json`` (or ``status``),
a bound with its direction (``max``: value <= bound, ``min``: value >= bound), where it applies
(tiers, a variant pattern, a largest dx) and its provenance:

* ``paper``: a number the paper reports; the suite puts ours beside it. Paper comparisons are
  *reported*, not gated (``gating=False``): a miss shows as ``fail`` with its margin in the
  report, but ``validate`` does not exit 1 for it, since no claim is made that the model as
  implemented reproduces it yet.
* ``derived``: a bound from the physics or the method, with its derivation in ``source``.
* ``measured``: a bound set from a measured value (a multiple of it, or of the measured spread),
  the measurement named in ``source`` (most of them are the bands of the unit tests).
* ``project``: an acceptance bound of the regression gate (the ``criteria.json`` of its case
  folder), read from that file so that the two never disagree.

Runs that are *expected to fail* a criterion (the traditional density-diffusion baselines that
the paper's §4.1 shows failing) are declared in :data:`EXPECTED_FAILURES` with the reason.

:func:`verdicts` turns the latest runs into one :class:`Verdict` per (run, criterion): ``pass``,
``fail``, ``expected-fail``, ``unexpected-pass`` (declared to fail, but met) or ``not-run`` (a
criterion no run was made for). :func:`run_outcomes` folds them per run for ``validate``.
This module only judges finished results; nothing here reaches a run (so it is not part of the
input hash, ``cases.inputs.DRIVER_MODULES``).
"""

from __future__ import annotations

import fnmatch
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

PASS, FAIL, EXPECTED_FAIL, UNEXPECTED_PASS, NOT_RUN = (
    "pass",
    "fail",
    "expected-fail",
    "unexpected-pass",
    "not-run",
)
STATUS = "status"


@dataclass(frozen=True)
class Criterion:
    case: str
    metric: str  # a result.json metric, or "status" (the run must not be stopped: not unstable)
    direction: str  # "max" | "min" | "stable"
    bound: float | None
    provenance: str  # "paper" | "derived" | "measured" | "project"
    source: str
    tiers: tuple[str, ...] = ("*",)
    variant: str = "*"  # fnmatch pattern on the run's variant tag
    max_dx: float | None = None
    gating: bool = True

    @property
    def name(self) -> str:
        if self.direction == "stable":
            return "status not unstable"
        op = "<=" if self.direction == "max" else ">="
        return f"{self.metric} {op} {self.bound:g}"

    def applies(self, run: Mapping[str, Any]) -> bool:
        return (
            self.case in ("*", run["case"])
            and ("*" in self.tiers or run["tier"] in self.tiers)
            and fnmatch.fnmatchcase(str(run["variant"]), self.variant)
            and (self.max_dx is None or float(run.get("dx", math.inf)) <= self.max_dx * 1.000001)
        )


@dataclass(frozen=True)
class ExpectedFailure:
    case: str
    variant: str  # fnmatch pattern
    metrics: tuple[str, ...]  # criteria (by metric, "status" included) it is expected to fail
    reason: str

    def covers(self, run: Mapping[str, Any], criterion: Criterion) -> bool:
        return (
            self.case == run["case"]
            and fnmatch.fnmatchcase(str(run["variant"]), self.variant)
            and (criterion.metric in self.metrics or "*" in self.metrics)
        )


WCSPH_DENSITY = (
    "weakly-compressible validity: with c0 >= 10 u_max the density varies by about Ma^2 = 1 %; "
    "3 % is the accuracy bound of the stability maps for cases without data "
    "(docs/physics.md §1.4)"
)

# The solver itself only warns of a crossing (Numerics.on_wall_penetration = "warn", so that an
# exploratory run keeps its numbers); a validation judges it here, as a failure.
WALL_CROSSING = (
    "impermeable walls: no fluid particle may pass through a wall (its centre deeper than "
    "Numerics.wall_penetration_depth_dx inside the solid). A crossing means the ghost pressure "
    "did not hold it; the run's numbers are kept, but it fails its validation"
)

CRITERIA: tuple[Criterion, ...] = (
    # every case ------------------------------------------------------------------------------
    Criterion(
        "*",
        STATUS,
        "stable",
        None,
        "derived",
        "the run's own stability checks (non-finite values, density beyond the EOS range, "
        "energy growth, wall penetration) did not stop it",
    ),
    Criterion("*", "max_density_deviation", "max", 0.03, "derived", WCSPH_DENSITY),
    Criterion("*", "n_wall_penetrations", "max", 0.0, "derived", WALL_CROSSING),
    # stratified column -----------------------------------------------------------------------
    *(
        Criterion(
            "stratified-column",
            f"p_relerr_mean_{probe}",
            "max",
            0.025,
            "measured",
            "tests/test_column.py: same-phase incremental diffusion from the hydrostatic start, "
            "measured 0.5 / 1.4 / 0.3 % at dx = 0.02 m; 2.5 % is above the coarse-tier spread "
            "and far below the failing baseline (molteni_same_phase: 7 % at P1)",
            tiers=("smoke",),
            variant="density_diffusion=incremental_same_phase,initial_state=hydrostatic",
        )
        for probe in ("P1", "Pint", "P2")
    ),
    # channel flows ---------------------------------------------------------------------------
    *(
        Criterion(
            name,
            "u_l2_rel_max",
            "max",
            0.01,
            "measured",
            "tests/test_channel_flows.py: L2 velocity error against the exact start-up at "
            "L/20 measured 0.45 % (Poiseuille) and 0.19 % (Couette) to 0.2 s, 0.55 % and 0.19 % "
            "to 0.5 s; bound 1 % (the paper's 0.01 h^2 regularisation gave 1.5 %)",
            variant="default" if name == "poiseuille" else "*",
            max_dx=0.005,
        )
        for name in ("poiseuille", "couette")
    ),
    Criterion(
        "poiseuille",
        "u_l2_rel_max",
        "max",
        0.05,
        "measured",
        "tests/test_channel_flows.py: two-layer Poiseuille against the finite-element "
        "reference, measured 2.9 % at L/10 and 0.70 % at L/20 (interface and walls carry the "
        "error); bound 5 %",
        variant="eta_upper=2.5,rho_upper=2000.0",
    ),
    Criterion(
        "poiseuille",
        "v_linf_rel_t0.2",
        "max",
        1e-3,
        "measured",
        "tests/test_channel_flows.py: the flow stays parallel; lattice noise measured 4e-5 of "
        "the velocity scale, a seam defect would show at the percent level",
        variant="default",
    ),
    # Taylor-Green ----------------------------------------------------------------------------
    Criterion(
        "taylor-green",
        "u_l2_rel_t0.1",
        "max",
        0.03,
        "measured",
        "tests/test_channel_flows.py: before the strained lattice breaks up the decay follows "
        "exp(2bt) with either scheme; velocity error measured 0.5 % (1.2 % with the paper's "
        "scheme) at t = 0.1 s on 25 x 25 particles",
    ),
    Criterion(
        "taylor-green",
        "ke_relerr_t0.1",
        "max",
        0.02,
        "measured",
        "tests/test_channel_flows.py: kinetic-energy error measured 0.3 % (0.4 % with the "
        "paper's scheme) at t = 0.1 s",
    ),
    Criterion(
        "taylor-green",
        "u_l2_rel_max",
        "max",
        0.05,
        "measured",
        "docs/error-budget.md: with the corrected divergence and delta+ shifting the largest "
        "velocity error over the run is 3.0 / 1.4 / 0.25 % at 25 / 50 / 100 per side (the "
        "paper's scheme, kept as the contrast variant, reaches 31 % and is not bound)",
        variant="default",
    ),
    Criterion(
        "taylor-green",
        "ke_relerr_max",
        "max",
        0.01,
        "paper",
        "the convergence issue's target at 100 x 100 and Re 100, from PySPH's transport-velocity "
        "and EDAC runs (about 1 %); measured 0.37 % (docs/error-budget.md)",
        variant="default",
        max_dx=0.01,
    ),
    # standing wave ---------------------------------------------------------------------------
    Criterion(
        "standing-wave",
        "omega_relerr",
        "max",
        0.05,
        "measured",
        "tests/test_standing_wave.py: frequency error measured 2.3 % at dx = 0.02 m "
        "(compressibility and the coarse surface); bound 5 %",
    ),
    Criterion(
        "standing-wave",
        "amplitude_ratio_last_first",
        "min",
        0.8,
        "measured",
        "tests/test_standing_wave.py: the amplitude neither dies nor blows up within two "
        "periods (measured ratio 1.02)",
    ),
    Criterion(
        "standing-wave",
        "amplitude_ratio_last_first",
        "max",
        1.2,
        "measured",
        "tests/test_standing_wave.py: as above, upper side",
    ),
    # slope basin -----------------------------------------------------------------------------
    Criterion(
        "slope-basin",
        "max_speed_m_s",
        "max",
        0.25,
        "measured",
        "tests/test_slope_basin.py: the hydrostatic start stays near rest; measured 0.148 / "
        "0.138 m/s at 2 s, far below sqrt(g d) = 1.4 m/s",
        tiers=("smoke",),
    ),
    *(
        Criterion(
            "slope-basin",
            f"p_relerr_mean_{probe}",
            "max",
            0.025,
            "measured",
            "tests/test_slope_basin.py: probes away from the slope, 1.5 x the worst measured "
            "mean error (1.6 %)",
            tiers=("smoke",),
        )
        for probe in ("Pmid", "Ptoe", "Pcorner")
    ),
    # Grilli submerged slide: the paper's own numbers (Qi et al. 2022, §4.4) ------------------
    Criterion(
        "grilli-submerged",
        "nrmse_range_t0.17",
        "max",
        0.069,
        "paper",
        "Qi et al. (2022) §4.4: NRMSE of the slide profile at 0.17 s, 0.069 at dx = 4 mm "
        "(normalisation not stated; ours is RMSE / range of the reference profile)",
        tiers=("standard", "paper"),
        gating=False,
    ),
    Criterion(
        "grilli-submerged",
        "nrmse_range_t0.47",
        "max",
        0.088,
        "paper",
        "Qi et al. (2022) §4.4: NRMSE of the slide profile at 0.47 s, 0.088 at dx = 4 mm",
        tiers=("standard", "paper"),
        gating=False,
    ),
    # Viroulet: the paper's numbers cannot be computed (no digitised data)
    Criterion(
        "viroulet-subaerial",
        "nrmse_range_t0.2",
        "max",
        0.0071,
        "paper",
        "Qi et al. (2022) §4.5: NRMSE 0.0071 at 0.2 s; no digitised Viroulet profiles are "
        "available, so the suite cannot compute it",
        tiers=("standard", "paper"),
        gating=False,
    ),
)

# A particle at a contact line on a slanted wall (the free surface meeting the slope) can sink
# through the slope, carried up along it by a spurious wall-parallel current at rest: measured
# 0.58-0.77 dx deep at the smoke tier (water beside a 35 deg slope, the Heinrich slope's run-up),
# and at the standard tier also beside the 45 deg slope (dx = 0.01 and 0.005 m) and in the
# two-layer tank's sloping sides (dx = 0.005 m). Clamping the ghost pressure at 0 does not stop
# it (measured: 0.80 dx); it is an open defect of the dummy-wall contact line (issue 13, 17).
# Declared for every run of the three cases with such walls, since which runs cross depends on
# the resolution: a run that does not cross shows as unexpected-pass.
SLANTED_CONTACT_LINE = (
    "a particle at the contact line of the free surface on a slanted wall sinks through it "
    "(an open defect of the dummy-particle wall at a contact line, docs/error-budget.md)"
)

EXPECTED_FAILURES: tuple[ExpectedFailure, ...] = (
    *(
        ExpectedFailure(case, "*", ("n_wall_penetrations",), SLANTED_CONTACT_LINE)
        for case in ("slope-basin", "hydrostatic-two-layer", "heinrich-wedge")
    ),
    ExpectedFailure(
        "stratified-column",
        "density_diffusion=molteni*",
        ("status", "max_density_deviation", "n_wall_penetrations"),
        "the traditional (Molteni-Colagrossi) density diffusion is the paper's failing "
        "baseline (§4.1): across the phases it diffuses the density jump and blows up within "
        "a few hundredths of a second; within each phase the bottom rows compact and cross the "
        "wall (docs/physics.md §1.5)",
    ),
    ExpectedFailure(
        "heinrich-wedge",
        "motion=planar",
        ("max_density_deviation",),
        "the free planar wedge (the cross-check of the 1-DOF model) strikes the floor instead "
        "of the plastic stop; the impact's water-hammer pressure, of order rho_w c0 U, is an "
        "artefact of weak compressibility that grows with c0 (docs/physics.md §5.2); measured "
        "4.0 % at the smoke tier, the value blessed in its case folder's self_reference.json",
    ),
    *(
        ExpectedFailure(
            "granular-column-collapse",
            pattern,
            ("runout_norm", "max_density_deviation"),
            "on the free-slip floor (the dry slide's default) the friction boundary's impulse "
            "is proportional to the approach velocity, so a column resting on the ghost "
            "pressure feels almost no basal friction (SPEC §2.5, §6.8): it slides as a plug "
            "until the end wall (measured at the standard tier, dx = 2.5 mm: run-out 2.69, "
            "5.38, 10.8, 17.3, 27.5 at a = 0.5, 1, 2, 4, 8, every front at the end wall); the "
            "plug striking the end wall at a = 4 raised the density deviation to 3.6 %; the "
            "Coulomb wall traction (friction_method = traction) does not reach the band either: "
            "2.68, 5.38, 10.8, 17.3 at a = 0.5, 1, 2, 4 with mu_w = 0.005 (every front at the end "
            "wall), 2.27, 5.36, 9.16, 9.81 with mu_w = mu1 (docs/physics.md §2.5)",
        )
        for pattern in ("aspect_ratio=?.?", "default")
    ),
    *(
        ExpectedFailure(
            "granular-column-collapse",
            variant,
            ("runout_norm",),
            "on the no-slip floor the contiguous deposit ends just beyond the high edge of the "
            "published band (measured at the standard tier, dx = 2.5 mm, eta_max = 1e3 Pa s, "
            f"rebalanced RKL2: {runout} against a band up to {high}; inside at a = 0.5 and 4: "
            "0.81 and 5.40), while 10-16 % of the grains slide on ahead as a detached sheet one "
            "or two rows thick, still moving at t_end: the basal stress of a layer that thin "
            "does not stop it (SPEC §6.8); with the plain Strang split the run-outs were 0.97, "
            "1.85, 5.88, 9.47 at a = 0.5, 1, 4, 8 (docs/physics.md §2.5)",
        )
        for variant, runout, high in (
            ("aspect_ratio=1.0,viscous_wall=no_slip", "1.84", "1.80"),
            ("viscous_wall=no_slip", "3.68", "3.60"),
            ("aspect_ratio=8.0,viscous_wall=no_slip", "10.20", "9.20"),
        )
    ),
)


def project_criteria(thresholds: Mapping[str, Any]) -> list[Criterion]:
    """The gate's acceptance bounds (the criteria.json of each case folder) as criteria."""
    out = []
    for key, entry in thresholds.items():
        if key.startswith("_"):
            continue
        case, tier, variant = key.split("|", 2)
        for metric, bound in entry.items():
            for side in ("max", "min"):
                if side in bound:
                    out.append(
                        Criterion(
                            case,
                            metric,
                            side,
                            float(bound[side]),
                            "project",
                            f"{key} (criteria.json of its case folder): an acceptance bound of the "
                            "regression gate",
                            tiers=(tier,),
                            variant=variant,
                        )
                    )
    return out


def all_criteria(thresholds: Mapping[str, Any] | None = None) -> list[Criterion]:
    if thresholds is None:
        from cases.gate import load_thresholds

        thresholds = load_thresholds()
    return [*CRITERIA, *project_criteria(thresholds)]


@dataclass
class Verdict:
    case: str
    tier: str
    variant: str
    criterion: Criterion
    verdict: str
    value: float | str | None = None
    margin: float | None = None  # bound - value for max, value - bound for min: >= 0 inside
    note: str = ""
    run: Mapping[str, Any] | None = field(default=None, repr=False)

    @property
    def margin_rel(self) -> float | None:
        b = self.criterion.bound
        return None if self.margin is None or not b else self.margin / abs(b)


def _number(value: Any) -> float | None:
    if value is None or isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value) if math.isfinite(value) else None


def judge(run: Mapping[str, Any], criterion: Criterion) -> Verdict:
    """The verdict of one run on one criterion that applies to it."""
    expected = next((e for e in EXPECTED_FAILURES if e.covers(run, criterion)), None)
    v = Verdict(run["case"], run["tier"], str(run["variant"]), criterion, FAIL, run=run)
    if criterion.direction == "stable":
        v.value = run["status"]
        met = run["status"] != "unstable"
        if not met and run.get("failure"):
            v.note = str(run["failure"])
    else:
        metrics = run.get("metrics", {})
        value = _number(metrics.get(criterion.metric))
        if criterion.metric not in metrics:
            v.verdict, v.note = NOT_RUN, "metric not reported by this run"
            return v
        v.value = value
        if value is None:
            met = False
            v.note = "NaN"
        else:
            assert criterion.bound is not None
            v.margin = (
                criterion.bound - value
                if criterion.direction == "max"
                else (value - criterion.bound)
            )
            met = v.margin >= 0
        if run["status"] == "unstable" and met:
            # a stopped run's metrics describe a partial run; a bound is not met by it
            met, v.note = False, "run stopped by its stability checks"
    if expected is not None:
        v.verdict = UNEXPECTED_PASS if met else EXPECTED_FAIL
        v.note = (v.note + "; " if v.note else "") + expected.reason
    else:
        v.verdict = PASS if met else FAIL
    return v


def latest_per_key(runs: Iterable[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    best: dict[tuple[str, str, str], Mapping[str, Any]] = {}
    for r in runs:
        key = (r["case"], r["tier"], str(r["variant"]))
        if key not in best or str(r.get("started_utc", "")) >= str(
            best[key].get("started_utc", "")
        ):
            best[key] = r
    return [best[k] for k in sorted(best)]


def verdicts(
    runs: Iterable[Mapping[str, Any]],
    criteria: Iterable[Criterion] | None = None,
    *,
    with_not_run: bool = True,
) -> list[Verdict]:
    """One verdict per (latest run per case|tier|variant, criterion that applies); with
    ``with_not_run`` also a ``not-run`` row for each non-wildcard criterion no run met."""
    criteria = list(all_criteria() if criteria is None else criteria)
    latest = latest_per_key(runs)
    out: list[Verdict] = []
    used: set[int] = set()
    for run in latest:
        for k, c in enumerate(criteria):
            if c.applies(run):
                out.append(judge(run, c))
                used.add(k)
    if with_not_run:
        for k, c in enumerate(criteria):
            if k not in used and c.case != "*":
                out.append(
                    Verdict(
                        c.case,
                        ",".join(c.tiers),
                        c.variant,
                        c,
                        NOT_RUN,
                        note="no run of this case, tier and variant in the results",
                    )
                )
    return out


@dataclass
class RunOutcome:
    key: str
    outcome: str  # "passed" | "expected-fail" | "reported" | "unexpected-fail"
    failed: list[Verdict]


def run_outcomes(runs: Iterable[Mapping[str, Any]], criteria=None) -> list[RunOutcome]:
    """Per run: ``passed`` (every criterion met, or none applies), ``expected-fail`` (every
    failure declared expected), ``reported`` (the only failures are of non-gating criteria,
    i.e. paper values), ``unexpected-fail`` (a gating criterion failed unexpectedly)."""
    by_run: dict[str, list[Verdict]] = {}
    for v in verdicts(runs, criteria, with_not_run=False):
        by_run.setdefault(f"{v.case}|{v.tier}|{v.variant}", []).append(v)
    out = []
    for run in latest_per_key(runs):
        key = f"{run['case']}|{run['tier']}|{run['variant']}"
        rows = by_run.get(key, [])
        failed = [v for v in rows if v.verdict in (FAIL, EXPECTED_FAIL)]
        unexpected = [v for v in failed if v.verdict == FAIL and v.criterion.gating]
        reported = [v for v in failed if v.verdict == FAIL and not v.criterion.gating]
        if unexpected:
            outcome = "unexpected-fail"
        elif reported:
            outcome = "reported"
        elif failed:
            outcome = "expected-fail"
        else:
            outcome = "passed"
        out.append(RunOutcome(key, outcome, failed))
    return out
