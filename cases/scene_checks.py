"""Geometry checks of a built scene before it runs (issue 18).

A rigid body must lie on the fluid side of every wall and bed and must not overlap another
body: a body whose particles sit inside a wall or bed, or inside another body's polygon, is a
set-up error (exit 2, naming the two and how deep), not a run that reports status ok.
"""

from __future__ import annotations

import numpy as np
from matplotlib.path import Path as MplPath

from cases.case import CaseError
from solver.geometry import signed_distance
from solver.simulation import Scene


def _point(p: np.ndarray) -> str:
    return f"[{float(p[0]):g}, {float(p[1]):g}]"


def check_bodies(scene: Scene, where: str) -> None:
    """Raise CaseError when a rigid body overlaps a wall, a bed or another body."""
    if not scene.bodies:
        return
    pt = scene.particles
    dx = scene.numerics.dx_m
    xy = np.column_stack([pt.x, pt.y])
    members = [np.flatnonzero(pt.body == k) for k in range(len(scene.bodies))]
    for k, body in enumerate(scene.bodies):
        own = xy[members[k]]
        if len(own) == 0:
            continue
        # body particles sit dx/2 inside the body's polygon: one with its centre on the solid
        # side of a wall means the polygon reaches at least dx/2 into that wall
        for w, wall in enumerate(scene.walls):
            sd = signed_distance(own, [wall])
            inside = sd < -1e-9 * dx
            if np.any(inside):
                depth = float(-sd[inside].min()) + 0.5 * dx
                raise CaseError(
                    f"{where}: rigid body {body.name!r} overlaps wall {w} (from "
                    f"{_point(wall.vertices[0])} to {_point(wall.vertices[-1])}): "
                    f"{int(inside.sum())} of its "
                    f"{len(own)} particles lie inside the solid, about {depth:.3g} m deep; move "
                    "the body's polygon to the fluid side of the wall"
                )
        for j in range(k + 1, len(scene.bodies)):
            other = scene.bodies[j]
            hit = MplPath(np.asarray(other.polygon, dtype=float)).contains_points(own)
            if np.any(hit):
                raise CaseError(
                    f"{where}: rigid bodies {body.name!r} and {other.name!r} overlap: "
                    f"{int(hit.sum())} particles of {body.name!r} lie inside {other.name!r}; "
                    "move one of the polygons"
                )
