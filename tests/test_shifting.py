"""Free-surface detection and two-step particle shifting (SPEC §1.11, paper Eq. 31 with E6)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import lattice
from scipy.spatial import cKDTree

from solver.config import ConfigError
from solver.free_surface import detect_free_surface, free_surface_distance
from solver.geometry import Wall, build_ghosts, lattice_points
from solver.neighbours import build_neighbour_list
from solver.particles import KIND_FLUID, KIND_GHOST
from solver.shifting import ShiftingParameters, shift_particles

DX = 0.01
H = 2.0 * DX
NX, NY = 30, 20
BOUNDS = (-0.1, 0.4, -0.1, 0.3)
# u_max dt = 0.25 dx: Mach 0.1 at dt = 1.25 h / c0 (Eq. 33), a typical step of the cases
UDT = 0.25 * DX
DT = 1e-4


class Patch:
    """Flat arrays of a test configuration: fluid lattice (column-major i, j) then ghosts."""

    def __init__(self, fluid: np.ndarray, ghosts: np.ndarray | None = None, phase=None):
        ghosts = np.zeros((0, 2)) if ghosts is None else ghosts
        pts = np.vstack([fluid, ghosts])
        self.x = pts[:, 0].copy()
        self.y = pts[:, 1].copy()
        self.nf = len(fluid)
        self.kind = np.r_[np.full(self.nf, KIND_FLUID), np.full(len(ghosts), KIND_GHOST)]
        self.phase = (
            np.zeros(len(pts), int) if phase is None else np.r_[phase, -np.ones(len(ghosts), int)]
        )
        self.vol = np.full(len(pts), DX * DX)

    def neighbours(self):
        return build_neighbour_list(self.x, self.y, BOUNDS, 2.0 * H, 0.1)

    def detect(self, active: np.ndarray, member: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        nl = self.neighbours()
        return detect_free_surface(self.x, self.y, self.vol, active, member, nl.start, nl.index, H)

    def shift(self, steps, udt: float = UDT, params: ShiftingParameters | None = None):
        nl = self.neighbours()
        return shift_particles(
            self.x,
            self.y,
            self.vol,
            self.kind,
            nl.csr,
            H,
            DX,
            DT,
            udt / DT,
            steps,
            params or ShiftingParameters(),
        )


def block_indices(nx: int = NX, ny: int = NY) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lattice indices of :func:`lattice` points and their depth (rows from the block edge)."""
    i, j = np.divmod(np.arange(nx * ny), ny)
    return i, j, np.minimum.reduce([i, j, nx - 1 - i, ny - 1 - j])


def floor_ghosts() -> np.ndarray:
    return build_ghosts([Wall(np.array([[-0.1, 0.0], [0.4, 0.0]]))], DX).positions


def everything(s: Patch) -> np.ndarray:
    return np.ones(len(s.x), bool)


def nn_spread(s: Patch, mask: np.ndarray) -> tuple[float, float]:
    """Standard deviation and minimum of the nearest-neighbour distance (units dx) over mask."""
    pts = np.c_[s.x[: s.nf], s.y[: s.nf]]
    d = cKDTree(pts).query(pts, k=2)[0][:, 1][mask] / DX
    return float(d.std()), float(d.min())


def test_block_outer_row_is_free_surface():
    s = Patch(lattice(NX, NY, DX))
    _, _, depth = block_indices()
    flag, lam = s.detect(everything(s), everything(s))
    assert np.all(flag[depth == 0] == 1)
    assert not np.any(flag[depth >= 1])
    # interior of a full kernel support: B = I up to the lattice quadrature error (measured
    # lambda = 0.99920 at depth >= 3)
    assert np.allclose(lam[depth >= 3], 1.0, atol=2e-3)


def test_ghost_floor_removes_bottom_free_surface():
    s = Patch(lattice(NX, NY, DX), floor_ghosts())
    i, j, _ = block_indices()
    fluid = np.r_[np.ones(s.nf, bool), np.zeros(len(s.x) - s.nf, bool)]
    flag, _ = s.detect(fluid, everything(s))
    flag = flag[: s.nf]
    assert not np.any(flag[(j == 0) & (i > 0) & (i < NX - 1)])
    assert np.all(flag[(j == NY - 1) | (i == 0) | (i == NX - 1)] == 1)
    assert not np.any(flag[(j < NY - 1) & (i > 0) & (i < NX - 1)])
    assert not np.any(flag[s.nf :])  # ghosts are members, never classified


