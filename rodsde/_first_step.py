"""A step-size controller whose first step is a (traced) value of its own."""

import diffrax as dfx
from jaxtyping import Array, Float


__all__ = ["FirstStep"]


class FirstStep(dfx.AbstractAdaptiveStepSizeController):
    """`controller`, starting with the step `dt0` (time units of the solve).

    Passing a traced `dt0` to `diffeqsolve` makes it check the step's sign at run time,
    a host callback that keeps the program out of JAX's persistent compilation cache.
    Given here, with `diffeqsolve(dt0=None)`, the first step holds no check; it must be
    > 0, which the caller checks while it is concrete.
    """

    controller: dfx.AbstractAdaptiveStepSizeController
    dt0: Float[Array, ""]

    @property
    def rtol(self):
        return self.controller.rtol

    @property
    def atol(self):
        return self.controller.atol

    @property
    def norm(self):
        return self.controller.norm

    def wrap(self, direction):
        return FirstStep(self.controller.wrap(direction), self.dt0 * direction)

    def init(self, terms, t0, t1, y0, dt0, args, func, error_order):
        del dt0
        return self.controller.init(terms, t0, t1, y0, self.dt0, args, func, error_order)

    def adapt_step_size(
        self, t0, t1, y0, y1_candidate, args, y_error, error_order, controller_state
    ):
        return self.controller.adapt_step_size(
            t0, t1, y0, y1_candidate, args, y_error, error_order, controller_state
        )
