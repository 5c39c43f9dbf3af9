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
from ._mobility import AbstractMobility
from ._rod import Rod


__all__ = [
    "force_jacobian",
    "force_jacobian_product",
    "local_force_blocks",
    "stiff_jacobian",
    "stiff_jacobian_product",
    "drift_with_stiff_jacobian",
]


def _vertex_forces(rod: Rod, z: Float[Array, "11"]) -> Float[Array, "11"]:
    """Forces (on beads i-1, i, i+1) and torques (on bonds i-1, i) of the bend and twist
    energy at interior bead i, from its local coordinates z (those three beads' positions,
    then theta_{i-1}, theta_i), flattened the same way.

    The bend energy of an isotropic rod without intrinsic curvature is
    A (1 - t_{i-1} . t_i), whatever the material frames; the twist strain tau changes
    under a displacement at fixed material frames by kb . (de_{i-1} / |e_{i-1}| +
    de_i / |e_i|) / 2 with kb = 2 t_{i-1} x t_i / (1 + t_{i-1} . t_i) (the holonomy of
    the two bonds; Bergou et al. 2008)."""
    x, theta = z[:9].reshape(3, 3), z[9:]
    e = x[1:] - x[:-1]
    length = jnp.linalg.norm(e, axis=-1, keepdims=True)
    t = e / length
    reference = rod.frame.reference_twist(t, rod.frame.normals(t))[0]
    tau = theta[1] - theta[0] + reference - rod.intrinsic_strain[2]
    c = jnp.sum(t[0] * t[1])
    kb = 2 * jnp.cross(t[0], t[1]) / (1 + c)
    # dE/de_k for both bonds: bend, then twist
    bend = -rod.bend_modulus * (t[::-1] - c * t)
    grad = (bend + 0.5 * rod.twist_modulus * tau * kb[None]) / length
    force = jnp.stack([grad[0], grad[1] - grad[0], -grad[1]])
    torque = rod.twist_modulus * tau * jnp.array([1.0, -1.0], z.dtype)
    return jnp.concatenate([force.reshape(-1), torque])


def _bond_forces(rod: Rod, z: Float[Array, "6"]) -> Float[Array, "6"]:
    """Stretching forces on the two beads of a bond, from their positions."""
    e = z[3:] - z[:3]
    length = jnp.linalg.norm(e)
    pull = rod.stretch_modulus * (length - 1.0) * e / length
    return jnp.concatenate([pull, -pull])


def _local_indices(rod: Rod) -> tuple[np.ndarray, np.ndarray]:
    """State indices of the 11 local coordinates of each interior bead, and of the 6
    of each bond."""
    n3, vertices = 3 * rod.n_beads, np.arange(1, rod.n_bonds)
    beads = 3 * (vertices[:, None] - 1) + np.arange(9)
    twists = n3 + vertices[:, None] - 1 + np.arange(2)
    bonds = 3 * np.arange(rod.n_bonds)[:, None] + np.arange(6)
    return np.concatenate([beads, twists], axis=1), bonds


def local_force_blocks(
    rod: Rod, t: Float[ArrayLike, ""], y: Float[Array, " state"]
) -> tuple[Float[Array, "vertices 11 11"], Float[Array, "bonds 6 6"]]:
    """The Jacobians of the closed-form local forces: 11 x 11 for the bend and twist
    energy of each interior bead (its coordinates as in `_local_indices`), 6 x 6 for the
    stretch of each bond; `force_jacobian` is their sum, scattered into the state."""
    r, theta = rod.configuration(t, y)
    z = jnp.concatenate([r.reshape(-1), theta])
    vertex, bond = _local_indices(rod)
    bend_twist = jax.vmap(jax.jacfwd(lambda w: _vertex_forces(rod, w)))(z[vertex])
    stretch = jax.vmap(jax.jacfwd(lambda w: _bond_forces(rod, w)))(z[bond])
    return bend_twist, stretch


def force_jacobian_product(
    rod: Rod, blocks: tuple[Array, Array], v: Float[Array, " state"]
) -> Float[Array, " state"]:
    """d(F, m)/dy v from the `local_force_blocks`, without forming the matrix: O(N)."""
    vertex, bond = _local_indices(rod)
    bend_twist, stretch = blocks
    out = jnp.zeros_like(v).at[vertex].add(jnp.einsum("kij,kj->ki", bend_twist, v[vertex]))
    return out.at[bond].add(jnp.einsum("kij,kj->ki", stretch, v[bond]))


def force_jacobian(
    rod: Rod, t: Float[ArrayLike, ""], y: Float[Array, " state"], *, dense: bool = False
) -> Float[Array, "state state"]:
    """d(F, m)/dy: derivatives of the bead forces (rows 3(N+1), k_BT/a^2) and twist
    torques (rows N, k_BT) with respect to the state.

    By default assembled from the 11 x 11 Jacobians of the closed-form forces of each
    interior bead's bend and twist energy and the 6 x 6 ones of each bond's stretch,
    all in one batch: exact for a rod without intrinsic curvature (whose forces are
    local in the state), where it agrees with `dense=True` to rounding; with intrinsic
    curvature the curvature's own terms are left out (a relative error of order
    |Omega^0| a). `dense=True` differentiates the forces of the whole chain, one JVP
    per coordinate."""
    if dense:

        def generalised_force(z):
            r, theta = rod.configuration(t, z)
            force, torque = rod.total_force(r, theta)
            return jnp.concatenate([force.reshape(-1), torque])

        return jax.jacfwd(generalised_force)(y)
    bend_twist, stretch = local_force_blocks(rod, t, y)
    vertex, bond = _local_indices(rod)
    out = jnp.zeros((rod.state_size, rod.state_size), y.dtype)
    out = out.at[vertex[:, :, None], vertex[:, None, :]].add(bend_twist)
    return out.at[bond[:, :, None], bond[:, None, :]].add(stretch)


def stiff_jacobian_product(
    rod: Rod,
    positions: Float[Array, "beads 3"],
    blocks: tuple[Array, Array],
    v: Float[Array, " state"],
    mobility: AbstractMobility | None = None,
) -> Float[Array, " state"]:
    """`stiff_jacobian` times `v` without forming either matrix: the force Jacobian
    from its local `blocks` (O(N)), the mobility by its matrix-free product (O(N^2)
    work, O(N) memory), with the base held as in the drift. `mobility` replaces the
    rod's (`FreeDraining()` gives the banded part that preconditions the product)."""
    mobility = rod.mobility if mobility is None else mobility
    n3 = 3 * rod.n_beads
    dforce = force_jacobian_product(rod, blocks, v)
    velocity = rod.base_condition.velocities(mobility, positions, dforce[:n3].reshape(-1, 3))
    spin = (rod.rotational_mobility * dforce[n3:]).at[0].set(0.0)
    return jnp.concatenate(
        [velocity.reshape(-1), spin + twist_rates(rod.frame, positions, velocity)]
    )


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
    the Jacobian, which `force_jacobian` assembles from closed-form local blocks. Not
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
