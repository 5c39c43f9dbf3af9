"""The driven bead-chain filament: its parameters, and the drift and energy they give.

The state `y` is laid out as `StateLayout` describes (positions, then co-rotating twist
angles psi = theta - Theta(t)); its noise is in `rodsde.diffusion`. Reduced units
throughout: length a, energy k_BT, time tau0 = a^2 / (mu0 k_BT).
"""

import equinox as eqx
from jaxtyping import Array, ArrayLike, Float

from ._base import AbstractBase, base_condition
from ._drive import AbstractDrive, ConstantDrive
from ._energy import elastic_energy, ElasticEnergy
from ._frames import AbstractFrame, TransportFrame
from ._layout import StateLayout
from ._mechanics import elastic_forces, twist_rates
from ._mobility import AbstractMobility, FreeDraining, RotnePrager
from ._noise import AbstractNoiseMethod, CholeskyNoise
from ._precision import check_precision
from ._units import ReducedParameters
from ._validate import finite, integer, nonnegative, positive


__all__ = ["Rod"]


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

    A rod computes in float64, which needs `jax.config.update("jax_enable_x64", True)`
    at the start of the program (importing rodsde leaves the setting alone); the
    keyword `precision="float32"`, with that setting off, asks for single precision
    instead (unsafe for stiff rods: see `benchmarks/gpu.py`).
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
        precision: str = "float64",
    ):
        check_precision(precision)
        self.n_bonds = int(integer("n_bonds (N)", n_bonds, 2))
        self.base_condition = base_condition(base)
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

    @property
    def base(self) -> str:
        """Name of the base condition: `"clamped"`, `"axial"` or `"free"`."""
        return self.base_condition.name

    @property
    def layout(self) -> StateLayout:
        """Where the positions and twists sit in the state `y`, and which are held."""
        return StateLayout(self.n_bonds, self.base_condition.held)

    @property
    def n_beads(self) -> int:
        return self.n_bonds + 1

    @property
    def state_size(self) -> int:
        return self.layout.state_size

    @property
    def noise_size(self) -> int:
        """Number of Brownian motions (`StateLayout.noise_size`)."""
        return self.layout.noise_size

    def unpack(
        self, y: Float[Array, " state"]
    ) -> tuple[Float[Array, "beads 3"], Float[Array, " bonds"]]:
        """Positions (beads, 3) and co-rotating angles psi (bonds,) of the state."""
        return self.layout.unpack(y)

    def pack(
        self, positions: Float[Array, "beads 3"], psi: Float[Array, " bonds"]
    ) -> Float[Array, " state"]:
        return self.layout.pack(positions, psi)

    def configuration(
        self, t, y: Float[Array, " state"]
    ) -> tuple[Float[Array, "beads 3"], Float[Array, " bonds"]]:
        """Positions and absolute twist angles theta = psi + Theta(t) at time `t`."""
        r, psi = self.unpack(y)
        return r, psi + self.drive.phase(t)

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
        theta_dot = self.spin_rates(t, torque) + twist_rates(self.frame, r, v)
        return self.pack(v, theta_dot - self.drive(t))

    def base_torque(self, t, y: Float[Array, " state"]) -> Float[Array, ""]:
        """Torque M the motor exerts on the driven bond about its tangent (k_BT):
        the constraint torque that makes it spin at omega(t), omega/mu_r - m_1."""
        r, theta = self.configuration(t, y)
        _, torque = self.forces(r, theta)
        return self.drive(t) / self.rotational_mobility - torque[0]
