"""A plain NumPy implementation of the rod and of one geometric Euler-Maruyama step.

Independent of JAX and of rodsde's code: the clamped, Rotne-Prager, constant-drive rod
with the parallel-transport frame, written out with NumPy arrays. It is the oracle the
tests compare `Rod.forces` and `GeometricEulerMaruyama` against
(`tests/test_numpy_model.py`) and the speed baseline of `benchmarks/benchmark.py`.
Reduced units throughout.
"""

import dataclasses

import jax
import numpy as np

import rodsde as rs


jax.config.update("jax_enable_x64", True)  # rodsde computes in float64


@dataclasses.dataclass(frozen=True)
class NumpyModel:
    """Plain-float copy of the parameters of a clamped, Rotne-Prager, constant-drive
    `Rod` (reduced units)."""

    n_bonds: int
    bend: float  # A
    twist: float  # C
    stretch: float  # K
    strain0: np.ndarray  # intrinsic (Omega_1, Omega_2, Omega_3)
    mu_r: float
    temperature: float
    external_force: float
    omega: float

    @classmethod
    def from_rod(cls, rod: rs.Rod) -> "NumpyModel":
        if rod.base != "clamped":
            raise ValueError("the NumPy step covers the clamped base only")
        if not isinstance(rod.mobility, rs.RotnePrager):
            raise ValueError("the NumPy step covers Rotne-Prager mobility only")
        if not isinstance(rod.frame, rs.TransportFrame):
            raise ValueError("the NumPy step covers the TransportFrame reference only")
        if not isinstance(rod.drive, rs.ConstantDrive):
            raise ValueError("the NumPy step covers a constant drive only")
        return cls(
            n_bonds=rod.n_bonds,
            bend=float(rod.bend_modulus),
            twist=float(rod.twist_modulus),
            stretch=float(rod.stretch_modulus),
            strain0=np.asarray(rod.intrinsic_strain, dtype=float),
            mu_r=float(rod.rotational_mobility),
            temperature=float(rod.temperature),
            external_force=float(rod.external_force),
            omega=float(rod.drive.omega),
        )


def _cross(a, b):
    """Cross product over the last axis (faster than np.cross for small arrays)."""
    return np.stack(
        [
            a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
            a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
            a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0],
        ],
        axis=-1,
    )


def _dot(a, b):
    return np.sum(a * b, axis=-1, keepdims=True)


def np_transport(t_from, t_to, v):
    """Minimal rotation of `v` taking unit `t_from` to unit `t_to`."""
    c = _dot(t_from, t_to)
    k = _cross(t_from, t_to)
    return c * v + _cross(k, v) + _dot(k, v) * k / (1 + c)


def np_transport_matrices(t_from, t_to):
    """Matrices of `np_transport`: P = c I + [k]_x + k k^T / (1 + c), shape (..., 3, 3)."""
    c = np.sum(t_from * t_to, axis=-1)[..., None, None]
    k = _cross(t_from, t_to)
    skew = np.zeros(k.shape + (3,))
    skew[..., 0, 1], skew[..., 0, 2], skew[..., 1, 2] = -k[..., 2], k[..., 1], -k[..., 0]
    skew = skew - np.swapaxes(skew, -1, -2)
    return c * np.eye(3) + skew + k[..., :, None] * k[..., None, :] / (1 + c)


def np_normals(t):
    """Transport (Bishop) reference normals: y^ carried from x^ to t_1, then from each
    tangent to the next. The transport matrices are built at once; only the 3-vector
    chain is sequential. Normalised once at the end (rodsde renormalises every bond;
    the difference is round-off)."""
    ex = np.array([1.0, 0.0, 0.0])
    mats = np_transport_matrices(np.concatenate([ex[None], t[:-1]]), t)
    n = np.empty_like(t)
    v = np.array([0.0, 1.0, 0.0])
    for k in range(t.shape[0]):
        v = mats[k] @ v
        n[k] = v
    n = n - _dot(n, t) * t
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def np_tangents(r):
    u = r[1:] - r[:-1]
    length = np.linalg.norm(u, axis=-1, keepdims=True)
    return u / length, length


