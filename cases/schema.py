"""The case-file schema: what a declarative (TOML) case may say, and its checked, typed form.

:func:`read_case_definition` reads one case file with :mod:`tomllib` (nothing in it is executed) and
returns a :class:`CaseDefinition`, the typed tables of everything the file declares: walls, phases,
regions and bodies, outputs, references and metrics as dataclasses, and every scalar setting as
a flat, overridable parameter (``CaseDefinition.defaults``). A malformed file raises
:class:`CaseFileError` (a :class:`cases.case.CaseError`) naming the file, the key and what was
expected; a reference file that is missing or lacks a mapped column raises
:class:`CaseFileReferenceError`, which is also a :class:`cases.references.ReferenceDataError`.
:mod:`cases.declarative` turns a spec into a case, :mod:`cases.scene_assembly` into a scene.

The tables are stdlib dataclasses filled by :class:`_Table`, a reader whose getters check each
value and mark its key as used. msgspec and pydantic were considered (issue 15): their errors
("Expected `float`, got `str` - at `$.numerics.c0`") name neither the file nor the unit, bound
or allowed values that the messages here give, and most checks of a case file span several
tables (a probe inside the domain, a metric naming a declared series and reference, parameter
names that must not collide), which a type library leaves to hand-written code anyway.

Schema
======

Lengths are in m, times in s, densities in kg/m^3, viscosities in Pa s, speeds in m/s.
Points are ``[x, y]`` arrays, polygons and polylines arrays of points. Names of phases, regions,
probes, gauges and references are identifiers (a letter, then letters, digits, ``_``): they
become parameter keys and CSV column names. Unknown keys are errors everywhere.

Top level
---------
``name`` (str, required)            catalogue name, e.g. ``"hydrostatic-tank"``
``kind`` (str, required)            ``"validation"`` (experiment) or ``"verification"`` (exact)
``title`` (str, required)           one line for listings and the report
``still_water_level`` (m)           height of the still water surface; required with wave gauges
``validation_matrix`` (array of tables of parameter overrides, default ``[{}]``)
                                    the runs ``validate`` makes, each as ``--set`` values

``[domain]`` (required)
-----------------------
``x``, ``y`` (``[min, max]``, m, required)  the box holding the fluid, probes and gauges. The
    solver's box is this one grown by 6 dx on every side (the 4 ghost layers and a margin), and
    a fluid particle leaving that is deactivated.
``tank`` (polygon, m)   convex cross-section of the tank that holds the fluid, for the exact
    hydrostatic state (initial state ``"hydrostatic"``, metric reference ``"hydrostatic"``).
    Default: the closed polyline of the only wall, when the file has exactly one wall or bed.

``[gravity]`` (default ``vector`` = the solver's default, ``[0, -9.81]``)
-------------------------------------------------------------------------
``vector`` (``[gx, gy]``, m/s^2)   or
``magnitude`` (m/s^2) with ``tilt_deg`` (deg, default 0): ``g = magnitude (sin a, -cos a)``,
    i.e. the tilt turns g from -y towards +x. A vector is stored as magnitude and tilt.

``[walls.<name>]``, ``[beds.<name>]``
-------------------------------------
``vertices`` (polyline of >= 2 points, m, required)  a ghost-particle wall, walked with the fluid
    on the left (``solver.geometry.Wall``). Beds (the ground a slide runs on) are walls as well,
    named apart for the reader: the friction boundary (``physics.friction_mu_w``) and the
    contact of planar bodies act on walls and beds alike.
``smooth`` (bool, default false)  the polyline samples a smooth curve (a curved toe), not
    corners: planar bodies then see a contact normal that turns continuously along it
    (``solver.geometry.Wall.smooth``), so that a frictionless body keeps its energy round the
    bend (a plastic impulse at each vertex would cost v^2 (1 - cos) of the turn there).

``[phases.<name>]`` (at least one; each must be used by a region)
-----------------------------------------------------------------
``model`` (str, required)   ``"newtonian"``, ``"granular"`` or ``"rigid"``; the other keys
    depend on it.

``model = "newtonian"``: a fluid (``solver.config.Phase``).
    ``rho0`` (kg/m^3 > 0, required), ``eta`` (Pa s >= 0, required)

``model = "granular"``: a mu(I) phase (``solver.config.Granular``, SPEC §1.8, §1.12). Its
    particles are fluid particles whose viscosity the rheology sets every stage; they start
    with ``eta_max``. Defaults are those of ``Granular`` (glass beads).
    ``rho0`` (kg/m^3 > 0, required)     bulk density of grains and pores (the EOS reference)
    ``d_s`` (m > 0, required)           grain diameter
    ``rho_grain`` (kg/m^3 > 0, required) density of the grain material
    ``regime`` (default ``"dry"``)      ``"dry"``, ``"submerged"`` or ``"wetting"`` (dry until
        it touches water, SPEC §1.9b); the last two need ``physics.water_phase``
    ``mu1`` (>= 0, default tan 20.9 deg), ``mu2`` (>= mu1, default tan 32.76 deg)  friction
        coefficients of the mu(I) law
    ``i0`` (> 0, default 0.279), ``c_d`` (> 0, default 0.4)
    ``m_s`` (s > 0, default 100)        Papanastasiou exponent
    ``eta_max`` (Pa s > 0, default 1e3), ``eta_min`` (Pa s, 0 < eta_min <= eta_max, default
        1e-3)  the clip of the viscosity
    ``rheology`` (default ``"mu_i"``)  the model form (``solver.config.RHEOLOGY_FORMS``,
        equations and sources in ``solver.rheology_forms``): ``"mu_i"`` (the keys above),
        ``"herschel_bulkley"`` (``tau_y`` (Pa >= 0) and ``k_hb`` (Pa s^n > 0) required,
        ``n_hb`` (> 0, default 1)), ``"newtonian"`` (``eta_n`` (Pa s > 0) required),
        ``"mu_j"`` and ``"visco_inertial"`` (``eta_fluid`` (Pa s > 0, default 1e-3, the pore
        fluid), ``j_mu1`` (default 0.32), ``j_mu2`` (default 0.7), ``j0`` (default 0.005),
        ``phi_c`` (default 0.585), ``k_alpha`` (default 0.635, visco_inertial only)). The
        Papanastasiou ``m_s`` and the clip apply to every form.
    ``dilatancy`` (bool, default false; mu_i only)  the dilatancy law with pore-pressure
        feedback (``solver.dilatancy``): ``phi_0`` (in (0, 1), required with it) the initial
        packing, ``dilatancy_k`` (default 4.09), ``dilatancy_phi_c`` (default 0.6) and
        ``dilatancy_b`` (default 0.31) of ``tan psi = K (phi - phi_c/(1 + b I))``;
        ``dilatancy_pore`` (bool, default true) false keeps the pore water out of it.

``model = "rigid"``: every region of the phase is one rigid body (``solver.rigid``, SPEC §3)
    of uniform density, coupled to the fluid at every RK4 stage (``solver.rigid_coupling``).
    ``density`` (kg/m^3 > 0, required)  the body mass is density x polygon area (per m width)
    ``motion`` (str, required)  ``"slide"``: 1-DOF Coulomb sliding along ``direction``
        (``solver.rigid.ConstrainedSlide``), its normal the perpendicular of ``direction`` that
        points against gravity; ``"planar"``: free 3-DOF motion with frictional, plastic
        contact on every wall and bed (``solver.rigid.PlanarContact``, boundary samples dx/2
        apart); ``"prescribed"``: moved along ``kinematics`` whatever the fluid does
        (``solver.prescribed.PrescribedMotion``: C2 cubic splines, velocity and acceleration
        their derivatives, so the moving ghosts are exact)
    ``kinematics`` (str; required with ``"prescribed"``)  a CSV beside the case file with
        columns ``t_s``, ``x_m``, ``y_m``, ``angle_rad`` (the centroid's position and the
        rotation; the first row, at t = 0, is subtracted), at least 4 rows, times strictly
        increasing, lasting at least t_end
    ``mu`` (>= 0, default 0)            Coulomb friction coefficient of the guide or contact
    ``direction`` (``[x, y]``, non-zero; required with ``"slide"``)  the downslope direction
    ``stop_travel`` (m > 0, default none)  a slide stops for good after this travel along
        ``direction`` (its exact stop time is an event of the run)

``[regions.<name>]`` (at least one)
-----------------------------------
``phase`` (str, required)       one of the ``[phases]``
``polygon`` (>= 3 points, m, required), inside the domain. A region of a Newtonian or granular
    phase is filled with the lattice of ``solver.geometry.lattice_points``: points
    ``((i + 1/2) dx, (j + 1/2) dx)`` inside the polygon and at least dx/2 from every wall.
    These regions must not overlap each other. A region of a rigid phase is a body: its R
    particles are the lattice points strictly inside the polygon (either orientation), and the
    points of the other regions inside a body or closer than dx/2 to its particles are left
    out (``solver.rigid_coupling.uncovered``), so a fluid region may hold a body. Bodies must
    not overlap each other; a body starts at rest.
``initial_state`` (str, default ``"rest"``; not for a body)  ``"rest"``: p = 0, rho = rho0,
    u = 0. ``"hydrostatic"``: the exact weakly-compressible hydrostatic state of all the fluid
    in ``domain.tank`` (``cases.hydrostatic.TankHydrostatics``, the particle set's mass, one
    layer per phase, stacked by the area-weighted height of their regions along -g): the
    particles of this region move along g to their levels in that state (``move_to_levels``)
    and take the density of its pressure; masses stay rho0 dx^2. Regions must then lie inside
    the tank. The pore water of submerged and wetting grains starts at the rho0 of
    ``physics.water_phase``; that of submerged grains in the hydrostatic start is hydrostatic
    below that state's surface (``solver.pore_pressure.hydrostatic_pore_density``). Bodies
    displace the fluid: their polygons (at their declared place) take their section out of the
    tank's width at every level, so the surface stands where the fluid's mass and the bodies
    put it and the pressure around a body is that of its depth.

``[physics]`` (optional; defaults those of ``solver.config.Physics``)
---------------------------------------------------------------------
``les`` (bool, default false), ``les_cs`` (>= 0, default 0.12)  delta-LES eddy viscosity
``shifting`` (``"off"`` (default), ``"one_step"``, ``"two_step"``)  particle shifting (§1.11)
``pore_pressure`` (``"A"`` (default), ``"B"``, ``"C"``)  pore-pressure option (SPEC §1.9b)
``water_phase`` (a Newtonian phase, default none)  the ambient water of submerged and wetting
    grains; ``still_water_level`` (top level), when given, is then the level below which a
    wetting grain always counts as wet
``friction_mu_w`` (>= 0, default none: off)  friction boundary of granular particles on the
    walls and beds (SPEC §2.5), with ``friction_d`` (in [0, 1], default 0.5)
``friction_method`` (``"momentum"`` (default), ``"traction"``)  the paper's post-step momentum
    method, or the Coulomb-capped wall traction in the rates (``solver.friction``)
``wetting_water_fraction`` (in [0, 1], default 0.05)  water kernel fraction that wets a grain

``[numerics]`` (required)
-------------------------
``c0`` (m/s > 0, required); ``cfl``, ``eos_gamma``, ``delta``, ``max_density_deviation``,
``h_over_dx`` (kernel length over spacing), ``viscous_regularisation`` (eps of ``r^2 + eps h^2`` in
the viscous term), ``max_energy_growth`` (the energy check's bound, a fraction of ``M |g| H``),
``max_mach`` (the speed check's bound, in c0), ``on_wall_penetration``, ``viscous_integrator``
(``"explicit"``, ``"rkl2"`` or ``"rkl2_merged"``), ``viscous_split`` (``"rebalanced"`` or
``"strang"``: how a split viscous step couples its substeps), ``pressure_gradient``
(``"symmetric"`` or ``"corrected"``), ``velocity_divergence`` (``"plain"`` or ``"corrected"``),
``precision`` (``"float64"`` or ``"float32"``, the storage of all particle arrays but the
positions): defaults and meaning those of ``solver.config.Numerics`` (1.25, 1.0, 0.1, 0.1, 2.0,
0.01, 5e-3, 1.0, ``"warn"``, ``"explicit"``, ``"rebalanced"``, ``"symmetric"``, ``"plain"``,
``"float64"``); ``density_diffusion`` (one of
``solver.config.DIFFUSION_FORMS``, default that of ``Physics``: ``"incremental_same_phase"``);
``viscous_wall`` (``"free_slip"`` (default) or ``"no_slip"``); ``settle_time`` (s >= 0, default 0:
off) and ``settle_interval`` (s > 0, default 0.02): a damped settle before t = 0 (``cases.settle``):
the scene advanced ``settle_time`` in pieces of ``settle_interval`` with the fluid's velocities
zeroed after each, so that a start which is not a discrete equilibrium (from rest, or a lattice at
uneven gaps to a slanted wall) relaxes, and its transient neither trips the energy check nor shifts
the surface inside the metrics; the run's first event reports it.

``[tiers.<name>]`` (``smoke`` required: the default tier of ``run`` and of the tests)
--------------------------------------------------------------------------------------
``dx`` (m > 0, required), ``t_end`` (s > 0, required), ``description`` (str, default "")

``[outputs]``
-------------
``dt`` (s > 0, default 0.01)    sample interval of the probes, gauges and body series
``snapshot_times`` (array of s, default ``[]``)  particle snapshots (``snapshots.csv``); the
    final time is always taken too (``particles_final.csv``)
``gauge_band`` (m > 0)  a gauge searches its surface within ``still_water_level +- (gauge_band
    + 4 dx)`` (a kernel support more), every dx/20; default the domain's reach from the level,
    ``max(still_water_level - y_min, y_max - still_water_level)``, so any level works, 0 too
``gauge_phases`` (array of Newtonian or granular phase names, default all)  the particles a
    gauge's kernel sum counts
``[outputs.pressure_probes]``  ``<name> = [x, y]`` (m, inside the domain): Shepard-interpolated
    pressure (``cases.probes.PressureProbes``), column ``p_<name>_pa`` of ``probes.csv``
``[outputs.wave_gauges]``      ``<name> = x`` (m, inside the domain): free-surface elevation
    above the still level (``cases.probes.WaveGauges``), column ``eta_<name>_m`` of
    ``gauges.csv``
``[outputs.body_series.<name>]``  the kinematics of one body at the sample times (the state at
    the start of the step that begins there, from ``RunSummary.bodies``): ``body`` (a rigid
    region, required) and ``quantity`` (required): ``"x"``, ``"y"`` (centroid, m), ``"angle"``
    (rad, counter-clockwise from the start), ``"u"``, ``"v"`` (centroid velocity, m/s),
    ``"omega"`` (rad/s), ``"displacement"`` (distance of the centroid from its start, m),
    ``"travel_x"``, ``"travel_y"`` (x and y of the centroid less their start, m), ``"speed"``
    (m/s); ``marker = [dx, dy]`` (m, default ``[0, 0]``) follows the point of the body that
    starts at that offset from its centroid instead (position and velocity of that point; the
    angle and omega are the body's); column ``<quantity>_<name>_<unit>`` of ``body_series.csv``
    (units ``m``, ``rad``, ``m_s``, ``rad_s``). With bodies, ``body_history.csv`` holds every step
    of every body (``solver.rigid_coupling.RigidCoupler.rows``, with ``t`` and ``name``).

``[outputs.profiles.<name>]``  a surface at one time, on vertical lines every dx/2 over ``x``
    (``[x0, x1]``, m, inside the domain), by the gauges' kernel-sum level 1/2 (lines where no
    surface is found are left out): ``kind = "surface"`` (the free surface of ``phases``, an
    array of Newtonian or granular phase names, default all) at ``time`` (s, required), or
    ``kind = "deposit"`` (the top of one granular ``phase``) at ``time`` (default the end of
    the run); table ``profile_<name>.csv`` (``x_m``, ``y_m``). A metric scores it against a
    reference whose ``x_col`` is x (m) and ``y_col`` the height y (m; an elevation above the
    still level maps with ``y_offset``), over the reference's x.
``[outputs.runouts.<name>]``  the front of one ``phase`` along ``direction`` (``"+x"`` (default)
    or ``"-x"``) at every sample time: its furthest particle reached from the phase's median
    without a gap wider than a kernel support (``cases.probes.contiguous_front``); column
    ``runout_<name>_m`` of ``runouts.csv``, and ``runout_<name>_final_m`` in the metrics.

``[references.<name>]`` (``"hydrostatic"`` is reserved)
-------------------------------------------------------
A time series read by ``cases.references.load_reference_csv``: ``file`` (str, required; a path
relative to the TOML file, in its folder or below: no other folder unless allowed with
``--allow-reference-dir DIR``; a regular file of at most 8 MB and 100,000 rows),
``x_col`` (the time column, required), ``y_col`` (the value column,
required), ``x_scale``, ``y_scale`` (default 1; to s and to Pa or m), ``x_offset``,
``y_offset`` (default 0, in s and Pa or m, added after scaling: ``t = t_file x_scale +
x_offset``), ``x_units``, ``y_units``, ``provenance`` (str, default ""). Times must increase.

``[[metrics]]``
---------------
``series`` (str, required)      a pressure probe, a wave gauge, a body series, a profile or a
    run-out
``reference`` (str, required)   a ``[references.<name>]`` table, or ``"hydrostatic"``
``kind`` (str, required)        with a reference file: ``"rmse"`` (in the series' unit),
    ``"nrmse_range"``, ``"nrmse_max"``, ``"max_abs_error"`` (the L-infinity norm of
    ``cases.metrics.error_norms``), over the reference's own time range, the model series
    linearly interpolated at the reference times (exact at the sample times, so a reference
    tabulated there is compared sample by sample). With ``"hydrostatic"`` (pressure probes
    only): ``"relerr_mean"``, ``"relerr_max"`` of |p - p_exact| / |p_exact| over
    ``[t_start, t_end]`` (``cases.metrics.relative_error_stats``), ``p_exact`` the exact state
    of ``domain.tank`` (as for the hydrostatic start) sampled with the probe's own weights.
``t_start``, ``t_end`` (s, default 0 and the end of the run)  the window the metric scores:
    reference times (or, with ``"hydrostatic"``, sample times) inside it. A reference that
    outlasts the run (or starts before its series) is scored over the overlap, and the result's
    notes say over which times.
``name`` (str, default ``<kind>_<series>_<reference>``)  the metric's key in ``result.json``
A metric with fewer than two reference points in its window and the run's span, or whose model
values are not finite, is NaN and the result's notes say why.

``[variants.<name>]``  parameter overrides (flat keys, below) selected with ``--variant``.

``[studies]`` (optional): the default studies, as a Python case declares them on its
``CaseSpec`` (``cases.case``); values of parameters are ``--set`` strings (numbers allowed).

``[studies.convergence]``  ``metrics`` (array of metric names), ``[studies.convergence.dx]``
    ``<tier> = [dx, ...]`` (at least two, m) and ``[studies.convergence.expected_order.<metric>]``
    ``min``, ``max``, ``why`` (the derivation) for each metric: the gate fails a study whose
    order leaves its band, so every studied metric needs one. ``h_exponent`` (default 1, in
    (0, 1]): h grows as dx^h_exponent along the study, from the case's h/dx at the coarsest dx
    (below 1: more neighbours at finer dx, the joint limit of ``cases.case.ConvergenceStudy``).
``[studies.stability]``  ``[studies.stability.accuracy]`` ``metric``, ``bound``, ``what`` (the
    bound splitting stable points into accurate and not), ``[studies.stability.base_sets]``
    (settings of every point), ``[studies.stability.grids.<name>]`` ``<parameter> = [values]``.
``[studies.trade]``  ``dx`` (array, m), ``tier`` (default ``"standard"``), ``[...grid]``,
    ``[...reference]`` (the reference point's settings), ``[...sets]``; ``trade_metrics`` (array
    of metric names, in ``[studies]``) the errors it records against cost.

Parameters
----------
Every scalar setting is a flat parameter of ``default_parameters()``, so ``--set key=value``,
variants and the validation matrix can change it: ``dx``, ``t_end`` (from the tier), ``c0``,
each key of ``[numerics]``, ``gravity`` (magnitude), ``gravity_tilt_deg``,
``still_water_level`` (when given), ``output_dt``, ``snapshot_times`` (comma-separated on the
command line), ``gauge_band`` (with gauges), ``les``, ``les_cs``, ``shifting``,
``pore_pressure``, ``friction_mu_w`` and ``friction_method`` (when given), ``friction_d``,
``wetting_water_fraction``;
per Newtonian phase ``rho0_<phase>``, ``eta_<phase>``; per granular phase ``rho0_<phase>`` and
``<key>_<phase>`` for each granular key above (``d_s_<phase>``, ``regime_<phase>``,
``rheology_<phase>``, ...; ``tau_y_<phase>``, ``k_hb_<phase>``, ``eta_n_<phase>`` only where the
file gives them); per
rigid phase ``density_<phase>``, ``motion_<phase>``, ``mu_<phase>``, ``stop_travel_<phase>``
(when given); ``initial_state_<region>`` per non-rigid region. Two keys that would make the
same parameter (phase names that run into each other) are an error. ``input_files_sha256``
(the TOML file and its reference files) is set by the loader so that a changed file is never
mistaken for an up-to-date run.

Tables and metrics
------------------
Besides the declared metrics every run reports ``n_wall_penetrations`` and ``n_deactivated``,
and, when it has fluid or granular particles, ``mass_rel_change``, ``max_density_deviation``
and ``min_wall_distance_dx``. Tables: ``probes``, ``gauges``, ``particles_final``,
``snapshots``, ``diagnostics``, and with bodies ``body_history`` and ``body_series``.
"""

