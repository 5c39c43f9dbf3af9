import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rodsde as rs


def _chains(n=8):
    x = jnp.arange(n, dtype=float)
    straight = jnp.stack([x, 0 * x, 0 * x], -1)
    # folded back on itself at distance 1.2 a, and an overlapping chain (bonds 0.4 a)
    half = n // 2
    folded = jnp.concatenate(
        [straight[:half], jnp.stack([x[:half][::-1], 1.2 + 0 * x[:half], 0 * x[:half]], -1)]
    )
    overlapping = 0.4 * straight + jnp.array([[0.0, 0.0, 0.0]])
    return {"straight": straight, "folded": folded, "overlapping": overlapping}


@pytest.mark.parametrize("name", ["straight", "folded", "overlapping"])
def test_rotne_prager_symmetric_positive_definite(name):
    r = _chains()[name]
    mu = rs.rotne_prager(r)
    np.testing.assert_allclose(mu, mu.T, atol=1e-15)
    assert float(jnp.min(jnp.linalg.eigvalsh(mu))) > 0


def test_rotne_prager_pair_formula():
    # Far branch, the paper's tensor: 1/(8 pi eta r)[1 + rr + a^2/(2 r^2)(1/3 - rr)]
    # with mu0 = 1/(3 pi eta a) = 1, a = 1; and continuity with the overlap branch at r = a.
    d = jnp.array([0.3, -1.1, 0.8])
    r = jnp.linalg.norm(d)
    rr = jnp.outer(d, d) / r**2
    expected = 3 / (8 * r) * (jnp.eye(3) + rr + 1 / (2 * r**2) * (jnp.eye(3) / 3 - rr))
    mu = rs.rotne_prager(jnp.stack([jnp.zeros(3), d]))
    np.testing.assert_allclose(mu[:3, 3:], expected, rtol=1e-14)
    np.testing.assert_allclose(mu[:3, :3], jnp.eye(3), rtol=1e-14)
    eps = 1e-9
    below = rs.rotne_prager(jnp.array([[0.0, 0, 0], [1 - eps, 0, 0]]))[:3, 3:]
    above = rs.rotne_prager(jnp.array([[0.0, 0, 0], [1 + eps, 0, 0]]))[:3, 3:]
    np.testing.assert_allclose(below, above, atol=1e-8)


@pytest.mark.parametrize("name", ["straight", "folded", "overlapping"])
def test_rotne_prager_gradients_finite(name):
    r = _chains()[name]
    g = jax.grad(lambda r: jnp.sum(rs.rotne_prager(r) ** 2))(r)
    assert bool(jnp.all(jnp.isfinite(g)))


@pytest.mark.parametrize("name", ["folded", "overlapping"])
def test_rotne_prager_divergence_free(name):
    # sum_j d mu_ij / d x_j = 0 in both branches (so Ito drift comes only from constraints)
    r = _chains()[name] + 0.01 * jnp.sin(jnp.arange(24.0)).reshape(8, 3)
    jac = jax.jacfwd(lambda x: rs.rotne_prager(x.reshape(-1, 3)))(r.ravel())
    np.testing.assert_allclose(jnp.einsum("ijj->i", jac), 0.0, atol=1e-12)


@pytest.mark.parametrize("mobility", [rs.RotnePrager(), rs.FreeDraining()])
@pytest.mark.parametrize("name", ["straight", "folded", "overlapping"])
@pytest.mark.parametrize("rows_per_block", [128, 3])
def test_matrix_free_apply_and_columns(getkey, mobility, name, rows_per_block, monkeypatch):
    # 3 rows per block: 8 beads in three blocks, the last one padded
    from rodsde import _mobility

    monkeypatch.setattr(_mobility, "ROWS_PER_BLOCK", rows_per_block)
    monkeypatch.setattr(_mobility, "BLOCKED_FROM", 0)
    r = _chains()[name] + 0.05 * jax.random.normal(getkey(), (8, 3))
    f = jax.random.normal(getkey(), (8, 3))
    mu = mobility(r)
    np.testing.assert_allclose(mobility.apply(r, f).ravel(), mu @ f.ravel(), rtol=1e-12)
    np.testing.assert_allclose(mobility.columns(r, (0, 1)), mu[:, :6], rtol=1e-14)
    # its derivative in the positions is that of the dense product (the drift's
    # Jacobian goes through it), finite at the self pairs
    dr = jax.random.normal(getkey(), (8, 3))
    _, d_apply = jax.jvp(lambda x: mobility.apply(x, f), (r,), (dr,))
    _, d_dense = jax.jvp(lambda x: mobility(x) @ f.ravel(), (r,), (dr,))
    np.testing.assert_allclose(d_apply.ravel(), d_dense, rtol=1e-10, atol=1e-12)
    g = jax.grad(lambda x: jnp.sum(mobility.apply(x, f) ** 2))(r)
    assert bool(jnp.all(jnp.isfinite(g)))


@pytest.mark.parametrize("mobility", [rs.RotnePrager(), rs.FreeDraining()])
def test_column_jacobian_is_derivative_of_columns(getkey, mobility):
    # d mu_(i alpha),c / d r_(i gamma) for the base columns, every bead i (zero on the
    # self blocks, which are constant)
    r = _chains()["folded"] + 0.05 * jax.random.normal(getkey(), (8, 3))
    jac = jax.jacfwd(lambda x: mobility.columns(x, (0, 1)))(r)  # (24, 6, 8, 3)
    expected = jnp.stack([jac[3 * i : 3 * i + 3, :, i, :] for i in range(8)])
    np.testing.assert_allclose(mobility.column_jacobian(r, (0, 1)), expected, atol=1e-14)
