import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rodsde as rs
from rodsde._block_tridiagonal import probe_block_tridiagonal
from rodsde._stiff_operator import _from_local, _to_local, solve_shifted, StiffOperator

from .helpers import random_configuration


def _bent_rod(base, key):
    rod = rs.Rod(n_bonds=13, bend_modulus=400.0, twist_modulus=800.0, drive=2.0, base=base)
    return rod, rod.pack(*random_configuration(rod, key))


@pytest.mark.parametrize("base", ["clamped", "axial", "free"])
def test_products_are_the_stiff_jacobian_and_its_free_draining_part(getkey, base):
    rod, y = _bent_rod(base, getkey())
    op = StiffOperator.at(rod, 0.3, y)
    v = jax.random.normal(getkey(), (rod.state_size,))
    jacobian = eqx.filter_jit(rs.stiff_jacobian)
    dense = jacobian(rod, 0.3, y) @ v
    scale = float(jnp.max(abs(dense)))
    np.testing.assert_allclose(eqx.filter_jit(op.mv)(v), dense, rtol=0, atol=1e-12 * scale)
    free = eqx.tree_at(lambda r: r.mobility, rod, rs.FreeDraining())
    local = jacobian(free, 0.3, y) @ v
    np.testing.assert_allclose(
        op.local_mv(v), local, rtol=0, atol=1e-12 * float(jnp.max(abs(local)))
    )


@pytest.mark.parametrize("base", ["clamped", "axial"])
def test_the_free_draining_part_is_block_tridiagonal_in_twist_differences(getkey, base):
    # what the preconditioner assumes: probing by blocks of four beads loses nothing
    rod, y = _bent_rod(base, getkey())
    op, h, n = StiffOperator.at(rod, 0.0, y), 0.01, rod.state_size

    def local(w):
        return _to_local(rod, _from_local(rod, w) - h * op.local_mv(_from_local(rod, w)))

    dense = jax.vmap(local, 1, 1)(jnp.eye(n))
    blocks = probe_block_tridiagonal(local, n, 16)
    np.testing.assert_allclose(
        blocks.dense(), dense, rtol=0, atol=1e-12 * float(jnp.max(abs(dense)))
    )
    w = jax.random.normal(getkey(), (n,))
    np.testing.assert_allclose(_from_local(rod, _to_local(rod, w)), w, rtol=0, atol=1e-12)


@pytest.mark.parametrize("h", [1e-4, 1e-2, 1.0])
def test_gmres_solves_the_shifted_system(getkey, h):
    # from steps near the explicit limit to 1e4 times beyond it
    rod, y = _bent_rod("clamped", getkey())
    op = StiffOperator.at(rod, 0.0, y)
    b = jax.random.normal(getkey(), (rod.state_size,))
    x, result, _ = eqx.filter_jit(solve_shifted)(op, h, b)
    a = jnp.eye(rod.state_size) - h * rs.stiff_jacobian(rod, 0.0, y)
    assert result == dfx.RESULTS.successful
    np.testing.assert_allclose(a @ x, b, rtol=0, atol=1e-7 * float(jnp.max(jnp.abs(b))))


def test_the_turning_frame_enters_both_products(getkey):
    # d/dy of the drift seen from a frame turning at Omega: J - Omega x_hat cross
    from rodsde._jacobian import drift_with_stiff_jacobian

    rod, y = _bent_rod("clamped", getkey())
    op = StiffOperator.at(rod, 0.3, y, frame_rotation=7.0)
    v = jax.random.normal(getkey(), (rod.state_size,))
    _, dense = jax.jvp(lambda z: drift_with_stiff_jacobian(0.3, z, rod, 7.0), (y,), (v,))
    scale = float(jnp.max(abs(dense)))
    np.testing.assert_allclose(eqx.filter_jit(op.mv)(v), dense, rtol=0, atol=1e-12 * scale)
    free = eqx.tree_at(lambda r: r.mobility, rod, rs.FreeDraining())
    _, local = jax.jvp(lambda z: drift_with_stiff_jacobian(0.3, z, free, 7.0), (y,), (v,))
    np.testing.assert_allclose(
        op.local_mv(v), local, rtol=0, atol=1e-12 * float(jnp.max(abs(local)))
    )
