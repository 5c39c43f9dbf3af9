"""Where each coordinate sits in the flat state `y` of a filament.

`y` (shape `(4N + 3,)`): the bead positions r (N+1, 3) flattened, coordinate 3 i + alpha
for bead i, then the co-rotating twist angles psi_k = theta_k - Theta(t) (N,), where
theta_k is the angle of bond k's material frame from its reference normal and Theta(t)
the drive phase. In these variables the twirling state is a fixed point and the angles
stay bounded however long the rod spins, so step-size control on them is meaningful.
"""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float


__all__ = ["StateLayout"]


class StateLayout(eqx.Module):
    """The layout of the state of N bonds whose base holds some position coordinates.

    **Fields:**

    - `n_bonds`: N (static).
    - `held`: flat indices of the held position coordinates (static), as
      `AbstractBase.held`.
    """

    n_bonds: int = eqx.field(static=True)
    held: tuple[int, ...] = eqx.field(static=True, default=())

    @property
    def n_beads(self) -> int:
        return self.n_bonds + 1

    @property
    def state_size(self) -> int:
        """4N + 3: 3(N+1) positions, then N angles."""
        return 3 * self.n_beads + self.n_bonds

    @property
    def noise_size(self) -> int:
        """Number of Brownian motions: one per position coordinate (those of held
        coordinates are unused) and one per undriven twist psi_2 ... psi_N."""
        return 3 * self.n_beads + self.n_bonds - 1

    @property
    def free(self) -> np.ndarray:
        """Flat indices of the mobile position coordinates."""
        return np.setdiff1d(np.arange(3 * self.n_beads), np.asarray(self.held, dtype=int))

    @property
    def free_state(self) -> np.ndarray:
        """Indices into `y` of the coordinates that move: the free positions, then the
        undriven twists psi_2 ... psi_N (psi_1 is set by the drive)."""
        return np.concatenate([self.free, 3 * self.n_beads + np.arange(1, self.n_bonds)])

    def unpack(
        self, y: Float[Array, " state"]
    ) -> tuple[Float[Array, "beads 3"], Float[Array, " bonds"]]:
        """Split the state into positions (beads, 3) and co-rotating angles psi (bonds,)."""
        k = 3 * self.n_beads
        return y[:k].reshape(self.n_beads, 3), y[k:]

    def pack(
        self, positions: Float[Array, "beads 3"], psi: Float[Array, " bonds"]
    ) -> Float[Array, " state"]:
        """The state of `positions` (beads, 3) and angles `psi` (bonds,)."""
        return jnp.concatenate([jnp.ravel(positions), psi])
