"""Initial configurations: straight, circular arc of bending angle alpha, the stationary
twirling state, or user-supplied positions and twists. Lengths in units of a; the rod
leaves the base along +x; theta is in the rod's reference frame."""

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from ._rod import Rod


__all__ = ["straight", "arc", "twirling_profile", "twirling_state", "from_configuration"]


def straight(rod: Rod) -> Float[Array, " state"]:
    """Straight, untwisted rod along +x with unit bonds, base bead at the origin."""
    x = np.arange(rod.n_beads, dtype=float)
    r = np.stack([x, np.zeros_like(x), np.zeros_like(x)], axis=-1)
    return rod.pack(jnp.asarray(r), jnp.zeros(rod.n_bonds))


def arc(rod: Rod, alpha: float, azimuth: float = 0.0) -> Float[Array, " state"]:
    """Circular arc of total bending angle `alpha` (rad), as in the inset of Fig. 1(g).

    The first bond lies along +x (so it satisfies the clamp); each of the N - 1 interior
    beads turns the tangent by alpha / (N - 1), so the beads lie on a circle of radius
    1 / (2 sin(alpha / (2 (N - 1)))). The arc bends towards the direction
    (0, cos(azimuth), sin(azimuth)).
    """
    alpha = float(alpha)
    if not np.isfinite(alpha) or abs(alpha) > np.pi:
        raise ValueError(f"alpha (bending angle) must be in [-pi, pi] rad, got {alpha!r}.")
    n = rod.n_bonds
    phi = alpha * np.arange(n) / (n - 1)
    bonds = np.stack(
        [np.cos(phi), np.sin(phi) * np.cos(azimuth), np.sin(phi) * np.sin(azimuth)], -1
    )
    r = np.concatenate([np.zeros((1, 3)), np.cumsum(bonds, axis=0)])
    return rod.pack(jnp.asarray(r), jnp.zeros(n))


def twirling_profile(rod: Rod, omega: float | None = None) -> Float[Array, " bonds"]:
    """Twist angles of the stationary twirling state of a straight rod, theta_1 = 0.

    Every bond spins at omega, so the torque transmitted across bead i balances the
    rotational drag of the bonds beyond it: C (theta_i - theta_{i-1}) / a =
    -(N - i + 1) omega / mu_r, the discrete form of Omega_3 = omega (s - L) / (mu_r C).
    """
    if omega is None:
        omega = rod.drive(0.0)
    n = rod.n_bonds
    beyond = jnp.arange(n - 1, 0, -1, dtype=float)  # bonds beyond each interior bead
    steps = -beyond * omega / (rod.rotational_mobility * rod.twist_modulus)
    steps = steps + rod.intrinsic_strain[2]
    return jnp.concatenate([jnp.zeros(1), jnp.cumsum(steps)])


def twirling_state(rod: Rod, shape: Float[Array, " state"] | None = None, omega=None):
    """`shape` (straight by default) with the stationary twirling twist profile."""
    y = straight(rod) if shape is None else shape
    r, _ = rod.unpack(y)
    return rod.pack(r, twirling_profile(rod, omega))


def from_configuration(
    rod: Rod,
    positions: Float[ArrayLike, "beads 3"],
    theta: Float[ArrayLike, " bonds"] | None = None,
) -> Float[Array, " state"]:
    """State vector from user positions (N+1, 3) and twist angles (N,) (default zero)."""
    positions = np.asarray(positions, dtype=float)
    if positions.shape != (rod.n_beads, 3):
        raise ValueError(f"positions must have shape ({rod.n_beads}, 3), got {positions.shape}.")
    theta = np.zeros(rod.n_bonds) if theta is None else np.asarray(theta, dtype=float)
    if theta.shape != (rod.n_bonds,):
        raise ValueError(f"theta must have shape ({rod.n_bonds},), got {theta.shape}.")
    if not (np.all(np.isfinite(positions)) and np.all(np.isfinite(theta))):
        raise ValueError("positions and theta must be finite.")
    lengths = np.linalg.norm(np.diff(positions, axis=0), axis=-1)
    if np.any(lengths < 1e-6):
        raise ValueError("positions: consecutive beads must not coincide.")
    return rod.pack(jnp.asarray(positions), jnp.asarray(theta))
