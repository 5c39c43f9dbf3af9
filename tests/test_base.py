import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rodsde as rs

from .helpers import random_configuration, random_rod


BASES = [rs.ClampedBase(), rs.AxialBase(), rs.FreeBase()]
MOBILITIES = [rs.RotnePrager(), rs.FreeDraining()]


def test_held_coordinates_and_names():
    assert rs.ClampedBase.held == (0, 1, 2, 3, 4, 5)  # beads 1, 2: x, y, z
    assert rs.AxialBase.held == (1, 2, 4, 5)  # beads 1, 2: y, z
    assert rs.FreeBase.held == ()
    for base in BASES:
        rod = random_rod(5, base=base.name)
        assert rod.base == base.name
        assert type(rod.base_condition) is type(base)
        assert rod.layout.held == base.held
    # a base condition is taken as it is, too
    assert random_rod(5, base=rs.AxialBase()).base == "axial"


@pytest.mark.parametrize("mobility", MOBILITIES)
@pytest.mark.parametrize("base", BASES)
def test_effective_mobility_and_velocities(getkey, base, mobility):
    rod = random_rod(6, base=base.name, mobility=mobility)
    r, theta = random_configuration(rod, getkey())
    held = np.asarray(base.held, dtype=int)
    meff = base.effective_mobility(mobility, r)
    np.testing.assert_allclose(meff, meff.T, atol=1e-14)
    assert float(jnp.min(jnp.linalg.eigvalsh(meff))) > -1e-12
    np.testing.assert_array_equal(np.asarray(meff)[held], 0.0)
    force = jax.random.normal(getkey(), r.shape)
    v = base.velocities(mobility, r, force)
    np.testing.assert_array_equal(np.asarray(v).ravel()[held], 0.0)
    np.testing.assert_allclose(v.ravel(), meff @ force.ravel(), rtol=1e-10, atol=1e-12)
    chol = base.noise_factor(mobility, r)
    np.testing.assert_array_equal(np.asarray(chol)[held], 0.0)
    np.testing.assert_allclose(chol @ chol.T, meff, atol=1e-12)


@pytest.mark.parametrize("base", BASES)
def test_free_draining_has_no_ito_drift(getkey, base):
    # mu = I: mu_eff is constant whatever is held
    rod = random_rod(5, base=base.name, mobility=rs.FreeDraining())
    r, _ = random_configuration(rod, getkey())
    ito = base.ito_drift(rs.FreeDraining(), r, jnp.asarray(1.0))
    np.testing.assert_allclose(ito, 0.0, atol=1e-15)


@pytest.mark.parametrize("base", [rs.ClampedBase(), rs.AxialBase()])
def test_ito_drift_scales_with_temperature(getkey, base):
    rod = random_rod(5, base=base.name)
    r, _ = random_configuration(rod, getkey())
    one = base.ito_drift(rs.RotnePrager(), r, jnp.asarray(1.0))
    two = base.ito_drift(rs.RotnePrager(), r, jnp.asarray(2.5))
    np.testing.assert_allclose(two, 2.5 * one, rtol=1e-14)
    assert float(jnp.max(jnp.abs(one))) > 1e-4
    np.testing.assert_array_equal(np.asarray(one)[np.asarray(base.held)], 0.0)
