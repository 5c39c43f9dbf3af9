"""Drive schedules omega(t) for the base rotation theta_1' = omega(t).

Frequencies in reduced units mu0 k_BT / a^2, times in tau0 = a^2 / (mu0 k_BT).
"""

import abc
from collections.abc import Sequence

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float


__all__ = ["AbstractDrive", "ConstantDrive", "StepDrive", "step_ramp", "change_drive"]


class AbstractDrive(eqx.Module):
    """A drive frequency as a function of time."""

    @abc.abstractmethod
    def __call__(self, t: Float[ArrayLike, ""]) -> Float[Array, ""]:
        """omega(t) in reduced units."""

    @abc.abstractmethod
    def phase(self, t: Float[ArrayLike, ""]) -> Float[Array, ""]:
        """Drive angle Theta(t) = integral of omega from 0 to t (rad)."""

    @abc.abstractmethod
    def peak(self) -> Float[Array, ""]:
        """Largest |omega| the drive reaches."""


class ConstantDrive(AbstractDrive):
    """omega(t) = omega."""

    omega: Float[Array, ""]

    def __init__(self, omega: Float[ArrayLike, ""]):
        self.omega = jnp.asarray(omega, dtype=float)

    def __call__(self, t):
        return self.omega

    def phase(self, t):
        return self.omega * t

    def peak(self):
        return jnp.abs(self.omega)


class StepDrive(AbstractDrive):
    """Piecewise-constant omega: `omegas[k]` for `k * hold <= t < (k + 1) * hold`,
    and the last value afterwards (the paper's stepwise ramps, Fig. 1e-f)."""

    omegas: Float[Array, " levels"]
    hold: Float[Array, ""]

    def __init__(self, omegas: ArrayLike | Sequence[float], hold: float | ArrayLike):
        omegas = np.asarray(omegas, dtype=float)
        if omegas.ndim != 1 or omegas.size == 0 or not np.all(np.isfinite(omegas)):
            raise ValueError("omegas must be a non-empty 1-d array of finite frequencies.")
        if not np.isfinite(hold) or float(hold) <= 0:
            raise ValueError(f"hold (time per level, tau0) must be > 0, got {hold!r}.")
        self.omegas = jnp.asarray(omegas)
        self.hold = jnp.asarray(hold, dtype=float)

    def __call__(self, t):
        k = jnp.clip(jnp.floor(t / self.hold), 0, self.omegas.shape[0] - 1)
        return self.omegas[k.astype(int)]

    def phase(self, t):
        k = jnp.clip(jnp.floor(t / self.hold), 0, self.omegas.shape[0] - 1).astype(int)
        before = self.hold * (jnp.cumsum(self.omegas) - self.omegas)
        return before[k] + self.omegas[k] * (t - k.astype(self.hold.dtype) * self.hold)

    def peak(self):
        return jnp.max(jnp.abs(self.omegas))

    def level_times(self) -> Float[Array, " levels"]:
        """Start time of every level (tau0)."""
        return jnp.arange(self.omegas.shape[0], dtype=self.hold.dtype) * self.hold


def step_ramp(start: float, stop: float, step: float, hold: float, down: bool = False) -> StepDrive:
    """Levels start, start + step, ..., stop (inclusive); with `down=True` the ramp goes
    back down to `start` afterwards (a hysteresis loop)."""
    if step <= 0:
        raise ValueError(f"step must be > 0, got {step!r}.")
    n = int(round((stop - start) / step))
    if n < 0:
        raise ValueError(f"stop ({stop}) must be >= start ({start}).")
    up = start + step * np.arange(n + 1)
    levels = np.concatenate([up, up[-2::-1]]) if down else up
    return StepDrive(levels, hold)


def change_drive(rod, y: Float[Array, " state"], t: float, drive: "AbstractDrive | float"):
    """The rod with a new drive from time `t` on, and its state `y` re-expressed so that
    the absolute twist angles theta = psi + Theta(t) are continuous across the change.

    **Arguments:**

    - `rod`: a `rodsde.Rod`.
    - `y`: its state at `t` (co-rotating angles psi are relative to the drive phase).
    - `t`: the time of the change (tau0).
    - `drive`: the new `AbstractDrive`, or a frequency omega for a `ConstantDrive`.

    **Returns:** `(rod, y)` with the new drive.
    """
    import equinox as eqx

    if not isinstance(drive, AbstractDrive):
        value = np.asarray(drive, dtype=float)
        if value.shape != () or not np.isfinite(value):
            raise ValueError(f"drive (omega) must be a finite scalar, got {drive!r}.")
        drive = ConstantDrive(value)
    new = eqx.tree_at(lambda m: m.drive, rod, drive)
    r, psi = rod.unpack(jnp.asarray(y, dtype=float))
    return new, new.pack(r, psi + rod.drive.phase(t) - drive.phase(t))
