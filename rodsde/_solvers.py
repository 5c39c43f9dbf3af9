"""Fixed-step thermal solvers for the rod, written as Diffrax solvers.

They take `terms = MultiTerm(drift, noise)`: `drift` an `AbstractRodDrift` (normally
`RodDrift(rod)`), whose pieces they step separately because the twist update is
geometric rather than a plain vector-field product, and `noise` any control term whose
`vf_prod` gives the state's noise increment (normally `RodNoise(rod, path)`). `args`
is passed on to the terms.
"""

from collections.abc import Callable
from typing import ClassVar

import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
import jax.scipy.linalg as jsl
from diffrax._term import WrapTerm

from ._stiff_operator import solve_shifted
from ._terms import AbstractRodDrift
from ._validate import is_integer


__all__ = ["GeometricEulerMaruyama", "LinearlyImplicitEulerMaruyama", "thermal_solver"]

JACOBIAN_EVERY = 4
"""A Jacobian interval for stiff rods (`jacobian_every`; the run layers default to 1). At
N = 30, L_p/L = 1e3 it gives the dynamics of a Jacobian every step to four digits at
steps of 2.5e-4 to 1e-3 tau0, and at N = 10 the same omega* seed by seed; 16 diverges in
the overwhirled state at 1e-3 tau0. Not safe for flexible rods with large thermal
displacements per step: at L_p/L = 10 and 0.24 a per step the twirling rods of the
Fig. 1(f) quick ramp folded at once (`benchmarks/jacobian_reuse.py`,
`benchmarks/transition_frequency.py --jacobian-every`, `docs/solvers.md`)."""


LINEAR_SOLVERS = ("lu", "gmres")
# From this many bonds on, the matrix-free methods cost no more than the dense ones on a
# CPU: the Lanczos noise against the Cholesky factor (benchmarks/scaling.py) and GMRES
# against the LU in both implicit solvers (benchmarks/implicit_large_n.py), each measured
# to cross near N = 300. `rodsde run` chooses by it where its options say "auto".
LARGE_N = 300


def check_linear_solver(linear_solver: str, gmres_rtol: float) -> None:
    """The linear-solver settings of the implicit solvers, one line each where wrong."""
    if linear_solver not in LINEAR_SOLVERS:
        raise ValueError(f"linear_solver must be 'lu' or 'gmres', got {linear_solver!r}.")
    if not (isinstance(gmres_rtol, float) and 0 < gmres_rtol < 1):
        raise ValueError(f"gmres_rtol must be a float in (0, 1), got {gmres_rtol!r}.")


def check_thermal_scheme(scheme: str, jacobian_every: int | None, linear_solver: str = "lu"):
    """The thermal scheme's settings (`jacobian_every=None`: 1), as `thermal_solver`
    checks them."""
    thermal_solver(scheme, 1 if jacobian_every is None else jacobian_every, linear_solver)


def _unwrap(term):
    # `diffeqsolve` wraps each term to normalise the direction of time; these schemes
    # step forwards only, and need the drift's own methods.
    return term.term if isinstance(term, WrapTerm) else term


def _geometric_step(drift: AbstractRodDrift, noise: dfx.AbstractTerm, t0, t1, y0, args):
    """One step: positions by Euler-Maruyama (Ito), twists by carrying the material
    frames along the displacement (no spurious drift), then torque, drive and noise."""
    dw = noise.contr(t0, t1)
    noise_increment = noise.vf_prod(t0, y0, args, dw)
    rate = drift.rates(t0, y0, args) + drift.ito_drift(t0, y0, args)
    return drift.advance(t0, t1, y0, rate * (t1 - t0) + noise_increment)


_TERMS = dfx.MultiTerm[tuple[AbstractRodDrift, dfx.AbstractTerm]]


def _step(increment, terms, t0, t1, y0, args):
    drift, noise = terms.terms
    y1 = increment(_unwrap(drift), noise, t0, t1, y0, args)
    return y1, None, dict(y0=y0, y1=y1), None, dfx.RESULTS.successful


