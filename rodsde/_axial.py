"""Rotations of a state about the drive axis (x), and the rotation that best relates two
states. The dynamics of a rod without intrinsic curvature, in the transported frame, is
invariant under them (energy, Rotne-Prager mobility, clamp and twist kinematics)."""

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from ._rod import Rod


__all__ = ["turn_about_axis", "axial_rotation"]


def turn_about_axis(
    rod: Rod, y: Float[Array, " state"], angle: Float[ArrayLike, ""]
) -> Float[Array, " state"]:
    """`y` (a state, or an increment of one) with every bead's vector turned by `angle`
    (rad) about x; the twist entries are unchanged."""
    n3 = 3 * rod.n_beads
    r = y[:n3].reshape(rod.n_beads, 3)
    c, s = jnp.cos(angle), jnp.sin(angle)
    r = jnp.stack([r[:, 0], c * r[:, 1] - s * r[:, 2], s * r[:, 1] + c * r[:, 2]], axis=-1)
    return y.at[:n3].set(r.reshape(n3))


def axial_rotation(
    rod: Rod, y_from: Float[Array, " state"], y_to: Float[Array, " state"]
) -> Float[Array, ""]:
    """The angle (rad, in (-pi, pi]) of the rotation about x that carries the beads of
    `y_from` closest to those of `y_to` (least squares over the beads' y, z); 0 when
    every bead is on the axis."""
    n3 = 3 * rod.n_beads
    a = y_from[:n3].reshape(rod.n_beads, 3)[:, 1:]
    b = y_to[:n3].reshape(rod.n_beads, 3)[:, 1:]
    cross = jnp.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])
    dot = jnp.sum(a * b)
    return jnp.arctan2(cross, dot)
