import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rodsde as rs

from .helpers import random_configuration, random_rod


@pytest.mark.parametrize("frame", [rs.TransportFrame(), rs.LabFrame()])
@pytest.mark.parametrize("base", ["clamped", "axial"])
@pytest.mark.parametrize("intrinsic_twist", [0.0, 0.3])
def test_assembled_force_jacobian_is_exact_without_intrinsic_curvature(
    frame, base, intrinsic_twist, getkey
):
    # The closed-form local forces differentiated bead by bead reproduce the Jacobian
    # of the autodiff forces of the whole chain: without intrinsic curvature nothing is
    # left out.
    strain = (0.0, 0.0, intrinsic_twist)
    rod = random_rod(n_bonds=12, base=base, frame=frame, intrinsic_strain=strain)
    r, theta = random_configuration(rod, getkey())
    y = rod.pack(r, theta - rod.drive.phase(0.0))
    assembled = rs.force_jacobian(rod, 0.0, y)
    dense = rs.force_jacobian(rod, 0.0, y, dense=True)
    scale = float(jnp.max(jnp.abs(dense)))
    assert float(jnp.max(jnp.abs(assembled - dense))) < 1e-12 * scale


def test_assembled_force_jacobian_leaves_out_only_the_curvature_terms(getkey):
    # With intrinsic curvature Omega^0 the bend energy's terms linear in Omega^0 are
    # left out: a relative error of order |Omega^0| a (here 0.22), below 0.05.
    rod = random_rod(n_bonds=12, intrinsic_strain=(0.2, -0.1, 0.0))
    r, theta = random_configuration(rod, getkey())
    y = rod.pack(r, theta)
    dense = rs.force_jacobian(rod, 0.0, y, dense=True)
    error = float(jnp.max(jnp.abs(rs.force_jacobian(rod, 0.0, y) - dense)))
    assert 1e-6 < error / float(jnp.max(jnp.abs(dense))) < 0.05


def test_stiff_jacobian_holds_the_stiff_spectrum(getkey):
    # What the cheap Jacobian leaves out, (d mu_eff / dr) F and the kinematic twist's
    # dependence on the shape, scales with the forces; in a bent, twisted rod with
    # bond lengths stretched by ~1e-3 (thermal at L_p/L = 1e3) it is slow: its
    # spectral radius (~3e-3 of the stiffest rate here) is below 1e-2 of it, and the
    # five stiffest eigenvalues agree to 0.5 %.
    params = rs.ReducedParameters.from_omega_ratio(8, 1e3, 1.2)
    rod = rs.Rod.from_reduced(params)
    r, theta = random_configuration(rod, getkey(), alpha=1.0, noise=1e-3)
    y = rod.pack(r, theta - rod.drive.phase(0.0))
    cheap = np.asarray(eqx.filter_jit(rs.stiff_jacobian)(rod, 0.0, y))
    full = np.asarray(jax.jit(jax.jacfwd(lambda z: rod.drift(0.0, z)))(y))
    radius = np.abs(np.linalg.eigvals(full)).max()
    assert np.abs(np.linalg.eigvals(full - cheap)).max() < 1e-2 * radius
    top = lambda m: np.sort(np.abs(np.linalg.eigvals(m)))[-5:]  # noqa: E731
    np.testing.assert_allclose(top(cheap), top(full), rtol=5e-3)


def test_held_coordinates_and_driven_twist_have_zero_rows(getkey):
    rod = random_rod(n_bonds=8)
    r, theta = random_configuration(rod, getkey())
    jac = eqx.filter_jit(rs.stiff_jacobian)(rod, 0.0, rod.pack(r, theta))
    held = np.r_[rod.layout.held, 3 * rod.n_beads]
    assert float(jnp.max(jnp.abs(jac[held]))) == 0.0
    assert eqx.tree_equal(jac.shape, (rod.state_size, rod.state_size))
