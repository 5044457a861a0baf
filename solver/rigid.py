"""Rigid bodies: polygon description, lattice particles and motion models (SPEC §3, §5.2).

A body is a counter-clockwise polygon of uniform density (per unit width). Its R particles fill the
interior on the fluid lattice and carry the outward normal of their nearest face. The body moves
under a motion model that integrates a small state vector with the coupler's RK4:

* :class:`ConstrainedSlide` (SPEC §3 default): 1-DOF Coulomb sliding along a fixed direction with a
  perfectly plastic stop (SPEC §6.8a, §6.10).
* :class:`PlanarContact` (SPEC §3 option): free 3-DOF planar motion with frictional, perfectly
  plastic contact against fixed walls, resolved by sequential impulses after each step.

Both expose ``n_state``, ``initial_state``, ``rates``, ``after_step``, ``pose`` and
``acceleration``; :func:`integrate_dry` runs either without fluid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar, NamedTuple

import numpy as np
import pandas as pd
from numba import njit

from .config import ConfigError
from .geometry import (
    Wall,
    lattice_points,
    segment_table,
    segment_vertex_normals,
    signed_distance_many,
    smooth_normals,
)


def _signed_area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _polygon_moments(poly: np.ndarray) -> tuple[float, np.ndarray, float]:
    """Area, centroid and polar second moment of area about the centroid (exact, shoelace).

    Evaluated about the vertex mean to keep round-off independent of where the body sits.
    """
    o = poly.mean(axis=0)
    x, y = (poly - o).T
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = 0.5 * cross.sum()
    cx = np.sum((x + xn) * cross) / (6.0 * area)
    cy = np.sum((y + yn) * cross) / (6.0 * area)
    j_origin = np.sum(cross * (x * x + x * xn + xn * xn + y * y + y * yn + yn * yn)) / 12.0
    return float(area), o + np.array([cx, cy]), float(j_origin - area * (cx * cx + cy * cy))


# what a motion model provides (solver.rigid_coupling drives each body through it)
MOTION_INTERFACE = ("n_state", "initial_state", "rates", "after_step", "pose", "acceleration")


@dataclass(frozen=True)
class RigidBodySpec:
    """A rigid polygon body of uniform density; all properties per unit width (2-D)."""

    name: str
    polygon: np.ndarray
    density_kg_m3: float
    motion: ConstrainedSlide | PlanarContact
    # Lubricating film: the polygon edge (vertex indices i, j) that lies on a wall. No fluid
    # particle reaches that face, so without the film it takes no pressure at all; with it the
    # face takes the fluid pressure interpolated linearly between its two ends
    # (:func:`solver.rigid_coupling.film_load`). None: no film.
    film_face: tuple[int, int] | None = None
    # Origin (x0, y0) of the lattice the R particles are laid on; (0, 0) is the fluid's global
    # lattice. A body whose axis-parallel faces are not on that lattice has its effective faces
    # moved by up to dx/2 from one dx to the next; an origin aligned with them (with
    # :func:`solver.geometry.aligned_origin`) puts the outer R rows dx/2 inside each.
    lattice_origin: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        poly = np.asarray(self.polygon, dtype=float)
        if poly.ndim != 2 or poly.shape[1] != 2 or poly.shape[0] < 3:
            raise ConfigError(
                f"body {self.name!r}: the polygon needs at least three (x, y) vertices, "
                f"got shape {poly.shape}"
            )
        if not np.all(np.isfinite(poly)):
            raise ConfigError(f"body {self.name!r}: polygon vertices must be finite")
        if not _signed_area(poly) > 0.0:
            raise ConfigError(
                f"body {self.name!r}: the polygon must be counter-clockwise with a positive "
                f"area, got signed area {_signed_area(poly):.6g} m^2"
            )
        if not (math.isfinite(self.density_kg_m3) and self.density_kg_m3 > 0.0):
            raise ConfigError(f"body {self.name!r}: density must be > 0, got {self.density_kg_m3}")
        if not all(hasattr(self.motion, name) for name in MOTION_INTERFACE):
            raise ConfigError(
                f"body {self.name!r}: motion must be a motion model (ConstrainedSlide, "
                f"PlanarContact, solver.prescribed.PrescribedMotion), got "
                f"{type(self.motion).__name__}"
            )
        object.__setattr__(self, "polygon", poly)
        if self.film_face is not None:
            i, j = (int(k) for k in self.film_face)
            n = len(poly)
            if not (0 <= i < n and 0 <= j < n and (j - i) % n == 1):
                raise ConfigError(
                    f"body {self.name!r}: film_face {self.film_face} must name an edge (i, i+1) "
                    f"of its {n}-vertex polygon"
                )
            object.__setattr__(self, "film_face", (i, j))

    @cached_property
    def _moments(self) -> tuple[float, np.ndarray, float]:
        return _polygon_moments(self.polygon)

    @property
    def area_m2(self) -> float:
        return self._moments[0]

    @property
    def mass_kg(self) -> float:
        """M = rho_b A (SPEC §3)."""
        return self.density_kg_m3 * self.area_m2

    @property
    def centroid(self) -> np.ndarray:
        """Initial centroid (2,) in m."""
        return self._moments[1].copy()

    @property
    def inertia_kg_m2(self) -> float:
        """Moment of inertia about the centroid, rho_b * integral of |r - c|^2 dA."""
        return self.density_kg_m3 * self._moments[2]


def _face_normals(poly: np.ndarray) -> np.ndarray:
    """Outward unit normals of the faces v_k -> v_{k+1} of a counter-clockwise polygon."""
    edge = np.roll(poly, -1, axis=0) - poly
    edge /= np.hypot(edge[:, 0], edge[:, 1])[:, None]
    return np.column_stack([edge[:, 1], -edge[:, 0]])


def _face_distances(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Distance (n, k) of every point to every polygon face (segment)."""
    a = poly[None, :, :]
    e = (np.roll(poly, -1, axis=0) - poly)[None, :, :]
    rel = points[:, None, :] - a
    t = np.clip(np.sum(rel * e, axis=2) / np.sum(e * e, axis=2), 0.0, 1.0)
    foot = a + t[:, :, None] * e
    return np.hypot(*(points[:, None, :] - foot).transpose(2, 0, 1))