from __future__ import annotations

import hashlib
import math
import os
import re
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from cases.case import (
    CaseError,
    CaseSpec,
    ConvergenceStudy,
    StabilityStudy,
    Tier,
    TradeStudy,
)
from cases.metrics import error_norms, nrmse_max, nrmse_range, rmse
from cases.polygons import (
    GEOMETRY_TOL_M,
    MAX_POLYGON_VERTICES,
    area_centroid,
    degenerate_area,
    self_crossing,
)
from cases.references import ReferenceCurve, ReferenceDataError, load_reference_csv
from solver.config import (
    DIFFUSION_FORMS,
    FRICTION_METHODS,
    GRANULAR_REGIMES,
    PORE_PRESSURE_OPTIONS,
    PRECISIONS,
    PRESSURE_GRADIENTS,
    RHEOLOGY_FORMS,
    SHIFTING_MODES,
    VELOCITY_DIVERGENCES,
    VISCOUS_INTEGRATORS,
    VISCOUS_SPLITS,
    VISCOUS_WALLS,
    WALL_PENETRATION_POLICIES,
    ConfigError,
    Granular,
    Numerics,
    Physics,
)
from solver.geometry import Wall
from solver.prescribed import PrescribedMotion

HYDROSTATIC = "hydrostatic"
INITIAL_STATES = ("rest", HYDROSTATIC)
NEWTONIAN, GRANULAR, RIGID = "newtonian", "granular", "rigid"
MODELS = (NEWTONIAN, GRANULAR, RIGID)
# The mu(I) keys of a granular phase: TOML key -> (solver.config.Granular field, unit, whether
# the value must be > 0). d_s and rho_grain have no default; the others take Granular's.
GRANULAR_KEYS: dict[str, tuple[str, str, bool]] = {
    "d_s": ("d_s_m", "m", True),
    "rho_grain": ("rho_grain_kg_m3", "kg/m^3", True),
    "mu1": ("mu1", "-", False),
    "mu2": ("mu2", "-", False),
    "i0": ("i0", "-", True),
    "c_d": ("c_d", "-", True),
    "m_s": ("m_s", "s", True),
    "eta_max": ("eta_max_pa_s", "Pa s", True),
    "eta_min": ("eta_min_pa_s", "Pa s", True),
    "n_hb": ("flow_index", "-", True),
    "eta_fluid": ("eta_fluid_pa_s", "Pa s", True),
    "j_mu1": ("j_mu1", "-", False),
    "j_mu2": ("j_mu2", "-", False),
    "j0": ("j0", "-", True),
    "phi_c": ("phi_c", "-", True),
    "k_alpha": ("k_alpha", "-", True),
    "dilatancy_k": ("dilatancy_k", "-", True),
    "dilatancy_phi_c": ("dilatancy_phi_c", "-", True),
    "dilatancy_b": ("dilatancy_b", "-", True),
}
# Switches of a granular phase (TOML key -> Granular field, a boolean with its default): the
# dilatancy law (solver.dilatancy), whose initial packing phi_0 is then required.
GRANULAR_FLAGS: dict[str, str] = {"dilatancy": "dilatancy", "dilatancy_pore": "dilatancy_pore"}
GRANULAR_REQUIRED = ("d_s", "rho_grain")
# Constants without a default, required by the model form that reads them (TOML key ->
# (Granular field, unit, the forms that need it)); a parameter only where the file gives them.
GRANULAR_FORM_KEYS: dict[str, tuple[str, str, tuple[str, ...]]] = {
    "tau_y": ("yield_stress_pa", "Pa", ("herschel_bulkley",)),
    "k_hb": ("consistency_pa_sn", "Pa s^n", ("herschel_bulkley",)),
    "eta_n": ("eta_newtonian_pa_s", "Pa s", ("newtonian",)),
}
# Regimes whose pore pressure refers to the ambient water (Physics.water_phase).
WET_REGIMES = ("submerged", "wetting")
SLIDE, PLANAR, PRESCRIBED = "slide", "planar", "prescribed"
MOTIONS = (SLIDE, PLANAR, PRESCRIBED)
KINEMATICS_COLUMNS = ("t_s", "x_m", "y_m", "angle_rad")


