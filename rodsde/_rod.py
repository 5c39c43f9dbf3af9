"""The driven bead-chain filament: energy, forces, mobility, constraints, drift and noise.

State vector `y` (shape `(4N + 3,)`): the bead positions r (N+1, 3) flattened, then the
co-rotating twist angles psi_k = theta_k - Theta(t) (N,), where theta_k is the angle of
bond k's material frame from its reference normal and Theta(t) the drive phase. In these
variables the twirling state is a fixed point and the angles stay bounded however long
the rod spins, so step-size control on them is meaningful.
Reduced units throughout: length a, energy k_BT, time tau0 = a^2 / (mu0 k_BT).
"""

from typing import Literal

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from ._drive import AbstractDrive, ConstantDrive
from ._energy import (
    bend_energy,
    bend_strains,
    elastic_energy,
    ElasticEnergy,
    Strains,
    strains,
    stretch_energy,
    twist_energy,
    twist_strains,
)
from ._frames import (
    AbstractFrame,
    material_frames,
    parallel_transport,
    signed_angle,
    tangents,
    TransportFrame,
)
from ._mobility import AbstractMobility, FreeDraining, rotne_prager_pair, RotnePrager
from ._units import ReducedParameters


__all__ = ["Rod", "BASES"]

BASES = ("clamped", "axial", "free")


def _constrained_coordinates(base: str) -> np.ndarray:
    """Flat indices of the position coordinates held fixed by the virtual base forces."""
    if base == "clamped":
        return np.arange(6)  # beads 1 and 2, all of x, y, z
    if base == "axial":
        return np.array([1, 2, 4, 5])  # y, z of beads 1 and 2: free to slide along x
    return np.zeros(0, dtype=int)


