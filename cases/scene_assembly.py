"""Scene assembly: the solver's :class:`solver.simulation.Scene` from a case's geometry.

The helpers are shared by the Python catalogue cases and the declarative ones:
:func:`padded_bounds` (the solver's box around a scene), :func:`tilted_gravity` (g from its
magnitude and tilt) and :func:`hydrostatic_start` (lattice particles moved to the exact
hydrostatic state). :class:`SceneAssembler` builds the scene a :class:`cases.schema.CaseDefinition`
declares: its regions filled with lattice particles (no two claiming one lattice cell), its
walls and ghosts, phases, rigid bodies with their motion models, the initial state and the pore
water of wet grains.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from cases.case import numerics_from
from cases.hydrostatic import Layer, TankHydrostatics, move_to_levels
from cases.polygons import area_centroid
from cases.schema import (
    GRANULAR_FLAGS,
    GRANULAR_FORM_KEYS,
    GRANULAR_KEYS,
    HYDROSTATIC,
    NEWTONIAN,
    PRESCRIBED,
    SLIDE,
    WET_REGIMES,
    CaseDefinition,
)
from solver.config import ConfigError, Granular, Phase, Physics
from solver.geometry import Wall, build_ghosts, lattice_points
from solver.pore_pressure import hydrostatic_pore_density
from solver.prescribed import PrescribedMotion
from solver.rigid import ConstrainedSlide, PlanarContact, RigidBodySpec, body_particles
from solver.rigid_coupling import make_particles_with_bodies, uncovered
from solver.simulation import Scene

# The solver's box reaches past the particles by the 4 ghost layers plus a margin, so the
# ghosts behind a wall on the box's edge are binned.
BOUNDS_MARGIN_DX = 6.0
# PlanarContact samples the body boundary this many dx apart (as the Heinrich wedge).
CONTACT_SPACING_DX = 0.5


def padded_bounds(points: np.ndarray, dx: float) -> tuple[float, float, float, float]:
    """``(xmin, xmax, ymin, ymax)`` of ``points`` (n, 2), grown by BOUNDS_MARGIN_DX dx."""
    lo = points.min(axis=0) - BOUNDS_MARGIN_DX * dx
    hi = points.max(axis=0) + BOUNDS_MARGIN_DX * dx
    return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])


def tilted_gravity(magnitude: float, tilt_deg: float) -> tuple[float, float]:
    """``g = magnitude (sin a, -cos a)``: the tilt turns g from -y towards +x."""
    a = math.radians(tilt_deg)
    return magnitude * math.sin(a), -magnitude * math.cos(a)


def hydrostatic_start(
    points: np.ndarray,
    phase: np.ndarray,
    rho0: np.ndarray,
    dx: float,
    state: Callable[[np.ndarray, bool], TankHydrostatics],
) -> tuple[np.ndarray, np.ndarray, TankHydrostatics]:
    """Lattice particles (mass rho0 dx^2) moved to the exact hydrostatic state (SPEC §5.1).

    ``state(masses, compressible)`` is the layered state of the per-phase masses (kg/m) in the
    tank. Both states hold the particle set's mass, not rho0 x the tank's area: a lattice leaves
    part of a sloping tank empty, and unequal masses would pile the top rows onto the exact
    surface. Returns the moved points, their densities at the exact pressure, and that state.
    """
    masses = np.bincount(phase, minlength=len(rho0)) * rho0 * dx * dx
    exact = state(masses, True)
    moved = move_to_levels(points, state(masses, False), exact)
    return moved, exact.density(moved, rho0[phase]), exact


class SceneAssembler:
    """The scene, physics and materials of a case file's :class:`CaseDefinition` at given
    parameters."""

    def __init__(self, spec: CaseDefinition) -> None:
        self.definition = spec

    def gravity(self, params: Mapping[str, Any]) -> tuple[float, float]:
        return tilted_gravity(params["gravity"], params["gravity_tilt_deg"])

    def physics(self, params: Mapping[str, Any]) -> Physics:
        water = self.definition.water_phase
        return Physics(
            density_diffusion=params["density_diffusion"],
            viscous_wall=params["viscous_wall"],
            gravity_m_s2=self.gravity(params),
            les=params["les"],
            les_cs=params["les_cs"],
            water_phase=water,
            pore_pressure=params["pore_pressure"],
            friction_mu_w=params.get("friction_mu_w"),
            friction_d=params["friction_d"],
            friction_method=params.get("friction_method", "momentum"),
            shifting=params["shifting"],
            wetting_water_fraction=params["wetting_water_fraction"],
            still_water_level_m=params.get("still_water_level") if water >= 0 else None,
        )

    def phases(self, params: Mapping[str, Any]) -> list[Phase]:
        """The solver's phases: the Newtonian and granular ones, in file order."""
        return [self._phase(name, params) for name in self.definition.phases]

    def _phase(self, name: str, params: Mapping[str, Any]) -> Phase:
        rho0 = params[f"rho0_{name}"]
        if self.definition.models[name] == NEWTONIAN:
            return Phase(name, rho0, params[f"eta_{name}"])
        values = {f: params[f"{key}_{name}"] for key, (f, _, _) in GRANULAR_KEYS.items()}
        for key, (f, _, _) in GRANULAR_FORM_KEYS.items():
            if f"{key}_{name}" in params:
                values[f] = params[f"{key}_{name}"]
        values.update({f: params[f"{key}_{name}"] for key, f in GRANULAR_FLAGS.items()})
        if f"phi_0_{name}" in params:
            values["phi_0"] = params[f"phi_0_{name}"]
        rheology = params[f"rheology_{name}"]
        try:
            granular = Granular(regime=params[f"regime_{name}"], rheology=rheology, **values)
        except ConfigError as err:
            raise ConfigError(f"phases.{name} (parameters <key>_{name}): {err}") from err
        # as the granular slides: the rheology sets the viscosity from the first stage on
        return Phase(name, rho0, granular.eta_max_pa_s, granular)

    def bodies(self, params: Mapping[str, Any]) -> list[RigidBodySpec]:
        """One rigid body per region of a rigid phase, with that phase's motion model."""
        out = []
        for body in self.definition.bodies:
            p = body.phase
            try:
                motion = self._motion(p, params)
                out.append(RigidBodySpec(body.name, body.polygon, params[f"density_{p}"], motion))
            except ConfigError as err:
                raise ConfigError(f"regions.{body.name} (phase {p}): {err}") from err
        return out

    def _motion(
        self, p: str, params: Mapping[str, Any]
    ) -> ConstrainedSlide | PlanarContact | PrescribedMotion:
        if params[f"motion_{p}"] == PRESCRIBED:
            # DeclarativeCase.check made sure the path exists and lasts the run
            return self.definition.rigid[p].path
        if params[f"motion_{p}"] != SLIDE:
            return PlanarContact(
                tuple(self.definition.walls.values()),
                params[f"mu_{p}"],
                CONTACT_SPACING_DX * params["dx"],
            )
        direction = self.definition.rigid[p].direction
        if direction is None:
            raise ConfigError(
                f"motion_{p} = 'slide' needs phases.{p}.direction, the downslope direction [x, y]"
            )
        tangent = np.array(direction) / math.hypot(*direction)
        normal = np.array([-tangent[1], tangent[0]])
        # the guide's normal points out of the bed, against gravity
        normal = -normal if float(normal @ np.array(self.gravity(params))) > 0.0 else normal
        stop = params.get(f"stop_travel_{p}", math.inf)
        return ConstrainedSlide(tangent, normal, params[f"mu_{p}"], stop)

    def _claim(
        self, taken: dict[tuple[int, int], str], name: str, pts: np.ndarray, dx: float
    ) -> None:
        """Mark the lattice cells of a region's points; a cell taken twice is an overlap."""
        # All regions and bodies share one lattice, so equal indices mean the same point twice.
        cells = set(map(tuple, np.rint(pts / dx - 0.5).astype(np.int64).tolist()))
        clash = next((taken[c] for c in cells if c in taken), None)
        if clash is not None:
            raise self.definition.error(f"regions.{name} overlaps regions.{clash}")
        taken.update(dict.fromkeys(cells, name))

    def _lattice(self, dx: float, walls: list[Wall]) -> tuple[np.ndarray, np.ndarray]:
        """Lattice points of every non-rigid region and the region index of each."""
        pts, owner = [np.zeros((0, 2))], [np.zeros(0, dtype=int)]
        taken: dict[tuple[int, int], str] = {}
        for k, region in enumerate(self.definition.regions):
            p = lattice_points(region.polygon, dx, walls)
            if len(p) == 0:
                raise self.definition.error(
                    f"regions.{region.name} holds no lattice point at dx = {dx} m "
                    "(points at least dx/2 from the walls): refine dx or enlarge the polygon"
                )
            self._claim(taken, region.name, p, dx)
            pts.append(p)
            owner.append(np.full(len(p), k))
        return np.concatenate(pts), np.concatenate(owner)

    def _check_bodies(self, bodies: list[RigidBodySpec], dx: float) -> None:
        taken: dict[tuple[int, int], str] = {}
        for body in bodies:
            p, _ = body_particles(body, dx)
            if len(p) == 0:
                raise self.definition.error(
                    f"regions.{body.name} holds no lattice point strictly inside at dx = {dx} m: "
                    "a body needs particles; refine dx or enlarge the polygon"
                )
            self._claim(taken, body.name, p, dx)

    def _stack_order(self, params: Mapping[str, Any]) -> list[int]:
        """Phases bottom first, by the area-weighted height of their regions along -g."""
        g = np.array(self.gravity(params))
        up = -g / np.linalg.norm(g)
        weight = np.zeros(len(self.definition.phases))
        moment = np.zeros(len(self.definition.phases))
        for region in self.definition.regions:
            area, centroid = area_centroid(region.polygon)
            weight[region.phase] += abs(area)
            moment[region.phase] += abs(area) * float(centroid @ up)
        return sorted(range(len(self.definition.phases)), key=lambda k: moment[k] / weight[k])

    def tank_state(
        self, params: Mapping[str, Any], masses: np.ndarray, compressible: bool = True
    ) -> TankHydrostatics:
        """Exact hydrostatic state of ``masses`` (kg/m per phase index) in ``domain.tank``, around
        the bodies."""
        layers = [
            Layer(params[f"rho0_{self.definition.phases[k]}"], float(masses[k]))
            for k in self._stack_order(params)
            if masses[k] > 0.0
        ]
        try:
            return TankHydrostatics(
                self.definition.tank,
                layers,
                self.gravity(params),
                params["c0"] if compressible else math.inf,
                params["eos_gamma"],
                # the bodies at their declared place displace the fluid around them
                solids=tuple(body.polygon for body in self.definition.bodies),
            )
        except ValueError as err:  # brentq: no level of the tank holds the mass
            raise self.definition.error(
                f"no hydrostatic level in {self.definition.tank_key} holds the fluid's mass "
                f"({err}); "
                "the fluid must fit below the tank's top"
            ) from err

    def _pore_water(
        self,
        params: Mapping[str, Any],
        pts: np.ndarray,
        phase: np.ndarray,
        hydro: np.ndarray,
        exact: TankHydrostatics | None,
    ) -> np.ndarray:
        """Starting pore-water density of each particle (SPEC §1.9b; 0 but in wet grains)."""
        spec = self.definition
        rho_w0 = params[f"rho0_{spec.phases[spec.water_phase]}"]
        regime = [params.get(f"regime_{p}") for p in spec.phases]
        wet = np.array([r in WET_REGIMES for r in regime], dtype=bool)[phase]
        rho_w = np.where(wet, rho_w0, 0.0)
        if exact is not None:
            submerged = np.array([r == "submerged" for r in regime], dtype=bool)[phase] & hydro
            pore = hydrostatic_pore_density(
                exact.height(pts), exact.surface_level, rho_w0, exact.g, params["c0"]
            )
            rho_w = np.where(submerged, pore, rho_w)
        return rho_w

    def build(self, params: Mapping[str, Any]) -> Scene:
        """The scene: region particles (less those a body covers), bodies, ghosts, walls."""
        spec, dx = self.definition, params["dx"]
        walls = list(spec.walls.values())
        ghosts = build_ghosts(walls, dx, params["h_over_dx"])
        bodies = self.bodies(params)
        self._check_bodies(bodies, dx)
        pts, owner = self._lattice(dx, walls)
        if bodies:
            kept = uncovered(pts, bodies, dx)
            pts, owner = pts[kept], owner[kept]
        phase = np.array([r.phase for r in spec.regions], dtype=int)[owner]
        phases = self.phases(params)
        rho0 = np.array([p.rho0_kg_m3 for p in phases])
        eta = np.array([p.eta_pa_s for p in phases])
        starts = [params[f"initial_state_{r.name}"] for r in spec.regions]
        hydro = np.array([s == HYDROSTATIC for s in starts], dtype=bool)[owner]
        rho_init, exact = None, None
        if hydro.any():
            moved, rho, exact = hydrostatic_start(
                pts, phase, rho0, dx, lambda m, c: self.tank_state(params, m, c)
            )
            pts = np.where(hydro[:, None], moved, pts)
            rho_init = np.where(hydro, rho, rho0[phase])
        particles = make_particles_with_bodies(
            pts, phase, rho0, eta, dx, ghosts, bodies, rho_init=rho_init
        )
        if spec.water_phase >= 0:
            particles.rho_w[: len(pts)] = self._pore_water(params, pts, phase, hydro, exact)
        x0, x1, y0, y1 = spec.domain
        return Scene(
            particles,
            self.physics(params),
            numerics_from(params),
            walls,
            padded_bounds(np.array([[x0, y0], [x1, y1]]), dx),
            phases,
            name=spec.name,
            bodies=bodies,
        )
