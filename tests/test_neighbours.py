"""Neighbour lists against brute force: any count, clustering, domain edges."""

import numpy as np
import pytest

from solver.neighbours import build_neighbour_list, sort_by_cell


def brute(x, y, radius):
    d2 = (x[:, None] - x[None, :]) ** 2 + (y[:, None] - y[None, :]) ** 2
    np.fill_diagonal(d2, np.inf)
    return [set(np.flatnonzero(row < radius * radius)) for row in d2]


def check(x, y, bounds, support=0.04, skin=0.1):
    order = sort_by_cell(x, y, bounds, support * (1 + skin))
    x, y = x[order], y[order]
    nl = build_neighbour_list(x, y, bounds, support, skin)
    expected = brute(x, y, support * (1 + skin))
    for i in range(len(x)):
        got = set(nl.index[nl.start[i] : nl.start[i + 1]].tolist())
        assert got == expected[i], f"particle {i}"
    return nl


@pytest.mark.parametrize("n", [0, 1, 2, 57, 800])
def test_random_particles(n):
    rng = np.random.default_rng(n)
    x, y = rng.uniform(0, 1, n), rng.uniform(0, 0.5, n)
    check(x, y, (0.0, 1.0, 0.0, 0.5))


def test_clustered_and_coincident_particles():
    rng = np.random.default_rng(3)
    x = np.r_[rng.normal(0.5, 0.003, 300), np.full(20, 0.2)]
    y = np.r_[rng.normal(0.25, 0.003, 300), np.full(20, 0.1)]
    nl = check(x, y, (0.0, 1.0, 0.0, 0.5))
    assert nl.start[-1] > 300 * 250  # the cluster really is dense


def test_particles_on_and_beyond_domain_edges_are_clamped_not_lost():
    x = np.array([0.0, 1.0, -0.3, 1.2, 0.5, 0.999999])
    y = np.array([0.0, 0.5, 0.2, 0.6, -0.1, 0.5])
    check(x, y, (0.0, 1.0, 0.0, 0.5))


def test_staleness_follows_the_skin():
    x, y = np.array([0.1, 0.12]), np.array([0.1, 0.1])
    nl = build_neighbour_list(x, y, (0, 1, 0, 1), 0.04, 0.1)
    assert not nl.is_stale(x + 0.0019, y)
    assert nl.is_stale(x + np.array([0.0021, 0.0]), y)


def test_rows_of_particles_not_sought_hold_only_the_sought_candidates():
    # ghosts (not sought) need their fluid neighbours only; the fluid rows must not change
    rng = np.random.default_rng(11)
    bounds = (0.0, 1.0, 0.0, 0.5)
    x, y = rng.uniform(0, 1, 600), rng.uniform(0, 0.5, 600)
    order = sort_by_cell(x, y, bounds, 0.044)
    x, y = x[order], y[order]
    sought = rng.uniform(size=600) < 0.4
    full = build_neighbour_list(x, y, bounds, 0.04, 0.1)
    part = build_neighbour_list(x, y, bounds, 0.04, 0.1, sought=sought)
    for i in range(600):
        row = full.index[full.start[i] : full.start[i + 1]]
        expected = row if sought[i] else row[sought[row]]
        np.testing.assert_array_equal(part.index[part.start[i] : part.start[i + 1]], expected)
    assert part.start[-1] < full.start[-1]
