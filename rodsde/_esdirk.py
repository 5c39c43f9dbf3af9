"""Kvaerno5 with one Jacobian and one factorisation per step.

Diffrax's `Kvaerno5` solves each implicit stage with an Optimistix root finder in
f-space. With Newton (a Jacobian and an LU at every iteration) a step of the N = 30 rod
costs about twelve Jacobians; with `VeryChord` (one per step) the convergence test, made
on the stage's vector field, meets the drift's round-off, which does not shrink with the
step, and the steps collapse in bent states. This solver keeps the tableau and its error
estimate, and solves the stages by a chord iteration in y-space, whose increments are
measured against the step's own error scale. With `linear_solver="gmres"` the chord
matrix is never formed: each iteration solves with it by preconditioned GMRES on the
term's matrix-free stiff Jacobian (`rodsde._stiff_operator`).
"""

from collections.abc import Callable
from typing import ClassVar

import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
import jax.scipy.linalg as jsl
import numpy as np
from jaxtyping import ArrayLike, Float

from ._solvers import _unwrap, check_linear_solver
from ._stiff_operator import shifted_preconditioner, solve_shifted
from ._terms import AbstractStiffTerm
from ._validate import is_integer, is_number


__all__ = ["ChordKvaerno5"]


_MAX_REFRESHES = 2
_KEEP_BELOW = 0.2


def _rms(x):
    return jnp.sqrt(jnp.mean(x**2))


