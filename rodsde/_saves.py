"""A wrapped solver that saves the solution at given times from inside its own state.

Diffrax's `SaveAt(ts=...)` checks the save times at run time (they must be increasing and
inside [t0, t1]); under `jit` those checks are host callbacks, and JAX does not store a
program holding host callbacks in its persistent compilation cache. Saving from the
solver state instead leaves the program without callbacks, so a second run loads it.
"""

from collections.abc import Callable

import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float, Int


__all__ = ["TimedSaves", "SavedTimes"]


def wrap_angle(angle):
    """`angle` wrapped into [-pi, pi)."""
    return jnp.mod(angle + jnp.pi, 2 * jnp.pi) - jnp.pi


class SavedTimes(eqx.Module):
    """What `TimedSaves` has saved so far, carried as (part of) the solver state.

    - `index`: the next save time to fill.
    - `ys`: states at the save times, shape `(times, state)`; `inf` where not reached.
    - `angle`: the unwrapped angle at the save times, shape `(times,)`; `inf` where not
      reached.
    - `unwrapped`: the angle at the start of the current step, accumulated step by step.
    """

    index: Int[Array, ""]
    ys: Float[Array, "times state"]
    angle: Float[Array, " times"]
    unwrapped: Float[Array, ""]


class TimedSaves(dfx.AbstractWrappedSolver):
    """`solver`, saving the solution at `ts` by its dense output, and the angle
    `angle(y)` accumulated over every accepted step (so it loses no multiple of 2 pi
    however far apart the saves are).

    The save times must be increasing and inside the solve's [t0, t1]; the caller checks
    them while they are concrete. A rejected step leaves no trace: Diffrax restores the
    solver state of a rejected step. Read the saves from `SaveAt(solver_state=True)`:
    `sol.solver_state[1]` is a `SavedTimes`.
    """

    solver: dfx.AbstractSolver
    ts: Float[Array, " times"]
    angle: Callable[[Float[Array, " state"]], Float[Array, ""]]

    @property
    def term_structure(self):
        return self.solver.term_structure

    @property
    def interpolation_cls(self):  # pyright: ignore
        return self.solver.interpolation_cls

    @property
    def root_finder(self):
        # Read by `diffeqsolve` to give an implicit solver the controller's tolerances.
        return self.solver.root_finder

    def order(self, terms):
        return self.solver.order(terms)

    def strong_order(self, terms):
        return self.solver.strong_order(terms)

    def init(self, terms, t0, t1, y0, args):
        inner = self.solver.init(terms, t0, t1, y0, args)
        a0 = self.angle(y0)
        n = self.ts.shape[0]
        saved = SavedTimes(
            index=jnp.array(0),
            ys=jnp.full((n,) + y0.shape, jnp.inf, dtype=y0.dtype),
            angle=jnp.full((n,), jnp.inf, dtype=a0.dtype),
            unwrapped=a0,
        )
        return inner, saved

    def step(self, terms, t0, t1, y0, args, solver_state, made_jump):
        inner, saved = solver_state
        y1, y_error, dense_info, inner, result = self.solver.step(
            terms, t0, t1, y0, args, inner, made_jump
        )
        interpolation = self.solver.interpolation_cls(t0=t0, t1=t1, **dense_info)
        n = self.ts.shape[0]

        start = self.angle(y0)

        def unwrap(y):
            return saved.unwrapped + wrap_angle(self.angle(y) - start)

        def cond(carry):
            index, _, _ = carry
            return (index < n) & (self.ts[jnp.minimum(index, n - 1)] <= t1)

        def body(carry):
            index, ys, angle = carry
            y = interpolation.evaluate(self.ts[index])
            return index + 1, ys.at[index].set(y), angle.at[index].set(unwrap(y))

        index, ys, angle = jax.lax.while_loop(cond, body, (saved.index, saved.ys, saved.angle))
        saved = SavedTimes(index, ys, angle, unwrap(y1))
        return y1, y_error, dense_info, (inner, saved), result

    def func(self, terms, t0, y0, args):
        return self.solver.func(terms, t0, y0, args)
