"""The straight, twirling rod: the torque it needs and how it translates along its axis.

Reduced units: torque k_BT, frequency mu0 k_BT / a^2, mobility (a/tau0)/(k_BT/a).
"""

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ._rod import Rod
from ._shapes import straight


__all__ = ["twirling_torque", "axial_mobility"]


def twirling_torque(rod: Rod, omega: float | None = None) -> Float[Array, ""]:
    """Torque the motor exerts on a straight rod spinning rigidly about its axis at
    `omega` (default: the rod's drive at t = 0): every bond turns at omega against its
    local rotational friction 1/mu_r, so M = N omega / mu_r (k_BT)."""
    omega = rod.drive(0.0) if omega is None else jnp.asarray(omega, dtype=float)
    return rod.n_bonds * omega / rod.rotational_mobility


def axial_mobility(rod: Rod) -> float:
    """Axial translational mobility of the straight rod, V / F ((a/tau0)/(k_BT/a)):
    the inverse of the total force that moves every bead at unit speed along x under
    the rod's translational mobility (Rotne-Prager or free draining), base unheld."""
    r, _ = rod.unpack(straight(rod))
    mu = np.asarray(rod.mobility(r))
    v = np.zeros((rod.n_beads, 3))
    v[:, 0] = 1.0
    return 1.0 / float(np.linalg.solve(mu, v.ravel()).reshape(-1, 3)[:, 0].sum())