def np_forces(m: NumpyModel, r, theta):
    """Elastic forces on the beads (k_BT/a) at fixed material frames, and torques about
    the tangents (k_BT), by hand-written gradients of the stretch, bend and twist
    energies (the reference twist of the transport frame is zero).

    Under a displacement that carries each material frame by the minimal rotation of its
    tangent, d_c changes by -t (d_c . dt); the curvature binormal kb is normal to both
    tangents, so the bend strains Omega_c = kb . d_c change only through kb, and the
    twist theta_k - theta_{k-1} changes by kb' . (dt_{k-1} + dt_k) / 2 with
    kb' = 2 t_{k-1} x t_k / (1 + t_{k-1} . t_k) (the holonomy of the transport).
    """
    t, length = np_tangents(r)
    n = np_normals(t)
    b = _cross(t, n)
    cos, sin = np.cos(theta)[:, None], np.sin(theta)[:, None]
    d1, d2 = cos * n + sin * b, -sin * n + cos * b
    t0, t1 = t[:-1], t[1:]
    tsum = t0 + t1
    msum = np.linalg.norm(tsum, axis=-1, keepdims=True)
    cr = _cross(t0, t1)
    kb = 2 * cr / msum  # (vertices, 3)

    # Bend: E = A/4 sum over vertices and both sides of |Omega - Omega0|^2.
    om = np.empty((t.shape[0] - 1, 2, 2))
    for side, sl in enumerate((slice(None, -1), slice(1, None))):
        om[:, side, 0] = np.sum(kb * d1[sl], -1)
        om[:, side, 1] = np.sum(kb * d2[sl], -1)
    dom = 0.5 * m.bend * (om - m.strain0[:2])  # dE/dOmega
    g = (  # dE/dkb
        dom[:, 0, 0, None] * d1[:-1]
        + dom[:, 0, 1, None] * d2[:-1]
        + dom[:, 1, 0, None] * d1[1:]
        + dom[:, 1, 1, None] * d2[1:]
    )
    gc = _dot(g, cr)
    common = -2 * gc / msum**2 * (tsum / msum)
    de_dt = np.zeros_like(t)
    de_dt[:-1] += 2 / msum * _cross(t1, g) + common
    de_dt[1:] += 2 / msum * _cross(g, t0) + common

    # Twist: E = C/2 sum over vertices of (theta_k - theta_{k-1} - Omega0_3)^2.
    tau = m.twist * (theta[1:] - theta[:-1] - m.strain0[2])  # dE/dtwist
    holonomy = 0.5 * tau[:, None] * 2 * cr / (1 + _dot(t0, t1))
    de_dt[:-1] += holonomy
    de_dt[1:] += holonomy

    # Stretch: E = K/2 sum over bonds of (|u| - 1)^2; then chain rule through t = u/|u|.
    de_du = m.stretch * (length - 1) * t + (de_dt - _dot(de_dt, t) * t) / length
    force = np.zeros_like(r)
    force[:-1] += de_du
    force[1:] -= de_du

    # Torques -dE/dtheta: d(d1)/dtheta = d2, d(d2)/dtheta = -d1.
    de_dth_side = dom[..., 0] * om[..., 1] - dom[..., 1] * om[..., 0]  # (vertices, side)
    de_dth = np.zeros(t.shape[0])
    de_dth[:-1] += de_dth_side[:, 0] - tau
    de_dth[1:] += de_dth_side[:, 1] + tau
    return force, -de_dth


def _rpy_scalars(dr):
    """Rotne-Prager-Yamakawa coefficients and their radial derivatives for separations
    `dr` (..., 3): iso, aniso, rhat, r, iso', aniso'; zero derivatives at r = 0."""
    r2 = np.sum(dr**2, axis=-1)
    zero = r2 == 0
    r = np.sqrt(np.where(zero, 1.0, r2))
    rhat = dr / r[..., None]
    far = (r >= 1.0) & ~zero
    near = ~far & ~zero
    rf = np.where(far, r, 1.0)
    rn = np.where(near, r, 0.0)
    iso = np.where(far, 3 / (8 * rf) * (1 + 1 / (6 * rf**2)), 1 - 9 * rn / 16)
    aniso = np.where(far, 3 / (8 * rf) * (1 - 1 / (2 * rf**2)), 3 * rn / 16)
    diso = np.where(far, -3 / (8 * rf**2) - 3 / (16 * rf**4), np.where(near, -9 / 16, 0.0))
    daniso = np.where(far, -3 / (8 * rf**2) + 9 / (16 * rf**4), np.where(near, 3 / 16, 0.0))
    return iso, aniso, rhat, r, diso, daniso


def np_rotne_prager(r):
    """The 3(N+1) x 3(N+1) Rotne-Prager-Yamakawa mobility (units mu0)."""
    n = r.shape[0]
    iso, aniso, rhat, *_ = _rpy_scalars(r[:, None, :] - r[None, :, :])
    blocks = iso[:, :, None, None] * np.eye(3) + aniso[:, :, None, None] * (
        rhat[..., :, None] * rhat[..., None, :]
    )  # (i, j, alpha, beta)
    return blocks.transpose(0, 2, 1, 3).reshape(3 * n, 3 * n)


