"""A state carried over to a rod of another number of bonds, with the same continuum
shape and twist profile.

At fixed L_p/L, C/A and omega/omega_c the continuum filament is the same whatever N:
its shape r(s)/L and its twist angle theta(s) are functions of s/L alone. A steady
state found at one N is therefore, after resampling, a close start for Newton's method
at another, which is how long filaments reach their relative equilibria without being
time-stepped there.
"""

import numpy as np
from jaxtyping import ArrayLike, Float

from ._rod import Rod
from ._shapes import straight


__all__ = ["resample_state"]


def resample_state(y: Float[ArrayLike, " state"], rod: Rod) -> np.ndarray:
    """The state `y` of a rod of any number of bonds N', resampled onto `rod` (N bonds).

    The bond directions, the bond lengths (so the stretch profile is kept) and the
    co-rotating twist angles psi are interpolated linearly in s/L between bond
    midpoints, and the positions rebuilt from the base bead by summing the bonds. The
    position coordinates `rod`'s base holds (the first bond, along +x, for a clamped
    base) are set to their values in the straight rod before the rest of the chain is
    built on them, and the driven angle psi_1 is kept.

    **Arguments:**

    - `y`: a state of a rod with N' bonds, shape `(4 N' + 3,)` (positions in a, psi
      in rad), base bead at the origin.
    - `rod`: the rod to resample onto.

    **Returns:** the state of `rod`, shape `(4 N + 3,)`.
    """
    y = np.asarray(y, dtype=float)
    if y.ndim != 1 or (y.size - 3) % 4 or y.size < 11:
        raise ValueError(f"y must be a state of shape (4 N' + 3,), N' >= 2, got {y.shape}.")
    old = (y.size - 3) // 4
    r = y[: 3 * (old + 1)].reshape(old + 1, 3)
    psi = y[3 * (old + 1) :]
    bonds = np.diff(r, axis=0)  # a t(s): the bond length is a whatever N
    s_old = (np.arange(old) + 0.5) / old
    n = rod.n_bonds
    s_new = (np.arange(n) + 0.5) / n
    # Directions and lengths apart: the chord between two tangents is shorter than they
    # are, and a stiff bond would pull on the difference.
    lengths = np.linalg.norm(bonds, axis=1)
    chords = np.stack([np.interp(s_new, s_old, bonds[:, k]) for k in range(3)], -1)
    new_bonds = chords / np.linalg.norm(chords, axis=1, keepdims=True)
    new_bonds *= np.interp(s_new, s_old, lengths)[:, None]
    new_psi = np.interp(s_new, s_old, psi)
    new_psi[0] = psi[0]
    # The held coordinates (all in the first two beads) first, then the chain from there.
    base = np.concatenate([r[0], r[0] + new_bonds[0]])
    held = np.asarray(rod.layout.held, dtype=int)
    base[held] = np.asarray(straight(rod))[:6][held]
    base = base.reshape(2, 3)
    positions = np.concatenate([base, base[1] + np.cumsum(new_bonds[1:], axis=0)])
    return np.concatenate([positions.ravel(), new_psi])