class GeometricEulerMaruyama(dfx.AbstractItoSolver):
    """Euler-Maruyama for the rod, with a geometric twist update.

    Positions: r1 = r0 + mu_eff F dt + k_BT div(mu_eff) dt + sqrt(2 k_BT) L dW (Ito, so
    the Ito drift makes the held base sample the Boltzmann distribution). Twists: each
    material frame is parallel-transported from its old to its new tangent, then spun by
    mu_r m dt + sqrt(2 k_BT mu_r) dW. The transport is the exact solution of
    theta' = -b . n' along the straight path from r0 to r1, so the twist sees no
    spurious Ito drift (a naive Euler step of -b . n' dt would). Strong order 1/2, weak
    order 1. Explicit: stable only below the step set by the stiffest mode
    (see `rodsde.max_stable_step`).

    Takes `terms = MultiTerm(drift, noise)`, `drift` an `AbstractRodDrift`: the step is
    `drift.advance(t0, t1, y0, (drift.rates + drift.ito_drift) dt + noise.vf_prod)`.
    """

    term_structure: ClassVar = _TERMS
    interpolation_cls: ClassVar[Callable[..., dfx.LocalLinearInterpolation]] = (
        dfx.LocalLinearInterpolation
    )

    def order(self, terms):
        return 1

    def strong_order(self, terms):
        return 0.5

    def init(self, terms, t0, t1, y0, args):
        return None

    def func(self, terms, t0, y0, args):
        return terms.vf(t0, y0, args)

    def step(self, terms, t0, t1, y0, args, solver_state, made_jump):
        return _step(_geometric_step, terms, t0, t1, y0, args)