def test_circular_patch_free_surface_on_rim():
    radius = 0.1
    th = np.linspace(0.0, 2.0 * np.pi, 200, endpoint=False)
    pts = lattice_points(np.c_[radius * np.cos(th), radius * np.sin(th)] + 0.15, DX)
    s = Patch(pts)
    flag, _ = s.detect(everything(s), everything(s))
    r = np.hypot(s.x - 0.15, s.y - 0.15)
    # the rim is a lattice staircase: outermost particles lie within one dx of the circle
    # (measured free-surface radii 9.19 dx to 9.92 dx)
    assert r[flag == 1].min() > radius - DX
    sectors = np.histogram(np.arctan2(s.y - 0.15, s.x - 0.15)[flag == 1], 24, (-np.pi, np.pi))[0]
    assert sectors.min() >= 2  # measured 2-3 per 15-degree sector: the rim is closed


def test_free_surface_distance():
    s = Patch(lattice(NX, NY, DX))
    _, _, depth = block_indices()
    a = everything(s)
    nl = s.neighbours()
    flag, _ = detect_free_surface(s.x, s.y, s.vol, a, a, nl.start, nl.index, H)
    l_fs = free_surface_distance(s.x, s.y, a, a, flag, nl.start, nl.index, H)
    for d in (1, 2, 3):
        # distance to the outer row is d dx exactly (lattice round-off only)
        assert np.allclose(l_fs[depth == d], d * DX, rtol=1e-12)
    # depth 4 sits exactly at 2h, where round-off decides; W(2h) = 0 makes both readings equal
    assert np.all(np.isinf(l_fs[depth >= 5]))


def test_perfect_lattice_not_shifted():
    s = Patch(lattice(NX, NY, DX), floor_ghosts())
    x0, y0 = s.x.copy(), s.y.copy()
    rep = s.shift([(everything(s), everything(s))])
    # symmetric neighbourhoods cancel; measured max |dr| = 2.3e-16 dx
    assert rep.max_shift_over_dx < 1e-12
    assert np.allclose(s.x, x0, atol=1e-12 * DX) and np.allclose(s.y, y0, atol=1e-12 * DX)
    assert rep.n_free_surface == (NX + 2 * (NY - 1),)


def test_jittered_lattice_becomes_regular():
    s = Patch(lattice(NX, NY, DX, jitter=0.2, seed=1), floor_ghosts())
    _, _, depth = block_indices()
    deep = depth >= 3
    std0, min0 = nn_spread(s, deep)
    ghosts0 = np.c_[s.x[s.nf :], s.y[s.nf :]].copy()
    for _ in range(10):
        a = everything(s)
        flag, _ = s.detect(a, a)
        x0, y0 = s.x.copy(), s.y.copy()
        rep = s.shift([(a, a)])
        moved = np.hypot(s.x - x0, s.y - y0)
        assert np.all(moved[flag == 1] == 0.0)
        assert rep.max_shift_over_dx <= 0.1 * (1 + 1e-12)  # cap, up to round-off
    std1, min1 = nn_spread(s, deep)
    assert np.array_equal(np.c_[s.x[s.nf :], s.y[s.nf :]], ghosts0)
    # measured spread 0.088 -> 0.050 dx (x0.56) and minimum 0.655 -> 0.783 dx after 10 steps;
    # the bounds ask for about half of each improvement
    assert std1 < 0.7 * std0
    assert min1 > min0 + 0.08


def test_cap_holds_and_ghosts_never_move():
    s = Patch(lattice(NX, NY, DX, jitter=0.2, seed=2), floor_ghosts())
    x0, y0 = s.x.copy(), s.y.copy()
    rep = s.shift([(everything(s), everything(s))], udt=100.0 * DX)
    dr = np.hypot(s.x - x0, s.y - y0) / DX
    assert dr.max() <= 0.1 * (1 + 1e-12)  # cap, up to round-off
    assert dr.max() > 0.1 * (1 - 1e-12)  # the cap is active at this huge u_max dt
    assert rep.max_shift_over_dx == pytest.approx(dr.max(), rel=1e-12)
    assert np.all(dr[s.nf :] == 0.0)


