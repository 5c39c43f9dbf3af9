"""Strains and elastic energy of the discrete rod, eq. (1) of the paper plus stretching.

All lengths in units of a (bond rest length), energies in k_BT, moduli A, C in k_BT a,
K in k_BT / a. Strains live on the N - 1 interior beads (between bonds i-1 and i).
"""

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from ._frames import (
    AbstractFrame,
    bond_vectors,
    curvature_binormals,
    material_frames,
)


__all__ = [
    "Strains",
    "strains",
    "bend_strains",
    "twist_density",
    "ElasticEnergy",
    "elastic_energy",
    "bend_energy",
    "twist_energy",
    "stretch_energy",
]


class Strains(eqx.Module):
    """Material strains at the interior beads, in units 1/a.

    `bend` holds (Omega_1, Omega_2) as seen from the material frame of the bond on each
    side of the vertex (shape `(vertices, 2, 2)`: vertex, side, component); `twist` is
    Omega_3 (shape `(vertices,)`); the vertices are the N - 1 interior beads.
    """

    bend: Float[Array, "vertices 2 2"]
    twist: Float[Array, " vertices"]


def bend_strains(
    t: Float[Array, "bonds 3"], d1: Float[Array, "bonds 3"], d2: Float[Array, "bonds 3"]
) -> Float[Array, "vertices 2 2"]:
    """(Omega_1, Omega_2) at each interior bead from the material frames on its two
    sides (shape: bead, side, component; units 1/a)."""
    kb = curvature_binormals(t)
    # Omega_1 = kb . d1 and Omega_2 = kb . d2 (so that kb = Omega_1 d1 + Omega_2 d2, the
    # paper's Omega_1 = -e2 . e3', Omega_2 = e1 . e3').
    sides = [
        jnp.stack([jnp.sum(kb * d1[lo:hi], -1), jnp.sum(kb * d2[lo:hi], -1)], -1)
        for lo, hi in ((0, -1), (1, None))
    ]
    return jnp.stack(sides, axis=1)


def twist_strains(
    theta: Float[Array, " bonds"],
    t: Float[Array, "bonds 3"],
    n: Float[Array, "bonds 3"],
    frame: AbstractFrame,
) -> Float[Array, " vertices"]:
    """Omega_3 = (theta_i - theta_{i-1} + reference twist) / a at the interior beads."""
    return theta[1:] - theta[:-1] + frame.reference_twist(t, n)


def strains(
    positions: Float[Array, "beads 3"],
    theta: Float[Array, " bonds"],
    frame: AbstractFrame,
) -> Strains:
    """Bend and twist strains of the chain (Omega in units 1/a, bond rest length a = 1).

    The twist is theta_i - theta_{i-1} plus the reference's own twist: unbounded in
    theta, so the twist energy has no false minima at +-pi per bond.
    """
    u = bond_vectors(positions)
    t = u / jnp.linalg.norm(u, axis=-1, keepdims=True)
    n = frame.normals(t)
    d1, d2 = material_frames(t, n, theta)
    return Strains(bend=bend_strains(t, d1, d2), twist=twist_strains(theta, t, n, frame))


def bend_energy(bend: Float[Array, "vertices 2 2"], bend_modulus, intrinsic_strain):
    """a A/2 sum over beads of |Omega - Omega^0|^2, averaged over the two sides."""
    return 0.25 * bend_modulus * jnp.sum((bend - intrinsic_strain[None, None, :2]) ** 2)


def twist_energy(twist: Float[Array, " vertices"], twist_modulus, intrinsic_strain):
    """a C/2 sum over beads of (Omega_3 - Omega^0_3)^2."""
    return 0.5 * twist_modulus * jnp.sum((twist - intrinsic_strain[2]) ** 2)


def stretch_energy(positions: Float[Array, "beads 3"], stretch_modulus):
    """K/(2a) sum over bonds of (|u| - a)^2."""
    length = jnp.linalg.norm(bond_vectors(positions), axis=-1)
    return 0.5 * stretch_modulus * jnp.sum((length - 1.0) ** 2)


def twist_density(
    positions: Float[Array, "beads 3"],
    theta: Float[Array, " bonds"],
    frame: AbstractFrame,
) -> Float[Array, " vertices"]:
    """Omega_3 at the interior beads (rad / a)."""
    return strains(positions, theta, frame).twist


class ElasticEnergy(eqx.Module):
    """Stretch, bend and twist parts of the elastic energy (k_BT)."""

    stretch: Float[Array, ""]
    bend: Float[Array, ""]
    twist: Float[Array, ""]

    @property
    def total(self) -> Float[Array, ""]:
        return self.stretch + self.bend + self.twist


def elastic_energy(
    positions: Float[Array, "beads 3"],
    theta: Float[Array, " bonds"],
    frame: AbstractFrame,
    bend_modulus: Float[Array, ""],
    twist_modulus: Float[Array, ""],
    stretch_modulus: Float[Array, ""],
    intrinsic_strain: Float[Array, "3"],
) -> ElasticEnergy:
    """E = sum_i a [A/2 |Omega_bend - Omega^0_bend|^2 + C/2 (Omega_3 - Omega^0_3)^2]
    + sum_k K/(2a) (|u_k| - a)^2.

    The bend term is averaged over the material frames on the two sides of each bead
    (as in Discrete Elastic Rods), which makes it exactly A/2 kappa^2 for an isotropic rod.
    """
    s = strains(positions, theta, frame)
    return ElasticEnergy(
        stretch=stretch_energy(positions, stretch_modulus),
        bend=bend_energy(s.bend, bend_modulus, intrinsic_strain),
        twist=twist_energy(s.twist, twist_modulus, intrinsic_strain),
    )
