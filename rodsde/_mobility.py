"""Translational mobility of the beads: Rotne-Prager(-Yamakawa) or free-draining.

Units: mobility in mu0 = 1 / (3 pi eta a), lengths in a (bead diameter; radius a/2).
Matrices act on flattened positions, coordinate 3 i + alpha for bead i.
"""

import abc

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import lax
from jaxtyping import Array, Float


__all__ = ["AbstractMobility", "RotnePrager", "FreeDraining", "rotne_prager", "rotne_prager_pair"]


def _rpy_scalars(dr: Float[Array, "*batch 3"]):
    """Coefficients (iso, aniso, r^) of mu = iso I + aniso r^ r^ for separations `dr`."""
    r2 = jnp.sum(dr**2, axis=-1)
    zero = r2 == 0
    # Double-where guard: no sqrt(0) for self pairs, so gradients stay finite.
    r = jnp.sqrt(jnp.where(zero, 1.0, r2))
    rhat = dr / r[..., None]
    far = (r >= 1.0) & ~zero
    r_far = jnp.where(far, r, 1.0)
    r_near = jnp.where(far | zero, 0.0, r)
    iso = jnp.where(far, 3 / (8 * r_far) * (1 + 1 / (6 * r_far**2)), 1 - 9 * r_near / 16)
    aniso = jnp.where(far, 3 / (8 * r_far) * (1 - 1 / (2 * r_far**2)), 3 * r_near / 16)
    return iso, aniso, rhat


# Above BLOCKED_FROM beads the matrix-free product runs over blocks of ROWS_PER_BLOCK
# rows: the (rows, beads) pair arrays of a block stay in cache, and the product needs
# O(N) memory (at N = 3000 on a 2-core CPU, 3-5x faster than one pass over all pairs).
# Below it, one pass: inside the Krylov loop of `LanczosNoise` XLA then computes the
# pair scalars once and keeps them across iterations, which costs (beads, beads) memory
# but makes an iteration 3-4x cheaper than recomputing them block by block.
ROWS_PER_BLOCK = 128
BLOCKED_FROM = 2048


def _rpy_rows(targets, positions, force):
    """sum_j mu(t_i - r_j) F_j for the beads at `targets` (rows, 3), with only (rows,
    beads) scalar arrays.

    mu_ij F_j = iso_ij F_j + (aniso_ij / r_ij^2) (d_ij . F_j) d_ij, d_ij = t_i - r_j; the
    separations are formed per component (exactly, also in float32), and the
    (rows, beads, 3) arrays of a pair-tensor build are never made.
    """
    d = [targets[:, None, k] - positions[None, :, k] for k in range(3)]
    r2 = d[0] ** 2 + d[1] ** 2 + d[2] ** 2
    zero = r2 == 0
    # Double-where guard as in `_rpy_scalars`: gradients stay finite at r = 0.
    r = jnp.sqrt(jnp.where(zero, 1.0, r2))
    far = (r >= 1.0) & ~zero
    r_far = jnp.where(far, r, 1.0)
    r_near = jnp.where(far | zero, 1.0, r)
    inv = 1 / r_far
    iso = jnp.where(far, 0.375 * inv * (1 + inv**2 / 6), jnp.where(zero, 1.0, 1 - 9 * r_near / 16))
    # aniso / r^2: 3/(8 r^3) (1 - 1/(2 r^2)) far, 3/(16 r) near, 0 for the self pair
    scaled = jnp.where(
        far, 0.375 * inv**3 * (1 - inv**2 / 2), jnp.where(zero, 0.0, 0.1875 / r_near)
    )
    proj = scaled * (d[0] * force[None, :, 0] + d[1] * force[None, :, 1] + d[2] * force[None, :, 2])
    return jnp.stack(
        [jnp.sum(iso * force[None, :, k] + proj * d[k], axis=1) for k in range(3)], axis=1
    )


