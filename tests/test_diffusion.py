import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rodsde as rs

from .helpers import random_configuration, random_rod, schur_mobility


# Compiled once per base: cheaper than running the Jacobians op by op.
diffusion = eqx.filter_jit(rs.diffusion)
noise_to_state = eqx.filter_jit(rs.noise_to_state)
ito_drift = eqx.filter_jit(rs.ito_drift)


@pytest.mark.parametrize("base", ["clamped", "axial", "free"])
def test_covariance_is_fluctuation_dissipation(getkey, base):
    # G G^T = 2 k_BT diag(mu_eff, mu_r), with no noise on the held coordinates or the
    # driven angle; mu_eff from the numpy Schur complement.
    kt, mu_r = 2.5, 3.0
    rod = random_rod(6, base=base, temperature=kt, rotational_mobility=mu_r)
    r, theta = random_configuration(rod, getkey())
    g = np.asarray(diffusion(rod, rod.pack(r, theta)))
    assert g.shape == (rod.state_size, rod.noise_size)
    free, meff, _ = schur_mobility(r, base)
    expected = np.zeros((rod.state_size, rod.state_size))
    expected[np.ix_(free, free)] = meff
    twists = 3 * rod.n_beads + np.arange(1, rod.n_bonds)
    expected[twists, twists] = mu_r
    np.testing.assert_allclose(g @ g.T, 2 * kt * expected, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("base", ["clamped", "axial"])
def test_noise_to_state_is_diffusion_times_increment(getkey, base):
    rod = random_rod(6, base=base, temperature=1.0)
    r, theta = random_configuration(rod, getkey())
    y = rod.pack(r, theta)
    dw = jax.random.normal(getkey(), (rod.noise_size,))
    np.testing.assert_allclose(
        noise_to_state(rod, y, dw), diffusion(rod, y) @ dw, rtol=1e-12, atol=1e-12
    )


def test_zero_temperature_has_no_noise(getkey):
    rod = random_rod(6, temperature=0.0)
    y = rod.pack(*random_configuration(rod, getkey()))
    np.testing.assert_array_equal(diffusion(rod, y), 0.0)


def test_ito_drift_sits_on_the_free_positions(getkey):
    # Its values are checked against the divergence of mu_eff in test_rod.py.
    rod = random_rod(6, base="axial", temperature=2.0)
    y = rod.pack(*random_configuration(rod, getkey()))
    dr, dpsi = rod.unpack(ito_drift(rod, y))
    np.testing.assert_array_equal(dpsi, 0.0)
    np.testing.assert_array_equal(jnp.ravel(dr)[np.asarray(rod.layout.held)], 0.0)
    assert float(jnp.min(jnp.abs(jnp.ravel(dr)[rod.layout.free]))) > 0
    cold = random_rod(6, base="axial", temperature=0.0)
    np.testing.assert_array_equal(ito_drift(cold, y), 0.0)
