import jax
import numpy as np
import pytest

import rodsde as rs

from .helpers import HELD, random_configuration, random_rod


def test_sizes():
    layout = rs.StateLayout(6)
    assert layout.n_beads == 7
    assert layout.state_size == 4 * 6 + 3  # 3 (N+1) positions, N angles
    assert layout.noise_size == 4 * 6 + 2  # no noise on the driven angle


def test_pack_unpack_round_trip(getkey):
    layout = rs.StateLayout(6)
    y = jax.random.normal(getkey(), (layout.state_size,))
    r, psi = layout.unpack(y)
    assert r.shape == (7, 3) and psi.shape == (6,)
    np.testing.assert_array_equal(r[2], y[6:9])  # bead i at 3 i + alpha
    np.testing.assert_array_equal(psi, y[21:])
    np.testing.assert_array_equal(layout.pack(r, psi), y)


@pytest.mark.parametrize("base", ["clamped", "axial", "free"])
def test_held_and_free_partition(base):
    rod = random_rod(6, base=base)
    layout = rod.layout
    assert layout == rs.StateLayout(6, tuple(HELD[base]))
    held, free = np.asarray(layout.held, int), layout.free
    assert np.intersect1d(held, free).size == 0
    np.testing.assert_array_equal(np.sort(np.r_[held, free]), np.arange(21))
    # the coordinates that move: the free positions, then psi_2 ... psi_N (not psi_1)
    np.testing.assert_array_equal(layout.free_state, np.r_[free, 22:27])
    assert layout.free_state.size == layout.state_size - held.size - 1


def test_rod_state_is_its_layout(getkey):
    rod = random_rod(6, base="axial")
    r, theta = random_configuration(rod, getkey())
    y = rod.pack(r, theta)
    np.testing.assert_array_equal(y, rod.layout.pack(r, theta))
    assert (rod.state_size, rod.noise_size) == (rod.layout.state_size, rod.layout.noise_size)
    r2, theta2 = rod.unpack(y)
    np.testing.assert_array_equal(r2, r)
    np.testing.assert_array_equal(theta2, theta)
