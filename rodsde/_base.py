"""How the base of the filament is held: clamped, sliding along the axis, or free.

A held base is a set of position coordinates c of beads 1 and 2 kept still by virtual
forces lambda, which solve (mu (F + lambda))_c = 0. On the other coordinates this gives
the effective mobility mu_eff = mu - mu_:c mu_cc^-1 mu_c: (units mu0), zero on c.
Coordinates are those of the flattened positions, 3 i + alpha for bead i.
"""

import abc
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ._mobility import AbstractMobility


__all__ = ["AbstractBase", "AbstractHeldBase", "ClampedBase", "AxialBase", "FreeBase"]

_BASE_BEADS = (0, 1)


class AbstractBase(eqx.Module):
    """A base condition: which coordinates are held, and the mobility it leaves.

    **Class variables:**

    - `name`: the name used by `Rod(base=...)` and recorded in results files.
    - `held`: flat indices of the held position coordinates (in beads 1 and 2).
    """

    name: eqx.AbstractClassVar[str]
    held: eqx.AbstractClassVar[tuple[int, ...]]

    @abc.abstractmethod
    def effective_mobility(
        self, mobility: AbstractMobility, positions: Float[Array, "beads 3"]
    ) -> Float[Array, "3*beads 3*beads"]:
        """mu_eff (units mu0), symmetric positive semi-definite, zero rows and columns
        on the held coordinates."""

    @abc.abstractmethod
    def velocities(
        self,
        mobility: AbstractMobility,
        positions: Float[Array, "beads 3"],
        force: Float[Array, "beads 3"],
    ) -> Float[Array, "beads 3"]:
        """Bead velocities mu_eff F (a / tau0) under forces F (k_BT / a)."""

    @abc.abstractmethod
    def noise_factor(
        self, mobility: AbstractMobility, positions: Float[Array, "beads 3"]
    ) -> Float[Array, "3*beads 3*beads"]:
        """Lower-triangular L with L L^T = mu_eff (units mu0^(1/2)), zero rows and
        columns on the held coordinates."""

    @abc.abstractmethod
    def ito_drift(
        self,
        mobility: AbstractMobility,
        positions: Float[Array, "beads 3"],
        temperature: Float[Array, ""],
    ) -> Float[Array, " 3*beads"]:
        """k_BT div(mu_eff) (a / tau0), summed over the free coordinates: the Ito drift
        that makes the dynamics sample the Boltzmann distribution."""


def _held_columns(mobility, positions, held):
    """Mobility columns of the held coordinates, and their square block."""
    held = np.asarray(held)
    h = mobility.columns(positions, _BASE_BEADS)[:, held]
    return h, h[held]


def _held_mobility(mobility, positions, held):
    # On the free coordinates the Schur complement mu_ff - mu_fc mu_cc^-1 mu_cf.
    held = np.asarray(held)
    mu = mobility(positions)
    h, hcc = _held_columns(mobility, positions, held)
    meff = mu - h @ jnp.linalg.solve(hcc, h.T)
    mask = jnp.ones(positions.size, mu.dtype).at[held].set(0.0)
    return meff * mask[:, None] * mask[None, :]


def _held_velocities(mobility, positions, force, held):
    held = np.asarray(held)
    v = jnp.ravel(mobility.apply(positions, force))
    h, hcc = _held_columns(mobility, positions, held)
    v = v - h @ jnp.linalg.solve(hcc, v[held])
    return v.at[held].set(0.0).reshape(positions.shape)


def _held_noise_factor(mobility, positions, held):
    held = np.asarray(held)
    meff = _held_mobility(mobility, positions, held)
    # unit diagonal on the held coordinates, so that the factorisation exists
    mask = jnp.zeros(positions.size, meff.dtype).at[held].set(1.0)
    chol = jnp.linalg.cholesky(meff + jnp.diag(mask))
    return chol * (1 - mask)[:, None]


