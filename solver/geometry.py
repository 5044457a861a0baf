"""Walls as polylines, ghost (dummy) layers inside them, and lattice filling (SPEC §2.1).

A wall is a polyline with the fluid on its left (walk it with the fluid on your left hand). Its
segments carry outward normals pointing into the fluid. Ghost particles fill the solid side as
deep as the kernel support (``ceil(2 h/dx)`` spacings); the signed distance (positive on the
fluid side) decides what is solid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from matplotlib.path import Path
from numba import njit
from scipy.spatial import cKDTree

from .config import ConfigError

# The most points one lattice (or one wall's ghost candidates) may hold before it is built: a
# guard against a spacing or a domain that would exhaust memory. The V&V layer sets it from its
# resource limits (cases/limits.py); 1e8 points is about 5 GB of temporaries.
MAX_LATTICE_POINTS = 100_000_000


def _check_lattice_size(n_points: int, dx: float, what: str) -> None:
    if n_points > MAX_LATTICE_POINTS:
        raise ConfigError(
            f"dx = {dx:g} m would make {float(n_points):.2g} lattice points for {what} (about "
            f"{n_points * 16 / 1e9:.2g} GB for their coordinates alone); the limit is "
            f"{MAX_LATTICE_POINTS:.2g} points: use a larger dx"
        )


@dataclass(frozen=True)
class Wall:
    """A solid boundary: polyline vertices (k, 2) with the fluid on the left.

    ``smooth``: the polyline samples a smooth curve (a curved bed, a toe), not a corner. Rigid
    bodies in planar contact (:class:`solver.rigid.PlanarContact`) then see a normal that turns
    continuously along it, interpolated between its vertex normals, so that a body gliding over
    it is steered round the bend instead of losing the normal part of its velocity to a plastic
    impulse at every vertex. The fluid's ghosts are the same either way.
    """

    vertices: np.ndarray
    smooth: bool = False

    def __post_init__(self) -> None:
        v = np.asarray(self.vertices, dtype=float)
        if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 2:
            raise ConfigError(f"a wall needs at least two (x, y) vertices, got shape {v.shape}")
        if np.any(np.hypot(*np.diff(v, axis=0).T) <= 0.0):
            raise ConfigError("a wall has two coincident consecutive vertices")
        object.__setattr__(self, "vertices", v)

    @property
    def segments(self) -> np.ndarray:
        """Array (n_seg, 4) of x0, y0, x1, y1."""
        v = self.vertices
        return np.hstack([v[:-1], v[1:]])


def segment_table(walls: list[Wall]) -> np.ndarray:
    """All wall segments as one (n, 8) table: x0, y0, x1, y1, wall id, has-prev, has-next,
    smooth (1 for a :attr:`Wall.smooth` wall)."""
    rows = []
    for k, wall in enumerate(walls):
        seg = wall.segments
        n = len(seg)
        smooth = 1.0 if wall.smooth else 0.0
        for s in range(n):
            rows.append([*seg[s], k, 1.0 if s > 0 else 0.0, 1.0 if s < n - 1 else 0.0, smooth])
    return np.array(rows, dtype=float).reshape(-1, 8)


@njit(cache=True)
def _signed_distance_point(px: float, py: float, seg: np.ndarray) -> tuple[float, int]:
    """Signed distance to the nearest segment (positive on the fluid side) and its index.

    At a shared vertex the side is judged by the vertex pseudo-normal (sum of the two segment
    normals), which is what keeps convex and concave corners right.
    """
    best = 1e300
    best_k = -1
    best_t = 0.0
    for k in range(seg.shape[0]):
        x0, y0, x1, y1 = seg[k, 0], seg[k, 1], seg[k, 2], seg[k, 3]
        tx, ty = x1 - x0, y1 - y0
        ll = tx * tx + ty * ty
        t = ((px - x0) * tx + (py - y0) * ty) / ll
        t = min(max(t, 0.0), 1.0)
        cx, cy = x0 + t * tx, y0 + t * ty
        d2 = (px - cx) ** 2 + (py - cy) ** 2
        if d2 < best - 1e-18:
            best, best_k, best_t = d2, k, t
    if best_k < 0:
        return 1e300, -1
    x0, y0, x1, y1 = seg[best_k, 0], seg[best_k, 1], seg[best_k, 2], seg[best_k, 3]
    ll = np.hypot(x1 - x0, y1 - y0)
    nx, ny = -(y1 - y0) / ll, (x1 - x0) / ll
    if best_t <= 0.0 and seg[best_k, 5] > 0.5:
        p = seg[best_k - 1]
        lp = np.hypot(p[2] - p[0], p[3] - p[1])
        nx, ny = nx - (p[3] - p[1]) / lp, ny + (p[2] - p[0]) / lp
        cx, cy = x0, y0
    elif best_t >= 1.0 and seg[best_k, 6] > 0.5:
        q = seg[best_k + 1]
        lq = np.hypot(q[2] - q[0], q[3] - q[1])
        nx, ny = nx - (q[3] - q[1]) / lq, ny + (q[2] - q[0]) / lq
        cx, cy = x1, y1
    else:
        cx, cy = x0 + best_t * (x1 - x0), y0 + best_t * (y1 - y0)
    d = np.sqrt(best)
    side = (px - cx) * nx + (py - cy) * ny
    return (d if side >= 0.0 else -d), best_k


def vertex_normals(v: np.ndarray) -> np.ndarray:
    """Unit normals (k, 2) at the vertices of a polyline (fluid on the left): the mean of the two
    segment normals that meet at an interior vertex, a segment's own at an end."""
    d = np.diff(v, axis=0)
    t = d / np.hypot(d[:, 0], d[:, 1])[:, None]
    n = np.column_stack([-t[:, 1], t[:, 0]])
    vn = np.vstack([n[:1], n[:-1] + n[1:], n[-1:]])
    return vn / np.hypot(vn[:, 0], vn[:, 1])[:, None]


