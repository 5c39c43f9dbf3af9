"""The rod's SDE as Diffrax terms: `MultiTerm(RodDrift(rod), RodNoise(rod, path))`.

The drift term also exposes the pieces that the geometric schemes step separately (the
bead velocities, the Ito drift, the spin of the material frames and the transport of
the frames along a displacement), so that a scheme reads the physics from the terms
it is given. Times in tau0, positions in a, angles in rad.
"""

import abc

import diffrax as dfx
import equinox as eqx
from jaxtyping import Array, ArrayLike, Float

from ._axial import axial_rotation, turn_about_axis
from ._diffusion import diffusion, ito_drift, noise_to_state
from ._jacobian import stiff_jacobian
from ._mechanics import kinematic_twist
from ._rod import Rod
from ._stiff_operator import StiffOperator


__all__ = ["AbstractRodDrift", "AbstractStiffTerm", "RodDrift", "RodNoise"]


class AbstractStiffTerm(dfx.AbstractTerm):
    """A term whose vector field has a stiff Jacobian that implicit solvers may use
    without forming it, as a matrix-free `StiffOperator`."""

    @abc.abstractmethod
    def stiff_operator(self, t, y: Float[Array, " state"], args) -> StiffOperator:
        """The stiff part of d(vf)/dy (1/tau0, per unit of control) at `(t, y)`, as a
        matrix-free operator with its banded part."""


class AbstractRodDrift(AbstractStiffTerm):
    """Drift of a filament state `y` (shape `(state,)`, as `Rod.pack`), with control
    dt = t1 - t0. The geometric schemes take one step as
    `advance(t0, t1, y0, (rates + ito_drift) dt + noise)`."""

    @abc.abstractmethod
    def rates(self, t, y: Float[Array, " state"], args) -> Float[Array, " state"]:
        """Bead velocities mu_eff F (a / tau0), then the spin of each material frame
        about its tangent, mu_r m_k, with omega(t) on the driven bond (rad / tau0): the
        drift without the kinematic twist -b . n' of the moving tangents."""

    @abc.abstractmethod
    def ito_drift(self, t, y: Float[Array, " state"], args) -> Float[Array, " state"]:
        """k_BT div(mu_eff) on the positions (a / tau0), zero on the twists."""

    @abc.abstractmethod
    def advance(
        self, t0, t1, y0: Float[Array, " state"], dy: Float[Array, " state"]
    ) -> Float[Array, " state"]:
        """The state at `t1` after the increment `dy` from `y0` at `t0`: the beads
        displaced by dy's positions, each material frame carried by parallel transport
        from its old to its new tangent and spun by dy's angle, except the driven bond,
        which turns by exactly the drive angle Theta(t1) - Theta(t0)."""

    @abc.abstractmethod
    def stiff_jacobian(
        self, t, y: Float[Array, " state"], args, dense: bool
    ) -> Float[Array, "state state"]:
        """The stiff part of d(vf)/dy (1/tau0), as `rodsde.stiff_jacobian`."""

    @abc.abstractmethod
    def axial_rotation(
        self, y_from: Float[Array, " state"], y_to: Float[Array, " state"]
    ) -> Float[Array, ""]:
        """The rotation about the drive axis (rad) that best carries `y_from` onto
        `y_to`, as `rodsde.axial_rotation`: the stiff Jacobian at `y_to` is close to the
        one at `y_from` turned by it, exactly so where the dynamics is invariant under
        it and the shape has not changed."""

    @abc.abstractmethod
    def turn(
        self, dy: Float[Array, " state"], angle: Float[ArrayLike, ""]
    ) -> Float[Array, " state"]:
        """`dy` with its bead vectors turned by `angle` (rad) about the drive axis, as
        `rodsde.turn_about_axis`."""


