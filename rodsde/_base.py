"""How the base of the filament is held: clamped, sliding along the axis, or free.

A held base is a set of position coordinates c of beads 1 and 2 kept still by virtual
forces lambda, which solve (mu (F + lambda))_c = 0. On the other coordinates this gives
the effective mobility mu_eff = mu - mu_:c mu_cc^-1 mu_c: (units mu0), zero on c.
Coordinates are those of the flattened positions, 3 i + alpha for bead i.
"""

import abc
from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jax import lax
from jaxtyping import Array, Float

from ._mobility import AbstractMobility


__all__ = [
    "AbstractBase",
    "AbstractHeldBase",
    "ClampedBase",
    "AxialBase",
    "FreeBase",
    "BASES",
    "base_condition",
]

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
    # With the held coordinates ordered first, the trailing block L_ff of the Cholesky
    # factor of the full mobility satisfies L_ff L_ff^T = mu_ff - mu_fc mu_cc^-1 mu_cf:
    # one factorisation, no separate Schur complement.
    held = np.asarray(held)
    size = positions.size
    free = np.setdiff1d(np.arange(size), held)
    order = np.concatenate([held, free])
    mu = mobility(positions)
    permuted = not np.array_equal(order, np.arange(size))
    if permuted:
        mu = mu[order][:, order]
    chol = lax.linalg.cholesky(mu, symmetrize_input=False)
    chol = jnp.zeros_like(chol).at[held.size :, held.size :].set(chol[held.size :, held.size :])
    if permuted:
        back = np.argsort(order)
        chol = chol[back][:, back]
    return chol


def _held_divergence(mobility, positions, held):
    """div(mu_eff) over the free coordinates j, zero on the held ones (units mu0 / a).

    mu itself is divergence-free (Rotne-Prager and free draining both are), so only the
    coupling to the held coordinates c contributes. With H = mu_:c and W = mu_cc^-1,
    mu_eff = mu - H W H^T and div_i = -sum_{j in c} d_j H_ij - sum_j d_j (H W H^T)_ij.
    H_(i alpha),a is the pair tensor mu(r_i - r_b) of bead i and the base bead b of
    column a, so d H / d r_i = G (`column_jacobian`) and d H / d r_b = -G: the O(N)
    pair Jacobians G are all it needs.
    """
    c = np.asarray(held)
    bead, comp = c // 3, c % 3  # base bead and component of each held column
    n = positions.shape[0]
    free = jnp.ones(positions.size, positions.dtype).at[c].set(0.0).reshape(n, 3)
    h = mobility.columns(positions, _BASE_BEADS)[:, c]  # (3 * beads, held)
    g = mobility.column_jacobian(positions, _BASE_BEADS)[:, :, c, :]  # (beads, 3, held, 3)
    w = jnp.linalg.inv(h[c])
    q = (h @ w).reshape(n, 3, c.size)
    cols = np.arange(c.size)
    # -sum over held j of d_j H_ij: minus the derivative in the column bead's own
    # coordinate, i.e. +G.
    div = jnp.sum(g[:, :, cols, comp], axis=-1)
    # sum over free j of (d_j H_ia) (H W)_ja: j in bead i, and j in the column's bead.
    div -= jnp.einsum("ixag,ig,iga->ix", g, free, q)
    div += jnp.einsum("ixag,ag,aga->ix", g, free[bead], q[bead])
    # sum over free j of H_ia (d_j W)_ab H_jb, with d_j W = -W (d_j mu_cc) W; mu_cc
    # couples base beads only, so j runs over their free coordinates.
    g_cc = g[bead, comp]  # (held d, held e, 3): d mu_cc,de / d r_(bead d)
    dmu_q = jnp.einsum("deg,dg,dge->d", g_cc, free[bead], q[bead]) - jnp.einsum(
        "deg,eg,ege->d", g_cc, free[bead], q[bead]
    )
    div += (h @ (w @ dmu_q)).reshape(n, 3)
    # sum over free j of (H W)_ia d_j H_ja
    s = jnp.einsum("kgag,kg->a", g, free)
    div -= (q @ s).reshape(n, 3)
    return jnp.ravel(div * free)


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


_BASES = {base.name: base for base in (ClampedBase, AxialBase, FreeBase)}
BASES = tuple(_BASES)


def base_condition(base: str | AbstractBase) -> AbstractBase:
    """The base condition named `base` (one of `BASES`), or `base` itself."""
    if isinstance(base, AbstractBase):
        return base
    if base not in _BASES:
        raise ValueError(f"base must be one of {BASES}, got {base!r}.")
    return _BASES[base]()
