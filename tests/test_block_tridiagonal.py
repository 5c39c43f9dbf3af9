import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rodsde._block_tridiagonal import probe_block_tridiagonal


def _banded(key, n, m):
    """A random diagonally dominant n x n matrix with nonzeros only within m of the
    diagonal: block tridiagonal in blocks of m rows."""
    a = jax.random.normal(key, (n, n))
    i, j = np.indices((n, n))
    a = jnp.where(np.abs(i - j) <= m, a, 0.0)
    return a + 2 * m * jnp.eye(n)


@pytest.mark.parametrize("n, m", [(37, 5), (40, 8), (7, 8), (9, 4)])
def test_probed_blocks_are_the_matrix_and_its_solve_is_exact(getkey, n, m):
    a = _banded(getkey(), n, m)
    blocks = probe_block_tridiagonal(lambda v: a @ v, n, m)
    np.testing.assert_array_equal(blocks.dense(), a)
    b = jax.random.normal(getkey(), (n,))
    x = jax.jit(lambda b: blocks.factor().solve(b))(b)
    np.testing.assert_allclose(a @ x, b, rtol=0, atol=1e-12 * float(jnp.max(jnp.abs(b))))
