"""The Case interface: tiers, parameters, scene building, observers and metrics.

A case turns a flat parameter dictionary (every physical and numerical value it uses) into a
:class:`solver.simulation.Scene`, declares the observers it needs, and turns what they recorded
into metrics and output tables. Parameters have typed defaults; tiers and named variants are
overrides of them, and ``--set key=value`` is checked against the defaults.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from solver.config import Numerics
from solver.simulation import Observer, RunSummary, Scene


class CaseError(ValueError):
    """Invalid case input (unknown case or key, bad value, dx unusable for the geometry)."""


def parse_sets(items: Sequence[str], flag: str = "--set") -> dict[str, str]:
    """``KEY=VALUE`` command-line items as a dict of strings (CaseError names a bad item)."""
    sets = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise CaseError(f"{flag} expects key=value, got {item!r}")
        sets[key.strip()] = value.strip()
    return sets


@dataclass(frozen=True)
class Tier:
    """A named resolution/duration: smoke (tests, CI), standard (validate), paper, long."""

    dx_m: float
    t_end_s: float
    description: str
    overrides: Mapping[str, Any] = field(default_factory=dict)


@dataclass
class CaseOutput:
    """What a case computed from a run: metrics, tables (CSV) and the reference it used."""

    metrics: dict[str, float]
    tables: dict[str, pd.DataFrame] = field(default_factory=dict)
    reference: dict[str, Any] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class ConvergenceStudy:
    """What ``converge`` (and ``validate``) refine: the resolutions per tier, the metrics whose
    observed order is fitted, and each metric's expected band ``(min, max, derivation)``; the
    gate fails a study whose order leaves its band.

    ``h_exponent`` says how the kernel length follows the spacing, ``h ~ dx^h_exponent``: 1
    keeps the case's h/dx at every dx; below 1 the neighbour count grows as dx falls, the
    joint limit h -> 0, dx/h -> 0 in which SPH converges where a fixed h/dx saturates
    (Quinlan, Basa & Lastiwka 2006): ``h/dx = (h/dx)_0 (dx_0/dx)^(1 - h_exponent)`` from
    the case's h/dx at the coarsest spacing dx_0.
    """

    dx: Mapping[str, tuple[float, ...]] = field(default_factory=dict)
    metrics: tuple[str, ...] = ()
    expected_order: Mapping[str, tuple[float, float, str]] = field(default_factory=dict)
    h_exponent: float = 1.0

    def __post_init__(self) -> None:
        check_h_exponent(self.h_exponent)


def check_h_exponent(q: float) -> float:
    """``q`` when it is a usable ``h ~ dx^q`` of a study, (0, 1]; CaseError naming it if not."""
    if not 0.0 < q <= 1.0:
        raise CaseError(f"h_exponent must lie in (0, 1], got {q:g}")
    return q


@dataclass(frozen=True)
class StabilityStudy:
    """What ``stability`` sweeps: the accuracy metric that splits stable points into accurate
    and inaccurate ``(metric, bound, what it measures)``, the settings every point starts from,
    and the named grids (a key with one value is a setting of that grid, not an axis)."""

    accuracy: tuple[str, float, str] | None = None
    base_sets: Mapping[str, str] = field(default_factory=dict)
    grids: Mapping[str, Mapping[str, Sequence[str]]] = field(default_factory=dict)


# The accuracy bound of a case without data: the weakly compressible model's own validity,
# |rho/rho0 - 1| <= 3 % (SPEC §1.4 sizes c0 for about 1 %).
WCSPH_VALIDITY = ("max_density_deviation", 0.03, "largest |rho/rho0 - 1| (WCSPH validity)")


@dataclass(frozen=True)
class TradeStudy:
    """The default ``trade`` study: a grid of options at each dx, scored against the
    ``reference`` point's run, with ``sets`` applied to every point."""

    grid: Mapping[str, Sequence[str]]
    dx: tuple[float, ...]
    tier: str = "standard"
    reference: Mapping[str, str] | None = None
    sets: Mapping[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class CaseSpec:
    """Everything a case declares besides its scene: its studies and the errors a trade study
    records against cost. One place per case (its folder), typed here."""

    convergence: ConvergenceStudy = ConvergenceStudy()
    stability: StabilityStudy = StabilityStudy()
    trade: TradeStudy | None = None
    trade_metrics: tuple[str, ...] = ()
    # the folders of reference_data/ the case reads (their provenance in PROVENANCE.md there);
    # data of the case alone lives in its own folder instead
    reference_data: tuple[str, ...] = ()


class Case(ABC):
    """A catalogue entry. Subclasses set the class attributes and implement the hooks."""

    name: str
    kind: str  # "validation" (experiment) or "verification" (exact/FE reference)
    title: str
    tiers: Mapping[str, Tier]
    variants: Mapping[str, Mapping[str, Any]] = {}
    validation_matrix: tuple[Mapping[str, Any], ...] = ({},)
    spec: CaseSpec = CaseSpec()
    # the case's folder under cases/catalogue/, set when the registry discovers it
    folder: Path | None = None

    def matrix(self, tier: str) -> tuple[Mapping[str, Any], ...]:
        """The runs ``validate`` makes at this tier: the validation matrix (and, where a case
        defines one, its parameter-sensitivity study)."""
        return self.validation_matrix

    @abstractmethod
    def default_parameters(self) -> dict[str, Any]:
        """Every physical and numerical value the case uses, with its default."""

    def check(self, params: Mapping[str, Any]) -> None:  # noqa: B027 - optional hook
        """Raise :class:`CaseError` for parameter combinations the geometry cannot take."""

    @abstractmethod
    def build(self, params: Mapping[str, Any]) -> Scene:
        """The scene (particles, physics switches, numerics, walls) for these parameters."""

    @abstractmethod
    def observers(self, params: Mapping[str, Any], scene: Scene) -> list[Observer]:
        """What to record during the run."""

    @abstractmethod
    def evaluate(
        self,
        params: Mapping[str, Any],
        scene: Scene,
        observers: list[Observer],
        summary: RunSummary,
    ) -> CaseOutput:
        """Metrics and tables from the recorded data (also called for a failed run)."""

    # Parameter handling ----------------------------------------------------------------------
    def resolve(
        self,
        tier: str = "smoke",
        dx: float | None = None,
        variant: str | None = None,
        sets: Mapping[str, str] | None = None,
    ) -> dict[str, Any]:
        """Defaults, then tier, then variant, then ``--set`` strings, then ``dx``; checked."""
        if tier not in self.tiers:
            raise CaseError(
                f"case {self.name!r} has no tier {tier!r}; tiers: {', '.join(self.tiers)}"
            )
        params = self.default_parameters()
        t = self.tiers[tier]
        params.update({"dx": t.dx_m, "t_end": t.t_end_s, **t.overrides})
        if variant is not None:
            if variant not in self.variants:
                raise CaseError(
                    f"case {self.name!r} has no variant {variant!r}; variants: "
                    f"{', '.join(self.variants) or '(none)'}"
                )
            params.update(self.variants[variant])
        for key, text in (sets or {}).items():
            params[key] = parse_value(self.name, key, text, params)
        if dx is not None:
            params["dx"] = float(dx)
        if not (np.isfinite(params["dx"]) and params["dx"] > 0.0):
            raise CaseError(f"dx must be a finite length > 0 m, got {params['dx']}")
        if not (np.isfinite(params["t_end"]) and params["t_end"] > 0.0):
            raise CaseError(f"t_end must be a finite time > 0 s, got {params['t_end']}")
        self.check(params)
        return params


# Case parameter names of the numerical settings, and the Numerics fields they fill.
NUMERIC_PARAMETERS = {
    "dx": "dx_m",
    "c0": "c0_m_s",
    "cfl": "cfl",
    "eos_gamma": "eos_gamma",
    "delta": "delta",
    "max_density_deviation": "max_density_deviation",
    "on_wall_penetration": "on_wall_penetration",
    "viscous_integrator": "viscous_integrator",
    "viscous_split": "viscous_split",
    "viscous_regularisation": "viscous_regularisation",
    "h_over_dx": "h_over_dx",
    "pressure_gradient": "pressure_gradient",
    "velocity_divergence": "velocity_divergence",
    "max_energy_growth": "max_energy_growth",
    "max_mach": "max_mach",
    "precision": "precision",
}


def numerics_from(params: Mapping[str, Any], **fixed: Any) -> Numerics:
    """The solver's Numerics from the case parameters that name them, plus ``fixed`` values."""
    given = {field: params[key] for key, field in NUMERIC_PARAMETERS.items() if key in params}
    return Numerics(**given, **fixed)


def parse_value(case: str, key: str, text: str, params: Mapping[str, Any]) -> Any:
    """Convert a ``--set`` string to the type of the parameter's default."""
    if key not in params:
        raise CaseError(
            f"unknown parameter {key!r} for case {case!r}; known: {', '.join(sorted(params))}"
        )
    default = params[key]
    try:
        if isinstance(default, bool):
            if text.lower() not in ("true", "false", "1", "0", "yes", "no"):
                raise ValueError(text)
            return text.lower() in ("true", "1", "yes")
        if isinstance(default, int):
            return int(text)
        if isinstance(default, float):
            return float(text)
        if isinstance(default, tuple | list):
            return tuple(float(v) for v in text.split(","))
    except ValueError:
        raise CaseError(
            f"parameter {key!r} of case {case!r} expects a "
            f"{type(default).__name__} (default {default!r}), got {text!r}"
        ) from None
    return text
