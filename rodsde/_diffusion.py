"""The thermal part of the rod's Ito SDE dy = [drift + ito_drift] dt + G dW.

Fluctuation-dissipation: <dy dy^T> = 2 k_BT diag(mu_eff, mu_r) dt, with mu_eff the
mobility with the base held (units mu0) and mu_r the rotational mobility (mu0 / a^2).
The driven bond has no noise. dW has shape `(rod.noise_size,)`: one Brownian motion per
position coordinate (those of held coordinates are unused), then one per undriven twist.
"""

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ._rod import Rod


__all__ = ["diffusion", "noise_to_state", "ito_drift"]


def diffusion(rod: Rod, y: Float[Array, " state"]) -> Float[Array, "state noise"]:
    """The noise amplitude G of `rod` at the state `y`, dense.

    sqrt(2 k_BT) S on the positions, S the dense square root of mu_eff that `rod.noise`
    applies (the Cholesky factor, or mu_eff^(1/2) for `LanczosNoise`), and
    sqrt(2 k_BT mu_r) on the undriven twists, so that G G^T = 2 k_BT diag(mu_eff, mu_r).

    **Returns:** G, shape `(rod.state_size, rod.noise_size)`.
    """
    r, _ = rod.unpack(y)
    n3 = 3 * rod.n_beads
    g = jnp.zeros((rod.state_size, rod.noise_size), y.dtype)
    s = rod.noise.factor(rod.base_condition, rod.mobility, r)
    g = g.at[:n3, :n3].set(jnp.sqrt(2 * rod.temperature) * s)
    rows = n3 + np.arange(1, rod.n_bonds)
    cols = n3 + np.arange(rod.n_bonds - 1)
    return g.at[rows, cols].set(jnp.sqrt(2 * rod.temperature * rod.rotational_mobility))


def noise_to_state(
    rod: Rod, y: Float[Array, " state"], dw: Float[Array, " noise"]
) -> Float[Array, " state"]:
    """G(y) dW without materialising G (with `LanczosNoise`, without forming any dense
    matrix): the state increment of the Brownian increment `dw`."""
    r, _ = rod.unpack(y)
    n3 = 3 * rod.n_beads
    dr = rod.noise.increment(rod.base_condition, rod.mobility, r, dw[:n3])
    dr = jnp.sqrt(2 * rod.temperature) * dr
    dth = (
        jnp.zeros(rod.n_bonds, y.dtype)
        .at[1:]
        .set(jnp.sqrt(2 * rod.temperature * rod.rotational_mobility) * dw[n3:])
    )
    return jnp.concatenate([dr, dth])


def ito_drift(rod: Rod, y: Float[Array, " state"]) -> Float[Array, " state"]:
    """k_BT div(mu_eff) on the free positions (a / tau0), zero elsewhere: the Ito drift
    that makes the constrained dynamics sample the Boltzmann distribution
    (`AbstractBase.ito_drift`)."""
    r, _ = rod.unpack(y)
    div = rod.base_condition.ito_drift(rod.mobility, r, rod.temperature)
    return jnp.zeros(rod.state_size, y.dtype).at[: 3 * rod.n_beads].set(div)
