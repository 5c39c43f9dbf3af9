"""One set of checks for the numbers a user passes in.

Each check names the parameter and the allowed range. A concrete value is checked at
once and refused with a `ValueError`; a traced one (under `jit` or `vmap`) carries an
`equinox.error_if`, so the check still holds when the program runs. `is_number` and
`is_integer` are the host-side tests beneath them, for values that never reach JAX
(the run parameters of a sweep, spec-file entries).
"""

import math
from numbers import Real

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array


__all__ = ["positive", "nonnegative", "finite", "integer", "is_number", "is_integer"]


def is_number(value) -> bool:
    """Whether `value` is one finite real number: a Python or NumPy scalar, not a bool."""
    return (
        isinstance(value, Real) and not isinstance(value, bool | np.bool_) and math.isfinite(value)
    )


def is_integer(value, minimum: int) -> bool:
    """Whether `value` is a whole number >= `minimum` (`is_number`; 3.0 counts)."""
    return is_number(value) and float(value).is_integer() and bool(value >= minimum)


def _checked(name: str, value, shape, bad, allowed: str) -> Array:
    value = jnp.asarray(value, dtype=float)
    if shape is not None and value.shape != tuple(shape):
        raise ValueError(f"{name} must have shape {tuple(shape)}, got {value.shape}.")
    if isinstance(value, jax.core.Tracer):
        return eqx.error_if(value, jnp.any(bad(value)), f"{name} must be {allowed}.")
    if np.any(bad(np.asarray(value))):
        shown = value.item() if value.shape == () else np.asarray(value).tolist()
        raise ValueError(f"{name} must be {allowed}, got {shown!r}.")
    return value


def positive(name: str, value, shape=()) -> Array:
    """`value` as a float array, refused unless finite and > 0."""
    return _checked(name, value, shape, lambda x: ~(jnp.isfinite(x) & (x > 0)), "finite and > 0")


def nonnegative(name: str, value, shape=()) -> Array:
    """`value` as a float array, refused unless finite and >= 0."""
    return _checked(name, value, shape, lambda x: ~(jnp.isfinite(x) & (x >= 0)), "finite and >= 0")


def finite(name: str, value, shape=()) -> Array:
    """`value` as a float array, refused unless finite."""
    return _checked(name, value, shape, lambda x: ~jnp.isfinite(x), "finite")


def integer(name: str, value, minimum: int) -> int:
    """`value` as a Python int, refused unless an integer >= `minimum` (never traced:
    integers here are sizes and counts)."""
    if not is_integer(value, minimum):
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}.")
    return int(value)