class Rod(eqx.Module):
    """A filament of N + 1 beads driven at its base, in reduced units.

    **Fields:**

    - `n_bonds`: N (static).
    - `bend_modulus`: A (k_BT a). `twist_modulus`: C (k_BT a).
      `stretch_modulus`: K (k_BT / a), bond energy K/(2a) (|u| - a)^2.
    - `intrinsic_strain`: (Omega^0_1, Omega^0_2, Omega^0_3) (1/a).
    - `rotational_mobility`: mu_r (mu0 / a^2), 3 for a sphere.
    - `temperature`: k_BT in units of k_BT: 1 for thermal runs, 0 at zero temperature.
      It only scales the noise; energies are always in units of k_BT.
    - `external_force`: x component of a force applied to the base bead (k_BT / a).
    - `drive`: omega(t) (mu0 k_BT / a^2).
    - `mobility`: `RotnePrager()` or `FreeDraining()`.
    - `frame`: reference frame for the twist angles, `TransportFrame()` by default.
    - `base`: `"clamped"` (beads 1, 2 fixed), `"axial"` (free to slide along x) or
      `"free"` (static).
    """

    n_bonds: int = eqx.field(static=True)
    bend_modulus: Float[Array, ""]
    twist_modulus: Float[Array, ""]
    stretch_modulus: Float[Array, ""]
    intrinsic_strain: Float[Array, "3"]
    rotational_mobility: Float[Array, ""]
    temperature: Float[Array, ""]
    external_force: Float[Array, ""]
    drive: AbstractDrive
    mobility: AbstractMobility
    frame: AbstractFrame
    base: Literal["clamped", "axial", "free"] = eqx.field(static=True)

    def __init__(
        self,
        n_bonds: int,
        bend_modulus: Float[ArrayLike, ""],
        twist_modulus: Float[ArrayLike, ""],
        stretch_modulus: Float[ArrayLike, ""] | None = None,
        intrinsic_strain: Float[ArrayLike, "3"] | tuple[float, float, float] = (0.0, 0.0, 0.0),
        rotational_mobility: Float[ArrayLike, ""] = 3.0,
        temperature: Float[ArrayLike, ""] = 0.0,
        external_force: Float[ArrayLike, ""] = 0.0,
        drive: AbstractDrive | float = 0.0,
        mobility: AbstractMobility | None = None,
        frame: AbstractFrame | None = None,
        base: str = "clamped",
    ):
        if isinstance(n_bonds, bool) or int(n_bonds) != n_bonds or n_bonds < 2:
            raise ValueError(f"n_bonds (N) must be an integer >= 2, got {n_bonds!r}.")
        if base not in BASES:
            raise ValueError(f"base must be one of {BASES}, got {base!r}.")
        self.n_bonds = int(n_bonds)

        def positive(name, value):
            value = jnp.asarray(value, dtype=float)
            if not isinstance(value, jax.core.Tracer):
                if not (np.all(np.isfinite(value)) and np.all(value > 0)):
                    raise ValueError(f"{name} must be finite and > 0, got {value}.")
            return value

        def finite(name, value, shape=()):
            value = jnp.asarray(value, dtype=float)
            if value.shape != shape:
                raise ValueError(f"{name} must have shape {shape}, got {value.shape}.")
            if not isinstance(value, jax.core.Tracer):
                if not np.all(np.isfinite(value)):
                    raise ValueError(f"{name} must be finite, got {value}.")
            return value

        self.bend_modulus = positive("bend_modulus (A)", bend_modulus)
        self.twist_modulus = positive("twist_modulus (C)", twist_modulus)
        if stretch_modulus is None:
            stretch_modulus = 16 * self.bend_modulus
        self.stretch_modulus = positive("stretch_modulus (K)", stretch_modulus)
        self.intrinsic_strain = finite("intrinsic_strain", intrinsic_strain, (3,))
        self.rotational_mobility = positive("rotational_mobility", rotational_mobility)
        temperature = jnp.asarray(temperature, dtype=float)
        if not isinstance(temperature, jax.core.Tracer):
            if not (np.isfinite(temperature) and temperature >= 0):
                raise ValueError(f"temperature must be finite and >= 0, got {temperature}.")
        self.temperature = temperature
        self.external_force = finite("external_force", external_force)
        if not isinstance(drive, AbstractDrive):
            drive = ConstantDrive(finite("omega", drive))
        self.drive = drive
        self.mobility = RotnePrager() if mobility is None else mobility
        self.frame = TransportFrame() if frame is None else frame
        self.base = base

    @classmethod
    def from_reduced(
        cls,
        params: ReducedParameters,
        *,
        drive: AbstractDrive | None = None,
        hydrodynamics: bool = True,
        thermal: bool = False,
        **kwargs,
    ) -> "Rod":
        """Build from the paper's dimensionless groups (`ReducedParameters`)."""
        return cls(
            n_bonds=params.n_bonds,
            bend_modulus=params.bend_modulus,
            twist_modulus=params.twist_modulus,
            stretch_modulus=params.stretch_modulus,
            rotational_mobility=params.rotational_mobility,
            temperature=1.0 if thermal else 0.0,
            drive=ConstantDrive(params.omega) if drive is None else drive,
            mobility=RotnePrager() if hydrodynamics else FreeDraining(),
            **kwargs,
        )

    # ---- state layout -------------------------------------------------------------

    @property
    def n_beads(self) -> int:
        return self.n_bonds + 1

    @property
    def state_size(self) -> int:
        return 3 * self.n_beads + self.n_bonds

    @property
    def constrained(self) -> np.ndarray:
        """Flat indices of the fixed position coordinates."""
        return _constrained_coordinates(self.base)

    @property
    def free(self) -> np.ndarray:
        """Flat indices of the mobile position coordinates."""
        return np.setdiff1d(np.arange(3 * self.n_beads), self.constrained)

    @property
    def noise_size(self) -> int:
        """Number of Brownian motions: one per position coordinate (those of held
        coordinates are unused) and one per undriven twist."""
        return 3 * self.n_beads + self.n_bonds - 1

    def unpack(
        self, y: Float[Array, " state"]
    ) -> tuple[Float[Array, "beads 3"], Float[Array, " bonds"]]:
        """Split the state into positions (beads, 3) and co-rotating angles psi (bonds,)."""
        k = 3 * self.n_beads
        return y[:k].reshape(self.n_beads, 3), y[k:]

    def pack(
        self, positions: Float[Array, "beads 3"], psi: Float[Array, " bonds"]
    ) -> Float[Array, " state"]:
        return jnp.concatenate([jnp.ravel(positions), psi])

    def configuration(
        self, t, y: Float[Array, " state"]
    ) -> tuple[Float[Array, "beads 3"], Float[Array, " bonds"]]:
        """Positions and absolute twist angles theta = psi + Theta(t) at time `t`."""
        r, psi = self.unpack(y)
        return r, psi + self.drive.phase(t)

    # ---- mechanics ----------------------------------------------------------------

    def normals(self, positions: Float[Array, "beads 3"]) -> Float[Array, "bonds 3"]:
        """Reference normals n_k(r) of the twist angles."""
        return self.frame.normals(tangents(positions))

    def strains(self, positions, theta) -> Strains:
        """Bend and twist strains at the interior beads (1/a)."""
        return strains(positions, theta, self.frame)

    def energy(
        self, positions: Float[Array, "beads 3"], theta: Float[Array, " bonds"]
    ) -> ElasticEnergy:
        """Elastic energy and its parts (k_BT)."""
        return elastic_energy(
            positions,
            theta,
            self.frame,
            self.bend_modulus,
            self.twist_modulus,
            self.stretch_modulus,
            self.intrinsic_strain,
        )

    def forces(
        self, positions: Float[Array, "beads 3"], theta: Float[Array, " bonds"]
    ) -> tuple[Float[Array, "beads 3"], Float[Array, " bonds"]]:
        """Elastic forces on the beads (k_BT/a) and torques about the tangents (k_BT).

        The force is the variation at fixed material frames, delta phi = 0 (eq. 5a,
        f_j = -dE/dr_j|_theta + sum_k dE/dtheta_k b_k . dn_k/dr_j). It is computed
        locally: a trial displacement carries every material frame by the minimal
        rotation from its old to its new tangent, which is exactly delta phi = 0, so no
        derivative of the (non-local) reference frame is needed. The torque is
        m_k = -dE/dtheta_k at fixed positions.
        """
        t = tangents(positions)
        n = self.frame.normals(t)
        d1, d2 = material_frames(t, n, theta)
        twist = twist_strains(theta, t, n, self.frame)

        def relative_twist(tt, e1):
            return signed_angle(parallel_transport(tt[:-1], tt[1:], e1[:-1]), e1[1:], tt[1:])

        twist_angle0 = relative_twist(t, d1)

        def carried_energy(r):
            tt = tangents(r)
            e1 = parallel_transport(t, tt, d1)
            e2 = parallel_transport(t, tt, d2)
            # Measured from its value at r, the relative angle is unwrapped near r.
            dtwist = relative_twist(tt, e1) - twist_angle0
            return (
                stretch_energy(r, self.stretch_modulus)
                + bend_energy(bend_strains(tt, e1, e2), self.bend_modulus, self.intrinsic_strain)
                + twist_energy(twist + dtwist, self.twist_modulus, self.intrinsic_strain)
            )

        def spun_energy(th):
            e1, e2 = material_frames(t, n, th)
            tw = th[1:] - th[:-1] + twist - (theta[1:] - theta[:-1])
            return bend_energy(
                bend_strains(t, e1, e2), self.bend_modulus, self.intrinsic_strain
            ) + twist_energy(tw, self.twist_modulus, self.intrinsic_strain)

        return -jax.grad(carried_energy)(positions), -jax.grad(spun_energy)(theta)

    def _base_columns(self, positions):
        """Mobility columns of the held coordinates, and their square block."""
        c = self.constrained
        h = self.mobility.columns(positions, (0, 1))[:, c]
        return h, h[c]

    def effective_mobility(
        self, positions: Float[Array, "beads 3"]
    ) -> Float[Array, "3*beads 3*beads"]:
        """Mobility with the base held by virtual forces, mu - mu_:c mu_cc^-1 mu_c: (units
        mu0): on the free coordinates the Schur complement mu_ff - mu_fc mu_cc^-1 mu_cf,
        zero on the held ones."""
        mu = self.mobility(positions)
        if self.constrained.size == 0:
            return mu
        h, hcc = self._base_columns(positions)
        meff = mu - h @ jnp.linalg.solve(hcc, h.T)
        mask = jnp.ones(3 * self.n_beads, mu.dtype).at[self.constrained].set(0.0)
        return meff * mask[:, None] * mask[None, :]

    def velocities(
        self, positions: Float[Array, "beads 3"], force: Float[Array, "beads 3"]
    ) -> Float[Array, "beads 3"]:
        """Bead velocities under `force` with the base held by virtual forces (a/tau0).

        The virtual forces lambda on the held coordinates c solve (mu (F + lambda))_c = 0.
        """
        v = jnp.ravel(self.mobility.apply(positions, force))
        if self.constrained.size > 0:
            h, hcc = self._base_columns(positions)
            v = v - h @ jnp.linalg.solve(hcc, v[self.constrained])
            v = v.at[self.constrained].set(0.0)
        return v.reshape(self.n_beads, 3)

    def total_force(self, positions, theta):
        """Elastic plus external forces, and torques about the tangents."""
        force, torque = self.forces(positions, theta)
        return force.at[0, 0].add(self.external_force), torque

    def spin_rates(self, t, torque):
        """Material spin about each tangent from the torques: mu_r m_k, and omega(t) on
        the driven bond (rad / tau0)."""
        spin = self.rotational_mobility * torque
        return spin.at[0].set(self.drive(t))

    def drift(self, t: Float[ArrayLike, ""], y: Float[Array, " state"]) -> Float[Array, " state"]:
        """dy/dt without noise: r' = mu_eff F (eq. 5a), theta' = -b . n' + mu_r m (eq. 5b)
        with the driven bond spinning at omega(t), written for psi = theta - Theta(t)."""
        r, theta = self.configuration(t, y)
        force, torque = self.total_force(r, theta)
        v = self.velocities(r, force)
        theta_dot = self.spin_rates(t, torque) + self.twist_rates(r, v)
        return self.pack(v, theta_dot - self.drive(t))

    def twist_rates(
        self, positions: Float[Array, "beads 3"], velocities: Float[Array, "beads 3"]
    ) -> Float[Array, " bonds"]:
        """-b_k . n_k': change of theta that keeps the material frames from spinning
        when the beads move at `velocities` (rad / tau0)."""
        u = positions[1:] - positions[:-1]
        length = jnp.linalg.norm(u, axis=-1, keepdims=True)
        t = u / length
        du = velocities[1:] - velocities[:-1]
        t_dot = (du - jnp.sum(du * t, axis=-1, keepdims=True) * t) / length
        return self.frame.twist_rates(t, t_dot)

    def base_torque(self, t, y: Float[Array, " state"]) -> Float[Array, ""]:
        """Torque M the motor exerts on the driven bond about its tangent (k_BT):
        the constraint torque that makes it spin at omega(t), omega/mu_r - m_1."""
        r, theta = self.configuration(t, y)
        _, torque = self.forces(r, theta)
        return self.drive(t) / self.rotational_mobility - torque[0]

    # ---- thermal pieces -----------------------------------------------------------

    def noise_factor(self, positions: Float[Array, "beads 3"]) -> Float[Array, "3*beads 3*beads"]:
        """Lower-triangular L with L L^T = mu_eff on the free coordinates, zero rows and
        columns on the held ones (the Cholesky factor of the fluctuation-dissipation
        covariance, units mu0^(1/2))."""
        meff = self.effective_mobility(positions)
        if self.constrained.size == 0:
            return jnp.linalg.cholesky(meff)
        held = jnp.zeros(3 * self.n_beads, meff.dtype).at[self.constrained].set(1.0)
        chol = jnp.linalg.cholesky(meff + jnp.diag(held))
        return chol * (1 - held)[:, None]

    def diffusion(self, t, y: Float[Array, " state"]) -> Float[Array, "state noise"]:
        """Noise amplitude G with dy = ... + G dW (dW of shape `(noise_size,)`):
        sqrt(2 k_BT) chol(mu_eff) on the positions and sqrt(2 k_BT mu_r) on the undriven
        twists, so that <dy dy^T> = 2 k_BT diag(mu_eff, mu_r) dt."""
        r, _ = self.unpack(y)
        n3 = 3 * self.n_beads
        g = jnp.zeros((self.state_size, self.noise_size), y.dtype)
        g = g.at[:n3, :n3].set(jnp.sqrt(2 * self.temperature) * self.noise_factor(r))
        rows = n3 + np.arange(1, self.n_bonds)
        cols = n3 + np.arange(self.n_bonds - 1)
        return g.at[rows, cols].set(jnp.sqrt(2 * self.temperature * self.rotational_mobility))

    def ito_drift(self, y: Float[Array, " state"]) -> Float[Array, " state"]:
        """k_BT div(mu_eff) on the free positions (a / tau0), zero elsewhere: the Ito
        drift that makes the constrained dynamics sample the Boltzmann distribution.

        mu itself is divergence-free (Rotne-Prager and free draining both are), so
        only the coupling to the held coordinates c contributes. With H = mu_:c and
        W = mu_cc^-1, mu_eff = mu - H W H^T and, summing over free j only,
        div_i = -sum_{j in c} d_j H_ij - sum_j d_j (H W H^T)_ij; it needs the Jacobian
        of the O(N) columns H alone, not of the full matrix.
        """
        r, _ = self.unpack(y)
        c = self.constrained
        n3 = 3 * self.n_beads
        if c.size == 0:
            return jnp.zeros(self.state_size, y.dtype)
        flat = jnp.ravel(r)

        def columns(x):
            return self.mobility.columns(x.reshape(-1, 3), (0, 1))[:, c]

        h = columns(flat)
        free = jnp.ones(n3, y.dtype).at[c].set(0.0)
        w = jnp.linalg.inv(h[c])
        hw = h @ w
        # d H_ia / d x_j is sparse: row i (bead >= 3) depends on its own bead and on the
        # base beads 1, 2 (coordinates 0..5); rows of the base beads on those alone.
        base = np.arange(6)
        jac_base = jax.jacfwd(lambda xb: columns(flat.at[base].set(xb)))(flat[base])
        own = self._own_column_jacobian(r)  # (beads-2, alpha, a, gamma) or None
        fb = free[base]
        # sum over held j of d_j mu_ij = -(sum over free j), mu_ij = H_ij for j in c.
        held_div = jac_base[:, np.arange(c.size), c]
        held_div = jnp.sum(held_div, axis=-1)
        b1 = jnp.einsum("iaj,ja,j->i", jac_base, hw[base], fb)
        # d_j W = -W (d_j H_c) W, and rows c belong to the base beads
        dw_h = jnp.einsum("ab,bdj,de,je,j->a", w, jac_base[c], w, h[base], fb)
        b2 = -h @ dw_h
        b3_sum = jnp.einsum("jbj,j->b", jac_base[base], fb)
        if own is not None:
            hw_own = hw[6:].reshape(-1, 3, c.size)
            b1 = b1.at[6:].add(jnp.einsum("ixag,iga->ix", own, hw_own).reshape(-1))
            b3_sum = b3_sum + jnp.einsum("igbg->b", own)
        b3 = hw @ b3_sum
        div = (-held_div - b1 - b2 - b3) * free
        return jnp.zeros(self.state_size, y.dtype).at[:n3].set(self.temperature * div)

    def _own_column_jacobian(self, positions):
        """d H_(i alpha), a / d r_(i gamma) for the beads i >= 3, where H = mu_:c: the
        derivative of the pair tensors mu(r_i - r_b) coupling bead i to the base."""
        c = self.constrained
        if isinstance(self.mobility, FreeDraining):
            return jnp.zeros((self.n_beads - 2, 3, c.size, 3), positions.dtype)
        if not isinstance(self.mobility, RotnePrager):
            return self._own_column_jacobian_generic(positions)
        grad_pair = jax.vmap(jax.jacfwd(rotne_prager_pair))
        blocks = [grad_pair(positions[2:] - positions[b][None, :]) for b in (0, 1)]
        # column a is held coordinate c_a = 3 b_a + beta_a
        return jnp.stack([blocks[k // 3][:, :, k % 3, :] for k in c], axis=2)

    def _own_column_jacobian_generic(self, positions):
        c = self.constrained

        def rows(x, i):
            return self.mobility.columns(positions.at[i].set(x), (0, 1))[3 * i : 3 * i + 3][:, c]

        return jnp.stack(
            [jax.jacfwd(rows)(positions[i], i) for i in range(2, self.n_beads)], axis=0
        )

    def kinematic_twist(
        self, r_old: Float[Array, "beads 3"], r_new: Float[Array, "beads 3"]
    ) -> Float[Array, " bonds"]:
        """Change of theta when the beads move from `r_old` to `r_new` with no spin of
        the material frames about the tangents: the finite-step form of -b . dn.

        Each material frame is parallel-transported from the old to the new tangent
        (the straight path in r traces a great circle of t), so no Ito correction is
        needed and no spurious twist drift appears."""
        t_old, t_new = tangents(r_old), tangents(r_new)
        n_old, n_new = self.frame.normals(t_old), self.frame.normals(t_new)
        return signed_angle(n_new, parallel_transport(t_old, t_new, n_old), t_new)

    def noise_to_state(self, y, dw: Float[Array, " noise"]) -> Float[Array, " state"]:
        """G(y) dW without materialising G."""
        r, _ = self.unpack(y)
        n3 = 3 * self.n_beads
        dr = jnp.sqrt(2 * self.temperature) * (self.noise_factor(r) @ dw[:n3])
        dth = (
            jnp.zeros(self.n_bonds, y.dtype)
            .at[1:]
            .set(jnp.sqrt(2 * self.temperature * self.rotational_mobility) * dw[n3:])
        )
        return jnp.concatenate([dr, dth])
