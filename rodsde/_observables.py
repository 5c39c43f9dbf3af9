"""Observables of a driven filament (reduced units; x is the rotation axis).

Instantaneous observables take `(rod, t, y)` and are vmappable over saved states;
`observables` evaluates them all on a saved trajectory.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ._rod import Rod


__all__ = [
    "end_radius",
    "crankshaft_frequency",
    "base_velocity",
    "observables",
    "azimuth_rate",
    "classify",
    "TWIRLING",
    "OVERWHIRLING",
]

TWIRLING = "twirling"
OVERWHIRLING = "overwhirling"


def end_radius(rod: Rod, y: Float[Array, " state"]) -> Float[Array, ""]:
    """Distance R of the free end from the rotation axis, the x axis (a)."""
    r, _ = rod.unpack(y)
    return jnp.hypot(r[-1, 1], r[-1, 2])


def crankshaft_frequency(rod: Rod, t, y: Float[Array, " state"]) -> Float[Array, ""]:
    """Instantaneous angular velocity chi of the free end about the x axis (rad/tau0),
    (y z' - z y') / (y^2 + z^2) from the deterministic bead velocities."""
    r, _ = rod.unpack(y)
    v, _ = rod.unpack(rod.drift(t, y))
    ye, ze = r[-1, 1], r[-1, 2]
    return (ye * v[-1, 2] - ze * v[-1, 1]) / (ye**2 + ze**2)


def base_velocity(rod: Rod, t, y: Float[Array, " state"]) -> Float[Array, ""]:
    """Deterministic velocity V_par of the base bead along x (a/tau0); zero when
    clamped."""
    v, _ = rod.unpack(rod.drift(t, y))
    return v[0, 0]


def azimuth_rate(
    ts: Float[np.ndarray, " times"], positions: Float[np.ndarray, "times beads 3"]
) -> np.ndarray:
    """chi from the unwrapped azimuth of the free end, by centred differences between
    saved frames (rad/tau0); usable for thermal runs, where velocities are noise."""
    phi = np.unwrap(np.arctan2(positions[:, -1, 2], positions[:, -1, 1]))
    if len(ts) < 2:
        return np.zeros_like(phi)
    return np.gradient(phi, ts)


@eqx.filter_jit
def _instantaneous(rod: Rod, ts, ys):
    def one(t, y):
        r, theta = rod.configuration(t, y)
        e = rod.energy(r, theta)
        return dict(
            end_radius=end_radius(rod, y),
            chi_instantaneous=crankshaft_frequency(rod, t, y),
            base_torque=rod.base_torque(t, y),
            base_velocity=base_velocity(rod, t, y),
            omega=rod.drive(t) * jnp.ones(()),
            energy_stretch=e.stretch,
            energy_bend=e.bend,
            energy_twist=e.twist,
            twist_density=rod.strains(r, theta).twist,
        )

    return jax.vmap(one)(ts, ys)


def observables(rod: Rod, ts, ys) -> dict[str, np.ndarray]:
    """All observables on saved states `ys` (times, state) at times `ts`.

    Keys: `end_radius` R (a), `chi` (end azimuth rate from the saved frames, rad/tau0),
    `chi_instantaneous` (from the deterministic velocities), `base_torque` M (k_BT),
    `base_velocity` V_par (a/tau0), `omega`, `energy_stretch`, `energy_bend`,
    `energy_twist` (k_BT), `twist_density` Omega_3 at the interior beads (rad/a,
    shape (times, N-1)), `extension` (x of the free end over L).
    """
    ts = jnp.asarray(ts)
    ys = jnp.asarray(ys)
    out = {k: np.asarray(v) for k, v in _instantaneous(rod, ts, ys).items()}
    positions = np.asarray(ys[:, : 3 * rod.n_beads]).reshape(len(ts), rod.n_beads, 3)
    out["chi"] = azimuth_rate(np.asarray(ts), positions)
    out["extension"] = (positions[:, -1, 0] - positions[:, 0, 0]) / rod.n_bonds
    return out


def classify(extension: float, end_radius_over_length: float) -> str:
    """Label a steady state: twirling if the rod is straight along the axis
    (extension > 0.95 and R/L < 0.05), overwhirling otherwise (the bent state; near
    onset no stable small-amplitude whirling exists)."""
    if extension > 0.95 and end_radius_over_length < 0.05:
        return TWIRLING
    return OVERWHIRLING