def segment_vertex_normals(walls: list[Wall]) -> np.ndarray:
    """Per row of :func:`segment_table`: the vertex normals at its start and end (n, 4)."""
    rows = [np.hstack([vn[:-1], vn[1:]]) for vn in (vertex_normals(w.vertices) for w in walls)]
    return np.vstack(rows) if rows else np.zeros((0, 4))


@njit(inline="always", cache=True)
def _segment_length(seg: np.ndarray, k: int) -> float:
    return np.hypot(seg[k, 2] - seg[k, 0], seg[k, 3] - seg[k, 1])


@njit(cache=True)
def smooth_normals(px: np.ndarray, py: np.ndarray, seg: np.ndarray, vn: np.ndarray) -> np.ndarray:
    """For points whose nearest segment is on a smooth wall, the normal at the point's
    projection (Phong): the segment's own, turning linearly to the vertex normal ``vn``
    (:func:`segment_vertex_normals`) over the last half of the shorter of the two segments that
    meet at a vertex; NaN rows for the others. Blending only that close to a vertex keeps a long
    straight segment's normal its own up to where a short one of a sampled curve joins it (a
    blend over the whole long segment tilted the normal there, and a body sliding down it
    towards a convex bend gained energy)."""
    out = np.full((px.shape[0], 2), np.nan)
    for i in range(px.shape[0]):
        _, k = _signed_distance_point(px[i], py[i], seg)
        if k < 0 or seg[k, 7] < 0.5:
            continue
        tx, ty = seg[k, 2] - seg[k, 0], seg[k, 3] - seg[k, 1]
        length = np.hypot(tx, ty)
        along = ((px[i] - seg[k, 0]) * tx + (py[i] - seg[k, 1]) * ty) / length
        along = min(max(along, 0.0), length)
        nx, ny = -ty / length, tx / length
        before = _segment_length(seg, k - 1) if seg[k, 5] > 0.5 else length
        after = _segment_length(seg, k + 1) if seg[k, 6] > 0.5 else length
        start, end = 0.5 * min(length, before), 0.5 * min(length, after)
        if along < start:
            a = along / start
            nx, ny = a * nx + (1.0 - a) * vn[k, 0], a * ny + (1.0 - a) * vn[k, 1]
        elif along > length - end:
            a = (length - along) / end
            nx, ny = a * nx + (1.0 - a) * vn[k, 2], a * ny + (1.0 - a) * vn[k, 3]
        n = np.hypot(nx, ny)
        out[i, 0], out[i, 1] = nx / n, ny / n
    return out


