"""Cell-sorted particles and Verlet neighbour lists with a skin (SPEC §4.1 step 0).

Particles are reordered by cell (row-major, cells of side ``2h + skin``) so that neighbours are
near in memory, then every particle gets the list of particles within ``2h + skin`` in CSR form.
The list stays valid for all RK stages and for as many steps as no two particles have closed in
by more than the skin; :meth:`NeighbourList.is_stale` tells when to rebuild.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit, prange


class Csr(NamedTuple):
    """Neighbour lists as the kernels take them: the candidates of i are
    ``index[start[i]:start[i+1]]``."""

    start: np.ndarray
    index: np.ndarray


@dataclass
class NeighbourList:
    """``index[start[i]:start[i+1]]`` are the candidates of i (j != i, within ``radius``)."""

    start: np.ndarray
    index: np.ndarray
    radius: float
    support: float
    x_built: np.ndarray
    y_built: np.ndarray

    @property
    def skin_length(self) -> float:
        """How far two particles may close in on each other before the list is stale."""
        return self.radius - self.support

    def max_drift(self, x: np.ndarray, y: np.ndarray) -> float:
        """Largest displacement of a particle since the list was built."""
        if len(x) == 0:
            return 0.0
        return float(np.sqrt(np.max((x - self.x_built) ** 2 + (y - self.y_built) ** 2)))

    def is_stale(self, x: np.ndarray, y: np.ndarray) -> bool:
        return 2.0 * self.max_drift(x, y) >= self.skin_length

    @property
    def csr(self) -> Csr:
        """The lists as a kernel bundle."""
        return Csr(self.start, self.index)


def cell_layout(
    bounds: tuple[float, float, float, float], size: float
) -> tuple[float, float, int, int]:
    """Origin and cell counts of square cells of side ``size`` covering ``bounds``."""
    xmin, xmax, ymin, ymax = bounds
    ncx = max(1, int(np.ceil((xmax - xmin) / size)))
    ncy = max(1, int(np.ceil((ymax - ymin) / size)))
    return xmin, ymin, ncx, ncy


@njit(cache=True)
def cell_index(
    x: np.ndarray, y: np.ndarray, x0: float, y0: float, size: float, ncx: int, ncy: int
) -> np.ndarray:
    """Row-major cell number of every point; points outside are clamped to the border cells."""
    n = x.shape[0]
    c = np.empty(n, dtype=np.int64)
    for i in range(n):
        ix = min(max(int(np.floor((x[i] - x0) / size)), 0), ncx - 1)
        iy = min(max(int(np.floor((y[i] - y0) / size)), 0), ncy - 1)
        c[i] = iy * ncx + ix
    return c


@njit(inline="always", cache=True)
def _row_range(cell_start: np.ndarray, cell: int, ncx: int, ncy: int, drow: int) -> tuple[int, int]:
    """Slot range of the cells (cx-1 .. cx+1) in row ``cy + drow`` (contiguous in cell order)."""
    cy = cell // ncx + drow
    if cy < 0 or cy >= ncy:
        return 0, 0
    cx = cell % ncx
    return cell_start[cy * ncx + max(cx - 1, 0)], cell_start[cy * ncx + min(cx + 1, ncx - 1) + 1]


@njit(parallel=True, cache=True)
def _candidate_bounds(
    n_owned: int, cell: np.ndarray, cell_start: np.ndarray, grid: tuple[int, int]
) -> np.ndarray:
    """The particles in the 3 x 3 cells around each owned i: an upper bound of its list."""
    ncx, ncy = grid
    bound = np.zeros(n_owned, dtype=np.int64)
    for i in prange(n_owned):
        c = 0
        for drow in range(-1, 2):
            lo, hi = _row_range(cell_start, cell[i], ncx, ncy, drow)
            c += hi - lo
        bound[i] = c
    return bound


@njit(parallel=True, cache=True)
def _scan(
    x: np.ndarray,
    y: np.ndarray,
    cell: np.ndarray,
    order: np.ndarray,
    cell_start: np.ndarray,
    grid: tuple[int, int],
    r2max: float,
    offset: np.ndarray,
    found: np.ndarray,
    count: np.ndarray,
    sought: np.ndarray,
) -> None:
    """Write the candidates of each owned i to ``found[offset[i]:]`` and their number to
    ``count[i]``: every particle for a ``sought`` i, the ``sought`` ones only for the others.
    ``grid`` is the number of cells along x and y. One pass: ``offset`` holds room for the
    :func:`_candidate_bounds`, so the distances are computed once, not once to count and again
    to fill."""
    ncx, ncy = grid
    for i in prange(count.shape[0]):
        k = offset[i]
        all_j = sought[i]
        for drow in range(-1, 2):
            lo, hi = _row_range(cell_start, cell[i], ncx, ncy, drow)
            for slot in range(lo, hi):
                j = order[slot]
                near = (x[i] - x[j]) ** 2 + (y[i] - y[j]) ** 2 < r2max
                if j != i and (all_j or sought[j]) and near:
                    found[k] = j
                    k += 1
        count[i] = k - offset[i]


@njit(parallel=True, cache=True)
def _compact(found: np.ndarray, offset: np.ndarray, start: np.ndarray, index: np.ndarray) -> None:
    """Copy each row of ``found`` (at ``offset``) to its place ``start`` in the CSR index."""
    for i in prange(start.shape[0] - 1):
        o, s = offset[i], start[i]
        for k in range(start[i + 1] - s):
            index[s + k] = found[o + k]


def sort_by_cell(
    x: np.ndarray, y: np.ndarray, bounds: tuple[float, float, float, float], size: float
) -> np.ndarray:
    """Stable order that groups particles by cell (apply it to every particle array)."""
    x0, y0, ncx, ncy = cell_layout(bounds, size)
    return np.argsort(cell_index(x, y, x0, y0, size, ncx, ncy), kind="stable")


def build_neighbour_list(
    x: np.ndarray,
    y: np.ndarray,
    bounds: tuple[float, float, float, float],
    support: float,
    skin: float,
    n_owned: int | None = None,
    sought: np.ndarray | None = None,
) -> NeighbourList:
    """Lists of the first ``n_owned`` particles (default all) within ``support (1 + skin)``.

    Every particle, including periodic images appended after the owned ones, is a candidate.
    With ``sought`` (a bool per particle: the fluid ones) the list of a particle that is not
    sought holds only the sought candidates: a ghost's pair sums (Eq. 36, a body's loads) run
    over fluid neighbours alone, and the ghost-ghost pairs were up to 94 % of a wall-bounded
    scene's ghost rows (column collapse), walked and skipped at every stage. The lists of the
    sought particles are unchanged, in the same order.
    The owned particles should be cell-sorted (:func:`sort_by_cell`) for memory locality; the
    cell traversal itself goes through a sort permutation, so correctness does not depend on it.
    """
    n_owned = len(x) if n_owned is None else n_owned
    sought = np.ones(len(x), np.bool_) if sought is None else np.ascontiguousarray(sought, np.bool_)
    radius = support * (1.0 + skin)
    x0, y0, ncx, ncy = cell_layout(bounds, radius)
    cell = cell_index(x, y, x0, y0, radius, ncx, ncy)
    order = np.argsort(cell, kind="stable")
    counts_cell = np.bincount(cell, minlength=ncx * ncy)
    cell_start = np.zeros(ncx * ncy + 1, dtype=np.int64)
    np.cumsum(counts_cell, out=cell_start[1:])
    grid, r2 = (ncx, ncy), radius**2
    bound = _candidate_bounds(n_owned, cell, cell_start, grid)
    offset = np.zeros(n_owned + 1, dtype=np.int64)
    np.cumsum(bound, out=offset[1:])
    found = np.empty(offset[-1], dtype=np.int32)
    count = np.zeros(n_owned, dtype=np.int64)
    _scan(x, y, cell, order, cell_start, grid, r2, offset, found, count, sought)
    start = np.zeros(n_owned + 1, dtype=np.int64)
    np.cumsum(count, out=start[1:])
    index = np.empty(start[-1], dtype=np.int32)
    _compact(found, offset, start, index)
    return NeighbourList(start, index, radius, support, x[:n_owned].copy(), y[:n_owned].copy())
