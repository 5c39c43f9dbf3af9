import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rodsde as rs

from .helpers import normals, random_configuration, random_rod


FRAMES = [rs.TransportFrame(), rs.LabFrame()]


def _bent_chain(key, frame):
    # The rod of test_rod.py's finite-difference test: eagerly evaluated operations are
    # compiled once per shape, and a worker that ran one reuses them here.
    rod = random_rod(7, frame=frame, base="free", intrinsic_strain=(0.1, 0.05, -0.1))
    r, theta = random_configuration(rod, key)
    return rod, r, theta


@pytest.mark.slow
@pytest.mark.parametrize("frame", FRAMES)
def test_forces_are_the_variation_at_fixed_material_frames(getkey, frame):
    # Eq. (5a): f_j = -dE/dr_j|_theta + sum_k dE/dtheta_k b_k . dn_k/dr_j, the gradient
    # at fixed theta corrected for the turn of the reference normals, both by autodiff
    # (the module computes the force another way, by carrying the frames locally);
    # m_k = -dE/dtheta_k. Agreement to rounding: rtol 1e-10 of the largest entry.
    rod, r, theta = _bent_chain(getkey(), frame)
    force, torque = rod.forces(r, theta)
    de_dr, de_dtheta = jax.grad(lambda r, th: rod.energy(r, th).total, (0, 1))(r, theta)
    b = jnp.cross(rs.tangents(r), normals(rod, r))
    dn_dr = jax.jacfwd(lambda x: normals(rod, x))(r)  # (bonds, 3, beads, 3)
    expected = -de_dr + jnp.einsum("k,ka,kajb->jb", de_dtheta, b, dn_dr)
    scale = float(jnp.max(jnp.abs(force)))
    np.testing.assert_allclose(force, expected, rtol=0, atol=1e-10 * scale)
    np.testing.assert_allclose(torque, -de_dtheta, rtol=0, atol=1e-10 * scale)
    # a bent, twisted chain: neither correction nor torque is negligible
    assert float(jnp.max(jnp.abs(expected + de_dr))) > 1e-3 * scale
    assert float(jnp.max(jnp.abs(torque))) > 1e-2 * scale


@pytest.mark.parametrize("frame", FRAMES)
def test_free_chain_has_no_net_force_or_torque(getkey, frame):
    # E is unchanged by a rigid translation and a rigid rotation (a rotation is the
    # fixed-frame variation plus a spin omega . t_k of each bond), so on a free chain
    # sum_j f_j = 0 and sum_j r_j x f_j + sum_k m_k t_k = 0, to rounding.
    rod, r, theta = _bent_chain(getkey(), frame)
    force, torque = rod.forces(r, theta)
    scale = float(jnp.max(jnp.abs(force)))
    np.testing.assert_allclose(jnp.sum(force, axis=0), 0.0, atol=1e-11 * scale)
    moment = jnp.sum(jnp.cross(r, force), axis=0)
    moment = moment + jnp.sum(torque[:, None] * rs.tangents(r), axis=0)
    np.testing.assert_allclose(moment, 0.0, atol=1e-11 * scale * rod.n_beads)


@pytest.mark.parametrize("frame", FRAMES)
def test_kinematic_twist_is_twist_rates_times_dt_to_second_order(getkey, frame):
    # kinematic_twist(r, r + h v) = h twist_rates(r, v) + O(h^2): halving h quarters the
    # remainder (ratio 4 to within the next order's share, here a few per cent).
    rod, r, _ = _bent_chain(getkey(), frame)
    v = jax.random.normal(getkey(), r.shape)
    rates = rs.twist_rates(rod.frame, r, v)
    errors = []
    for h in (1e-2, 5e-3, 2.5e-3):
        step = rs.kinematic_twist(rod.frame, r, r + h * v)
        errors.append(float(jnp.max(jnp.abs(step - h * rates))))
    assert float(jnp.max(jnp.abs(rates))) > 0.1
    assert 3.6 < errors[0] / errors[1] < 4.4, errors
    assert 3.6 < errors[1] / errors[2] < 4.4, errors


@pytest.mark.parametrize("frame", FRAMES)
def test_kinematic_twist_is_reversible_and_zero_for_a_translation(getkey, frame):
    # Parallel transport back undoes parallel transport there: the twist of the step
    # back is minus that of the step forward, to rounding (mod 2 pi).
    rod, r, _ = _bent_chain(getkey(), frame)
    r_new = r + 0.2 * jax.random.normal(getkey(), r.shape)
    forward = rs.kinematic_twist(rod.frame, r, r_new)
    back = rs.kinematic_twist(rod.frame, r_new, r)
    assert float(jnp.max(jnp.abs(forward))) > 1e-2
    residual = np.angle(np.exp(1j * np.asarray(forward + back)))
    np.testing.assert_allclose(residual, 0.0, atol=1e-13)
    # no bond turns in a translation
    moved = r + jnp.array([[0.3, -1.2, 0.7]])
    np.testing.assert_allclose(rs.kinematic_twist(rod.frame, r, moved), 0.0, atol=1e-13)