@njit(cache=True)
def signed_distance_many(px: np.ndarray, py: np.ndarray, seg: np.ndarray) -> np.ndarray:
    """Signed distance of many points to a segment table (see :func:`segment_table`)."""
    out = np.empty(px.shape[0])
    for i in range(px.shape[0]):
        out[i], _ = _signed_distance_point(px[i], py[i], seg)
    return out


def signed_distance(points: np.ndarray, walls: list[Wall]) -> np.ndarray:
    """Signed distance (m) of points (n, 2) to the union of walls; +inf when there are none."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if not walls:
        return np.full(len(pts), np.inf)
    return signed_distance_many(pts[:, 0].copy(), pts[:, 1].copy(), segment_table(walls))


@dataclass(frozen=True)
class GhostLayer:
    """Fixed dummy particles: positions (n, 2), unit normals (n, 2) into the fluid and the
    area (n,) each stands for (row spacing times layer spacing; dx^2 on a straight wall)."""

    positions: np.ndarray
    normals: np.ndarray
    volumes: np.ndarray


# An interior vertex that turns the wall by more than this is a corner: the ghost rows of the
# segments on either side are laid apart and overlap there. Below it the segments are a sampled
# curve, and their rows follow its arc length.
CORNER_DEG = 20.0


def smooth_runs(wall: Wall) -> list[tuple[int, int]]:
    """The wall's segments as runs ``[a, b)`` between corners (see :data:`CORNER_DEG`)."""
    d = np.diff(wall.vertices, axis=0)
    heading = np.arctan2(d[:, 1], d[:, 0])
    turn = np.degrees(np.abs((np.diff(heading) + np.pi) % (2.0 * np.pi) - np.pi))
    cuts = [0, *(k + 1 for k in np.flatnonzero(turn > CORNER_DEG)), len(d)]
    return list(zip(cuts[:-1], cuts[1:], strict=True))