def body_particles(spec: RigidBodySpec, dx: float) -> tuple[np.ndarray, np.ndarray]:
    """R particles of a body (SPEC §3): lattice points strictly inside and their face normals.

    Points ``origin + ((i + 1/2) dx, (j + 1/2) dx)`` inside the polygon (``spec.lattice_origin``);
    points lying on a face (to 1e-9
    dx) are left out, as they sit on the surface the fluid or a wall touches. Each point gets
    the outward unit normal of its nearest face (first face on a tie), for the viscous velocity.
    For the Heinrich wedge at dx = 0.01 m this gives 1225 points (the 50 lattice points on the
    hypotenuse are excluded).
    """
    pts = lattice_points(spec.polygon, dx, origin=spec.lattice_origin)
    dist = _face_distances(pts, spec.polygon)
    keep = dist.min(axis=1) > 1e-9 * dx
    pts, dist = pts[keep], dist[keep]
    return pts, _face_normals(spec.polygon)[np.argmin(dist, axis=1)]


def boundary_samples(polygon: np.ndarray, spacing: float) -> np.ndarray:
    """Points along a polygon's boundary at most ``spacing`` apart, vertices included."""
    poly = np.asarray(polygon, dtype=float)
    out = []
    for a, b in zip(poly, np.roll(poly, -1, axis=0), strict=True):
        n = max(1, math.ceil(np.hypot(*(b - a)) / spacing - 1e-9))
        out.append(a + np.arange(n)[:, None] / n * (b - a))
    return np.vstack(out)