def marker_track(history: pd.DataFrame, marker: tuple[float, float]) -> dict[str, np.ndarray]:
    """Position and velocity of a point fixed in a body, ``marker`` from its initial centroid
    in the body frame (which is the world frame at t = 0): ``r = c + R(angle) m`` and
    ``v = v_c + omega x (R m)``."""
    angle = history["angle_rad"].to_numpy()
    cos, sin = np.cos(angle), np.sin(angle)
    mx, my = cos * marker[0] - sin * marker[1], sin * marker[0] + cos * marker[1]
    omega = history["omega_rad_s"].to_numpy()
    return {
        "x": history["x_m"].to_numpy() + mx,
        "y": history["y_m"].to_numpy() + my,
        "u": history["u_m_s"].to_numpy() - omega * my,
        "v": history["v_m_s"].to_numpy() + omega * mx,
    }


# Body series: quantity -> (unit in the column name, values from the marker's track and the
# marker's initial position).
BODY_QUANTITIES: dict[
    str, tuple[str, Callable[[dict[str, np.ndarray], np.ndarray], np.ndarray]]
] = {
    "x": ("m", lambda m, r0: m["x"]),
    "y": ("m", lambda m, r0: m["y"]),
    "angle": ("rad", lambda m, r0: m["angle"]),
    "u": ("m_s", lambda m, r0: m["u"]),
    "v": ("m_s", lambda m, r0: m["v"]),
    "omega": ("rad_s", lambda m, r0: m["omega"]),
    "displacement": ("m", lambda m, r0: np.hypot(m["x"] - r0[0], m["y"] - r0[1])),
    "travel_x": ("m", lambda m, r0: m["x"] - r0[0]),
    "travel_y": ("m", lambda m, r0: m["y"] - r0[1]),
    "speed": ("m_s", lambda m, r0: np.hypot(m["u"], m["v"])),
}
CSV_METRICS: dict[str, Callable[[np.ndarray, np.ndarray], float]] = {
    "rmse": rmse,
    "nrmse_range": nrmse_range,
    "nrmse_max": nrmse_max,
    "max_abs_error": lambda model, ref: error_norms(model, ref).linf,
}
HYDROSTATIC_METRICS = ("relerr_mean", "relerr_max")

