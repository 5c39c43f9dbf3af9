"""What one run is: the rod, its drive and its initial state, as a few named numbers.

One place builds a `Rod` and its initial state from them, for `rodsde run` and for every
point of a sweep (`rodsde.SweepSpec`). Reduced units: length a, energy k_BT, time
tau0 = a^2 / (mu0 k_BT).
"""

import dataclasses
import math

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from ._base import BASES
from ._memory import check_memory
from ._rod import Rod
from ._shapes import arc, straight, twirling_state
from ._units import ReducedParameters
from ._validate import is_integer, is_number


__all__ = ["RunParameters", "SHAPES", "MOBILITIES"]

SHAPES = ("arc", "straight", "twirling", "twirling_arc")
MOBILITIES = ("rotne_prager", "free_draining")


@dataclasses.dataclass(frozen=True)
class RunParameters:
    """The parameters of one run (the axes a sweep can vary).

    - `bonds`: N, an integer >= 2 (L = N a).
    - `persistence`: L_p/L = A/(a N k_BT), > 0.
    - `twist_ratio`: C/A, > 0.
    - `omega_ratio`: drive frequency omega/omega_c with omega_c of eq. (6), finite.
    - `alpha`: bending angle of the initial arc (rad), |alpha| <= pi.
    - `shape`: initial shape, `"arc"` (untwisted arc of angle `alpha`), `"straight"`,
      `"twirling"` (straight with the stationary twirling twist profile) or
      `"twirling_arc"` (the arc with that twist profile, as in Fig. 1(g)).
    - `external_force`: force on the base bead along x (k_BT/a), finite.
    - `mobility`: `"rotne_prager"` or `"free_draining"`.
    - `base`: `"clamped"`, `"axial"` or `"free"`.
    - `temperature`: k_BT of the noise in units of k_BT, >= 0 (0: deterministic, 1:
      thermal).
    - `seed`: seed of the thermal noise, an integer >= 0.
    """

    bonds: int = 30
    persistence: float = 1e3
    twist_ratio: float = 2.0
    omega_ratio: float = 1.2
    alpha: float = 0.02
    shape: str = "arc"
    external_force: float = 0.0
    mobility: str = "rotne_prager"
    base: str = "clamped"
    temperature: float = 0.0
    seed: int = 0

    def __post_init__(self):
        for field in dataclasses.fields(self):
            object.__setattr__(self, field.name, check(field.name, getattr(self, field.name)))

    def reduced(self) -> ReducedParameters:
        """The dimensionless groups (`rodsde.ReducedParameters`) of this run."""
        return ReducedParameters.from_omega_ratio(
            int(self.bonds), float(self.persistence), float(self.omega_ratio),
            twist_ratio=float(self.twist_ratio),
        )  # fmt: skip

    def rod(self) -> Rod:
        """The `Rod` of this run (refused up front if it cannot fit in memory)."""
        check_memory(int(self.bonds))
        rod = Rod.from_reduced(
            self.reduced(),
            hydrodynamics=self.mobility == "rotne_prager",
            thermal=self.temperature > 0,
            base=self.base,
            external_force=float(self.external_force),
        )
        if self.temperature not in (0, 1):
            rod = eqx.tree_at(lambda r: r.temperature, rod, jnp.asarray(float(self.temperature)))
        return rod

    def initial_state(self, rod: Rod) -> Float[Array, " state"]:
        """The initial state of `rod` for `shape` and `alpha`."""
        if self.shape == "straight":
            return straight(rod)
        if self.shape == "arc":
            return arc(rod, self.alpha)
        if self.shape == "twirling":
            return twirling_state(rod)
        return twirling_state(rod, arc(rod, self.alpha))


def _integer(minimum):
    return (lambda value: is_integer(value, minimum)), f"an integer >= {minimum}"


def _number(test, allowed):
    return (lambda value: is_number(value) and test(value)), allowed


def _choice(choices):
    return (lambda value: value in choices), f"one of {', '.join(choices)}"


# name: (check, allowed values)
RULES = {
    "bonds": _integer(2),
    "persistence": _number(lambda x: x > 0, "finite and > 0 (L_p/L)"),
    "twist_ratio": _number(lambda x: x > 0, "finite and > 0 (C/A)"),
    "omega_ratio": _number(lambda x: True, "finite (omega/omega_c)"),
    "alpha": _number(lambda x: abs(x) <= math.pi, "in [-pi, pi] (rad)"),
    "shape": _choice(SHAPES),
    "external_force": _number(lambda x: True, "finite (k_BT/a)"),
    "mobility": _choice(MOBILITIES),
    "base": _choice(BASES),
    "temperature": _number(lambda x: x >= 0, "finite and >= 0 (k_BT)"),
    "seed": _integer(0),
}


def check(name: str, value):
    """`value` of parameter `name` in its type (an integer for `bonds` and `seed`, a
    float for the numbers); refuses an unknown `name`, or a `value` outside its range,
    with a `ValueError` that names both."""
    if name not in RULES:
        raise ValueError(f"unknown parameter {name!r}; known: {', '.join(RULES)}.")
    ok, allowed = RULES[name]
    if not ok(value):
        raise ValueError(f"{name} must be {allowed}, got {value!r}.")
    kind = _TYPES[name]
    return kind(value) if kind in (int, float) else value


_TYPES = {f.name: f.type for f in dataclasses.fields(RunParameters)}