def test_pushes_close_pair_apart():
    s = Patch(lattice(NX, NY, DX))
    i, j, _ = block_indices()
    k = int(np.flatnonzero((i == 15) & (j == 10))[0])
    right = int(np.flatnonzero((i == 16) & (j == 10))[0])
    s.x[k] += 0.3 * DX  # now 0.7 dx from its right neighbour
    x0, y0 = s.x.copy(), s.y.copy()
    s.shift([(everything(s), everything(s))])
    dxk, dyk = s.x[k] - x0[k], s.y[k] - y0[k]
    assert dxk < 0.0  # away from the close neighbour
    assert abs(dyk) < 1e-12 * DX  # mirror symmetry about the row
    assert s.x[right] - x0[right] > 0.0


def two_phase() -> tuple[Patch, np.ndarray, np.ndarray, np.ndarray]:
    """Grains (phase 1) in rows 0-9 under water (phase 0) in rows 10-19, over a ghost floor."""
    pts = lattice(NX, NY, DX, jitter=0.2, seed=3)
    _, j, _ = block_indices()
    phase = np.where(j < 10, 1, 0)
    s = Patch(pts, floor_ghosts(), phase)
    ng = len(s.x) - s.nf
    grains = np.r_[phase == 1, np.zeros(ng, bool)]
    water = np.r_[phase == 0, np.zeros(ng, bool)]
    ghost = s.kind == KIND_GHOST
    return s, grains, water, ghost


def test_two_step_classification():
    s, grains, water, ghost = two_phase()
    i, j, _ = block_indices()
    side = (i == 0) | (i == NX - 1)
    flag1, _ = s.detect(grains, grains | ghost)
    assert np.all(flag1[: s.nf][j == 9] == 1)  # slide surface, water ignored
    assert not np.any(flag1[: s.nf][(j < 9) & ~side])
    flag2, _ = s.detect(water, water | grains | ghost)
    assert not np.any(flag2[: s.nf][(j == 10) & ~side])  # water on the grains is interior
    assert np.all(flag2[: s.nf][j == NY - 1] == 1)


def test_two_step_shifting():
    s, grains, water, ghost = two_phase()
    _, j, _ = block_indices()
    steps = [(grains, grains | ghost), (water, water | grains | ghost)]
    seq = two_phase()[0]
    x0, y0 = s.x.copy(), s.y.copy()
    rep = s.shift(steps)
    moved = np.hypot(s.x - x0, s.y - y0)
    assert np.all(moved[: s.nf][j == 9] == 0.0)  # slide surface is not shifted in step 1
    assert np.all(moved[s.nf :] == 0.0)
    assert np.count_nonzero(moved[grains]) > 0 and np.count_nonzero(moved[water]) > 0
    # one call equals the steps applied one after another (later step sees earlier moves)
    seq.shift(steps[:1])
    g_after_1 = np.c_[seq.x, seq.y][grains].copy()
    seq.shift(steps[1:])
    assert np.array_equal(np.c_[seq.x, seq.y][grains], g_after_1)  # step 2 leaves grains
    assert np.array_equal(seq.x, s.x) and np.array_equal(seq.y, s.y)
    # step 1: top grain row + two side columns of rows 0-8; step 2: top water row + sides
    assert rep.n_free_surface == (NX + 2 * 9, NX + 2 * 9)
    assert 0.0 < rep.min_lambda < 0.2  # jittered corners are open on two sides


def test_literal_vicinity_variant_changes_only_vicinity():
    _, _, depth = block_indices()
    a = Patch(lattice(NX, NY, DX, jitter=0.2, seed=4))
    b = Patch(lattice(NX, NY, DX, jitter=0.2, seed=4))
    x0 = a.x.copy()
    a.shift([(everything(a), everything(a))])
    b.shift([(everything(b), everything(b))], params=ShiftingParameters(literal_vicinity=True))
    same = a.x == b.x
    # particles deeper than 2h from the surface are interior in both variants
    assert np.all(same[depth >= 5])
    assert not np.all(same[(depth >= 1) & (depth <= 3)])
    assert np.all(a.x[depth == 0] == x0[depth == 0])


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("anti_clustering", -0.1),
        ("exponent", 0.0),
        ("coefficient", float("nan")),
        ("max_shift_dx", 0.0),
        ("literal_vicinity", 1),
        ("lambda_free_surface", 0.8),
        ("lambda_interior", "0.75"),
    ],
)
def test_parameters_validated(field, value):
    with pytest.raises(ConfigError, match=field):
        dataclasses.replace(ShiftingParameters(), **{field: value})