def _held_divergence(mobility, positions, held):
    """div(mu_eff) over the free coordinates j, zero on the held ones (units mu0 / a).

    mu itself is divergence-free (Rotne-Prager and free draining both are), so only the
    coupling to the held coordinates c contributes. With H = mu_:c and W = mu_cc^-1,
    mu_eff = mu - H W H^T and div_i = -sum_{j in c} d_j H_ij - sum_j d_j (H W H^T)_ij;
    it needs the Jacobian of the O(N) columns H alone, not of the full matrix.
    """
    c = np.asarray(held)
    flat = jnp.ravel(positions)

    def columns(x):
        return mobility.columns(x.reshape(-1, 3), _BASE_BEADS)[:, c]

    h = columns(flat)
    free = jnp.ones(flat.size, flat.dtype).at[c].set(0.0)
    w = jnp.linalg.inv(h[c])
    hw = h @ w
    # d H_ia / d x_j is sparse: row i (bead >= 3) depends on its own bead and on the
    # base beads 1, 2 (coordinates 0..5); rows of the base beads on those alone.
    base = np.arange(6)
    jac_base = jax.jacfwd(lambda xb: columns(flat.at[base].set(xb)))(flat[base])
    own = mobility.column_jacobian(positions, _BASE_BEADS)[:, :, c, :]
    fb = free[base]
    # sum over held j of d_j mu_ij = -(sum over free j), mu_ij = H_ij for j in c.
    held_div = jnp.sum(jac_base[:, np.arange(c.size), c], axis=-1)
    b1 = jnp.einsum("iaj,ja,j->i", jac_base, hw[base], fb)
    # d_j W = -W (d_j H_c) W, and rows c belong to the base beads
    dw_h = jnp.einsum("ab,bdj,de,je,j->a", w, jac_base[c], w, h[base], fb)
    b2 = -h @ dw_h
    b3_sum = jnp.einsum("jbj,j->b", jac_base[base], fb)
    hw_own = hw[6:].reshape(-1, 3, c.size)
    b1 = b1.at[6:].add(jnp.einsum("ixag,iga->ix", own, hw_own).reshape(-1))
    b3_sum = b3_sum + jnp.einsum("igbg->b", own)
    b3 = hw @ b3_sum
    return (-held_div - b1 - b2 - b3) * free


class AbstractHeldBase(AbstractBase):
    """A base held by virtual forces on the coordinates `held`: the constrained mobility
    is the Schur complement on the free coordinates, and its divergence is the Ito
    drift."""

    def effective_mobility(self, mobility, positions):
        return _held_mobility(mobility, positions, self.held)

    def velocities(self, mobility, positions, force):
        return _held_velocities(mobility, positions, force, self.held)

    def noise_factor(self, mobility, positions):
        return _held_noise_factor(mobility, positions, self.held)

    def ito_drift(self, mobility, positions, temperature):
        return temperature * _held_divergence(mobility, positions, self.held)


class ClampedBase(AbstractHeldBase):
    """Beads 1 and 2 held fixed, all of x, y and z."""

    name: ClassVar[str] = "clamped"
    held: ClassVar[tuple[int, ...]] = (0, 1, 2, 3, 4, 5)


class AxialBase(AbstractHeldBase):
    """Beads 1 and 2 held on the x axis, free to slide along it (y and z held)."""

    name: ClassVar[str] = "axial"
    held: ClassVar[tuple[int, ...]] = (1, 2, 4, 5)


class FreeBase(AbstractBase):
    """Nothing held: mu_eff = mu."""

    name: ClassVar[str] = "free"
    held: ClassVar[tuple[int, ...]] = ()

    def effective_mobility(self, mobility, positions):
        return mobility(positions)

    def velocities(self, mobility, positions, force):
        return mobility.apply(positions, force)

    def noise_factor(self, mobility, positions):
        return jnp.linalg.cholesky(mobility(positions))

    def ito_drift(self, mobility, positions, temperature):
        # mu is divergence-free
        return jnp.zeros(positions.size, positions.dtype)