class ChordKvaerno5(dfx.AbstractAdaptiveSolver):
    """Kvaerno's L-stable, stiffly accurate ESDIRK method of order 5 (embedded order 4,
    Diffrax's `Kvaerno5.tableau`), with its six implicit stages solved by a chord
    iteration on one Jacobian per step.

    At each step the Jacobian `J` of the vector field is taken at `y0` (one JVP of
    `terms.vf` per coordinate, so a term with a custom JVP rule, like the rod's drift
    with its cheap stiff Jacobian, sets the cost), and `I - gamma dt J` is factorised:
    every stage shares the diagonal `gamma`. Stage `i` solves
    `z = y_partial + gamma dt f(t_i, z)` from the tableau's predictor by
    `z <- z - (I - gamma dt J)^-1 (z - y_partial - gamma dt f(t_i, z))`, and takes
    `dt f_i = (z - y_partial) / gamma`, so that stage value and stage slope agree.

    Convergence is measured in y-space against the step's error scale
    `atol + rtol |y0|` (RMS over the state): with `theta` the ratio of two successive
    increments, a stage has converged when `theta / (1 - theta) |increment| <= kappa`
    (Hairer & Wanner, Solving ODEs II, IV.8), never on its first iteration (whose
    increment alone says nothing of the error left). Where an iteration contracts more
    slowly than `refresh_above`, `J` is taken again at the current iterate and kept for
    the later stages, at most twice per stage. With `keep_jacobian`, a step whose stages
    all contracted faster than 0.2 without taking `J` again hands its `J` (rescaled to the
    new step size) to the next step, which then only refactorises. A stage that still
    diverges, or has not converged in `max_iterations`, fails the step: its error is
    infinite, so the step-size controller rejects it and tries a shorter one. (Under
    `vmap` the refresh becomes a select that factorises at every iteration; the package
    solves deterministic runs one rod at a time.)

    **Arguments:**

    - `rtol`, `atol`: the step's tolerances (set them to the controller's).
    - `kappa`: the stage tolerance, as a fraction of the error scale, in (0, 1).
    - `max_iterations`: chord iterations per stage, at least 1.
    - `refresh_above`: the contraction rate above which `J` is taken again.
    - `keep_jacobian`: whether a step that converged fast keeps `J` for the next.
    - `linear_solver`: `"lu"` (the dense `I - gamma dt J`, factorised), or `"gmres"`:
      `J` is the term's matrix-free `stiff_operator` (the term must be an
      `AbstractStiffTerm`, as the zero-temperature drift of `solve_deterministic` is),
      and each iteration solves with `I - gamma dt J` by GMRES preconditioned with its
      banded free-draining part, to `gmres_rtol` times the residual's largest
      component (or to 1e-3 `kappa` times the error scale, where that is larger); a
      solve that does not converge fails the step. O(N^2) work and O(N)
      memory per product instead of the O(N^3) dense factorisation: for long rods.
    - `gmres_rtol`: that tolerance, in (0, 1). The chord iteration is inexact anyway
      and measures its own convergence, so a loose one suffices: in one step of the
      N = 100 arc the error estimate agreed with the LU's to 1e-13 relative at 1e-4
      and to 2e-12 at 1e-2 (a run is tested against the LU's steps at 1e-4).
    """

    rtol: Float[ArrayLike, ""] = 1e-6
    atol: Float[ArrayLike, ""] = 1e-6
    kappa: float = eqx.field(static=True, default=5e-2)
    max_iterations: int = eqx.field(static=True, default=30)
    refresh_above: float = eqx.field(static=True, default=0.5)
    keep_jacobian: bool = eqx.field(static=True, default=True)
    linear_solver: str = eqx.field(static=True, default="lu")
    gmres_rtol: float = eqx.field(static=True, default=1e-4)

    tableau: ClassVar[dfx.ButcherTableau] = dfx.Kvaerno5.tableau
    term_structure: ClassVar = dfx.AbstractTerm
    interpolation_cls: ClassVar[Callable[..., dfx.ThirdOrderHermitePolynomialInterpolation]] = (
        dfx.ThirdOrderHermitePolynomialInterpolation.from_k
    )

    def __check_init__(self):
        for name in ("rtol", "atol"):
            value = getattr(self, name)
            # A traced tolerance is checked by its caller: an `error_if` here would put a
            # host callback in every solve.
            if not isinstance(value, jax.core.Tracer):
                value = np.asarray(value)
                if value.shape != () or not (np.isfinite(value) and value > 0):
                    raise ValueError(f"{name} must be a finite scalar > 0, got {value!r}.")
        if not (is_number(self.kappa) and 0 < self.kappa < 1):
            raise ValueError(f"kappa must be a number in (0, 1), got {self.kappa!r}.")
        if not (is_number(self.refresh_above) and 0 < self.refresh_above < 1):
            raise ValueError(
                f"refresh_above must be a number in (0, 1), got {self.refresh_above!r}."
            )
        if not isinstance(self.keep_jacobian, bool):
            raise ValueError(f"keep_jacobian must be True or False, got {self.keep_jacobian!r}.")
        check_linear_solver(self.linear_solver, self.gmres_rtol)
        if not is_integer(self.max_iterations, 1):
            raise ValueError(
                f"max_iterations must be an integer >= 1, got {self.max_iterations!r}."
            )

    def order(self, terms):
        return 5

    def error_order(self, terms):
        return 5

    def init(self, terms, t0, t1, y0, args):
        # (dt J of the last step, or its operator; that step; whether the next may keep it)
        if self.linear_solver == "gmres":
            kept, _ = eqx.partition(_stiff_term(terms).stiff_operator(t0, y0, args), eqx.is_array)
        else:
            kept = jnp.zeros((y0.size, y0.size), y0.dtype)
        return kept, jnp.asarray(t1 - t0), jnp.array(False)

    def func(self, terms, t0, y0, args):
        return terms.vf(t0, y0, args)

    def step(self, terms, t0, t1, y0, args, solver_state, made_jump):
        if y0.ndim != 1:
            raise ValueError(f"ChordKvaerno5 needs a 1-D state, got shape {y0.shape}.")
        tableau = self.tableau
        control = terms.contr(t0, t1)
        dt = t1 - t0
        gamma = float(tableau.a_diagonal[1])
        n_stages = len(tableau.a_diagonal)
        # The tableau as square arrays, so that one compiled stage serves them all.
        lower, predictor = np.zeros((2, n_stages, n_stages))
        for i in range(1, n_stages):
            lower[i, :i] = tableau.a_lower[i - 1]
            predictor[i, :i] = tableau.a_predictor[i - 1]
        times = t0 + jnp.concatenate([jnp.zeros(1), jnp.asarray(tableau.c)]) * dt
        eye = jnp.eye(y0.size, dtype=y0.dtype)

        def k_of(t, y):
            return terms.vf_prod(t, y, args, control)

        def jacobian(t, y):
            # dt J, dense: one JVP per coordinate of the linearisation
            _, jvp = jax.linearize(lambda z: k_of(t, z), y)
            return jax.vmap(jvp, in_axes=1, out_axes=1)(eye)

        def factor(dt_jac):
            return dt_jac, jsl.lu_factor(eye - gamma * dt_jac)

        kept, kept_dt, keep = solver_state
        if self.linear_solver == "gmres":
            term = _stiff_term(terms)
            _, static = eqx.partition(term.stiff_operator(t0, y0, args), eqx.is_array)

            def with_preconditioner(op):
                # only the operator's arrays are carried; every iteration shares the
                # factorised banded part
                return op, shifted_preconditioner(eqx.combine(op, static), gamma * control)

            def operator(t, y):
                return eqx.partition(term.stiff_operator(t, y, args), eqx.is_array)[0]

            def take(t, y):
                return with_preconditioner(operator(t, y))

            def solve(factors, r):
                op, preconditioner = factors
                # no residual need be smaller than round-off of the stage's own tolerance
                floor = 1e-3 * self.kappa * jnp.min(scale)
                x, result, _ = solve_shifted(
                    eqx.combine(op, static), gamma * control, r, rtol=self.gmres_rtol,
                    atol=floor, preconditioner=preconditioner,
                )  # fmt: skip
                return x, result == dfx.RESULTS.successful

            first = with_preconditioner(jax.lax.cond(keep, lambda: kept, lambda: operator(t0, y0)))
        else:

            def take(t, y):
                return factor(jacobian(t, y))

            def solve(factors, r):
                return jsl.lu_solve(factors[1], r), jnp.array(True)

            # A Jacobian kept from the last step is rescaled to this step.
            first = factor(
                jax.lax.cond(keep, lambda: kept * (dt / kept_dt), lambda: jacobian(t0, y0))
            )

        scale = self.atol + self.rtol * jnp.abs(y0)

        def stage(i, carry):
            ks, factors, ok, fastest = carry
            ti = times[i]
            partial = y0 + jnp.asarray(lower)[i] @ ks
            z0 = partial + gamma * jnp.asarray(predictor)[i] @ ks

            def cond(inner):
                *_, m, done, failed = inner
                return ~done & ~failed & (m < self.max_iterations)

            def body(inner):
                z, factors, previous, _, refreshes, m, _, _ = inner
                delta, solved = solve(factors, z - partial - gamma * k_of(ti, z))
                size = _rms(delta / scale)
                # the first iteration after a factorisation has no rate of its own yet
                first = previous == jnp.inf
                rate = jnp.where(first, 0.0, size / jnp.maximum(previous, 1e-300))
                z = z - delta
                tiny = size <= 1e-12
                done = tiny | (~first & (rate < 1) & (rate / (1 - rate) * size <= self.kappa))
                slow = ~first & ~done & (rate > self.refresh_above)
                refresh = slow & (refreshes < _MAX_REFRESHES)
                failed = (slow & ~refresh & (rate >= 1)) | ~jnp.all(jnp.isfinite(z)) | ~solved
                factors = jax.lax.cond(refresh, lambda: take(ti, z), lambda: factors)
                previous = jnp.where(refresh, jnp.inf, size)
                refreshes = refreshes + jnp.where(refresh, 1, 0)
                return z, factors, previous, rate, refreshes, m + 1, done, failed

            zero, no = jnp.array(0), jnp.array(False)
            inner = (z0, factors, jnp.inf, jnp.asarray(0.0, y0.dtype), zero, zero, no, no)
            z, factors, _, theta, refreshes, _, done, failed = jax.lax.while_loop(cond, body, inner)
            ks = ks.at[i].set((z - partial) / gamma)
            fastest = fastest & (refreshes == 0) & (theta <= _KEEP_BELOW)
            return ks, factors, ok & done & ~failed, fastest

        k0 = k_of(t0, y0)
        ks = jnp.zeros((n_stages,) + y0.shape, y0.dtype).at[0].set(k0)
        yes = jnp.array(True)
        start = (ks, first, yes, yes)
        ks, factors, ok, fastest = jax.lax.fori_loop(1, n_stages, stage, start)
        y1 = y0 + jnp.asarray(tableau.b_sol) @ ks
        y_error = jnp.where(ok, jnp.asarray(tableau.b_error) @ ks, jnp.inf)
        result = dfx.RESULTS.where(ok, dfx.RESULTS.successful, dfx.RESULTS.nonlinear_divergence)
        kept = factors[0]  # J, or its operator
        state = (kept, dt, fastest & ok & self.keep_jacobian)
        return y1, y_error, dict(y0=y0, y1=y1, k=ks), state, result


def _stiff_term(terms) -> AbstractStiffTerm:
    term = _unwrap(terms)
    if not isinstance(term, AbstractStiffTerm):
        raise ValueError(
            "ChordKvaerno5(linear_solver='gmres') needs an AbstractStiffTerm (a term with a "
            f"matrix-free stiff_operator), got {type(term).__name__}."
        )
    return term
