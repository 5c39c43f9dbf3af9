"""Scalar parameters a branch of steady states can be continued in.

Each parameter reads its value from a rod and returns a copy of the rod with a new value,
traceably (the value may be a JAX tracer), so that one compiled linearisation serves
every point of a branch.
"""

import abc
from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from ._drive import ConstantDrive
from ._rod import Rod


__all__ = [
    "AbstractParameter",
    "DriveFrequency",
    "PersistenceRatio",
    "TwistRatio",
    "ExternalForce",
    "PARAMETERS",
]


class AbstractParameter(eqx.Module):
    """A scalar parameter of a `Rod`.

    **Class variables:** `name` (as on the command line and in results files) and
    `symbol` (for figure labels).
    """

    name: ClassVar[str]
    symbol: ClassVar[str]

    @abc.abstractmethod
    def value(self, rod: Rod) -> Float[Array, ""]:
        """The parameter's value for `rod`."""

    @abc.abstractmethod
    def set(self, rod: Rod, value: Float[ArrayLike, ""]) -> Rod:
        """`rod` with the parameter set to `value` (may be traced)."""


class DriveFrequency(AbstractParameter):
    """The drive frequency omega (rad/tau0) of a `ConstantDrive`."""

    name: ClassVar[str] = "omega"
    symbol: ClassVar[str] = r"$\omega$"

    def value(self, rod):
        if not isinstance(rod.drive, ConstantDrive):
            raise ValueError("continuation in omega needs a ConstantDrive.")
        return rod.drive.omega

    def set(self, rod, value):
        return eqx.tree_at(lambda m: m.drive, rod, ConstantDrive(value))


class PersistenceRatio(AbstractParameter):
    """L_p/L = A / (N a k_BT); the twist and stretch moduli scale with A, so C/A and
    K a^2/A stay fixed."""

    name: ClassVar[str] = "persistence"
    symbol: ClassVar[str] = r"$L_p/L$"

    def value(self, rod):
        return rod.bend_modulus / rod.n_bonds

    def set(self, rod, value):
        scale = jnp.asarray(value, dtype=float) * rod.n_bonds / rod.bend_modulus
        return eqx.tree_at(
            lambda m: (m.bend_modulus, m.twist_modulus, m.stretch_modulus),
            rod,
            (rod.bend_modulus * scale, rod.twist_modulus * scale, rod.stretch_modulus * scale),
        )


class TwistRatio(AbstractParameter):
    """C/A, the twist modulus over the bend modulus."""

    name: ClassVar[str] = "twist_ratio"
    symbol: ClassVar[str] = r"$C/A$"

    def value(self, rod):
        return rod.twist_modulus / rod.bend_modulus

    def set(self, rod, value):
        twist = jnp.asarray(value, dtype=float) * rod.bend_modulus
        return eqx.tree_at(lambda m: m.twist_modulus, rod, twist)


class ExternalForce(AbstractParameter):
    """F_ext, the force on the base bead along x (k_BT/a); it acts only where the base
    can slide (`base="axial"`)."""

    name: ClassVar[str] = "external_force"
    symbol: ClassVar[str] = r"$F_\mathrm{ext}$"

    def value(self, rod):
        return rod.external_force

    def set(self, rod, value):
        return eqx.tree_at(lambda m: m.external_force, rod, jnp.asarray(value, dtype=float))


PARAMETERS = {p.name: p for p in (DriveFrequency, PersistenceRatio, TwistRatio, ExternalForce)}