def rotate_vectors(vectors: np.ndarray, angle: float) -> np.ndarray:
    """Rotate vectors (..., 2) counter-clockwise by ``angle`` rad (body normals, offsets)."""
    v = np.asarray(vectors, dtype=float)
    c, s = math.cos(angle), math.sin(angle)
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], axis=-1)


@dataclass(frozen=True)
class Pose:
    """Rigid-body pose relative to the initial configuration.

    ``translation`` (2,) of the centroid from its initial position (m), ``angle`` (rad, CCW) from
    the initial orientation, ``velocity`` (2,) of the centroid (m/s), ``omega`` (rad/s, CCW).
    """

    translation: np.ndarray
    angle: float
    velocity: np.ndarray
    omega: float


def rigid_point_kinematics(
    pose: Pose, accel: np.ndarray, alpha: float, centroid0: np.ndarray, offsets: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions, velocities and accelerations (n, 2) of body points (SPEC §3, Eq. 36 a_s).

    ``offsets`` are initial positions minus the initial centroid. With r = R(angle) offsets:
    x = c + r, u = V + omega x r, a = A + alpha x r - omega^2 r.
    """
    r = rotate_vectors(offsets, pose.angle)
    perp = np.column_stack([-r[:, 1], r[:, 0]])
    positions = np.asarray(centroid0) + pose.translation + r
    velocities = pose.velocity + pose.omega * perp
    accelerations = np.asarray(accel) + alpha * perp - pose.omega**2 * r
    return positions, velocities, accelerations


def _unit(v: np.ndarray | tuple[float, float], what: str) -> np.ndarray:
    a = np.asarray(v, dtype=float).reshape(-1)
    if a.shape != (2,) or not np.all(np.isfinite(a)) or not np.hypot(*a) > 0.0:
        raise ConfigError(f"{what} must be a finite non-zero 2-vector, got {v!r}")
    return a / np.hypot(*a)


@dataclass(frozen=True)
class ConstrainedSlide:
    """1-DOF Coulomb sliding along a fixed slope with a plastic stop (SPEC §3, §6.8a, §6.10).

    ``tangent`` is the downslope direction, ``normal`` the outward slope normal (into the fluid);
    both are normalised. State ``[s, U, stopped]``: travel along the tangent (m), speed (m/s),
    1 once stopped. With the total load F = F_h + M g: N = max(0, -F.n), F_d = F.t; if U > 0 or
    F_d > mu N then M dU/dt = F_d - mu N (friction opposes the downslope motion, also at the
    instant sliding starts), else dU/dt = 0 (static friction holds); ds/dt = U; no rotation.
    When s reaches ``stop_travel_m`` (travel along the tangent; the Heinrich wedge stops after
    0.49 m of vertical travel, s = 0.49 sqrt 2) the body stops for good. U never goes negative.
    """

    tangent: np.ndarray
    normal: np.ndarray
    mu: float
    stop_travel_m: float = math.inf
    n_state: ClassVar[int] = 3

    def __post_init__(self) -> None:
        t, n = _unit(self.tangent, "tangent"), _unit(self.normal, "normal")
        if abs(float(t @ n)) > 1e-9:
            raise ConfigError(f"tangent {t} and normal {n} must be orthogonal")
        if not (math.isfinite(self.mu) and self.mu >= 0.0):
            raise ConfigError(f"friction coefficient mu must be >= 0, got {self.mu}")
        if not self.stop_travel_m > 0.0:
            raise ConfigError(f"stop_travel_m must be > 0, got {self.stop_travel_m}")
        object.__setattr__(self, "tangent", t)
        object.__setattr__(self, "normal", n)

    def initial_state(self, spec: RigidBodySpec) -> np.ndarray:
        return np.zeros(3)

    def rates(
        self,
        state: np.ndarray,
        force: np.ndarray,
        torque: float,
        spec: RigidBodySpec,
        gravity: np.ndarray | tuple[float, float],
    ) -> np.ndarray:
        """d[s, U, stopped]/dt (SPEC §3); the torque is carried by the guide."""
        out = np.zeros(3)
        if state[2] > 0.5:
            return out
        mass = spec.mass_kg
        load = np.asarray(force, dtype=float) + mass * np.asarray(gravity, dtype=float)
        friction = self.mu * max(0.0, -float(load @ self.normal))
        drive = float(load @ self.tangent)
        out[0] = state[1]
        if state[1] > 0.0 or drive > friction:
            out[1] = (drive - friction) / mass
        return out

    def after_step(self, state: np.ndarray, dt: float, spec: RigidBodySpec) -> np.ndarray:
        """Plastic stop at ``stop_travel_m`` and no backward sliding (U >= 0)."""
        if state[2] > 0.5 or state[0] >= self.stop_travel_m:
            return np.array([self.stop_travel_m, 0.0, 1.0])
        return np.array([state[0], max(state[1], 0.0), 0.0])

    def stop_fraction(self, before: np.ndarray, after: np.ndarray, dt: float) -> float:
        """Fraction of the step (0..1) at which s reached the stop, ``after`` being the raw RK4
        result (before :meth:`after_step`).

        Root of the cubic Hermite interpolant of (s, U) over the step, exact when s(t) is a
        polynomial of degree <= 3 (uniform acceleration: SPEC §6.10 stop time to round-off).
        """
        s0, u0, s1, u1 = before[0], before[1] * dt, after[0], after[1] * dt

        def s_of(tau: float) -> float:
            return s0 + tau * (
                u0 + tau * ((-3 * s0 - 2 * u0 + 3 * s1 - u1) + tau * (2 * s0 + u0 - 2 * s1 + u1))
            )

        lo, hi = 0.0, 1.0
        # s is monotone over the step (U >= 0), so bisection to round-off is safe and exact
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if s_of(mid) < self.stop_travel_m else (lo, mid)
        return 0.5 * (lo + hi)

    def pose(self, state: np.ndarray, spec: RigidBodySpec) -> Pose:
        return Pose(state[0] * self.tangent, 0.0, state[1] * self.tangent, 0.0)

    def acceleration(self, rate: np.ndarray) -> tuple[np.ndarray, float]:
        """Centroid acceleration (2,) and angular acceleration from a :meth:`rates` result."""
        return rate[1] * self.tangent, 0.0


# The push-out solve is linear in the rotation; one re-evaluation of the geometry normally ends
# it, a few cover a large rotation without looping on a jammed body.
_PUSH_OUT_PASSES = 4


class Contacts(NamedTuple):
    """Contact points k of a body: lever arm ``(rx, ry)`` from the centroid, wall normal
    ``(nx, ny)`` and the velocity bias of the constraint ``n.(V + w x r) + bias >= 0``."""

    rx: np.ndarray
    ry: np.ndarray
    nx: np.ndarray
    ny: np.ndarray
    bias: np.ndarray


@njit(fastmath=True, cache=True)
def _sequential_impulses(
    contacts: Contacts,
    inv_m: float,
    inv_i: float,
    mu: float,
    u: float,
    v: float,
    w: float,
    max_iter: int,
    tol: float,
) -> tuple[float, float, float, np.ndarray]:
    """Projected Gauss-Seidel over contacts k: n_k.(V + w x r_k) + bias_k >= 0, Coulomb friction.

    Accumulated impulses are clamped (normal >= 0, |tangential| <= mu normal) so that a contact
    visited again can give back what an earlier sweep over-applied. Iterates until no impulse
    changes a contact-point velocity by more than ``tol``. Returns the new (u, v, w) and the
    accumulated normal impulses.
    """
    rx, ry, nx, ny, bias = contacts
    n = rx.shape[0]
    lam_n = np.zeros(n)
    lam_t = np.zeros(n)
    rn = rx * ny - ry * nx
    rt = rx * nx + ry * ny
    kn = 1.0 / (inv_m + inv_i * rn * rn)
    kt = 1.0 / (inv_m + inv_i * rt * rt)
    for _ in range(max_iter):
        change = 0.0
        for k in range(n):
            vn = (u - w * ry[k]) * nx[k] + (v + w * rx[k]) * ny[k] + bias[k]
            new = max(lam_n[k] - vn * kn[k], 0.0)
            d = new - lam_n[k]
            lam_n[k] = new
            u += d * nx[k] * inv_m
            v += d * ny[k] * inv_m
            w += d * rn[k] * inv_i
            change = max(change, abs(d) / kn[k])
            if mu > 0.0:
                vt = -(u - w * ry[k]) * ny[k] + (v + w * rx[k]) * nx[k]
                cap = mu * lam_n[k]
                new = min(max(lam_t[k] - vt * kt[k], -cap), cap)
                d = new - lam_t[k]
                lam_t[k] = new
                u -= d * ny[k] * inv_m
                v += d * nx[k] * inv_m
                w += d * rt[k] * inv_i
                change = max(change, abs(d) / kt[k])
        if change < tol:
            break
    return u, v, w, lam_n


@dataclass(frozen=True)
class PlanarContact:
    """Free planar (3-DOF) motion with frictional plastic contact on fixed walls (SPEC §3 option).

    State ``[xc, yc, theta, u, v, omega]``: centroid, rotation from the initial orientation and
    their rates. :meth:`rates` is free flight under the given load plus gravity. Contact acts
    in :meth:`after_step`, once per step, on points sampled along the body boundary at most
    ``contact_spacing_m`` apart (vertices included):

    1. Velocity pass. Points with signed wall distance d < 1e-9 spacing (fluid side of a
       :class:`~solver.geometry.Wall` positive; normal = gradient of the signed distance, by
       central differences of ``signed_distance_many``) are the active contacts. Sequential
       impulses (projected Gauss-Seidel with accumulated clamping) drive their normal velocity
       to zero (no restitution: perfectly plastic) with the tangential impulse capped at mu
       times the normal one (Coulomb; sticking when it can). Each impulse changes both the
       centroid velocity and omega through the point's lever arm.
    2. Pose update. The impulse is taken to have acted over the last T of the step, so the pose
       moves by T (dV, d omega), with T = sum_k lambda_k d_k / sum_k lambda_k v_n,k (normal
       impulses lambda, depths d < 0 and closing normal velocities v_n < 0 before the impulse),
       clipped to [0, dt]. A body resting or sliding on a plane gets T = dt/2, exactly the
       displacement a constant contact force gives: the penetration gravity built up over the
       step is undone, the friction displacement is right, and the uniform acceleration of a
       block on an incline is reproduced to round-off. An impact gets the time since touching,
       so the body stops on the wall instead of leaving a gap.
    3. Position pass. What penetration remains (after impacts) is removed by the same solver
       on positions (bias = d, no friction, no velocity change), repeated on the updated
       geometry (at most four times) until the deepest point is within ``tolerance`` of the
       wall.

    ``tolerance`` bounds the contact-point velocity (m/s) and position (m) changes at which the
    iterations stop; ``max_iterations`` caps each solve.
    """

    walls: tuple[Wall, ...]
    mu: float
    contact_spacing_m: float
    max_iterations: int = 500
    tolerance: float = 1e-12
    n_state: ClassVar[int] = 6

    def __post_init__(self) -> None:
        object.__setattr__(self, "walls", tuple(self.walls))
        if not all(isinstance(w, Wall) for w in self.walls):
            raise ConfigError("walls must be solver.geometry.Wall objects")
        if not (math.isfinite(self.mu) and self.mu >= 0.0):
            raise ConfigError(f"friction coefficient mu must be >= 0, got {self.mu}")
        if not (math.isfinite(self.contact_spacing_m) and self.contact_spacing_m > 0.0):
            raise ConfigError(f"contact_spacing_m must be > 0, got {self.contact_spacing_m}")
        if self.max_iterations < 1 or not self.tolerance > 0.0:
            raise ConfigError("max_iterations must be >= 1 and tolerance > 0")

    @cached_property
    def segments(self) -> np.ndarray:
        return segment_table(list(self.walls))

    @cached_property
    def any_smooth(self) -> bool:
        return any(w.smooth for w in self.walls)

    @cached_property
    def vertex_normals(self) -> np.ndarray:
        return segment_vertex_normals(list(self.walls))

    def initial_state(self, spec: RigidBodySpec) -> np.ndarray:
        return np.array([*spec.centroid, 0.0, 0.0, 0.0, 0.0])

    def rates(
        self,
        state: np.ndarray,
        force: np.ndarray,
        torque: float,
        spec: RigidBodySpec,
        gravity: np.ndarray | tuple[float, float],
    ) -> np.ndarray:
        """Free flight: d[xc, yc, theta]/dt = [u, v, omega], M dV/dt = F + M g, I domega/dt = T."""
        acc = np.asarray(force, dtype=float) / spec.mass_kg + np.asarray(gravity, dtype=float)
        return np.array([state[3], state[4], state[5], acc[0], acc[1], torque / spec.inertia_kg_m2])

    def contacts(
        self, state: np.ndarray, offsets: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Lever arms r (n, 2), signed wall distances d (n,) and wall normals (n, 2) of the
        body points ``state[:2] + R(theta) offsets``."""
        r = rotate_vectors(offsets, state[2])
        p = state[:2] + r
        # sd is linear across a face's zone, so central differences are exact there; a step far
        # above round-off keeps the normal accurate (1e-16 m / eps)
        eps = 1e-3 * self.contact_spacing_m
        shift = np.array([[0.0, 0.0], [eps, 0.0], [-eps, 0.0], [0.0, eps], [0.0, -eps]])
        q = (p[None, :, :] + shift[:, None, :]).reshape(-1, 2)
        sd = signed_distance_many(q[:, 0].copy(), q[:, 1].copy(), self.segments)
        sd = sd.reshape(5, -1)
        grad = np.column_stack([sd[1] - sd[2], sd[3] - sd[4]])
        norm = np.maximum(np.hypot(grad[:, 0], grad[:, 1]), 1e-300)
        normal = grad / norm[:, None]
        if self.any_smooth:
            # on a smooth bed the normal turns continuously (Wall.smooth)
            smooth = smooth_normals(
                p[:, 0].copy(), p[:, 1].copy(), self.segments, self.vertex_normals
            )
            on = np.isfinite(smooth[:, 0])
            normal[on] = smooth[on]
        return r, sd[0], normal

    def _solve(
        self,
        r: np.ndarray,
        normal: np.ndarray,
        bias: np.ndarray,
        mu: float,
        vel: np.ndarray,
        spec: RigidBodySpec,
    ) -> tuple[np.ndarray, np.ndarray]:
        contacts = Contacts(
            r[:, 0].copy(), r[:, 1].copy(), normal[:, 0].copy(), normal[:, 1].copy(), bias.copy()
        )
        u, v, w, lam = _sequential_impulses(
            contacts,
            1.0 / spec.mass_kg,
            1.0 / spec.inertia_kg_m2,
            mu,
            vel[0],
            vel[1],
            vel[2],
            self.max_iterations,
            self.tolerance,
        )
        return np.array([u, v, w]), lam

    def after_step(self, state: np.ndarray, dt: float, spec: RigidBodySpec) -> np.ndarray:
        """Contact impulses and penetration removal (method in the class docstring)."""
        out = np.array(state, dtype=float)
        if len(self.segments) == 0:
            return out
        offsets = boundary_samples(spec.polygon, self.contact_spacing_m) - spec.centroid
        r, d, normal = self.contacts(out, offsets)
        active = d < 1e-9 * self.contact_spacing_m
        if np.any(active):
            r, d, normal = r[active], d[active], normal[active]
            vel, lam = self._solve(r, normal, np.zeros(len(d)), self.mu, out[3:], spec)
            u, v, w = out[3:]
            closing = -float(
                lam @ ((u - w * r[:, 1]) * normal[:, 0] + (v + w * r[:, 0]) * normal[:, 1])
            )
            t_act = min(max(-float(lam @ d) / closing, 0.0), dt) if closing > 0.0 else 0.5 * dt
            out[:3] += t_act * (vel - out[3:])
            out[3:] = vel
        for _ in range(_PUSH_OUT_PASSES):
            r, d, normal = self.contacts(out, offsets)
            if d.min() >= -self.tolerance:
                break
            # points a little off the wall join so the push-out cannot drive them in
            near = d < self.contact_spacing_m
            out[:3] += self._solve(r[near], normal[near], d[near], 0.0, np.zeros(3), spec)[0]
        return out

    def pose(self, state: np.ndarray, spec: RigidBodySpec) -> Pose:
        return Pose(state[:2] - spec.centroid, float(state[2]), state[3:5].copy(), float(state[5]))

    def acceleration(self, rate: np.ndarray) -> tuple[np.ndarray, float]:
        """Centroid acceleration (2,) and angular acceleration from a :meth:`rates` result."""
        return rate[3:5].copy(), float(rate[5])


def integrate_dry(
    spec: RigidBodySpec,
    t_end: float,
    dt: float,
    gravity: tuple[float, float] = (0.0, -9.81),
) -> pd.DataFrame:
    """Move a body without fluid (zero hydrodynamic load): RK4, then ``after_step`` each step.

    Columns t, x, y (centroid), angle, u, v, omega, and s, U for :class:`ConstrainedSlide`, whose
    exact stop time (:meth:`ConstrainedSlide.stop_fraction`) is in ``attrs["t_stop"]`` (NaN if
    it did not stop). Used by SPEC §6.8a and §6.10 and by the no-fluid check of §5.2.
    """
    if not (dt > 0.0 and t_end >= 0.0):
        raise ConfigError(f"need dt > 0 and t_end >= 0, got dt={dt}, t_end={t_end}")
    model = spec.motion
    g = np.asarray(gravity, dtype=float)
    zero = np.zeros(2)
    c0 = spec.centroid
    sliding = isinstance(model, ConstrainedSlide)

    def rate(y: np.ndarray) -> np.ndarray:
        return model.rates(y, zero, 0.0, spec, g)

    def row(t: float, y: np.ndarray) -> list[float]:
        p = model.pose(y, spec)
        base = [t, *(c0 + p.translation), p.angle, *p.velocity, p.omega]
        return base + [y[0], y[1]] if sliding else base

    state = model.initial_state(spec)
    rows = [row(0.0, state)]
    t_stop = math.nan
    for k in range(int(round(t_end / dt))):
        k1 = rate(state)
        k2 = rate(state + 0.5 * dt * k1)
        k3 = rate(state + 0.5 * dt * k2)
        k4 = rate(state + dt * k3)
        raw = state + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        if sliding and state[2] < 0.5 and raw[0] >= model.stop_travel_m:
            t_stop = (k + model.stop_fraction(state, raw, dt)) * dt
        state = model.after_step(raw, dt, spec)
        rows.append(row((k + 1) * dt, state))
    columns = ["t", "x", "y", "angle", "u", "v", "omega"] + (["s", "U"] if sliding else [])
    df = pd.DataFrame(rows, columns=columns)
    df.attrs["t_stop"] = t_stop
    return df
