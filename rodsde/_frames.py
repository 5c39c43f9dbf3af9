"""Tangents, reference frames and material frames of a bead chain.

Each bond k carries a tangent t_k and a material frame (d1_k, d2_k, t_k). The material
frame is stored as an angle theta_k measured from a *reference* normal n_k(r), a function
of the positions only:

    d1 = cos(theta) n + sin(theta) b,   d2 = -sin(theta) n + cos(theta) b,   b = t x n,

which is the paper's e1 + i e2 = exp(-i theta) (n + i b). Two references are offered:

- `TransportFrame` (default): n_1 is y^ parallel-transported from x^ to t_1, and each
  n_k is n_{k-1} parallel-transported from t_{k-1} to t_k (a discrete Bishop frame).
  It is defined for every tangent direction; it fails only for a bond that turns back
  exactly onto its neighbour (or a first bond along -x^), which the bend energy forbids.
  It has no reference twist, so the twist density is exactly (theta_k - theta_{k-1})/a.
- `LabFrame`: the paper's n = t x z^ / |t x z^| (Allison et al. 1989), singular where a
  tangent points along +-z^.
"""

import abc
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float


__all__ = [
    "AbstractFrame",
    "LabFrame",
    "TransportFrame",
    "bond_vectors",
    "tangents",
    "parallel_transport",
    "signed_angle",
    "material_frames",
    "curvature_binormals",
]


def bond_vectors(positions: Float[Array, "beads 3"]) -> Float[Array, "bonds 3"]:
    """u_k = r_{k+1} - r_k."""
    return positions[1:] - positions[:-1]


def tangents(positions: Float[Array, "beads 3"]) -> Float[Array, "bonds 3"]:
    """Unit tangents t_k = u_k / |u_k|."""
    u = bond_vectors(positions)
    return u / jnp.linalg.norm(u, axis=-1, keepdims=True)


def parallel_transport(
    t_from: Float[Array, "*batch 3"],
    t_to: Float[Array, "*batch 3"],
    v: Float[Array, "*batch 3"],
) -> Float[Array, "*batch 3"]:
    """Rotate `v` by the minimal rotation that takes unit `t_from` to unit `t_to`.

    Written without the rotation angle, P v = c v + k x v + (k.v) k / (1 + c) with
    c = t_from . t_to and k = t_from x t_to, so it is smooth everywhere except at
    t_to = -t_from.
    """
    c = jnp.sum(t_from * t_to, axis=-1, keepdims=True)
    k = jnp.cross(t_from, t_to)
    kv = jnp.sum(k * v, axis=-1, keepdims=True)
    return c * v + jnp.cross(k, v) + kv * k / (1 + c)


def signed_angle(
    u: Float[Array, "*batch 3"], v: Float[Array, "*batch 3"], axis: Float[Array, "*batch 3"]
) -> Float[Array, " *batch"]:
    """Angle in (-pi, pi] that rotates `u` onto `v` about `axis` (all normal to `axis`)."""
    sin = jnp.sum(jnp.cross(u, v) * axis, axis=-1)
    cos = jnp.sum(u * v, axis=-1)
    return jnp.arctan2(sin, cos)


def _minimal_rotations(
    t_from: Float[Array, "bonds 3"], t_to: Float[Array, "bonds 3"]
) -> Float[Array, "bonds 3 3"]:
    """The matrices of `parallel_transport` from `t_from` to `t_to`."""
    shape = (t_from.shape[0], 3, 3)
    basis = jnp.broadcast_to(jnp.eye(3, dtype=t_from.dtype), shape)
    images = parallel_transport(  # [k, j] = R_k e_j
        jnp.broadcast_to(t_from[:, None], shape), jnp.broadcast_to(t_to[:, None], shape), basis
    )
    return jnp.swapaxes(images, -1, -2)


def _orthonormalise(n, t):
    n = n - jnp.sum(n * t, axis=-1, keepdims=True) * t
    return n / jnp.linalg.norm(n, axis=-1, keepdims=True)