class RodDrift(AbstractRodDrift):
    """The drift of `rod`. Its vector field is dy/dt = `rod.drift(t, y)` plus the Ito
    drift of the positions (the twists' Ito correction is left to the geometric
    update, which needs none)."""

    rod: Rod

    def vf(self, t, y, args):
        return self.rod.drift(t, y) + ito_drift(self.rod, y)

    def contr(self, t0, t1, **kwargs):
        return t1 - t0

    def prod(self, vf, control):
        return control * vf

    def rates(self, t, y, args):
        rod = self.rod
        r, theta = rod.configuration(t, y)
        force, torque = rod.total_force(r, theta)
        return rod.pack(rod.velocities(r, force), rod.spin_rates(t, torque))

    def ito_drift(self, t, y, args):
        return ito_drift(self.rod, y)

    def advance(self, t0, t1, y0, dy):
        rod = self.rod
        r0, psi0 = rod.unpack(y0)
        dr, spin = rod.unpack(dy)
        r1 = r0 + dr
        dphase = rod.drive.phase(t1) - rod.drive.phase(t0)
        # The driven bond turns by exactly the drive angle; psi = theta - Theta(t).
        spin = spin.at[0].set(dphase)
        return rod.pack(r1, psi0 + (spin + kinematic_twist(rod.frame, r0, r1) - dphase))

    def stiff_jacobian(self, t, y, args, dense):
        return stiff_jacobian(self.rod, t, y, dense=dense)

    def stiff_operator(self, t, y, args):
        return StiffOperator.at(self.rod, t, y)

    def axial_rotation(self, y_from, y_to):
        return axial_rotation(self.rod, y_from, y_to)

    def turn(self, dy, angle):
        return turn_about_axis(self.rod, dy, angle)


class RodNoise(dfx.AbstractTerm):
    """The noise of `rod` driven by `path`, a Brownian motion of shape
    `(rod.noise_size,)`: G(y) dW with G = `rodsde.diffusion(rod, y)`."""

    rod: Rod
    path: dfx.AbstractBrownianPath

    def vf(self, t, y, args):
        return diffusion(self.rod, y)

    def contr(self, t0, t1, **kwargs):
        return self.path.evaluate(t0, t1, **kwargs)

    def prod(self, vf, control):
        return vf @ control

    def vf_prod(self, t, y, args, control):
        # G dW without materialising G
        return noise_to_state(self.rod, y, control)


class StepTimeDrift(AbstractRodDrift):
    """`drift` in units of a fixed step: local time s = (t - t0) / dt, so that a solve
    from s = 0 to n with unit steps is the solve of `drift` from t0 in n steps of dt.

    Fixed-step solves use it to keep t0 and dt out of the solver's own arguments: with
    concrete times Diffrax inserts no run-time checks (host callbacks), and JAX can
    then keep the compiled program in its persistent cache."""

    drift: AbstractRodDrift
    t0: Float[Array, ""]
    dt: Float[Array, ""]

    def vf(self, t, y, args):
        return self.dt * self.drift.vf(self.t0 + self.dt * t, y, args)

    def contr(self, t0, t1, **kwargs):
        return t1 - t0

    def prod(self, vf, control):
        return control * vf

    def rates(self, t, y, args):
        return self.dt * self.drift.rates(self.t0 + self.dt * t, y, args)

    def ito_drift(self, t, y, args):
        return self.dt * self.drift.ito_drift(self.t0 + self.dt * t, y, args)

    def advance(self, t0, t1, y0, dy):
        return self.drift.advance(self.t0 + self.dt * t0, self.t0 + self.dt * t1, y0, dy)

    def stiff_jacobian(self, t, y, args, dense):
        return self.dt * self.drift.stiff_jacobian(self.t0 + self.dt * t, y, args, dense)

    def stiff_operator(self, t, y, args):
        op = self.drift.stiff_operator(self.t0 + self.dt * t, y, args)
        return eqx.tree_at(lambda o: o.scale, op, self.dt * op.scale)

    def axial_rotation(self, y_from, y_to):
        return self.drift.axial_rotation(y_from, y_to)

    def turn(self, dy, angle):
        return self.drift.turn(dy, angle)


class StepTimeNoise(dfx.AbstractTerm):
    """`noise` in the local time of `StepTimeDrift`: its increments are those of the
    physical times t0 + dt s."""

    noise: dfx.AbstractTerm
    t0: Float[Array, ""]
    dt: Float[Array, ""]

    def vf(self, t, y, args):
        return self.noise.vf(self.t0 + self.dt * t, y, args)

    def contr(self, t0, t1, **kwargs):
        return self.noise.contr(self.t0 + self.dt * t0, self.t0 + self.dt * t1, **kwargs)

    def prod(self, vf, control):
        return self.noise.prod(vf, control)

    def vf_prod(self, t, y, args, control):
        return self.noise.vf_prod(self.t0 + self.dt * t, y, args, control)