def np_base_column_jacobian(r):
    """d H_ia / d x_j for the mobility columns H = mu[:, :6] of the two clamped beads,
    shape (3n, 6, 3n). Column block b of bead p is T(r_p - r_b), so only x_p and x_b
    enter it."""
    n = r.shape[0]
    dr = r[:, None, :] - r[None, :2, :]  # (p, b, 3)
    _, aniso, rhat, dist, diso, daniso = _rpy_scalars(dr)
    eye = np.eye(3)
    # dT_ab/dd_g = iso' rh_g d_ab + aniso' rh_a rh_b rh_g + aniso d(rh_a rh_b)/dd_g
    proj = eye - rhat[..., :, None] * rhat[..., None, :]  # (p, b, a, g)
    inv_r = np.where(dist > 0, 1 / dist, 0.0)[..., None, None, None]
    d_tensor = (
        diso[..., None, None, None] * eye[:, :, None] * rhat[..., None, None, :]
        + daniso[..., None, None, None]
        * rhat[..., :, None, None]
        * rhat[..., None, :, None]
        * rhat[..., None, None, :]
        + aniso[..., None, None, None]
        * inv_r
        * (
            proj[..., :, None, :] * rhat[..., None, :, None]
            + rhat[..., :, None, None] * proj[..., None, :, :]
        )
    )  # (p, b, alpha, beta, gamma)
    jac = np.zeros((n, 3, 2, 3, n, 3))
    p = np.arange(n)[:, None]
    b = np.arange(2)[None, :]
    jac[p, :, b, :, p, :] += d_tensor
    jac[p, :, b, :, b, :] -= d_tensor
    return jac.reshape(3 * n, 6, 3 * n)


def np_ito_drift(m: NumpyModel, r, mu):
    """k_BT div(mu_eff) on the free coordinates (a/tau0), as in `rodsde.ito_drift`."""
    n3 = mu.shape[0]
    c = np.arange(6)
    free = np.ones(n3)
    free[c] = 0.0
    h = mu[:, c]
    jac = np_base_column_jacobian(r)
    w = np.linalg.inv(h[c])
    hw = h @ w
    held_div = np.einsum("iaa->i", jac[:, :, c])
    b1 = np.einsum("iaj,ja,j->i", jac, hw, free)
    dw_h = w @ np.einsum("bdj,jd->b", jac[c], free[:, None] * (h @ w.T))
    b2 = -h @ dw_h
    b3 = hw @ np.einsum("jbj,j->b", jac, free)
    return m.temperature * (-held_div - b1 - b2 - b3) * free


def np_signed_angle(u, v, axis):
    return np.arctan2(np.sum(_cross(u, v) * axis, -1), np.sum(u * v, -1))


def numpy_step(m: NumpyModel, t0, t1, y, dw, forces=None):
    """One geometric Euler-Maruyama step (as `GeometricEulerMaruyama`), in NumPy.

    `forces(r, theta) -> (force, torque)` defaults to `np_forces`."""
    forces = (lambda r, th: np_forces(m, r, th)) if forces is None else forces
    nb = m.n_bonds + 1
    n3 = 3 * nb
    dt = t1 - t0
    r = y[:n3].reshape(nb, 3)
    psi = y[n3:]
    force, torque = forces(r, psi + m.omega * t0)
    force[0, 0] += m.external_force

    mu = np_rotne_prager(r)
    c = np.arange(6)
    held = np.zeros(n3)
    held[c] = 1.0
    h = mu[:, c]
    # Velocities with the virtual base forces, and the Schur-complement noise factor.
    v = mu @ force.reshape(-1)
    v = (v - h @ np.linalg.solve(h[c], v[c])) * (1 - held)
    meff = (mu - h @ np.linalg.solve(h[c], h.T)) * np.outer(1 - held, 1 - held)
    chol = np.linalg.cholesky(meff + np.diag(held)) * (1 - held)[:, None]
    noise_r = np.sqrt(2 * m.temperature) * (chol @ dw[:n3])

    drift = v + np_ito_drift(m, r, mu)
    r1 = r + (drift * dt + noise_r).reshape(nb, 3)

    dphase = m.omega * (t1 - t0)
    spin = m.mu_r * torque * dt
    spin[1:] += np.sqrt(2 * m.temperature * m.mu_r) * dw[n3:]
    spin[0] = dphase
    t_old, _ = np_tangents(r)
    t_new, _ = np_tangents(r1)
    n_old, n_new = np_normals(t_old), np_normals(t_new)
    kinematic = np_signed_angle(n_new, np_transport(t_old, t_new, n_old), t_new)
    return np.concatenate([r1.reshape(-1), psi + spin + kinematic - dphase])