_IDENTIFIER = re.compile(r"[A-Za-z][A-Za-z0-9_]*")
_CASE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")
_REQUIRED = object()


class CaseFileError(CaseError):
    """A case file is malformed: the message names the file, the key and what was expected."""


class CaseFileReferenceError(CaseFileError, ReferenceDataError):
    """A reference file named by a case file is missing or does not hold what it maps."""


def _default(cls: type, name: str) -> Any:
    """The solver's own default of a config field, so the schema never restates it."""
    return next(f.default for f in fields(cls) if f.name == name)


def _describe(value: Any) -> str:
    kinds = ((bool, "a boolean"), (int | float, "a number"), (str, "a string"), (list, "an array"))
    if isinstance(value, dict):
        return "a table"
    for cls, what in kinds:
        if isinstance(value, cls):
            return f"{what} {value!r}"
    return f"{type(value).__name__} {value!r}"


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


class _Table:
    """One TOML table being read: each getter marks its key as used, ``close`` rejects the rest."""

    def __init__(self, source: Path, where: str, data: Any) -> None:
        if not isinstance(data, dict):
            raise CaseFileError(f"{source}: {where} must be a table, got {_describe(data)}")
        self.source, self.where, self.data = source, where, data
        self.used: set[str] = set()
        # keys asked after without being read (optional ones absent here), for the message
        self.known: set[str] = set()

    def key(self, name: str) -> str:
        return f"{self.where}.{name}" if self.where else name

    def error(self, name: str, expected: str, value: Any) -> CaseFileError:
        return CaseFileError(
            f"{self.source}: {self.key(name)} must be {expected}, got {_describe(value)}"
        )

    def has(self, name: str) -> bool:
        self.known.add(name)
        return name in self.data

    def raw(self, name: str, expected: str, default: Any = _REQUIRED) -> Any:
        self.used.add(name)
        if name in self.data:
            return self.data[name]
        if default is _REQUIRED:
            raise CaseFileError(
                f"{self.source}: missing required key {self.key(name)!r}: expected {expected}"
            )
        return default

    def number(
        self,
        name: str,
        unit: str,
        default: Any = _REQUIRED,
        *,
        positive: bool = False,
        minimum: float | None = None,
        maximum: float | None = None,
    ) -> float:
        """A finite number, > 0 with ``positive``, within ``[minimum, maximum]`` when given."""
        bound = " > 0" if positive else ""
        if minimum is not None and maximum is not None:
            bound = f" in [{minimum:g}, {maximum:g}]"
        elif minimum is not None:
            bound = f" >= {minimum:g}"
        elif maximum is not None:
            bound = f"{bound} and <= {maximum:g}" if bound else f" <= {maximum:g}"
        expected = f"a finite number{bound} ({unit})"
        value = self.raw(name, expected, default)
        if not (_is_number(value) and math.isfinite(value)) or (
            (positive and value <= 0.0)
            or (minimum is not None and value < minimum)
            or (maximum is not None and value > maximum)
        ):
            raise self.error(name, expected, value)
        return float(value)

    def flag(self, name: str, default: Any = _REQUIRED) -> bool:
        value = self.raw(name, "a boolean (true or false)", default)
        if not isinstance(value, bool):
            raise self.error(name, "a boolean (true or false)", value)
        return value

    def text(self, name: str, default: Any = _REQUIRED, choices: Any = None) -> str:
        expected = "a string" if choices is None else f"one of {sorted(choices)}"
        value = self.raw(name, expected, default)
        if not isinstance(value, str) or (choices is not None and value not in choices):
            raise self.error(name, expected, value)
        return value

    def numbers(self, name: str, unit: str, default: Any = _REQUIRED) -> tuple[float, ...]:
        expected = f"an array of finite numbers ({unit})"
        value = self.raw(name, expected, default)
        if not isinstance(value, list | tuple) or not all(
            _is_number(v) and math.isfinite(v) for v in value
        ):
            raise self.error(name, expected, value)
        return tuple(float(v) for v in value)

    def interval(self, name: str) -> tuple[float, float]:
        expected = "an array [min, max] of two finite numbers with min < max (m)"
        value = self.raw(name, expected)
        if not (isinstance(value, list) and len(value) == 2) or not all(
            _is_number(v) and math.isfinite(v) for v in value
        ):
            raise self.error(name, expected, value)
        if not value[0] < value[1]:
            raise self.error(name, expected, value)
        return float(value[0]), float(value[1])

    def points(self, name: str, least: int, default: Any = _REQUIRED) -> np.ndarray | None:
        expected = f"an array of at least {least} [x, y] points (m)"
        value = self.raw(name, expected, default)
        if value is None:
            return None
        ok = isinstance(value, list) and all(
            isinstance(p, list)
            and len(p) == 2
            and all(_is_number(c) and math.isfinite(c) for c in p)
            for p in value
        )
        if not ok or len(value) < least:
            raise self.error(name, expected, value)
        return np.array(value, dtype=float)

    def point(self, name: str) -> tuple[float, float]:
        expected = "an [x, y] pair of finite numbers (m)"
        value = self.raw(name, expected)
        if not (isinstance(value, list) and len(value) == 2) or not all(
            _is_number(c) and math.isfinite(c) for c in value
        ):
            raise self.error(name, expected, value)
        return float(value[0]), float(value[1])

    def sub(self, name: str, required: bool = False) -> _Table | None:
        value = self.raw(name, "a table", _REQUIRED if required else None)
        return None if value is None else _Table(self.source, self.key(name), value)

    def named(self, name: str, required: bool = False) -> dict[str, _Table]:
        """A table of named tables (``[phases.water]``): names checked as identifiers."""
        table = self.sub(name, required)
        if table is None:
            return {}
        out = {}
        for item in table.data:
            table.check_identifier(item)
            out[item] = _Table(self.source, table.key(item), table.raw(item, "a table"))
        if required and not out:
            raise CaseFileError(f"{self.source}: {self.key(name)} must hold at least one table")
        return out

    def check_identifier(self, item: str) -> None:
        if not _IDENTIFIER.fullmatch(item):
            raise CaseFileError(
                f"{self.source}: {self.key(item)}: the name {item!r} must be an identifier "
                "(a letter, then letters, digits or _): it becomes a parameter or column name"
            )

    def close(self) -> None:
        unknown = [k for k in self.data if k not in self.used]
        if unknown:
            raise CaseFileError(
                f"{self.source}: unknown key {self.key(unknown[0])!r}; expected one of: "
                f"{', '.join(sorted(self.used | self.known)) or '(no keys)'}"
            )


@dataclass(frozen=True)
class RegionSpec:
    """A material region: a polygon filled with one phase's particles."""

    name: str
    phase: int
    polygon: np.ndarray


@dataclass(frozen=True)
class RigidPhase:
    """What a rigid phase fixes beyond its flat parameters: the slide direction and the
    prescribed path, if given (``kinematics`` the file it was read from)."""

    name: str
    direction: tuple[float, float] | None
    path: PrescribedMotion | None = None
    kinematics: Path | None = None


@dataclass(frozen=True)
class BodyRegion:
    """A region of a rigid phase: one body, its polygon counter-clockwise."""

    name: str
    phase: str
    polygon: np.ndarray


@dataclass(frozen=True)
class BodySeries:
    """One declared body series: ``quantity`` of the body of region ``body``."""

    name: str
    body: str
    quantity: str
    marker: tuple[float, float] = (0.0, 0.0)

    def values(self, history: pd.DataFrame, centroid0: np.ndarray) -> np.ndarray:
        """The series from the body's history rows and its initial centroid."""
        track = {
            **marker_track(history, self.marker),
            "angle": history["angle_rad"].to_numpy(),
            "omega": history["omega_rad_s"].to_numpy(),
        }
        return BODY_QUANTITIES[self.quantity][1](track, centroid0 + np.asarray(self.marker))

    @property
    def column(self) -> str:
        return f"{self.quantity}_{self.name}_{BODY_QUANTITIES[self.quantity][0]}"


@dataclass(frozen=True)
class ProfileSpec:
    """A surface profile at one time: the top of ``phases`` on vertical lines every dx/2 over
    ``x`` (``kind`` "surface": the free surface of the chosen phases; "deposit": the top of one
    granular phase, by default at the end of the run, ``time`` None)."""

    name: str
    kind: str
    phases: tuple[int, ...]
    time: float | None
    x: tuple[float, float]


@dataclass(frozen=True)
class RunoutSpec:
    """The furthest contiguous extent of one phase along ``direction`` (+1: +x, -1: -x)."""

    name: str
    phase: int
    direction: int


@dataclass(frozen=True)
class MetricSpec:
    """One declared metric: ``kind`` of ``series`` against ``reference`` (file or hydrostatic)."""

    name: str
    kind: str
    series: str
    reference: str
    t_start: float
    t_end: float | None = None  # None: the end of the run


