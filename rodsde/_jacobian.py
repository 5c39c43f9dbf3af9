"""The stiff part of the drift Jacobian, cheaply, for linearly implicit solvers.

The drift is r' = mu_eff(r) F(y), theta' = mu_r m(y) - b . n'(r, r'). Its stiffness
(stretch, bend and twist rates up to ~1e6 / tau0) comes entirely from the force and
torque Jacobian dF/dy, which is banded: the elastic energy of a bead chain couples
beads at most two apart. Freezing mu_eff and the kinematic twist operator at y gives

    J ~ [mu_eff dF/dy ; mu_r dm/dy - (b . n')[mu_eff dF/dy]]

which misses only the slow terms (d mu_eff / dr) F and d(b . n')/dr at fixed velocities,
rates of order omega and the whirling frequency, far below the stiff ones.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from ._mechanics import twist_rates
from ._rod import Rod


__all__ = ["force_jacobian", "stiff_jacobian", "drift_with_stiff_jacobian"]

# Coordinates more than this many sites apart (bead i at site i, bond k at k + 1/2)
# never share an energy term, so their force derivatives vanish.
_REACH = 2.0
_STRIDE = 5  # > 2 * _REACH: coordinates this far apart can share one probe direction


def _sites(rod: Rod) -> np.ndarray:
    beads = np.repeat(np.arange(rod.n_beads, dtype=float), 3)
    bonds = np.arange(rod.n_bonds, dtype=float) + 0.5
    return np.concatenate([beads, bonds])


def _colouring(rod: Rod) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Probe directions (colours x state), the band mask (state x state) and the colour
    of each coordinate."""
    sites = _sites(rod)
    n3 = 3 * rod.n_beads
    colour = np.empty(rod.state_size, dtype=int)
    colour[:n3] = (np.arange(rod.n_beads)[:, None] % _STRIDE * 3 + np.arange(3)).ravel()
    colour[n3:] = 3 * _STRIDE + np.arange(rod.n_bonds) % _STRIDE
    probes = np.zeros((colour.max() + 1, rod.state_size))
    probes[colour, np.arange(rod.state_size)] = 1.0
    band = np.abs(sites[:, None] - sites[None, :]) <= _REACH
    return probes, band, colour


def force_jacobian(
    rod: Rod, t: Float[ArrayLike, ""], y: Float[Array, " state"], *, dense: bool = False
) -> Float[Array, "state state"]:
    """d(F, m)/dy: derivatives of the bead forces (rows 3(N+1), k_BT/a^2) and twist
    torques (rows N, k_BT) with respect to the state.

    By default from 20 JVPs along coloured probe directions (exact when the energy is
    local, i.e. without intrinsic curvature); `dense=True` uses one JVP per
    coordinate."""

    def generalised_force(z):
        r, theta = rod.configuration(t, z)
        force, torque = rod.total_force(r, theta)
        return jnp.concatenate([force.reshape(-1), torque])

    if dense:
        return jax.jacfwd(generalised_force)(y)
    probes, band, colour = _colouring(rod)
    _, jvp = jax.linearize(generalised_force, y)
    compressed = jax.vmap(jvp)(jnp.asarray(probes, y.dtype))  # (colours, state)
    return jnp.where(band, compressed.T[:, colour], 0.0)


def stiff_jacobian(
    rod: Rod, t: Float[ArrayLike, ""], y: Float[Array, " state"], *, dense: bool = False
) -> Float[Array, "state state"]:
    """Approximate Jacobian of `rod.drift(t, y)` (1/tau0) that contains all of its stiff
    part; see the module docstring. Shape `(state, state)`.

    Held base coordinates and the driven twist get zero rows, as in the drift."""
    r, _ = rod.configuration(t, y)
    dforce = force_jacobian(rod, t, y, dense=dense)
    n3 = 3 * rod.n_beads
    j_r = rod.effective_mobility(r) @ dforce[:n3]
    j_kin = jax.vmap(lambda col: twist_rates(rod.frame, r, col.reshape(-1, 3)), 1, 1)(j_r)
    j_spin = (rod.rotational_mobility * dforce[n3:]).at[0].set(0.0)
    return jnp.concatenate([j_r, j_spin + j_kin], axis=0)


def _frame_velocity(rod: Rod, y, frame_rotation):
    """Velocity of the beads due to a frame rotating at `frame_rotation` about x:
    Omega x_hat cross r, zero on the twists."""
    r, _ = rod.unpack(y)
    v = jnp.stack([jnp.zeros_like(r[:, 0]), -r[:, 2], r[:, 1]], axis=-1)
    return jnp.zeros_like(y).at[: 3 * rod.n_beads].set(frame_rotation * v.reshape(-1))


@eqx.filter_custom_jvp
def drift_with_stiff_jacobian(t, y, rod: Rod, frame_rotation=0.0):
    """`rod.drift(t, y)` seen from a frame rotating at `frame_rotation` (rad/tau0) about
    the x axis, with derivative in `y` given by `stiff_jacobian`.

    For the Newton iterations of implicit ODE solvers only: they need the stiff part of
    the Jacobian, and 20 coloured JVPs cost a quarter of one JVP per coordinate. Not
    for computing sensitivities (derivatives in t and in the rod are dropped).

    The rotating frame is exact for every rod without intrinsic curvature whose
    reference frame turns with it (`TransportFrame`): the energy, the mobility, the base
    constraint and the twist kinematics are then invariant under rotations about x, so
    only the bead velocities change, by -Omega x_hat cross r."""
    return rod.drift(t, y) - _frame_velocity(rod, y, frame_rotation)


@drift_with_stiff_jacobian.def_jvp
def _drift_jvp(primals, tangents):
    t, y, rod, frame_rotation = primals
    _, y_dot, _, _ = tangents
    out = rod.drift(t, y) - _frame_velocity(rod, y, frame_rotation)
    if y_dot is None:
        return out, jnp.zeros_like(out)
    return out, stiff_jacobian(rod, t, y) @ y_dot - _frame_velocity(rod, y_dot, frame_rotation)
