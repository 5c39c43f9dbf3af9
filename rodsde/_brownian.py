"""A Brownian path keyed on the integer step index, for fixed-step thermal runs."""

import equinox as eqx
import jax
import jax.numpy as jnp
import jax.random as jr
from diffrax import AbstractBrownianPath
from jaxtyping import Array, Float, PRNGKeyArray


__all__ = ["StepBrownianPath"]


class StepBrownianPath(AbstractBrownianPath):
    """Independent Gaussian increments, one per step of a fixed step size `dt`, drawn
    from `fold_in(key, k)` with k = round((t0 - origin) / dt) the global step index.

    The increment of a step depends only on the key and the step's index, so a run
    split into chunks (or resumed after an interruption) sees exactly the same noise
    as an uninterrupted one, and no draw is ever reused however long the run (unlike a
    path keyed on the bits of t). Only valid with a constant step size equal to `dt`.
    """

    shape: tuple[int, ...] = eqx.field(static=True)
    key: PRNGKeyArray
    dt: Float[Array, ""]
    origin: Float[Array, ""]

    def __init__(self, shape, key, dt, origin=0.0):
        self.shape = tuple(shape)
        self.key = key
        self.dt = jnp.asarray(dt, dtype=float)
        self.origin = jnp.asarray(origin, dtype=float)

    @property
    def t0(self):
        return -jnp.inf

    @property
    def t1(self):
        return jnp.inf

    @property
    def levy_area(self):
        from diffrax import BrownianIncrement

        return BrownianIncrement

    def step_index(self, t0) -> Array:
        return jnp.round((t0 - self.origin) / self.dt).astype(int)  # int32 in float32 programs

    def evaluate(self, t0, t1=None, left=True, use_levy=False) -> Float[Array, "..."]:
        del left
        if use_levy:
            raise ValueError("StepBrownianPath provides no Levy area.")
        if t1 is None:
            raise ValueError("StepBrownianPath only evaluates increments W(t1) - W(t0).")
        t0 = jax.lax.stop_gradient(t0)
        t1 = jax.lax.stop_gradient(t1)
        k = self.step_index(t0)
        if k.dtype == jnp.int64:
            key = jr.fold_in(jr.fold_in(self.key, k // 2**31), k % 2**31)
        else:  # float32 programs (jax_enable_x64 off): a 32-bit index, the same keys
            key = jr.fold_in(jr.fold_in(self.key, jnp.zeros_like(k)), k)
        return jnp.sqrt(t1 - t0) * jr.normal(key, self.shape)