@dataclass(frozen=True)
class CaseDefinition:
    """Everything a case file declares, checked; parameters are the flat, overridable part."""

    source: Path
    name: str
    kind: str
    title: str
    tiers: dict[str, Tier]
    defaults: dict[str, Any]
    origins: dict[str, str]  # flat parameter -> the file's key, for messages
    domain: tuple[float, float, float, float]
    tank: np.ndarray | None
    tank_key: str
    walls: dict[str, Wall]
    phases: tuple[str, ...]  # the Newtonian and granular phases: the solver's phase indices
    models: dict[str, str]  # model of each of those phases
    regions: tuple[RegionSpec, ...]
    rigid: dict[str, RigidPhase]
    bodies: tuple[BodyRegion, ...]
    water_phase: int  # index into phases, -1: none
    choices: dict[str, tuple[str, ...]]  # flat text parameter -> its allowed values
    probes: dict[str, tuple[float, float]]
    gauges: dict[str, float]
    body_series: dict[str, BodySeries]
    gauge_phases: tuple[int, ...] | None
    profiles: dict[str, ProfileSpec]
    runouts: dict[str, RunoutSpec]
    references: dict[str, ReferenceCurve]
    metrics: tuple[MetricSpec, ...]
    variants: dict[str, dict[str, Any]]
    validation_matrix: tuple[dict[str, Any], ...]
    studies: CaseSpec

    def error(self, message: str) -> CaseError:
        """A CaseError about this file (parameters checked after loading, the scene)."""
        return CaseError(f"{self.source}: {message}")


def _coerce(source: Path, key: str, name: str, value: Any, defaults: Mapping[str, Any]) -> Any:
    """An override from the file, checked against the type of the parameter's default."""
    if name not in defaults:
        raise CaseFileError(
            f"{source}: {key}: unknown parameter {name!r}; expected one of: "
            f"{', '.join(sorted(defaults))}"
        )
    default = defaults[name]
    if isinstance(default, float) and _is_number(value) and math.isfinite(value):
        return float(value)
    if isinstance(default, str) and isinstance(value, str):
        return value
    if isinstance(default, tuple) and isinstance(value, list) and all(map(_is_number, value)):
        return tuple(float(v) for v in value)
    if isinstance(default, bool) and isinstance(value, bool):
        return value
    kind = {
        float: "a finite number",
        str: "a string",
        tuple: "an array of numbers",
        bool: "a boolean",
    }
    raise CaseFileError(
        f"{source}: {key}.{name} must be {kind[type(default)]} like its default "
        f"{default!r}, got {_describe(value)}"
    )


def _domain_text(domain: tuple[float, float, float, float]) -> str:
    x0, x1, y0, y1 = domain
    return f"x in [{x0:g}, {x1:g}], y in [{y0:g}, {y1:g}] m"


def _in_domain(domain: tuple[float, float, float, float], x: float, y: float | None) -> bool:
    x0, x1, y0, y1 = domain
    inside_x = x0 - GEOMETRY_TOL_M <= x <= x1 + GEOMETRY_TOL_M
    return inside_x and (y is None or y0 - GEOMETRY_TOL_M <= y <= y1 + GEOMETRY_TOL_M)


# Folders besides a case file's own from which its reference files may be read
# (--allow-reference-dir DIR, which sets this variable, os.pathsep-separated; issue 18).
REFERENCE_DIRS_ENV = "LANDSLIDE_VV_REFERENCE_DIRS"


def allowed_reference_dirs(source: Path) -> list[Path]:
    """The case file's folder, then the folders $LANDSLIDE_VV_REFERENCE_DIRS names."""
    extra = [d for d in os.environ.get(REFERENCE_DIRS_ENV, "").split(os.pathsep) if d.strip()]
    return [source.parent.resolve(), *(Path(d).expanduser().resolve() for d in extra)]


def _confined_reference(source: Path, table: _Table, text: str, key: str = "file") -> Path:
    """The reference file ``text`` (of ``key``) names, resolved relative to the case file, if it
    lies in an allowed folder (symbolic links followed); else CaseFileReferenceError, nothing
    read."""
    if not text.strip() or "\0" in text:
        raise table.error(key, "a file name relative to the case file", text)
    path = (source.parent / text).resolve()
    allowed = allowed_reference_dirs(source)
    if not any(path.is_relative_to(folder) for folder in allowed):
        raise CaseFileReferenceError(
            f"{source}: {table.key(key)} = {text!r} resolves to {path}, outside the case "
            f"file's folder {allowed[0]}: a reference file must lie in that folder (or below "
            "it); copy it there, or allow its folder with --allow-reference-dir DIR"
        )
    return path


def _read_reference(source: Path, table: _Table) -> ReferenceCurve:
    text = table.text("file")
    path = _confined_reference(source, table, text)
    kwargs = {
        "x_col": table.text("x_col"),
        "y_col": table.text("y_col"),
        "x_scale": table.number("x_scale", "file x unit to s", 1.0),
        "y_scale": table.number("y_scale", "file y unit to Pa or m", 1.0),
        "x_offset": table.number("x_offset", "s", 0.0),
        "y_offset": table.number("y_offset", "Pa or m", 0.0),
        "x_units": table.text("x_units", "s"),
        "y_units": table.text("y_units", ""),
        "provenance": table.text("provenance", ""),
    }
    table.close()
    for scale in ("x_scale", "y_scale"):
        if kwargs[scale] == 0.0:
            raise table.error(scale, "a non-zero number", 0.0)
    try:
        curve = load_reference_csv(path, **kwargs)
    except ReferenceDataError as err:
        raise CaseFileReferenceError(
            f"{source}: {table.where} (file = {text!r}, x_col = {kwargs['x_col']!r}, "
            f"y_col = {kwargs['y_col']!r}): {err}"
        ) from err
    if np.any(np.diff(curve.x) <= 0.0):
        raise CaseFileReferenceError(
            f"{source}: {table.key('x_col')}: the times in column {kwargs['x_col']!r} of {path} "
            "must increase strictly; expected a time series"
        )
    return curve


def _read_metrics(
    source: Path, entries: Any, outputs: _Outputs, references: Mapping[str, ReferenceCurve]
) -> tuple[MetricSpec, ...]:
    """The [[metrics]], each naming a declared series and a reference it can be scored on."""
    probes = outputs.probes
    if not isinstance(entries, list):
        raise CaseFileError(
            f"{source}: metrics must be an array of tables ([[metrics]]), got {_describe(entries)}"
        )
    out: list[MetricSpec] = []
    for k, entry in enumerate(entries):
        t = _Table(source, f"metrics[{k}]", entry)
        series = t.text("series", choices=outputs.names())
        reference = t.text("reference", choices=[*references, HYDROSTATIC])
        if reference == HYDROSTATIC:
            if series not in probes:
                raise t.error("series", "a pressure probe for reference = 'hydrostatic'", series)
            kind = t.text("kind", choices=HYDROSTATIC_METRICS)
        else:
            kind = t.text("kind", choices=CSV_METRICS)
            # The normalised errors are undefined for a flat or zero reference: say so now.
            try:
                CSV_METRICS[kind](references[reference].y, references[reference].y)
            except ValueError as err:
                raise CaseFileError(
                    f"{source}: {t.key('kind')} = {kind!r} cannot be computed against "
                    f"references.{reference}: {err}"
                ) from None
        if series in outputs.profiles:
            # a profile is scored over the reference's x range: no time window
            t_start, t_end = -math.inf, None
        else:
            t_start = t.number("t_start", "s", 0.0, minimum=0.0)
            t_end = t.number("t_end", "s", None, minimum=0.0) if t.has("t_end") else None
        if t_end is not None and not t_end > t_start:
            raise t.error("t_end", f"a time > t_start = {t_start:g} s", t_end)
        name = t.text("name", f"{kind}_{series}_{reference}")
        t.close()
        if any(m.name == name for m in out):
            raise t.error("name", "unique among the metrics", name)
        out.append(MetricSpec(name, kind, series, reference, t_start, t_end))
    return tuple(out)


class _Parameters:
    """The flat parameters being collected, with the file key each came from (for messages)
    and, for text parameters with a fixed set of values, those values."""

    def __init__(self, source: Path) -> None:
        self.source = source
        self.defaults: dict[str, Any] = {}
        self.origins: dict[str, str] = {}
        self.choices: dict[str, tuple[str, ...]] = {}

    def add(self, flat: str, key: str, value: Any, choices: Any = None) -> None:
        if flat in self.defaults:
            raise CaseFileError(
                f"{self.source}: {key} and {self.origins[flat]} would both be the parameter "
                f"{flat!r}: rename a phase or region"
            )
        self.defaults[flat], self.origins[flat] = value, key
        if choices is not None:
            self.choices[flat] = tuple(choices)