class LinearlyImplicitEulerMaruyama(dfx.AbstractItoSolver):
    """Drift-implicit Euler-Maruyama, linearised: the stiff modes are stable at any step.

    y1 = y0 + (I - dt J)^-1 D, where D is the increment of `GeometricEulerMaruyama`
    (drift, Ito drift, noise and the geometric twist update) and J the stiff part of
    the drift Jacobian at y0 (`drift.stiff_jacobian`; for `RodDrift`,
    `rodsde.stiff_jacobian`: mobility times the banded force Jacobian, assembled from
    closed-form local blocks).
    This is one Newton step of drift-implicit Euler-Maruyama:
    strong order 1/2 and weak order 1 like Euler-Maruyama, but a mode of rate lambda is
    multiplied by 1/(1 + lambda dt) per step instead of (1 - lambda dt), so the step is
    limited by accuracy on the slow modes, not by the fastest one.

    What it gets wrong at large steps: a mode with lambda dt >> 1 relaxes in one step
    and its stationary variance is reduced by 1/(1 + lambda dt / 2) (bond-length and
    short-wavelength twist fluctuations are damped, see `rodsde.stationary_covariance`);
    modes with lambda dt << 1 (the bending modes that set the end-point fluctuations,
    whirling and the transition) are sampled correctly to O(lambda dt). The linear J
    also misses the bond stretching |displacement|^2 / 2 that the step's own noise causes
    (a bead moves by sqrt(2 mu0 k_BT dt) per step), so bonds are sampled too long by
    O(dt); `rodsde.choose_thermal_step` keeps that thermal displacement below a tenth of
    a bond.

    `jacobian_every = k` keeps J and its LU factorisation for k steps, a W-method of
    the same orders (any J gives a consistent scheme): J is taken at y_0, y_k, y_2k, ...
    (and again whenever the step size changes by more than 1e-9 relative), and in
    between it is turned with the rod, J(y) ~ R J(y_mk) R^T with R the rotation about
    the drive axis that best carries y_mk onto y (`drift.axial_rotation`). For a rod
    without intrinsic curvature, in the transported frame, that is exact up to the
    change of shape, so a rod whirling at chi keeps an accurate J (an unturned one is
    off by chi k dt rad, and at the default step diverges in the overwhirled state from
    k = 4 on). With `LabFrame` or intrinsic curvature the turn is only approximate.
    Each step still uses the drift, Ito drift and noise at its own y_0. The count
    starts again with each solve (every chunk of a run refactorises at its start), and
    depends on nothing else, so in a vmapped ensemble the skipped factorisations are
    skipped for every member.

    `dense_jacobian=True` builds J from one JVP per coordinate; needed only for
    energies that are not local along the chain (intrinsic curvature), where the
    assembled J is an approximation (still consistent, since any J gives a consistent
    scheme).

    `linear_solver="gmres"` never forms J: (I - dt J) x = D is solved by GMRES with
    matrix-free products of J and the free-draining part of J as preconditioner (block
    tridiagonal, factorised in O(N); `rodsde._stiff_operator`), to a residual of
    `gmres_rtol` times the largest component of D; for long rods, where the dense LU
    (O(N^3)) dominates the step. A step whose GMRES does not converge ends the solve
    with a failure code. With `jacobian_every = 1` only.
    """

    dense_jacobian: bool = eqx.field(static=True, default=False)
    jacobian_every: int = eqx.field(static=True, default=1)
    linear_solver: str = eqx.field(static=True, default="lu")
    gmres_rtol: float = eqx.field(static=True, default=1e-8)
    term_structure: ClassVar = _TERMS
    interpolation_cls: ClassVar[Callable[..., dfx.LocalLinearInterpolation]] = (
        dfx.LocalLinearInterpolation
    )

    def __check_init__(self):
        every = self.jacobian_every
        if not (isinstance(every, int) and is_integer(every, 1)):
            raise ValueError(f"jacobian_every must be an integer >= 1, got {every!r}.")
        check_linear_solver(self.linear_solver, self.gmres_rtol)
        if self.linear_solver == "gmres" and (every != 1 or self.dense_jacobian):
            raise ValueError(
                "linear_solver='gmres' needs jacobian_every = 1 and dense_jacobian = False."
            )

    def order(self, terms):
        return 1

    def strong_order(self, terms):
        return 0.5

    def init(self, terms, t0, t1, y0, args):
        if self.jacobian_every == 1:
            return None
        lu = self._factor(_unwrap(terms.terms[0]), t0, t1, y0, args)
        return lu, jnp.asarray(t1 - t0), jnp.asarray(0), y0

    def func(self, terms, t0, y0, args):
        return terms.vf(t0, y0, args)

    def step(self, terms, t0, t1, y0, args, solver_state, made_jump):
        drift, noise = terms.terms
        drift = _unwrap(drift)
        explicit = _geometric_step(drift, noise, t0, t1, y0, args) - y0
        if self.linear_solver == "gmres":
            op = drift.stiff_operator(t0, y0, args)
            dy, result, _ = solve_shifted(op, t1 - t0, explicit, rtol=self.gmres_rtol)
            y1 = y0 + dy
            return y1, None, dict(y0=y0, y1=y1), None, result
        if self.jacobian_every == 1:
            y1 = y0 + jsl.lu_solve(self._factor(drift, t0, t1, y0, args), explicit)
            return y1, None, dict(y0=y0, y1=y1), None, dfx.RESULTS.successful
        lu, dt, age, y_ref = solver_state
        # The count and the step do not depend on the state, so under vmap this stays a
        # branch instead of a select that would factorise at every step.
        refresh = (age >= self.jacobian_every) | (jnp.abs(t1 - t0 - dt) > 1e-9 * jnp.abs(dt))
        lu, y_ref = jax.lax.cond(
            refresh, lambda: (self._factor(drift, t0, t1, y0, args), y0), lambda: (lu, y_ref)
        )
        # (I - dt R J R^T)^-1 = R (I - dt J)^-1 R^T
        angle = drift.axial_rotation(y_ref, y0)
        y1 = y0 + drift.turn(jsl.lu_solve(lu, drift.turn(explicit, -angle)), angle)
        state = (lu, jnp.asarray(t1 - t0), jnp.where(refresh, 0, age) + 1, y_ref)
        return y1, None, dict(y0=y0, y1=y1), state, dfx.RESULTS.successful

    def _factor(self, drift, t0, t1, y0, args):
        jac = drift.stiff_jacobian(t0, y0, args, self.dense_jacobian)
        return jsl.lu_factor(jnp.eye(y0.size, dtype=y0.dtype) - (t1 - t0) * jac)


def thermal_solver(
    scheme: str, jacobian_every: int = 1, linear_solver: str = "lu"
) -> GeometricEulerMaruyama | LinearlyImplicitEulerMaruyama:
    """The solver of a thermal `scheme`: `"explicit"`, `GeometricEulerMaruyama`;
    `"implicit"`, `LinearlyImplicitEulerMaruyama` keeping its Jacobian for
    `jacobian_every` steps and solving with `linear_solver` (both checked for both
    schemes)."""
    implicit = LinearlyImplicitEulerMaruyama(
        jacobian_every=jacobian_every, linear_solver=linear_solver
    )
    if scheme == "explicit":
        return GeometricEulerMaruyama()
    if scheme == "implicit":
        return implicit
    raise ValueError(f"scheme must be one of explicit, implicit, got {scheme!r}.")
