"""Structure-of-arrays particle set (SPEC §0 particle sets).

Physical (fluid) particles and fixed ghost particles share one set of flat arrays so that a single
cell-sorted order serves every pair loop; ``kind`` tells them apart.
"""

from __future__ import annotations

import operator
from dataclasses import dataclass, fields
from typing import NamedTuple

import numpy as np

KIND_FLUID = 0
KIND_GHOST = 1


class ParticleArrays(NamedTuple):
    """The arrays of a :class:`ParticleSet` as one named bundle for the numba kernels.

    Kernels take this instead of two dozen positional arrays, so that no two of them can be
    swapped unseen; the fields are those of :class:`ParticleSet`, in the same order.
    """

    x: np.ndarray
    y: np.ndarray
    u: np.ndarray
    v: np.ndarray
    rho: np.ndarray
    rho0: np.ndarray
    mass: np.ndarray
    eta: np.ndarray
    vol: np.ndarray
    nx: np.ndarray
    ny: np.ndarray
    uw: np.ndarray
    vw: np.ndarray
    phase: np.ndarray
    kind: np.ndarray
    ids: np.ndarray
    awx: np.ndarray
    awy: np.ndarray
    body: np.ndarray
    rho_w: np.ndarray
    wet: np.ndarray
    pe: np.ndarray
    gdot: np.ndarray
    phi_p: np.ndarray
    phi_s: np.ndarray


@dataclass
class ParticleSet:
    """Flat float64 (or float32: :meth:`cast`) and int arrays of equal length.

    ``eta`` is the dynamic viscosity (Pa s) of each particle; ``nx, ny`` are ghost normals into
    the fluid; ``uw, vw`` the wall velocity at a ghost and ``awx, awy`` its acceleration (a
    rigid body's, Eq. 36); ``body`` the rigid body a ghost belongs to (-1: fixed wall, and
    every physical particle); ``vol`` is m/rho for fluid particles and dx^2 for ghosts (SPEC §0).
    Granular particles carry the pore-water density ``rho_w`` (SPEC §1.9b; 0 where unused), the
    irreversible ``wet`` flag, and the diagnostics of the last stage: effective pressure ``pe``,
    shear rate ``gdot`` (SPEC E5) and granular volume fraction ``phi_p`` (Eq. 13). ``phi_s``
    is the solid volume fraction that the dilatancy law carries (solver.dilatancy; 0 where
    unused).
    """

    x: np.ndarray
    y: np.ndarray
    u: np.ndarray
    v: np.ndarray
    rho: np.ndarray
    rho0: np.ndarray
    mass: np.ndarray
    eta: np.ndarray
    vol: np.ndarray
    nx: np.ndarray
    ny: np.ndarray
    uw: np.ndarray
    vw: np.ndarray
    phase: np.ndarray
    kind: np.ndarray
    ids: np.ndarray
    awx: np.ndarray
    awy: np.ndarray
    body: np.ndarray
    rho_w: np.ndarray
    wet: np.ndarray
    pe: np.ndarray
    gdot: np.ndarray
    phi_p: np.ndarray
    phi_s: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.x)
        for f in fields(self):
            arr = getattr(self, f.name)
            if len(arr) != n:
                raise ValueError(f"particle array {f.name!r} has length {len(arr)}, expected {n}")

    def __len__(self) -> int:
        return len(self.x)

    @property
    def n_fluid(self) -> int:
        return int(np.count_nonzero(self.kind == KIND_FLUID))

    def arrays(self) -> ParticleArrays:
        """The current arrays as a kernel bundle (views: what a kernel writes, the set holds)."""
        # called before every kernel: one attrgetter, not dataclasses.fields each time (it was
        # a tenth of a small scene's run time)
        return ParticleArrays(*_ALL_ARRAYS(self))

    def cast(self, dtype: np.dtype | type) -> None:
        """Store every floating-point array but the positions ``x, y`` as ``dtype`` (in place;
        a no-op where they already are). Positions stay float64 so that a particle's motion
        over one step is not lost to the rounding of its coordinate (Numerics.precision)."""
        for f in fields(self):
            arr = getattr(self, f.name)
            if f.name not in ("x", "y") and arr.dtype.kind == "f" and arr.dtype != dtype:
                setattr(self, f.name, arr.astype(dtype))

    def take(self, index: np.ndarray) -> None:
        """Reorder (or subset) every array in place by an index array."""
        for f in fields(self):
            setattr(self, f.name, np.ascontiguousarray(getattr(self, f.name)[index]))