def _read_gravity(top: _Table, params: _Parameters) -> None:
    grav = top.sub("gravity")
    if grav is None or grav.has("vector"):
        if grav is not None and (grav.has("magnitude") or grav.has("tilt_deg")):
            raise CaseFileError(
                f"{top.source}: gravity: give either vector or magnitude (with tilt_deg), not both"
            )
        gx, gy = _default(Physics, "gravity_m_s2") if grav is None else grav.point("vector")
        magnitude, tilt = math.hypot(gx, gy), math.degrees(math.atan2(gx, -gy))
        if magnitude == 0.0:
            raise grav.error("vector", "a non-zero vector (m/s^2)", [gx, gy])
        keys = ("gravity.vector", "gravity.vector")
    else:
        magnitude = grav.number("magnitude", "m/s^2", positive=True)
        tilt = grav.number("tilt_deg", "deg", 0.0)
        keys = ("gravity.magnitude", "gravity.tilt_deg")
    if grav is not None:
        grav.close()
    params.add("gravity", keys[0], magnitude)
    params.add("gravity_tilt_deg", keys[1], tilt)


def _read_walls(top: _Table) -> tuple[dict[str, Wall], dict[str, str]]:
    """Walls and beds by name, and the file key of each one's vertices."""
    walls: dict[str, Wall] = {}
    keys: dict[str, str] = {}
    for group in ("walls", "beds"):
        for name, table in top.named(group).items():
            if name in walls:
                raise CaseFileError(
                    f"{top.source}: {table.where}: the name is used by {keys[name]}"
                )
            keys[name] = table.key("vertices")
            vertices = table.points("vertices", 2)
            smooth = table.flag("smooth", False)
            table.close()
            try:
                walls[name] = Wall(vertices, smooth=smooth)
            except ConfigError as err:
                raise CaseFileError(f"{top.source}: {keys[name]}: {err}") from None
    return walls, keys


@dataclass
class _Materials:
    """The phases and regions of a file, split into particle phases and rigid bodies."""

    phases: list[str] = field(default_factory=list)
    models: dict[str, str] = field(default_factory=dict)
    rigid: dict[str, RigidPhase] = field(default_factory=dict)
    regions: list[RegionSpec] = field(default_factory=list)
    bodies: list[BodyRegion] = field(default_factory=list)


def _read_granular(table: _Table, name: str, params: _Parameters) -> None:
    """The mu(I) keys of a granular phase, each checked here so the message names its key."""
    values: dict[str, float] = {}
    for key, (attr, unit, positive) in GRANULAR_KEYS.items():
        default = _REQUIRED if key in GRANULAR_REQUIRED else _default(Granular, attr)
        values[key] = table.number(key, unit, default, positive=positive)
    if values["mu1"] < 0.0:
        raise table.error("mu1", "a finite number >= 0 (-)", values["mu1"])
    if values["mu2"] < values["mu1"]:
        raise table.error("mu2", f"a finite number >= mu1 = {values['mu1']:g} (-)", values["mu2"])
    if values["eta_min"] > values["eta_max"]:
        expected = f"a finite number in (0, eta_max = {values['eta_max']:g}] (Pa s)"
        raise table.error("eta_min", expected, values["eta_min"])
    regime = table.text("regime", _default(Granular, "regime"), GRANULAR_REGIMES)
    params.add(f"regime_{name}", table.key("regime"), regime, GRANULAR_REGIMES)
    rheology = table.text("rheology", _default(Granular, "rheology"), RHEOLOGY_FORMS)
    params.add(f"rheology_{name}", table.key("rheology"), rheology, RHEOLOGY_FORMS)
    for key, (_, unit, forms) in GRANULAR_FORM_KEYS.items():
        if rheology in forms or table.has(key):
            minimum = 0.0 if key == "tau_y" else None
            values[key] = table.number(key, unit, positive=minimum is None, minimum=minimum)
    for key, attr in GRANULAR_FLAGS.items():
        flag = table.flag(key, _default(Granular, attr))
        params.add(f"{key}_{name}", table.key(key), flag)
    if params.defaults[f"dilatancy_{name}"] or table.has("phi_0"):
        values["phi_0"] = table.number("phi_0", "-", positive=True)
    for key, value in values.items():
        params.add(f"{key}_{name}", table.key(key), value)


def _read_rigid(table: _Table, name: str, params: _Parameters) -> RigidPhase:
    density = table.number("density", "kg/m^3", positive=True)
    params.add(f"density_{name}", table.key("density"), density)
    motion = table.text("motion", choices=MOTIONS)
    params.add(f"motion_{name}", table.key("motion"), motion, MOTIONS)
    params.add(f"mu_{name}", table.key("mu"), table.number("mu", "-", 0.0, minimum=0.0))
    direction = None
    if motion == SLIDE or table.has("direction"):
        direction = table.point("direction")
        if math.hypot(*direction) == 0.0:
            raise table.error("direction", "a non-zero [x, y] direction", list(direction))
    if table.has("stop_travel"):
        travel = table.number("stop_travel", "m", positive=True)
        params.add(f"stop_travel_{name}", table.key("stop_travel"), travel)
    if motion == PRESCRIBED or table.has("kinematics"):
        file = _confined_reference(table.source, table, table.text("kinematics"), "kinematics")
        return RigidPhase(name, direction, _read_path(table, file), file)
    return RigidPhase(name, direction)


def _read_path(table: _Table, file: Path) -> PrescribedMotion:
    """The prescribed path of ``file`` (columns :data:`KINEMATICS_COLUMNS`)."""
    where = f"{table.source}: {table.key('kinematics')} ({file})"
    try:
        frame = pd.read_csv(file)
    except (OSError, ValueError) as err:
        raise CaseFileReferenceError(f"{where}: cannot read it as CSV ({err})") from None
    missing = [c for c in KINEMATICS_COLUMNS if c not in frame.columns]
    if missing:
        raise CaseFileReferenceError(
            f"{where}: lacks the column(s) {missing}; it needs {list(KINEMATICS_COLUMNS)}"
        )
    try:
        return PrescribedMotion(*(frame[c].to_numpy(dtype=float) for c in KINEMATICS_COLUMNS))
    except (ConfigError, ValueError) as err:
        raise CaseFileReferenceError(f"{where}: {err}") from None


def _read_materials(
    top: _Table, domain: tuple[float, float, float, float], params: _Parameters
) -> _Materials:
    found = _Materials()
    for name, table in top.named("phases", required=True).items():
        model = table.text("model", choices=MODELS)
        if model == RIGID:
            found.rigid[name] = _read_rigid(table, name, params)
        else:
            found.phases.append(name)
            found.models[name] = model
            rho0 = table.number("rho0", "kg/m^3", positive=True)
            params.add(f"rho0_{name}", table.key("rho0"), rho0)
            if model == NEWTONIAN:
                eta = table.number("eta", "Pa s", minimum=0.0)
                params.add(f"eta_{name}", table.key("eta"), eta)
            else:
                _read_granular(table, name, params)
        table.close()
    for name, table in top.named("regions", required=True).items():
        phase = table.text("phase", choices=[*found.phases, *found.rigid])
        polygon = table.points("polygon", 3)
        if len(polygon) > MAX_POLYGON_VERTICES:
            raise table.error(
                "polygon", f"at most {MAX_POLYGON_VERTICES} points", f"{len(polygon)} points"
            )
        if not all(_in_domain(domain, x, y) for x, y in polygon):
            where = f"inside the domain ({_domain_text(domain)})"
            raise table.error("polygon", where, polygon.tolist())
        crossing = self_crossing(polygon)
        if crossing is not None:
            i, j = crossing
            raise table.error(
                "polygon",
                f"a simple polygon (edges {i} and {j} cross: a bow-tie)",
                polygon.tolist(),
            )
        area = area_centroid(polygon)[0]
        if degenerate_area(polygon, area):
            raise table.error("polygon", "a polygon of non-zero area", polygon.tolist())
        if phase in found.rigid:
            if "initial_state" in table.data:
                raise table.error(
                    "initial_state",
                    "absent in a region of a rigid phase (a body starts at rest)",
                    table.data["initial_state"],
                )
            table.close()
            # solver.rigid.RigidBodySpec takes its polygon counter-clockwise
            found.bodies.append(BodyRegion(name, phase, polygon if area > 0 else polygon[::-1]))
            continue
        state = table.text("initial_state", "rest", choices=INITIAL_STATES)
        table.close()
        params.add(f"initial_state_{name}", table.key("initial_state"), state, INITIAL_STATES)
        found.regions.append(RegionSpec(name, found.phases.index(phase), polygon))
    used = {found.phases[r.phase] for r in found.regions} | {b.phase for b in found.bodies}
    unused = [p for p in [*found.phases, *found.rigid] if p not in used]
    if unused:
        raise CaseFileError(f"{top.source}: phases.{unused[0]} is declared but no region uses it")
    return found


def _read_physics(top: _Table, found: _Materials, params: _Parameters) -> int:
    """The [physics] switches; returns the index of the water phase (-1: none)."""
    phy = top.sub("physics") or _Table(top.source, "physics", {})
    params.add("les", "physics.les", phy.flag("les", _default(Physics, "les")))
    les_cs = phy.number("les_cs", "-", _default(Physics, "les_cs"), minimum=0.0)
    params.add("les_cs", "physics.les_cs", les_cs)
    for key, choices in (("shifting", SHIFTING_MODES), ("pore_pressure", PORE_PRESSURE_OPTIONS)):
        params.add(key, f"physics.{key}", phy.text(key, _default(Physics, key), choices), choices)
    if phy.has("friction_mu_w"):
        mu_w = phy.number("friction_mu_w", "-", minimum=0.0)
        params.add("friction_mu_w", "physics.friction_mu_w", mu_w)
    if phy.has("friction_method"):
        method = phy.text("friction_method", choices=FRICTION_METHODS)
        params.add("friction_method", "physics.friction_method", method, FRICTION_METHODS)
    for key in ("friction_d", "wetting_water_fraction"):
        value = phy.number(key, "-", _default(Physics, key), minimum=0.0, maximum=1.0)
        params.add(key, f"physics.{key}", value)
    water = -1
    if phy.has("water_phase"):
        fluids = [p for p in found.phases if found.models[p] == NEWTONIAN]
        water = found.phases.index(phy.text("water_phase", choices=fluids))
    phy.close()
    return water


