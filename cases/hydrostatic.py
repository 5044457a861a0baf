"""Exact hydrostatic state of the weakly-compressible model in a tank (docs/physics.md §5.1, §6.1).

The reference for a layered fluid at rest is the equilibrium of the model's own equations, not
the incompressible profile: the EOS ``p = (rho0 c0^2/gamma)((rho/rho0)^gamma - 1)`` per layer,
the layer masses fixed at those of the particle set, ``dp/dzeta = -rho(p) |g|`` along the height
``zeta = -g_hat . r``. The tank cross-section may be any convex polygon and gravity may be tilted,
so the width of a level ``w(zeta)`` varies; each layer's extent follows from its mass. Solid
bodies in the tank (any simple polygons) take their cross-section out of the width at each level:
the fluid around them rises by what they displace, and the pressure stays a function of the
height alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import cumulative_trapezoid, quad
from scipy.optimize import brentq


def chord_width(polygon: np.ndarray, normal: np.ndarray, level: float) -> float:
    """Length of the chord ``{r : normal . r = level}`` inside a convex polygon."""
    poly = np.asarray(polygon, dtype=float)
    s = poly @ normal - level
    pts = []
    for k in range(len(poly)):
        a, b = poly[k], poly[(k + 1) % len(poly)]
        sa, sb = s[k], s[(k + 1) % len(poly)]
        if sa == 0.0:
            pts.append(a)
        if sa * sb < 0.0:
            pts.append(a + (b - a) * sa / (sa - sb))
    if len(pts) < 2:
        return 0.0
    pts = np.array(pts)
    tangent = np.array([-normal[1], normal[0]])
    proj = pts @ tangent
    return float(proj.max() - proj.min())


def section_length(polygon: np.ndarray, normal: np.ndarray, level: float) -> float:
    """Total length of the line ``{r : normal . r = level}`` inside a simple polygon (convex or
    not): its crossings with the boundary, sorted along the line, pair up as in and out."""
    poly = np.asarray(polygon, dtype=float)
    s = poly @ normal - level
    tangent = np.array([-normal[1], normal[0]])
    cuts = []
    for k in range(len(poly)):
        a, b = poly[k], poly[(k + 1) % len(poly)]
        sa, sb = s[k], s[(k + 1) % len(poly)]
        # half-open in the level, so a vertex on the line is counted once
        if (sa <= 0.0) != (sb <= 0.0):
            cuts.append(float((a + (b - a) * sa / (sa - sb)) @ tangent))
    cuts.sort()
    return float(sum(cuts[k + 1] - cuts[k] for k in range(0, len(cuts) - 1, 2)))


@dataclass(frozen=True)
class Layer:
    """A fluid layer: reference density and the mass it holds per unit tank depth (kg/m)."""

    rho0: float
    mass_kg_m: float


class TankHydrostatics:
    """Equilibrium of stacked layers (``layers`` bottom first) in a convex tank.

    ``c0 = inf`` gives the incompressible state (used to place a lattice at the right levels).
    """

    def __init__(
        self,
        tank: np.ndarray,
        layers: list[Layer],
        gravity: tuple[float, float],
        c0: float,
        gamma: float = 1.0,
        solids: tuple[np.ndarray, ...] = (),
    ) -> None:
        self.tank = np.asarray(tank, dtype=float)
        self.solids = tuple(np.asarray(s, dtype=float) for s in solids)
        self.layers = list(layers)
        self.g = float(np.hypot(*gravity))
        self.up = -np.asarray(gravity, dtype=float) / self.g
        levels = {float(z) for poly in (self.tank, *self.solids) for z in poly @ self.up}
        self._vertex_levels = sorted(levels)
        self.c0 = float(c0)
        self.gamma = float(gamma)
        zetas = self.tank @ self.up
        self.zeta_min, self.zeta_max = float(zetas.min()), float(zetas.max())
        self.levels = self._solve_levels()

    def width(self, zeta: float) -> float:
        """The fluid's width at the height ``zeta``: the tank's chord less the bodies' sections."""
        solid = sum(section_length(s, self.up, zeta) for s in self.solids)
        return chord_width(self.tank, self.up, zeta) - solid

    # EOS along the column -------------------------------------------------------------------
    def _rho(self, p: np.ndarray | float, rho0: float) -> np.ndarray | float:
        if not np.isfinite(self.c0):
            return rho0 + 0.0 * np.asarray(p)
        b = rho0 * self.c0**2
        if self.gamma == 1.0:
            return rho0 + np.asarray(p) / self.c0**2
        return rho0 * (1.0 + self.gamma * np.asarray(p) / b) ** (1.0 / self.gamma)

    def _pressure_below(
        self, p_top: float, dzeta: np.ndarray | float, rho0: float
    ) -> np.ndarray | float:
        """Pressure a height ``dzeta`` below a level at ``p_top`` inside one layer (exact)."""
        dz = np.asarray(dzeta, dtype=float)
        if not np.isfinite(self.c0):
            return p_top + rho0 * self.g * dz
        b = rho0 * self.c0**2
        if self.gamma == 1.0:
            return (b + p_top) * np.exp(self.g * dz / self.c0**2) - b
        e = (self.gamma - 1.0) / self.gamma
        f_top = b / (self.gamma - 1.0) * (1.0 + self.gamma * p_top / b) ** e
        f = f_top + rho0 * self.g * dz
        return b / self.gamma * (((self.gamma - 1.0) * f / b) ** (1.0 / e) - 1.0)

    def _layer_mass(self, zeta_lo: float, zeta_hi: float, p_top: float, rho0: float) -> float:
        def integrand(z: float) -> float:
            p = self._pressure_below(p_top, zeta_hi - z, rho0)
            return float(self._rho(p, rho0)) * self.width(z)

        # a body's section jumps at its vertex levels: split there (a tank's own kinks are mild
        # enough for quad, whose results the blessed runs of bodiless tanks were made with)
        kinks = [z for z in self._vertex_levels if zeta_lo < z < zeta_hi] if self.solids else []
        val, _ = quad(
            integrand, zeta_lo, zeta_hi, points=kinks or None, limit=200, epsabs=1e-13, epsrel=1e-12
        )
        return val

    def _stack_from_top(self, zeta_s: float) -> tuple[list[float], list[float]]:
        """Levels (top of each layer, from the top) and pressures there for a surface level."""
        tops, p_tops = [zeta_s], [0.0]
        for layer in reversed(self.layers[1:]):
            z_hi, p_hi = tops[-1], p_tops[-1]

            def excess(
                z_lo: float, z_hi: float = z_hi, p_hi: float = p_hi, layer: Layer = layer
            ) -> float:
                return self._layer_mass(z_lo, z_hi, p_hi, layer.rho0) - layer.mass_kg_m

            lo = self.zeta_min
            z_lo = brentq(excess, lo, z_hi, xtol=1e-14) if excess(lo) > 0.0 else lo
            tops.append(z_lo)
            p_tops.append(float(self._pressure_below(p_hi, z_hi - z_lo, layer.rho0)))
        return tops, p_tops

    def _solve_levels(self) -> list[float]:
        def bottom_excess(zeta_s: float) -> float:
            tops, p_tops = self._stack_from_top(zeta_s)
            layer = self.layers[0]
            return (
                self._layer_mass(self.zeta_min, tops[-1], p_tops[-1], layer.rho0) - layer.mass_kg_m
            )

        zeta_s = brentq(bottom_excess, self.zeta_min + 1e-9, self.zeta_max, xtol=1e-14)
        tops, p_tops = self._stack_from_top(zeta_s)
        self._tops, self._p_tops = tops[::-1], p_tops[::-1]
        return self._tops

    # Public queries ---------------------------------------------------------------------------
    @property
    def surface_level(self) -> float:
        """Height ``zeta`` of the free surface."""
        return self._tops[-1]

    @property
    def interface_levels(self) -> list[float]:
        """Heights of the interfaces between layers, bottom first."""
        return self._tops[:-1]

    def height(self, points: np.ndarray) -> np.ndarray:
        """``zeta = up . r`` of points (n, 2)."""
        return np.asarray(points, dtype=float).reshape(-1, 2) @ self.up

    def pressure_at_level(self, zeta: np.ndarray) -> np.ndarray:
        """Exact pressure at heights ``zeta`` (negative above the surface: EOS extension)."""
        z = np.asarray(zeta, dtype=float)
        out = np.empty_like(z)
        for k, layer in enumerate(self.layers):
            sel = self._in_layer(z, k)
            out[sel] = self._pressure_below(self._p_tops[k], self._tops[k] - z[sel], layer.rho0)
        return out

    def _in_layer(self, z: np.ndarray, k: int) -> np.ndarray:
        """Levels that belong to layer k (the top layer extends upwards, the bottom downwards)."""
        lo = -np.inf if k == 0 else self._tops[k - 1]
        hi = np.inf if k == len(self.layers) - 1 else self._tops[k]
        return (z >= lo) & (z < hi)

    def pressure(self, points: np.ndarray) -> np.ndarray:
        """Exact pressure at points (n, 2)."""
        return self.pressure_at_level(self.height(points))

    def mass_table(self, n: int = 2001) -> tuple[np.ndarray, np.ndarray]:
        """Levels from the bottom to the surface and the mass (kg/m) below each.

        Cumulative trapezoid over each layer separately, so the density jump at an interface
        falls on a node; within a layer the integrand is smooth except where the width kinks at
        a tank corner, so the relative error is of order ``(dzeta / H)^2`` (about 1e-7 here).
        """
        zs, ms, total = [], [], 0.0
        for k, layer in enumerate(self.layers):
            lo = self.zeta_min if k == 0 else self._tops[k - 1]
            z = np.linspace(lo, self._tops[k], n)
            p = self._pressure_below(self._p_tops[k], self._tops[k] - z, layer.rho0)
            width = np.array([self.width(zz) for zz in z])
            m = total + cumulative_trapezoid(self._rho(p, layer.rho0) * width, z, initial=0.0)
            zs.append(z)
            ms.append(m)
            total = float(m[-1])
        return np.concatenate(zs), np.concatenate(ms)

    def density(self, points: np.ndarray, phase_rho0: np.ndarray) -> np.ndarray:
        """Density of particles with reference densities ``phase_rho0`` at their exact pressure."""
        return np.asarray(
            self._rho(self.pressure(points), np.asarray(phase_rho0, dtype=float)), dtype=float
        )


def move_to_levels(
    points: np.ndarray, lattice: TankHydrostatics, exact: TankHydrostatics
) -> np.ndarray:
    """Points moved along g from the levels of ``lattice`` to those of ``exact`` (SPEC §5.1).

    The hydrostatic start: the same particles and masses, each moved to the level of the exact
    (compressed) state where the mass below equals its mass coordinate in ``lattice`` (usually the
    incompressible state that placed the lattice). Both states must hold the same total mass, or
    the particles beyond the smaller one's surface all land on it.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    zeta = lattice.height(pts)
    z_lat, m_lat = lattice.mass_table()
    z_c, m_c = exact.mass_table()
    zeta_new = np.interp(np.interp(zeta, z_lat, m_lat), m_c, z_c)
    return pts + np.outer(zeta_new - zeta, exact.up)
