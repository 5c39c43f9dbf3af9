import jax.numpy as jnp
import numpy as np
import pytest

import rodsde as rs

from .helpers import random_rod


def test_arc_lies_on_circle_with_clamped_first_bond():
    rod = random_rod(12)
    alpha = 1.3
    r, _ = rod.unpack(rs.arc(rod, alpha))
    np.testing.assert_allclose(r[1] - r[0], [1.0, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(jnp.linalg.norm(r[1:] - r[:-1], axis=-1), 1.0, atol=1e-14)
    t = rs.tangents(r)
    total = np.arccos(np.clip(float(jnp.dot(t[0], t[-1])), -1, 1))
    assert total == pytest.approx(alpha, rel=1e-12)
    # all beads equidistant from the circle's centre
    rho = 1 / (2 * np.sin(alpha / (2 * 11)))
    # the centre of the circle through three of the beads
    a, b, c = np.asarray(r[1]), np.asarray(r[5]), np.asarray(r[9])
    mat = np.array([b - a, c - a])[:, :2] * 2
    rhs = np.array([b @ b - a @ a, c @ c - a @ a])
    centre = np.linalg.solve(mat, rhs)
    dist = np.linalg.norm(np.asarray(r[1:])[:, :2] - centre, axis=-1)
    np.testing.assert_allclose(dist, rho, rtol=1e-10)


def test_from_configuration_validates():
    rod = random_rod(4)
    with pytest.raises(ValueError, match="positions must have shape"):
        rs.from_configuration(rod, np.zeros((3, 3)))
    with pytest.raises(ValueError, match="coincide"):
        rs.from_configuration(rod, np.zeros((5, 3)))
    with pytest.raises(ValueError, match="alpha"):
        rs.arc(rod, 4.0)
    y = rs.from_configuration(rod, np.asarray(rod.unpack(rs.straight(rod))[0]), np.ones(4))
    assert y.shape == (rod.state_size,)
