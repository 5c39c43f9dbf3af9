"""Observables of a driven filament (reduced units; x is the rotation axis).

Instantaneous observables take `(rod, t, y)` and are vmappable over saved states;
`observables` evaluates them all on a solved stretch of trajectory and returns them as
one typed `Observables`.
"""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from ._energy import strains
from ._exported import disk_cached
from ._rod import Rod


__all__ = [
    "end_radius",
    "crankshaft_frequency",
    "base_velocity",
    "helicity",
    "observables",
    "Observables",
]


class Observables(eqx.Module):
    """Observables at the saved times of a trajectory (NumPy arrays, shape `(times,)`
    unless stated).

    - `time`: t (tau0).
    - `end_radius`: distance R of the free end from the x axis (a).
    - `end_azimuth`: azimuth of the free end about x, accumulated inside the
      integration (rad); never aliased by the save interval.
    - `chi`: crankshaft frequency, the time derivative of `end_azimuth` by centred
      differences (rad/tau0): the mean whirl rate over neighbouring save intervals, valid
      at any save interval and with noise.
    - `chi_instantaneous`: angular velocity of the free end from the deterministic bead
      velocities (rad/tau0); exact at zero temperature, meaningless for a noisy shape
      (the stiff modes' restoring velocities dominate it).
    - `base_torque`: torque M of the motor on the driven bond (k_BT).
    - `base_velocity`: deterministic velocity V_par of the base along x (a/tau0).
    - `omega`: drive frequency (rad/tau0).
    - `energy_stretch`, `energy_bend`, `energy_twist`: elastic energies (k_BT).
    - `twist_density`: Omega_3 at the vertices (the N - 1 interior beads, rad/a), shape
      `(times, vertices)`.
    - `extension`: (x_end - x_base) / L.
    """

    time: np.ndarray
    end_radius: np.ndarray
    end_azimuth: np.ndarray
    chi: np.ndarray
    chi_instantaneous: np.ndarray
    base_torque: np.ndarray
    base_velocity: np.ndarray
    omega: np.ndarray
    energy_stretch: np.ndarray
    energy_bend: np.ndarray
    energy_twist: np.ndarray
    twist_density: np.ndarray
    extension: np.ndarray

    def as_dict(self) -> dict[str, np.ndarray]:
        """The observables by name."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    def __getitem__(self, index) -> "Observables":
        """The observables at the frames `index` (an integer keeps a length-1 axis)."""
        if isinstance(index, int):
            index = slice(index, index + 1 if index != -1 else None)
        return jax.tree.map(lambda x: x[index], self)

    def __len__(self) -> int:
        return len(self.time)


def end_radius(rod: Rod, y: Float[Array, " state"]) -> Float[Array, ""]:
    """Distance R of the free end from the rotation axis, the x axis (a)."""
    r, _ = rod.unpack(y)
    return jnp.hypot(r[-1, 1], r[-1, 2])


def _end_angular_velocity(r, v):
    """(y z' - z y') / (y^2 + z^2) of the free end, from positions and velocities."""
    ye, ze = r[-1, 1], r[-1, 2]
    return (ye * v[-1, 2] - ze * v[-1, 1]) / (ye**2 + ze**2)


def crankshaft_frequency(rod: Rod, t, y: Float[Array, " state"]) -> Float[Array, ""]:
    """Instantaneous angular velocity chi of the free end about the x axis (rad/tau0),
    (y z' - z y') / (y^2 + z^2) from the deterministic bead velocities."""
    r, _ = rod.unpack(y)
    v, _ = rod.unpack(rod.drift(t, y))
    return _end_angular_velocity(r, v)


def base_velocity(rod: Rod, t, y: Float[Array, " state"]) -> Float[Array, ""]:
    """Deterministic velocity V_par of the base bead along x (a/tau0); zero when
    clamped."""
    v, _ = rod.unpack(rod.drift(t, y))
    return v[0, 0]


def helicity(positions: Float[Array, "beads 3"]) -> Float[Array, ""]:
    """sum_i (t_i x t_(i+1)) . t_(i+2) over the bond tangents: the handedness of the
    shape, a pseudoscalar (it flips sign in a mirror)."""
    u = positions[1:] - positions[:-1]
    t = u / jnp.linalg.norm(u, axis=-1, keepdims=True)
    return jnp.sum(jnp.sum(jnp.cross(t[:-2], t[1:-1]) * t[2:], axis=-1))


@eqx.filter_jit
def _instantaneous(rod: Rod, ts, ys):
    def one(t, y):
        r, theta = rod.configuration(t, y)
        e = rod.energy(r, theta)
        v, _ = rod.unpack(rod.drift(t, y))  # one drift for chi and V_par
        return dict(
            end_radius=end_radius(rod, y),
            chi_instantaneous=_end_angular_velocity(r, v),
            base_torque=rod.base_torque(t, y),
            base_velocity=v[0, 0],
            omega=rod.drive(t) * jnp.ones(()),
            energy_stretch=e.stretch,
            energy_bend=e.bend,
            energy_twist=e.twist,
            twist_density=strains(r, theta, rod.frame).twist,
            extension=(r[-1, 0] - r[0, 0]) / rod.n_bonds,
        )

    return jax.vmap(one)(ts, ys)


_INSTANTANEOUS = (
    "end_radius chi_instantaneous base_torque base_velocity omega energy_stretch "
    "energy_bend energy_twist twist_density extension"
).split()
# Loaded from disk by a later process, where a folder for it is enabled.
_instantaneous_cached = disk_cached(
    _instantaneous, lambda *args, **kwargs: jax.tree.structure(dict.fromkeys(_INSTANTANEOUS, 0))
)


def rate(ts: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Time derivative of a saved series by centred differences (one-sided at the ends);
    zero for a single frame."""
    if len(ts) < 2:
        return np.zeros_like(values)
    return np.gradient(values, ts)


def observables(
    rod: Rod,
    ts: Float[ArrayLike, " times"],
    ys: Float[ArrayLike, "times state"],
    end_azimuth: Float[ArrayLike, " times"],
) -> Observables:
    """All observables on saved states `ys` (times, state) at times `ts`, with the
    accumulated `end_azimuth` (rad) that every solve returns (`Solution.end_azimuth`).

    Typically `observables(rod, sol.ts, sol.ys, sol.end_azimuth)`.
    """
    ts = jnp.asarray(ts, dtype=float)
    ys = jnp.asarray(ys, dtype=float)
    if ys.ndim != 2 or ys.shape != (ts.shape[0], rod.state_size):
        raise ValueError(
            f"ys must have shape (len(ts), {rod.state_size}) = ({ts.shape[0]}, "
            f"{rod.state_size}), got {ys.shape}."
        )
    azimuth = np.asarray(end_azimuth, dtype=float)
    if azimuth.shape != ts.shape:
        raise ValueError(f"end_azimuth must have shape {ts.shape}, got {azimuth.shape}.")
    out = {k: np.asarray(v) for k, v in _instantaneous_cached(rod, ts, ys).items()}
    t = np.asarray(ts)
    return Observables(time=t, end_azimuth=azimuth, chi=rate(t, azimuth), **out)
