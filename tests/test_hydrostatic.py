"""The exact weakly-compressible hydrostatic reference (docs/physics.md §5.1 numbers)."""

import math

import numpy as np
import pytest

from cases.hydrostatic import Layer, TankHydrostatics, chord_width, section_length

TANK = np.array([[0.0, 0.0], [0.6, 0.0], [0.6, 0.45], [0.0, 0.45]])
LAYERS = [Layer(2000.0, 2000.0 * 0.6 * 0.2), Layer(1000.0, 1000.0 * 0.6 * 0.2)]
PROBES = np.array([[0.3, 0.3], [0.3, 0.2], [0.3, 0.1]])


def test_consistent_column_matches_the_spec_numbers():
    # SPEC §5.1: interface 0.19902 m, surface 0.39854 m, p = 967.80 / 1952.38 / 3911.99 Pa.
    ref = TankHydrostatics(TANK, LAYERS, (0.0, -9.81), 20.0)
    assert ref.interface_levels[0] == pytest.approx(0.19902, abs=1e-5)
    assert ref.surface_level == pytest.approx(0.39854, abs=1e-5)
    np.testing.assert_allclose(ref.pressure(PROBES), [967.80, 1952.38, 3911.99], atol=0.01)


def test_incompressible_limit_gives_the_textbook_values():
    ref = TankHydrostatics(TANK, LAYERS, (0.0, -9.81), math.inf)
    np.testing.assert_allclose(ref.pressure(PROBES), [981.0, 1962.0, 3924.0], rtol=1e-12)


@pytest.mark.parametrize("gamma", [1.0, 7.0])
def test_layer_masses_and_hydrostatic_balance(gamma):
    ref = TankHydrostatics(TANK, LAYERS, (0.0, -9.81), 20.0, gamma)
    z, m = ref.mass_table()
    assert m[-1] == pytest.approx(sum(layer.mass_kg_m for layer in LAYERS), rel=1e-6)
    # bottom pressure carries the whole weight per unit width (vertical walls)
    assert ref.pressure(np.array([[0.3, 0.0]]))[0] == pytest.approx(9.81 * m[-1] / 0.6, rel=1e-6)


def test_tilted_gravity_conserves_mass_and_keeps_levels_normal_to_g():
    tank = np.array([[0.0, 0.0], [0.6, 0.0], [0.6, 0.65], [0.0, 0.65]])
    a = math.radians(30.0)
    ref = TankHydrostatics(tank, LAYERS, (9.81 * math.sin(a), -9.81 * math.cos(a)), 20.0)
    _, m = ref.mass_table()
    assert m[-1] == pytest.approx(sum(layer.mass_kg_m for layer in LAYERS), rel=1e-6)
    along = np.array([[0.1, 0.3], [0.1 + math.cos(a) * 0.1, 0.3 + math.sin(a) * 0.1]])
    p = ref.pressure(along)  # two points on one level (normal to g): same pressure
    assert p[0] == pytest.approx(p[1], rel=1e-12)


def test_chord_width_of_a_rectangle():
    assert chord_width(TANK, np.array([0.0, 1.0]), 0.2) == pytest.approx(0.6)
    assert chord_width(TANK, np.array([0.0, 1.0]), 0.5) == 0.0


def test_a_body_takes_its_section_out_of_the_width():
    # a U-shaped body (two 1 m arms) in a 3 m tank: 1 m left at arm level, 0 below the U's
    # floor, the full 3 m above it
    u_shape = np.array([[0, 0], [3, 0], [3, 2], [2, 2], [2, 1], [1, 1], [1, 2], [0, 2]], float)
    assert section_length(u_shape, np.array([0.0, 1.0]), 1.5) == pytest.approx(2.0)
    assert section_length(u_shape, np.array([0.0, 1.0]), 0.5) == pytest.approx(3.0)
    tank = np.array([[-1.0, 0.0], [4.0, 0.0], [4.0, 5.0], [-1.0, 5.0]])
    block = np.array([[1.0, 0.0], [2.0, 0.0], [2.0, 1.0], [1.0, 1.0]])
    # incompressible: 4 m^2 of water around a 1 x 1 block in a 5 m wide tank stands at 1 m
    state = TankHydrostatics(tank, [Layer(1000.0, 4000.0)], (0.0, -9.81), math.inf, solids=(block,))
    assert state.surface_level == pytest.approx(1.0, rel=1e-9)
    assert state.width(0.5) == pytest.approx(4.0) and state.width(1.5) == pytest.approx(5.0)