def _reference_twist(t, n):
    transported = parallel_transport(t[:-1], t[1:], n[:-1])
    return signed_angle(transported, n[1:], t[1:])


def _twist_rates(normals, t, t_dot):
    n, n_dot = jax.jvp(normals, (t,), (t_dot,))
    return -jnp.sum(jnp.cross(t, n) * n_dot, axis=-1)


def _transport_twist(normals, t_old, t_new):
    n_old, n_new = normals(t_old), normals(t_new)
    return signed_angle(n_new, parallel_transport(t_old, t_new, n_old), t_new)


def _perpendicular(t):
    # A unit vector normal to t: t x e for the axis e least aligned with t.
    axis = jnp.argmin(jnp.abs(t), axis=-1)
    e = jax.nn.one_hot(axis, 3, dtype=t.dtype)
    v = jnp.cross(t, e)
    return v / jnp.linalg.norm(v, axis=-1, keepdims=True)


class AbstractFrame(eqx.Module):
    """A reference normal n_k(t_1, ..., t_N) for every bond.

    `turns_about_x`: whether the normals of a rod turned about the x axis are its
    normals turned likewise. Only then are the twist angles, and so the rod's dynamics,
    unchanged by a turn about x, which solves in a turning frame rely on."""

    turns_about_x: ClassVar[bool]

    @abc.abstractmethod
    def normals(self, t: Float[Array, "bonds 3"]) -> Float[Array, "bonds 3"]:
        """Reference normals, unit and normal to the tangents."""

    @abc.abstractmethod
    def reference_twist(
        self, t: Float[Array, "bonds 3"], n: Float[Array, "bonds 3"]
    ) -> Float[Array, " vertices"]:
        """Twist of the reference itself between consecutive bonds (rad): the angle
        about t_k from the parallel transport of n_{k-1} to n_k."""

    @abc.abstractmethod
    def twist_rates(
        self, t: Float[Array, "bonds 3"], t_dot: Float[Array, "bonds 3"]
    ) -> Float[Array, " bonds"]:
        """-b_k . dn_k/dt for tangents moving at `t_dot`: the rate at which theta must
        change for the material frames not to spin about their tangents (eq. 5b)."""

    @abc.abstractmethod
    def transport_twist(
        self, t_old: Float[Array, "bonds 3"], t_new: Float[Array, "bonds 3"]
    ) -> Float[Array, " bonds"]:
        """Angle (rad) about t_new from the new reference normal to the old one carried
        by parallel transport from t_old to t_new: the change of theta that keeps the
        material frames from spinning when the tangents move from t_old to t_new."""


