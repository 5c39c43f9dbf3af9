"""Fixed-step thermal solvers for the rod, written as Diffrax solvers.

They take `terms = MultiTerm(ODETerm(drift), ControlTerm(diffusion, brownian))` and
`args = rod` (a `Rod`): the Brownian increment comes from the control term, the rest from
the rod, because the twist update is geometric rather than a plain vector-field product.
"""

import abc
from collections.abc import Callable
from typing import ClassVar

import diffrax as dfx
import equinox as eqx
import jax.numpy as jnp
import jax.scipy.linalg as jsl

from ._jacobian import stiff_jacobian
from ._rod import Rod


__all__ = ["GeometricEulerMaruyama", "LinearlyImplicitEulerMaruyama"]


def _geometric_increment(rod: Rod, t0, t1, y0, dw):
    """One step: positions by Euler-Maruyama (Ito), twists by carrying the material
    frames along the displacement (no spurious drift), then torque, drive and noise."""
    dt = t1 - t0
    r, theta = rod.configuration(t0, y0)
    force, torque = rod.total_force(r, theta)
    n3 = 3 * rod.n_beads
    noise = rod.noise_to_state(y0, dw)
    drift = rod.velocities(r, force).reshape(-1) + rod.ito_drift(y0)[:n3]
    dr = (drift * dt + noise[:n3]).reshape(-1, 3)
    r1 = r + dr
    spin = rod.rotational_mobility * torque * dt + noise[n3:]
    dphase = rod.drive.phase(t1) - rod.drive.phase(t0)
    # The driven bond turns by exactly the drive angle; psi = theta - Theta(t).
    spin = spin.at[0].set(dphase)
    dpsi = spin + rod.kinematic_twist(r, r1) - dphase
    _, psi = rod.unpack(y0)
    return rod.pack(r1, psi + dpsi)


class _AbstractRodSolver(dfx.AbstractItoSolver):
    """Shared plumbing of the fixed-step rod schemes: Ito, strong order 1/2, weak
    order 1, `terms = MultiTerm(ODETerm(drift), ControlTerm(diffusion, brownian))`,
    `args = rod`; subclasses define `_increment(rod, t0, t1, y0, dw) -> y1`."""

    term_structure: ClassVar = dfx.MultiTerm[tuple[dfx.AbstractTerm, dfx.AbstractTerm]]
    interpolation_cls: ClassVar[Callable[..., dfx.LocalLinearInterpolation]] = (
        dfx.LocalLinearInterpolation
    )

    def order(self, terms):
        return 1

    def strong_order(self, terms):
        return 0.5

    def init(self, terms, t0, t1, y0, args):
        return None

    def step(self, terms, t0, t1, y0, args, solver_state, made_jump):
        del solver_state, made_jump
        y1 = self._increment(args, t0, t1, y0, terms.terms[1].contr(t0, t1))
        return y1, None, dict(y0=y0, y1=y1), None, dfx.RESULTS.successful

    def func(self, terms, t0, y0, args):
        return terms.vf(t0, y0, args)

    @abc.abstractmethod
    def _increment(self, rod: Rod, t0, t1, y0, dw): ...


class GeometricEulerMaruyama(_AbstractRodSolver):
    """Euler-Maruyama for the rod, with a geometric twist update.

    Positions: r1 = r0 + mu_eff F dt + k_BT div(mu_eff) dt + sqrt(2 k_BT) L dW (Ito, so
    the Ito drift makes the held base sample the Boltzmann distribution). Twists: each
    material frame is parallel-transported from its old to its new tangent, then spun by
    mu_r m dt + sqrt(2 k_BT mu_r) dW. The transport is the exact solution of
    theta' = -b . n' along the straight path from r0 to r1, so the twist sees no
    spurious Ito drift (a naive Euler step of -b . n' dt would). Strong order 1/2, weak
    order 1. Explicit: stable only below the step set by the stiffest mode
    (see `rodsde.max_stable_step`).
    """

    def _increment(self, rod, t0, t1, y0, dw):
        return _geometric_increment(rod, t0, t1, y0, dw)


def _iteration_matrix(rod: Rod, t, y, h, dense: bool):
    """LU factors of I - h J, with J the stiff part of the drift Jacobian."""
    jac = stiff_jacobian(rod, t, y, dense=dense)
    return jsl.lu_factor(jnp.eye(y.size, dtype=y.dtype) - h * jac)


class LinearlyImplicitEulerMaruyama(_AbstractRodSolver):
    """Drift-implicit Euler-Maruyama, linearised: the stiff modes are stable at any step.

    y1 = y0 + (I - dt J)^-1 D, where D is the increment of `GeometricEulerMaruyama`
    (drift, Ito drift, noise and the geometric twist update) and J the stiff part of
    the drift Jacobian at y0 (`rodsde.stiff_jacobian`: mobility times the banded force
    Jacobian, from 20 JVPs). This is one Newton step of drift-implicit Euler-Maruyama:
    strong order 1/2 and weak order 1 like Euler-Maruyama, but a mode of rate lambda is
    multiplied by 1/(1 + lambda dt) per step instead of (1 - lambda dt), so the step is
    limited by accuracy on the slow modes, not by the fastest one.

    What it gets wrong at large steps: a mode with lambda dt >> 1 relaxes in one step
    and its stationary variance is reduced by 1/(1 + lambda dt / 2) (bond-length and
    short-wavelength twist fluctuations are damped, see `rodsde.stationary_covariance`);
    modes with lambda dt << 1 (the bending modes that set the end-point fluctuations,
    whirling and the transition) are sampled correctly to O(lambda dt). The linear J
    also misses the bond stretching |kick|^2 / 2 that the step's own noise causes (a
    bead moves by sqrt(2 mu0 k_BT dt) per step), so bonds are sampled too long by
    O(dt); `rodsde.thermal_step` keeps that kick below a tenth of a bond.

    `dense_jacobian=True` builds J from one JVP per coordinate; needed only for
    energies that are not local along the chain (intrinsic curvature), where the
    coloured J is an approximation (still consistent, since any J gives a consistent
    scheme).
    """

    dense_jacobian: bool = eqx.field(static=True, default=False)

    def _increment(self, rod, t0, t1, y0, dw):
        explicit = _geometric_increment(rod, t0, t1, y0, dw) - y0
        lu = _iteration_matrix(rod, t0, y0, t1 - t0, self.dense_jacobian)
        return y0 + jsl.lu_solve(lu, explicit)
