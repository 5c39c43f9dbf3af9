"""Block-tridiagonal matrices: read from a matrix-vector product, factorised and solved
in O(n m^2) with blocks of m rows, for the banded part of the stiff Jacobian."""

import math
from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import jax.scipy.linalg as jsl
from jaxtyping import Array, Float


__all__ = ["BlockTridiagonal", "probe_block_tridiagonal"]


class BlockTridiagonal(eqx.Module):
    """The blocks of an n x n matrix with nonzeros only within adjacent blocks of m rows
    (n padded with identity rows to `blocks * m`).

    - `lower[k]`: rows of block k, columns of block k - 1 (`lower[0]` is zero).
    - `diagonal[k]`: rows and columns of block k.
    - `upper[k]`: rows of block k, columns of block k + 1 (the last is zero).
    """

    lower: Float[Array, "blocks m m"]
    diagonal: Float[Array, "blocks m m"]
    upper: Float[Array, "blocks m m"]
    size: int = eqx.field(static=True)

    def dense(self) -> Float[Array, "n n"]:
        """The matrix, n x n (for tests and small n)."""
        nb, m, _ = self.diagonal.shape
        out = jnp.zeros((nb * m, nb * m), self.diagonal.dtype)
        for k in range(nb):
            rows = slice(k * m, (k + 1) * m)
            out = out.at[rows, rows].set(self.diagonal[k])
            if k > 0:
                out = out.at[rows, (k - 1) * m : k * m].set(self.lower[k])
            if k < nb - 1:
                out = out.at[rows, (k + 1) * m : (k + 2) * m].set(self.upper[k])
        return out[: self.size, : self.size]

    def factor(self) -> "BlockTridiagonalLU":
        """Block LU (block Thomas): S_k = D_k - L_k S_{k-1}^-1 U_{k-1}, each S_k
        factorised with partial pivoting inside the block. Stable where the matrix is
        block diagonally dominant or positive definite, as I - dt J for a decaying J is."""

        def step(previous, blocks):
            lower, diagonal, upper = blocks
            schur = diagonal - lower @ previous
            lu = jsl.lu_factor(schur)
            ahead = jsl.lu_solve(lu, upper)
            return ahead, (lu, ahead)

        m = self.diagonal.shape[1]
        zero = jnp.zeros((m, m), self.diagonal.dtype)
        _, (lu, ahead) = jax.lax.scan(step, zero, (self.lower, self.diagonal, self.upper))
        return BlockTridiagonalLU(self.lower, lu, ahead, self.size)


class BlockTridiagonalLU(eqx.Module):
    """`BlockTridiagonal.factor`: the lower blocks, the factorised S_k, and
    E_k = S_k^-1 U_k."""

    lower: Float[Array, "blocks m m"]
    lu: tuple[Float[Array, "blocks m m"], Array]
    ahead: Float[Array, "blocks m m"]
    size: int = eqx.field(static=True)

    def solve(self, b: Float[Array, " n"]) -> Float[Array, " n"]:
        """x with A x = b, in two sequential passes over the blocks."""
        nb, m, _ = self.ahead.shape
        rhs = jnp.zeros(nb * m, b.dtype).at[: self.size].set(b).reshape(nb, m)

        def forward(previous, blocks):
            lower, lu, piv, rhs = blocks
            y = jsl.lu_solve((lu, piv), rhs - lower @ previous)
            return y, y

        def backward(following, blocks):
            ahead, y = blocks
            x = y - ahead @ following
            return x, x

        lu, piv = self.lu
        _, ys = jax.lax.scan(forward, jnp.zeros(m, b.dtype), (self.lower, lu, piv, rhs))
        _, xs = jax.lax.scan(backward, jnp.zeros(m, b.dtype), (self.ahead, ys), reverse=True)
        return xs.reshape(-1)[: self.size]


def probe_block_tridiagonal(
    matvec: Callable[[Float[Array, " n"]], Float[Array, " n"]], size: int, m: int, dtype=float
) -> BlockTridiagonal:
    """The blocks of the n x n matrix that `matvec` applies, for a matrix known to be
    block tridiagonal with blocks of `m` rows: 3 m products, each with unit vectors in
    every third block, so that the columns they pick never overlap in a row."""
    nb = math.ceil(size / m)
    pad = nb * m - size

    def padded(v):
        return jnp.concatenate([matvec(v[:size]), v[size:]]) if pad else matvec(v)

    eye = jnp.eye(m, dtype=dtype)
    colour = jnp.arange(nb) % 3
    # probes[c, j] has a 1 at row j of every block k with k % 3 == c
    picked = (colour[None, :, None] == jnp.arange(3)[:, None, None]).astype(dtype)
    probes = picked[:, None, :, :] * eye[None, :, None, :]
    out = jax.vmap(jax.vmap(lambda p: padded(p.reshape(-1)).reshape(nb, m)))(probes)
    # out[c, j, row block, row] = A[row block * m + row, (column block) * m + j], where
    # the column block is the one of colour c within one block of the row block
    k = jnp.arange(nb)
    diagonal = jnp.swapaxes(out[colour, :, k, :], 1, 2)
    above = jnp.swapaxes(out[colour[(k + 1) % nb], :, k, :], 1, 2)
    below = jnp.swapaxes(out[colour[(k - 1) % nb], :, k, :], 1, 2)
    last, first = (k == nb - 1)[:, None, None], (k == 0)[:, None, None]
    return BlockTridiagonal(
        lower=jnp.where(first, 0.0, below), diagonal=diagonal, upper=jnp.where(last, 0.0, above),
        size=size,
    )  # fmt: skip
