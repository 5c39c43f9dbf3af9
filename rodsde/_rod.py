"""The driven bead-chain filament: its parameters, state layout, drift and noise.

State vector `y` (shape `(4N + 3,)`): the bead positions r (N+1, 3) flattened, then the
co-rotating twist angles psi_k = theta_k - Theta(t) (N,), where theta_k is the angle of
bond k's material frame from its reference normal and Theta(t) the drive phase. In these
variables the twirling state is a fixed point and the angles stay bounded however long
the rod spins, so step-size control on them is meaningful.
Reduced units throughout: length a, energy k_BT, time tau0 = a^2 / (mu0 k_BT).
"""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from ._base import AbstractBase, AxialBase, ClampedBase, FreeBase
from ._drive import AbstractDrive, ConstantDrive
from ._energy import elastic_energy, ElasticEnergy, Strains, strains
from ._frames import AbstractFrame, tangents, TransportFrame
from ._mechanics import elastic_forces, kinematic_twist, twist_rates
from ._mobility import AbstractMobility, FreeDraining, RotnePrager
from ._noise import AbstractNoiseMethod, CholeskyNoise
from ._units import ReducedParameters
from ._validate import finite, integer, nonnegative, positive


__all__ = ["Rod", "BASES"]

_BASES = {base.name: base for base in (ClampedBase, AxialBase, FreeBase)}
BASES = tuple(_BASES)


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
    - `base_condition`: how the base is held, `ClampedBase()` (beads 1, 2 fixed),
      `AxialBase()` (free to slide along x) or `FreeBase()`; `Rod(base=...)` takes one
      of these or its name, `"clamped"`, `"axial"` or `"free"`, and `rod.base` is the
      name.
    - `noise`: how the Brownian displacements are drawn, `CholeskyNoise()` (default,
      exact, dense) or `LanczosNoise(tolerance, max_iterations)` (matrix-free, for
      long filaments).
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
    base_condition: AbstractBase
    noise: AbstractNoiseMethod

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
        base: str | AbstractBase = "clamped",
        noise: AbstractNoiseMethod | None = None,
    ):
        n_bonds = integer("n_bonds (N)", n_bonds, 2)
        if isinstance(base, str):
            if base not in _BASES:
                raise ValueError(f"base must be one of {BASES}, got {base!r}.")
            base = _BASES[base]()
        self.n_bonds = int(n_bonds)
        self.bend_modulus = positive("bend_modulus (A)", bend_modulus, shape=None)
        self.twist_modulus = positive("twist_modulus (C)", twist_modulus, shape=None)
        if stretch_modulus is None:
            stretch_modulus = 16 * self.bend_modulus
        self.stretch_modulus = positive("stretch_modulus (K)", stretch_modulus, shape=None)
        self.intrinsic_strain = finite("intrinsic_strain", intrinsic_strain, (3,))
        self.rotational_mobility = positive("rotational_mobility", rotational_mobility, shape=None)
        self.temperature = nonnegative("temperature", temperature, shape=None)
        self.external_force = finite("external_force", external_force, shape=None)
        if not isinstance(drive, AbstractDrive):
            drive = ConstantDrive(finite("omega", drive, shape=None))
        self.drive = drive
        self.mobility = RotnePrager() if mobility is None else mobility
        self.frame = TransportFrame() if frame is None else frame
        self.base_condition = base
        self.noise = CholeskyNoise() if noise is None else noise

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
    def base(self) -> str:
        """Name of the base condition: `"clamped"`, `"axial"` or `"free"`."""
        return self.base_condition.name

    @property
    def n_beads(self) -> int:
        return self.n_bonds + 1

    @property
    def state_size(self) -> int:
        return 3 * self.n_beads + self.n_bonds

    @property
    def constrained(self) -> np.ndarray:
        """Flat indices of the fixed position coordinates."""
        return np.asarray(self.base_condition.held, dtype=int)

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
        return elastic_energy(positions, theta, self.frame, *self._moduli())

    def forces(
        self, positions: Float[Array, "beads 3"], theta: Float[Array, " bonds"]
    ) -> tuple[Float[Array, "beads 3"], Float[Array, " bonds"]]:
        """Elastic forces on the beads (k_BT/a), the variation of the energy at fixed
        material frames (eq. 5a), and torques about the tangents m_k = -dE/dtheta_k at
        fixed positions (k_BT)."""
        return elastic_forces(positions, theta, self.frame, *self._moduli())

    def _moduli(self):
        return self.bend_modulus, self.twist_modulus, self.stretch_modulus, self.intrinsic_strain

    def total_force(self, positions, theta):
        """Elastic plus external forces, and torques about the tangents."""
        force, torque = self.forces(positions, theta)
        return force.at[0, 0].add(self.external_force), torque

    def twist_rates(
        self, positions: Float[Array, "beads 3"], velocities: Float[Array, "beads 3"]
    ) -> Float[Array, " bonds"]:
        """-b_k . n_k': change of theta that keeps the material frames from spinning
        when the beads move at `velocities` (rad / tau0)."""
        return twist_rates(self.frame, positions, velocities)

    def kinematic_twist(
        self, r_old: Float[Array, "beads 3"], r_new: Float[Array, "beads 3"]
    ) -> Float[Array, " bonds"]:
        """Change of theta when the beads move from `r_old` to `r_new` with no spin of
        the material frames about the tangents, by parallel transport (rad)."""
        return kinematic_twist(self.frame, r_old, r_new)

    # ---- dynamics -----------------------------------------------------------------

    def effective_mobility(
        self, positions: Float[Array, "beads 3"]
    ) -> Float[Array, "3*beads 3*beads"]:
        """Mobility with the base held by virtual forces, mu - mu_:c mu_cc^-1 mu_c:
        (units mu0), zero on the held coordinates."""
        return self.base_condition.effective_mobility(self.mobility, positions)

    def velocities(
        self, positions: Float[Array, "beads 3"], force: Float[Array, "beads 3"]
    ) -> Float[Array, "beads 3"]:
        """Bead velocities under `force` with the base held by virtual forces (a/tau0)."""
        return self.base_condition.velocities(self.mobility, positions, force)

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

    def base_torque(self, t, y: Float[Array, " state"]) -> Float[Array, ""]:
        """Torque M the motor exerts on the driven bond about its tangent (k_BT):
        the constraint torque that makes it spin at omega(t), omega/mu_r - m_1."""
        r, theta = self.configuration(t, y)
        _, torque = self.forces(r, theta)
        return self.drive(t) / self.rotational_mobility - torque[0]

    # ---- thermal pieces -----------------------------------------------------------

    def noise_factor(self, positions: Float[Array, "beads 3"]) -> Float[Array, "3*beads 3*beads"]:
        """Lower-triangular L with L L^T = mu_eff, zero rows and columns on the held
        coordinates (the Cholesky factor of the fluctuation-dissipation covariance,
        units mu0^(1/2))."""
        return self.base_condition.noise_factor(self.mobility, positions)

    def diffusion(self, t, y: Float[Array, " state"]) -> Float[Array, "state noise"]:
        """Noise amplitude G with dy = ... + G dW (dW of shape `(noise_size,)`):
        sqrt(2 k_BT) S on the positions, S the dense square root of mu_eff that `noise`
        applies (the Cholesky factor, or mu_eff^(1/2) for `LanczosNoise`), and
        sqrt(2 k_BT mu_r) on the undriven twists, so that
        <dy dy^T> = 2 k_BT diag(mu_eff, mu_r) dt."""
        r, _ = self.unpack(y)
        n3 = 3 * self.n_beads
        g = jnp.zeros((self.state_size, self.noise_size), y.dtype)
        s = self.noise.factor(self.base_condition, self.mobility, r)
        g = g.at[:n3, :n3].set(jnp.sqrt(2 * self.temperature) * s)
        rows = n3 + np.arange(1, self.n_bonds)
        cols = n3 + np.arange(self.n_bonds - 1)
        return g.at[rows, cols].set(jnp.sqrt(2 * self.temperature * self.rotational_mobility))

    def noise_to_state(self, y, dw: Float[Array, " noise"]) -> Float[Array, " state"]:
        """G(y) dW without materialising G (with `LanczosNoise`, without forming any
        dense matrix)."""
        r, _ = self.unpack(y)
        n3 = 3 * self.n_beads
        dr = self.noise.increment(self.base_condition, self.mobility, r, dw[:n3])
        dr = jnp.sqrt(2 * self.temperature) * dr
        dth = (
            jnp.zeros(self.n_bonds, y.dtype)
            .at[1:]
            .set(jnp.sqrt(2 * self.temperature * self.rotational_mobility) * dw[n3:])
        )
        return jnp.concatenate([dr, dth])

    def ito_drift(self, y: Float[Array, " state"]) -> Float[Array, " state"]:
        """k_BT div(mu_eff) on the free positions (a / tau0), zero elsewhere: the Ito
        drift that makes the constrained dynamics sample the Boltzmann distribution."""
        r, _ = self.unpack(y)
        div = self.base_condition.ito_drift(self.mobility, r, self.temperature)
        return jnp.zeros(self.state_size, y.dtype).at[: 3 * self.n_beads].set(div)