# the numbers of solver.config.Numerics a case file may set (their defaults are Numerics')
NUMERIC_NUMBERS = (
    "cfl",
    "eos_gamma",
    "delta",
    "max_density_deviation",
    "h_over_dx",
    "viscous_regularisation",
    "max_energy_growth",
    "max_mach",
)


def _read_numerics(top: _Table, params: _Parameters) -> dict[str, Tier]:
    """The [numerics] settings and the tiers (whose first one gives the default dx, t_end)."""
    num = top.sub("numerics", required=True)
    params.add("c0", "numerics.c0", num.number("c0", "m/s", positive=True))
    for key in NUMERIC_NUMBERS:
        params.add(key, f"numerics.{key}", num.number(key, "-", _default(Numerics, key)))
    # the damped settle before t = 0 (cases.settle): off by default
    params.add(
        "settle_time", "numerics.settle_time", num.number("settle_time", "s", 0.0, minimum=0.0)
    )
    params.add(
        "settle_interval",
        "numerics.settle_interval",
        num.number("settle_interval", "s", 0.02, positive=True),
    )
    for key, cls, choices in (
        ("density_diffusion", Physics, DIFFUSION_FORMS),
        ("viscous_wall", Physics, VISCOUS_WALLS),
        ("on_wall_penetration", Numerics, WALL_PENETRATION_POLICIES),
        ("viscous_integrator", Numerics, VISCOUS_INTEGRATORS),
        ("viscous_split", Numerics, VISCOUS_SPLITS),
        ("pressure_gradient", Numerics, PRESSURE_GRADIENTS),
        ("velocity_divergence", Numerics, VELOCITY_DIVERGENCES),
        ("precision", Numerics, PRECISIONS),
    ):
        params.add(key, f"numerics.{key}", num.text(key, _default(cls, key), choices))
    num.close()
    tiers: dict[str, Tier] = {}
    for name, table in top.named("tiers", required=True).items():
        tiers[name] = Tier(
            table.number("dx", "m", positive=True),
            table.number("t_end", "s", positive=True),
            table.text("description", ""),
        )
        table.close()
    if "smoke" not in tiers:
        raise CaseFileError(
            f"{top.source}: tiers.smoke is missing: every case needs a smoke tier (the "
            "default of run and of the tests)"
        )
    first = next(iter(tiers.values()))
    params.add("dx", "tiers.<tier>.dx", first.dx_m)
    params.add("t_end", "tiers.<tier>.t_end", first.t_end_s)
    return tiers


@dataclass
class _Outputs:
    probes: dict[str, tuple[float, float]]
    gauges: dict[str, float]
    gauge_phases: tuple[int, ...] | None
    body_series: dict[str, BodySeries]
    profiles: dict[str, ProfileSpec]
    runouts: dict[str, RunoutSpec]

    def names(self) -> list[str]:
        """Every series a metric may score."""
        return [*self.probes, *self.gauges, *self.body_series, *self.profiles, *self.runouts]


def _read_outputs(
    top: _Table,
    domain: tuple[float, float, float, float],
    found: _Materials,
    params: _Parameters,
) -> _Outputs:
    """Probes, gauges, the phases the gauges count, and the body series."""
    phases = found.phases
    out = top.sub("outputs") or _Table(top.source, "outputs", {})
    params.add("output_dt", "outputs.dt", out.number("dt", "s", 0.01, positive=True))
    params.add("snapshot_times", "outputs.snapshot_times", out.numbers("snapshot_times", "s", []))
    inside = f"inside the domain ({_domain_text(domain)})"
    probes: dict[str, tuple[float, float]] = {}
    ptab = out.sub("pressure_probes")
    for name in ptab.data if ptab else ():
        ptab.check_identifier(name)
        probes[name] = ptab.point(name)
        if not _in_domain(domain, *probes[name]):
            raise ptab.error(name, f"a point {inside}", ptab.data[name])
    gauges: dict[str, float] = {}
    gtab = out.sub("wave_gauges")
    for name in gtab.data if gtab else ():
        gtab.check_identifier(name)
        if name in probes:
            raise CaseFileError(f"{top.source}: {gtab.key(name)}: the name is used by a probe")
        gauges[name] = gtab.number(name, "m")
        if not _in_domain(domain, gauges[name], None):
            raise gtab.error(name, f"an x {inside}", gauges[name])
    gauge_phases = None
    if gauges:
        if "still_water_level" not in params.defaults:
            raise CaseFileError(
                f"{top.source}: missing required key 'still_water_level': expected the height "
                "of the still water surface (m), which outputs.wave_gauges measure from"
            )
        # by default the whole domain above and below the level (which may be 0 or negative)
        level = params.defaults["still_water_level"]
        reach = max(level - domain[2], domain[3] - level)
        band = out.number("gauge_band", "m", reach, positive=True)
        params.add("gauge_band", "outputs.gauge_band", band)
        if out.has("gauge_phases"):
            names = out.raw("gauge_phases", "an array of phase names")
            if not isinstance(names, list) or not names or any(n not in phases for n in names):
                raise out.error("gauge_phases", f"an array of phases from {phases}", names)
            gauge_phases = tuple(phases.index(n) for n in names)
    body_series: dict[str, BodySeries] = {}
    bodies = [b.name for b in found.bodies]
    for name, table in out.named("body_series").items():
        if name in probes or name in gauges:
            raise CaseFileError(
                f"{top.source}: {table.where}: the name is used by a probe or gauge"
            )
        if not bodies:
            raise CaseFileError(
                f"{top.source}: {table.where}: there is no body to follow; a body is a region of "
                'a phase with model = "rigid"'
            )
        body = table.text("body", choices=bodies)
        quantity = table.text("quantity", choices=BODY_QUANTITIES)
        marker = table.point("marker") if table.has("marker") else (0.0, 0.0)
        table.close()
        body_series[name] = BodySeries(name, body, quantity, marker)
    profiles = _read_profiles(out, domain, found, taken=[*probes, *gauges, *body_series])
    runouts = _read_runouts(out, found, taken=[*probes, *gauges, *body_series, *profiles])
    out.close()
    return _Outputs(probes, gauges, gauge_phases, body_series, profiles, runouts)


def _fresh_name(table: _Table, taken: list[str]) -> None:
    if table.where.rsplit(".", 1)[-1] in taken:
        raise CaseFileError(f"{table.source}: {table.where}: the name is used by another series")


def _read_profiles(
    out: _Table, domain: tuple[float, float, float, float], found: _Materials, taken: list[str]
) -> dict[str, ProfileSpec]:
    """``[outputs.profiles.<name>]``: surface or deposit profiles at one time."""
    fluids = [p for p in found.phases if found.models[p] in (NEWTONIAN, GRANULAR)]
    grains = [p for p in found.phases if found.models[p] == GRANULAR]
    profiles: dict[str, ProfileSpec] = {}
    for name, table in out.named("profiles").items():
        _fresh_name(table, taken)
        kind = table.text("kind", choices=("surface", "deposit"))
        if kind == "surface":
            chosen = table.raw("phases", "an array of phase names", fluids)
            if not isinstance(chosen, list) or not chosen or any(c not in fluids for c in chosen):
                raise table.error("phases", f"an array of phases from {fluids}", chosen)
            time = table.number("time", "s", minimum=0.0)
        else:
            chosen = [table.text("phase", choices=grains)]
            time = table.number("time", "s", None, minimum=0.0) if table.has("time") else None
        x = table.interval("x")
        if not (_in_domain(domain, x[0], domain[2]) and _in_domain(domain, x[1], domain[2])):
            raise table.error("x", f"an interval inside the domain ({_domain_text(domain)})", x)
        table.close()
        phases = tuple(found.phases.index(c) for c in chosen)
        profiles[name] = ProfileSpec(name, kind, phases, time, x)
    return profiles


def _read_runouts(out: _Table, found: _Materials, taken: list[str]) -> dict[str, RunoutSpec]:
    """``[outputs.runouts.<name>]``: the front of one phase at every sample time."""
    movable = [p for p in found.phases if found.models[p] in (NEWTONIAN, GRANULAR)]
    runouts: dict[str, RunoutSpec] = {}
    for name, table in out.named("runouts").items():
        _fresh_name(table, taken)
        phase = found.phases.index(table.text("phase", choices=movable))
        direction = table.text("direction", "+x", choices=("+x", "-x"))
        table.close()
        runouts[name] = RunoutSpec(name, phase, 1 if direction == "+x" else -1)
    return runouts