class TransportFrame(AbstractFrame):
    """Space-parallel-transported (Bishop) reference, started from y^ on the x^ axis.

    Singularity-free for every tangent direction; has zero reference twist. A turn of
    the rod about x shifts every angle theta_k by the same amount, which leaves the
    twist and the dynamics unchanged (`turns_about_x`).
    """

    turns_about_x: ClassVar[bool] = True

    def normals(self, t: Float[Array, "bonds 3"]) -> Float[Array, "bonds 3"]:
        # n_k = R_k ... R_1 y^ with R_k the minimal rotation from t_{k-1} to t_k
        # (t_0 = x^): the products by an associative scan, in log2(N) vectorised
        # levels instead of N sequential transports.
        ex = jnp.zeros((1, 3), t.dtype).at[0, 0].set(1.0)
        rotations = _minimal_rotations(jnp.concatenate([ex, t[:-1]]), t)
        chained = jax.lax.associative_scan(lambda a, b: b @ a, rotations)
        return _orthonormalise(chained[:, :, 1], t)

    def reference_twist(self, t, n):
        return jnp.zeros(t.shape[0] - 1, t.dtype)

    def twist_rates(self, t, t_dot):
        # Closed form of the derivative of the transport chain (no sequential JVP): the
        # holonomy of transporting n_{k-1} to n_k changes at the rate
        # kb_k . (t_{k-1}' + t_k') / 2 with kb_k = 2 t_{k-1} x t_k / (1 + t_{k-1} . t_k)
        # (Bergou et al. 2008), accumulated from the base where t_0 = x^ is fixed.
        ex = jnp.zeros((1, 3), t.dtype).at[0, 0].set(1.0)
        t_prev = jnp.concatenate([ex, t[:-1]])
        dt_prev = jnp.concatenate([jnp.zeros_like(ex), t_dot[:-1]])
        c = jnp.sum(t_prev * t, axis=-1, keepdims=True)
        kb = 2 * jnp.cross(t_prev, t) / (1 + c)
        rate = 0.5 * jnp.sum(kb * (dt_prev + t_dot), axis=-1)
        return jnp.cumsum(rate)

    def transport_twist(self, t_old, t_new):
        # Finite-step form of `twist_rates`, with no sequential scan: the change of
        # bond k's angle is that of bond k-1 plus the holonomy h_k of the loop
        # t_{k-1} -> t_k -> t_k' against t_{k-1} -> t_{k-1}' -> t_k' (primes: new),
        # measured on any vector normal to t_{k-1}; t_0 = x^ stays fixed.
        ex = jnp.zeros((1, 3), t_old.dtype).at[0, 0].set(1.0)
        prev_old = jnp.concatenate([ex, t_old[:-1]])
        prev_new = jnp.concatenate([ex, t_new[:-1]])
        v = _perpendicular(prev_old)
        along_old = parallel_transport(t_old, t_new, parallel_transport(prev_old, t_old, v))
        along_new = parallel_transport(prev_new, t_new, parallel_transport(prev_old, prev_new, v))
        return jnp.cumsum(signed_angle(along_new, along_old, t_new))


class LabFrame(AbstractFrame):
    """The paper's laboratory reference n = t x z^ / |t x z^|.

    Undefined where a tangent is parallel to z^: use only for shapes that stay away from
    the z axis, e.g. to compare with the paper's formulation. Tied to z^, so a rod
    turned about x has other twist angles and another drift: no turning frames.
    """

    turns_about_x: ClassVar[bool] = False

    def normals(self, t: Float[Array, "bonds 3"]) -> Float[Array, "bonds 3"]:
        ez = jnp.zeros(3, t.dtype).at[2].set(1.0)
        n = jnp.cross(t, jnp.broadcast_to(ez, t.shape))
        return n / jnp.linalg.norm(n, axis=-1, keepdims=True)

    def reference_twist(self, t, n):
        return _reference_twist(t, n)

    def twist_rates(self, t, t_dot):
        return _twist_rates(self.normals, t, t_dot)

    def transport_twist(self, t_old, t_new):
        return _transport_twist(self.normals, t_old, t_new)


def material_frames(
    t: Float[Array, "bonds 3"], n: Float[Array, "bonds 3"], theta: Float[Array, " bonds"]
) -> tuple[Float[Array, "bonds 3"], Float[Array, "bonds 3"]]:
    """Material directors (d1, d2) from tangents, reference normals and twist angles."""
    b = jnp.cross(t, n)
    c, s = jnp.cos(theta)[:, None], jnp.sin(theta)[:, None]
    return c * n + s * b, -s * n + c * b


def curvature_binormals(t: Float[Array, "bonds 3"]) -> Float[Array, "vertices 3"]:
    """Dimensionless curvature binormal at each interior bead.

    kappa b_i = 2 (t_{i-1} x t_i) / |t_{i-1} + t_i|, of magnitude 2 sin(phi_i / 2) with
    phi_i the turning angle: exactly a/rho for beads on a circle of radius rho.
    """
    t0, t1 = t[:-1], t[1:]
    cross = jnp.cross(t0, t1)
    return 2 * cross / jnp.linalg.norm(t0 + t1, axis=-1, keepdims=True)