def _row_positions(v: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points at arc lengths ``s`` along the polyline ``v`` (straight on past its ends) and the
    normal there, interpolated between the vertex normals (a segment's own at the ends)."""
    d = np.diff(v, axis=0)
    length = np.hypot(d[:, 0], d[:, 1])
    t = d / length[:, None]
    vn = vertex_normals(v)
    c = np.concatenate([[0.0], np.cumsum(length)])
    j = np.clip(np.searchsorted(c, s, side="right") - 1, 0, len(d) - 1)
    along = s - c[j]
    pos = v[j] + along[:, None] * t[j]
    tau = np.clip(along / length[j], 0.0, 1.0)[:, None]
    normal = (1.0 - tau) * vn[j] + tau * vn[j + 1]
    normal /= np.hypot(normal[:, 0], normal[:, 1])[:, None]
    return pos, normal


def _row_spacing(total: float, dx: float) -> float:
    """Spacing of the rows along a run joined at both ends: the nearest to dx that fits a whole
    number of rows, so that they meet the neighbours' rows at both corners."""
    n = max(1, round(total / dx))
    return dx if abs(n * dx - total) <= 1e-9 * dx else total / n


def _row_candidates(
    v: np.ndarray, joined: tuple[bool, bool], dx: float, n_layers: int
) -> tuple[np.ndarray, np.ndarray, float]:
    """Ghost candidates (their normals, and the spacing along the rows) behind the polyline
    ``v``: rows along its arc length, ``n_layers`` deep, run on by ``n_layers`` spacings past an
    end that joins another segment (``joined`` = start, end) so that corners fill. A single
    segment of whole spacings gives exactly the rows ``a + (i + 1/2) dx t - (l + 1/2) dx n`` of
    SPEC §2.1; a run joined at both ends spaces its rows by :func:`_row_spacing`."""
    total = float(np.sum(np.hypot(*np.diff(v, axis=0).T)))
    step = _row_spacing(total, dx) if all(joined) else dx
    ext0, ext1 = (n_layers * step if j else 0.0 for j in joined)
    # anchor the rows at a joined end so that they line up with the neighbour's whatever the
    # length (and with a fluid lattice started at that corner)
    if not joined[0] and joined[1]:
        v, ext0, ext1 = v[::-1], ext1, ext0
    s = np.arange(-ext0, total + ext1 - 1e-12 * dx, step) + 0.5 * step
    s = s[s < total + ext1]
    back = -1.0 if not joined[0] and joined[1] else 1.0
    layers = (np.arange(n_layers) + 0.5) * dx
    if len(v) == 2:
        # one segment: its own tangent and normal, as SPEC §2.1 writes the rows
        t = back * (v[1] - v[0]) / total
        n = np.array([-t[1], t[0]])
        S, L = np.meshgrid(s, layers, indexing="ij")
        cand = v[0] + back * S.reshape(-1, 1) * t - L.reshape(-1, 1) * n
        return cand, np.tile(n, (len(cand), 1)), step
    pos, normal = _row_positions(v, s)
    # walked backwards, the left-hand normal points into the solid
    normal = back * normal
    cand = pos[:, None, :] - layers[None, :, None] * normal[:, None, :]
    return cand.reshape(-1, 2), np.repeat(normal, n_layers, axis=0), step


def ghost_layers_for(h_over_dx: float) -> int:
    """Ghost rows that fill the kernel support ``2h`` behind a wall: ``ceil(2 h/dx)``.

    Fewer rows leave the wall's particles with a truncated kernel, as at a free surface: the
    default 4 rows are right for h = 2 dx only.
    """
    return math.ceil(2.0 * h_over_dx - 1e-9)


def build_ghosts(walls: list[Wall], dx: float, h_over_dx: float = 2.0) -> GhostLayer:
    """Ghost particles behind every wall (SPEC §2.1 steps 1-3).

    Each run of segments between corners (:func:`smooth_runs`; a straight wall's segments are
    runs of one) gets the rows of :func:`_row_candidates`. Candidates must lie on the solid side
    and within ``ghost_layers_for(h_over_dx)`` spacings of the wall, so that they fill the
    kernel support; longer runs go first and a candidate closer than
    0.6 dx to an accepted ghost is dropped (merges overlaps at concave corners). Laying a sampled
    curve's rows along its arc length, not segment by segment, keeps them even where the
    segments are shorter than a spacing: there the per-segment rows, each run on past its ends,
    overlapped and thinned out unevenly, and water leaked through (a bed sampled every dx/2).
    """
    if not dx > 0.0:
        raise ConfigError(f"dx must be > 0, got {dx}")
    n_layers = ghost_layers_for(h_over_dx)
    seg = segment_table(walls)
    if len(seg) == 0:
        return GhostLayer(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0))
    lengths = np.hypot(seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1])
    span = float(np.sum(lengths)) + 2.0 * n_layers * dx * len(seg)
    _check_lattice_size(int(min(span / dx + len(seg), 1e30)) * n_layers, dx, "the wall ghosts")
    runs = [
        (wall.vertices[a : b + 1], (a > 0, b < len(wall.vertices) - 1))
        for wall in walls
        for a, b in smooth_runs(wall)
    ]
    run_lengths = np.array([np.sum(np.hypot(*np.diff(v, axis=0).T)) for v, _ in runs])
    accepted: list[np.ndarray] = []
    normals: list[np.ndarray] = []
    volumes: list[float] = []
    occupied: dict[tuple[int, int], list[np.ndarray]] = {}
    cell = 0.6 * dx
    for k in np.argsort(-run_lengths, kind="stable"):
        cand, cand_normal, step = _row_candidates(*runs[k], dx, n_layers)
        sd = signed_distance(cand, walls)
        keep = (sd < 0.0) & (sd > -n_layers * dx)
        for p, n in zip(cand[keep], cand_normal[keep], strict=True):
            key = (int(np.floor(p[0] / cell)), int(np.floor(p[1] / cell)))
            near = False
            for ix in (key[0] - 1, key[0], key[0] + 1):
                for iy in (key[1] - 1, key[1], key[1] + 1):
                    for q in occupied.get((ix, iy), ()):
                        if (p[0] - q[0]) ** 2 + (p[1] - q[1]) ** 2 < cell * cell:
                            near = True
            if not near:
                occupied.setdefault(key, []).append(p)
                accepted.append(p)
                normals.append(n)
                volumes.append(step * dx)
    return GhostLayer(
        np.array(accepted).reshape(-1, 2), np.array(normals).reshape(-1, 2), np.array(volumes)
    )