def _read_overrides(
    top: _Table, defaults: Mapping[str, Any]
) -> tuple[dict[str, dict[str, Any]], tuple[dict[str, Any], ...]]:
    """The variants and the validation matrix, each value checked against its parameter."""
    variants: dict[str, dict[str, Any]] = {}
    vtab = top.sub("variants")
    for name in vtab.data if vtab else ():
        table = _Table(top.source, vtab.key(name), vtab.raw(name, "a table"))
        variants[name] = {
            k: _coerce(top.source, table.where, k, v, defaults) for k, v in table.data.items()
        }
    raw = top.raw("validation_matrix", "an array of tables", [{}])
    if not isinstance(raw, list) or not all(isinstance(e, dict) for e in raw):
        raise top.error("validation_matrix", "an array of tables", raw)
    matrix = tuple(
        {k: _coerce(top.source, f"validation_matrix[{i}]", k, v, defaults) for k, v in e.items()}
        for i, e in enumerate(raw)
    )
    return variants, matrix


def _read_toml(source: Path) -> tuple[bytes, dict[str, Any]]:
    """The file's bytes (for its digest) and its parsed tables."""
    try:
        blob = source.read_bytes()
    except OSError as err:
        raise CaseFileError(f"{source}: cannot read the case file ({err})") from None
    try:
        return blob, tomllib.loads(blob.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as err:
        raise CaseFileError(f"{source}: not a valid UTF-8 TOML file ({err})") from None


def _read_references(top: _Table) -> dict[str, ReferenceCurve]:
    references: dict[str, ReferenceCurve] = {}
    for ref_name, table in top.named("references").items():
        if ref_name == HYDROSTATIC:
            raise CaseFileError(f"{top.source}: {table.where}: the name 'hydrostatic' is reserved")
        references[ref_name] = _read_reference(top.source, table)
    return references


def _known_parameter(table: _Table, key: str, defaults: Mapping[str, Any]) -> None:
    if key not in defaults:
        raise CaseFileError(
            f"{table.source}: {table.key(key)}: unknown parameter {key!r}; expected one of: "
            f"{', '.join(sorted(defaults))}"
        )


def _set_strings(table: _Table, name: str, defaults: Mapping[str, Any]) -> dict[str, str]:
    """A table of ``--set`` values (strings or numbers) of known parameters."""
    sets = table.sub(name)
    if sets is None:
        return {}
    out = {}
    for key, value in sets.data.items():
        _known_parameter(sets, key, defaults)
        if not (isinstance(value, str) or (_is_number(value) and math.isfinite(value))):
            raise sets.error(key, "a string or a finite number (a --set value)", value)
        sets.used.add(key)
        out[key] = str(value)
    return out


def _grid(table: _Table, defaults: Mapping[str, Any]) -> dict[str, list[str]]:
    """A grid: parameter -> array of values (strings or numbers), each parameter known."""
    grid = {}
    for key, values in table.data.items():
        _known_parameter(table, key, defaults)
        if not (isinstance(values, list) and values) or not all(
            isinstance(v, str) or (_is_number(v) and math.isfinite(v)) for v in values
        ):
            raise table.error(key, "a non-empty array of values (strings or numbers)", values)
        table.used.add(key)
        grid[key] = [str(v) for v in values]
    return grid


def _read_convergence(table: _Table, tiers: Mapping[str, Tier]) -> ConvergenceStudy:
    dx_table = table.sub("dx", required=True)
    dx = {}
    for tier in dx_table.data:
        if tier not in tiers:
            raise CaseFileError(
                f"{table.source}: {dx_table.key(tier)}: no tier {tier!r}; tiers: {', '.join(tiers)}"
            )
        values = dx_table.numbers(tier, "m")
        if len(values) < 2 or not all(v > 0.0 for v in values):
            raise dx_table.error(tier, "an array of at least two spacings > 0 (m)", values)
        dx[tier] = values
    dx_table.close()
    metrics = table.raw("metrics", "an array of metric names")
    bands = table.named("expected_order", required=True)
    if not (isinstance(metrics, list) and metrics and set(metrics) == set(bands)):
        raise CaseFileError(
            f"{table.source}: {table.key('metrics')} must name the metrics of "
            f"{table.key('expected_order')} exactly (each studied metric needs its band: a band "
            f"that is not declared cannot fail), got {metrics!r} and {sorted(bands)}"
        )
    expected = {}
    for name, band in bands.items():
        lo, hi = band.number("min", "-"), band.number("max", "-")
        if not lo < hi:
            raise band.error("max", f"a number > min = {lo:g}", hi)
        expected[name] = (lo, hi, band.text("why"))
        band.close()
    h_exponent = table.number("h_exponent", "-", 1.0, positive=True, maximum=1.0)
    table.close()
    return ConvergenceStudy(
        dx=dx, metrics=tuple(metrics), expected_order=expected, h_exponent=h_exponent
    )


def _read_stability(table: _Table, defaults: Mapping[str, Any]) -> StabilityStudy:
    acc = table.sub("accuracy")
    accuracy = None
    if acc is not None:
        accuracy = (acc.text("metric"), acc.number("bound", "-"), acc.text("what"))
        acc.close()
    base = _set_strings(table, "base_sets", defaults)
    grids = {name: _grid(grid, defaults) for name, grid in table.named("grids").items()}
    table.close()
    return StabilityStudy(accuracy=accuracy, base_sets=base, grids=grids)


def _read_trade(
    table: _Table, tiers: Mapping[str, Tier], defaults: Mapping[str, Any]
) -> TradeStudy:
    grid_table = table.sub("grid", required=True)
    grid = _grid(grid_table, defaults)
    study = TradeStudy(
        grid=grid,
        dx=table.numbers("dx", "m"),
        tier=table.text("tier", "standard", choices=tuple(tiers)),
        reference=_set_strings(table, "reference", defaults) or None,
        sets=_set_strings(table, "sets", defaults),
    )
    table.close()
    return study


def _read_studies(top: _Table, tiers: Mapping[str, Tier], defaults: Mapping[str, Any]) -> CaseSpec:
    """The ``[studies]`` table: what converge, stability and trade run by default."""
    studies = top.sub("studies")
    if studies is None:
        return CaseSpec()
    conv, stab, trade = (studies.sub(k) for k in ("convergence", "stability", "trade"))
    spec = CaseSpec(
        convergence=_read_convergence(conv, tiers) if conv else ConvergenceStudy(),
        stability=_read_stability(stab, defaults) if stab else StabilityStudy(),
        trade=_read_trade(trade, tiers, defaults) if trade else None,
        trade_metrics=tuple(studies.raw("trade_metrics", "an array of metric names", [])),
    )
    studies.close()
    return spec


def read_case_definition(source: Path) -> CaseDefinition:
    """Everything the case file ``source`` declares, checked (CaseFileError names what not)."""
    blob, data = _read_toml(source)
    top = _Table(source, "", data)
    name = top.text("name")
    if not _CASE_NAME.fullmatch(name):
        raise top.error("name", "a name of letters, digits, '.', '_' or '-'", name)
    kind = top.text("kind", choices=("validation", "verification"))
    title = top.text("title")
    params = _Parameters(source)
    dom = top.sub("domain", required=True)
    domain = (*dom.interval("x"), *dom.interval("y"))
    tank = dom.points("tank", 3, None)
    dom.close()
    _read_gravity(top, params)
    if top.has("still_water_level"):
        level = top.number("still_water_level", "m")
        params.add("still_water_level", "still_water_level", level)
    walls, wall_keys = _read_walls(top)
    tank_key = "domain.tank"
    if tank is None and len(walls) == 1:
        ((wall_name, wall),) = walls.items()
        tank, tank_key = wall.vertices, f"{wall_keys[wall_name]} (closed: the default domain.tank)"
    found = _read_materials(top, domain, params)
    water_phase = _read_physics(top, found, params)
    tiers = _read_numerics(top, params)
    outputs = _read_outputs(top, domain, found, params)
    references = _read_references(top)
    metrics = _read_metrics(
        source, top.raw("metrics", "[[metrics]] tables", []), outputs, references
    )
    digest = hashlib.sha256(blob)
    for curve in references.values():
        digest.update(curve.source.read_bytes())
    for rigid in found.rigid.values():
        if rigid.kinematics is not None:
            digest.update(rigid.kinematics.read_bytes())
    params.add("input_files_sha256", "(the loader)", digest.hexdigest()[:16])
    variants, matrix = _read_overrides(top, params.defaults)
    studies = _read_studies(top, tiers, params.defaults)
    top.close()
    return CaseDefinition(
        source=source,
        name=name,
        kind=kind,
        title=title,
        tiers=tiers,
        defaults=params.defaults,
        origins=params.origins,
        domain=domain,
        tank=tank,
        tank_key=tank_key,
        walls=walls,
        phases=tuple(found.phases),
        models=found.models,
        regions=tuple(found.regions),
        rigid=found.rigid,
        bodies=tuple(found.bodies),
        water_phase=water_phase,
        choices=params.choices,
        probes=outputs.probes,
        gauges=outputs.gauges,
        body_series=outputs.body_series,
        profiles=outputs.profiles,
        runouts=outputs.runouts,
        gauge_phases=outputs.gauge_phases,
        references=references,
        metrics=metrics,
        variants=variants,
        validation_matrix=matrix,
        studies=studies,
    )