_ALL_ARRAYS = operator.attrgetter(*(f.name for f in fields(ParticleSet)))


def make_particles(
    fluid_xy: np.ndarray,
    fluid_phase: np.ndarray,
    rho0_of_phase: np.ndarray,
    eta_of_phase: np.ndarray,
    dx: float,
    ghost_xy: np.ndarray,
    ghost_normals: np.ndarray,
    rho_init: np.ndarray | None = None,
    mass_from_initial_density: bool = False,
    ghost_volumes: np.ndarray | None = None,
) -> ParticleSet:
    """Fluid particles of volume dx^2 (mass rho0 dx^2, SPEC §1.2) followed by fixed ghosts.

    ``rho_init`` sets the starting density. The mass stays ``rho0 dx^2`` (the column's
    hydrostatic start, which moves particles instead) unless ``mass_from_initial_density``, the
    landslide cases' ``m = rho(0) dx^2`` of SPEC §4.3, which keeps every volume at dx^2.
    ``ghost_volumes`` are the areas the ghosts stand for (``GhostLayer.volumes``; dx^2 if None).
    """
    nf, ng = len(fluid_xy), len(ghost_xy)
    phase = np.asarray(fluid_phase, dtype=np.int32)
    rho0 = np.asarray(rho0_of_phase, dtype=float)[phase]
    rho = rho0.copy() if rho_init is None else np.asarray(rho_init, dtype=float)
    mass = (rho if mass_from_initial_density else rho0) * dx * dx

    def cat(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(np.concatenate([a, b]))

    zeros_g = np.zeros(ng)
    fxy = np.asarray(fluid_xy, dtype=float).reshape(-1, 2)
    gxy = np.asarray(ghost_xy, dtype=float).reshape(-1, 2)
    gn = np.asarray(ghost_normals, dtype=float).reshape(-1, 2)
    return ParticleSet(
        x=cat(fxy[:, 0], gxy[:, 0]),
        y=cat(fxy[:, 1], gxy[:, 1]),
        u=np.zeros(nf + ng),
        v=np.zeros(nf + ng),
        rho=cat(rho, zeros_g),
        rho0=cat(rho0, zeros_g),
        mass=cat(mass, zeros_g),
        eta=cat(np.asarray(eta_of_phase, dtype=float)[phase], zeros_g),
        vol=cat(mass / rho, np.full(ng, dx * dx) if ghost_volumes is None else ghost_volumes),
        nx=cat(np.zeros(nf), gn[:, 0]),
        ny=cat(np.zeros(nf), gn[:, 1]),
        uw=np.zeros(nf + ng),
        vw=np.zeros(nf + ng),
        phase=cat(phase, np.full(ng, -1, dtype=np.int32)).astype(np.int32),
        kind=cat(np.full(nf, KIND_FLUID, np.int8), np.full(ng, KIND_GHOST, np.int8)).astype(
            np.int8
        ),
        ids=np.arange(nf + ng, dtype=np.int64),
        awx=np.zeros(nf + ng),
        awy=np.zeros(nf + ng),
        body=np.full(nf + ng, -1, dtype=np.int32),
        rho_w=np.zeros(nf + ng),
        wet=np.zeros(nf + ng, dtype=np.int8),
        pe=np.zeros(nf + ng),
        gdot=np.zeros(nf + ng),
        phi_p=np.zeros(nf + ng),
        phi_s=np.zeros(nf + ng),
    )