def _rpy_apply(positions, force):
    """sum_j mu(r_i - r_j) F_j for every bead i (`ROWS_PER_BLOCK` rows at a time from
    `BLOCKED_FROM` beads)."""
    n = positions.shape[0]
    if n < BLOCKED_FROM or n <= ROWS_PER_BLOCK:
        return _rpy_rows(positions, positions, force)
    blocks = -(-n // ROWS_PER_BLOCK)
    # Padding rows repeat the last bead; their results are dropped.
    pad = jnp.broadcast_to(positions[-1], (blocks * ROWS_PER_BLOCK - n, 3))
    targets = jnp.concatenate([positions, pad]).reshape(blocks, ROWS_PER_BLOCK, 3)
    out = lax.map(lambda t: _rpy_rows(t, positions, force), targets)
    return out.reshape(-1, 3)[:n]


def rotne_prager_pair(dr: Float[Array, "3"]) -> Float[Array, "3 3"]:
    """The Rotne-Prager-Yamakawa tensor mu(r_i - r_j) of one pair (units mu0)."""
    iso, aniso, rhat = _rpy_scalars(dr)
    return iso * jnp.eye(3, dtype=dr.dtype) + aniso * jnp.outer(rhat, rhat)


def rotne_prager(positions: Float[Array, "beads 3"]) -> Float[Array, "3*beads 3*beads"]:
    """Rotne-Prager-Yamakawa mobility of spheres of diameter 1, in units mu0.

    For r >= a: mu_ij = 3/(8 r) [(1 + 1/(6 r^2)) I + (1 - 1/(2 r^2)) r^ r^], the paper's
    tensor. For overlapping beads (r < a) the Yamakawa branch
    mu_ij = (1 - 9r/16) I + (3r/16) r^ r^ keeps the matrix positive definite; at r = 0
    it is the self-mobility I. Both branches are divergence-free.
    """
    n = positions.shape[0]
    dr = positions[:, None, :] - positions[None, :, :]
    iso, aniso, rhat = _rpy_scalars(dr)
    rhat_t = jnp.moveaxis(rhat, -1, 1)  # (i, alpha, j)
    eye3 = jnp.eye(3, dtype=positions.dtype)
    blocks = (
        iso[:, None, :, None] * eye3[None, :, None, :]
        + aniso[:, None, :, None] * rhat_t[:, :, :, None] * rhat_t.transpose(0, 2, 1)[:, None]
    )
    return blocks.reshape(3 * n, 3 * n)


class AbstractMobility(eqx.Module):
    """Maps positions to the 3(N+1) x 3(N+1) translational mobility (units mu0).

    Pairwise: block (i, j) depends on r_i - r_j alone, so a column of bead b depends on
    bead i's position only through r_i and r_b.
    """

    @abc.abstractmethod
    def __call__(self, positions: Float[Array, "beads 3"]) -> Float[Array, "3*beads 3*beads"]:
        """The mobility matrix, symmetric positive definite."""

    @abc.abstractmethod
    def apply(
        self, positions: Float[Array, "beads 3"], force: Float[Array, "beads 3"]
    ) -> Float[Array, "beads 3"]:
        """Velocities mu F (a / tau0) for forces F (k_BT / a)."""

    @abc.abstractmethod
    def columns(
        self, positions: Float[Array, "beads 3"], beads: tuple[int, ...]
    ) -> Float[Array, "3*beads cols"]:
        """The columns of the mobility belonging to `beads`, `cols = 3 len(beads)`."""

    @abc.abstractmethod
    def column_jacobian(
        self, positions: Float[Array, "beads 3"], beads: tuple[int, ...]
    ) -> Float[Array, "beads 3 cols 3"]:
        """d mu_(i alpha),c / d r_(i gamma) for the columns c of `beads`, for every bead
        i, with respect to bead i's own position at fixed column bead b (units mu0 / a);
        entry `[i, alpha, c, gamma]`. Zero for i = b (the self-mobility is constant)."""


class RotnePrager(AbstractMobility):
    """Rotne-Prager-Yamakawa hydrodynamic interactions (the paper's choice)."""

    def __call__(self, positions):
        return rotne_prager(positions)

    def apply(self, positions, force):
        # Matrix-free: O(N^2) work; O(N) memory from `BLOCKED_FROM` beads.
        return _rpy_apply(positions, force)

    def columns(self, positions, beads):
        n = positions.shape[0]
        out = []
        for b in beads:
            iso, aniso, rhat = _rpy_scalars(positions - positions[b][None, :])
            eye3 = jnp.eye(3, dtype=positions.dtype)
            blk = (
                iso[:, None, None] * eye3[None, :, :]
                + aniso[:, None, None] * rhat[:, :, None] * rhat[:, None, :]
            )
            out.append(blk.reshape(3 * n, 3))
        return jnp.concatenate(out, axis=1)

    def column_jacobian(self, positions, beads):
        grad_pair = jax.vmap(jax.jacfwd(rotne_prager_pair))
        # (beads, alpha, beta, gamma) for each b; column 3 k + beta is bead beads[k].
        # At r = 0 the pair tensor is the constant I, and its derivative vanishes.
        blocks = [grad_pair(positions - positions[b][None, :]) for b in beads]
        return jnp.concatenate(blocks, axis=2)


class FreeDraining(AbstractMobility):
    """No hydrodynamic interactions: mu_ij = delta_ij mu0 I."""

    def __call__(self, positions):
        return jnp.eye(positions.size, dtype=positions.dtype)

    def apply(self, positions, force):
        return force

    def columns(self, positions, beads):
        cols = [3 * b + a for b in beads for a in range(3)]
        return jnp.eye(positions.size, dtype=positions.dtype)[:, cols]

    def column_jacobian(self, positions, beads):
        n = positions.shape[0]
        return jnp.zeros((n, 3, 3 * len(beads), 3), positions.dtype)