def lattice_points(
    polygon: np.ndarray,
    dx: float,
    walls: list[Wall] | None = None,
    origin: tuple[float, float] = (0.0, 0.0),
) -> np.ndarray:
    """Cartesian lattice points ``origin + ((i + 1/2) dx, (j + 1/2) dx)`` inside a polygon.

    Points closer than dx/2 to a wall are dropped (SPEC §2.1 step 4).
    """
    if not dx > 0.0:
        raise ConfigError(f"dx must be > 0, got {dx}")
    poly = np.asarray(polygon, dtype=float)
    lo, hi = poly.min(axis=0), poly.max(axis=0)
    extent = (hi - lo) / dx + 3.0
    _check_lattice_size(int(min(float(extent[0]) * float(extent[1]), 1e30)), dx, "a region")
    i0 = np.floor((lo - origin) / dx).astype(int) - 1
    i1 = np.ceil((hi - origin) / dx).astype(int) + 1
    xs = origin[0] + (np.arange(i0[0], i1[0]) + 0.5) * dx
    ys = origin[1] + (np.arange(i0[1], i1[1]) + 0.5) * dx
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    pts = np.column_stack([X.ravel(), Y.ravel()])
    pts = pts[Path(poly).contains_points(pts)]
    if walls:
        pts = pts[signed_distance(pts, walls) >= 0.5 * dx - 1e-9 * dx]
    return pts


def aligned_origin(wall_coordinate: float, dx: float) -> float:
    """Lattice origin coordinate that puts a lattice line on ``wall_coordinate``.

    With it, the points of :func:`lattice_points` beside an axis-parallel wall sit dx/2 from
    it, as the ghosts behind it do. Otherwise the dx/2 fill rule can leave a slot of up to
    dx more between the wall and the fluid, which the fluid slumps into at the start.
    """
    offset = wall_coordinate - dx * round(wall_coordinate / dx)
    # a wall already on the lattice keeps origin 0 exactly, not a round-off shift of it
    return 0.0 if abs(offset) < 1e-9 * dx else offset


def far_from(points: np.ndarray, others: np.ndarray, min_distance: float) -> np.ndarray:
    """Mask of the points (n, 2) at least ``min_distance`` from every one of ``others`` (m, 2).

    The filling rule of SPEC §2.1 step 4 for one particle set next to another (water beside
    grains, fluid beside a rigid body's particles).
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    oth = np.asarray(others, dtype=float).reshape(-1, 2)
    if len(oth) == 0 or len(pts) == 0:
        return np.ones(len(pts), bool)
    dist, _ = cKDTree(oth).query(pts, k=1)
    return dist >= min_distance
