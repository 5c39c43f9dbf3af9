"""Batched thermal runs: many members (seeds, stiffnesses, ramps) integrated side by side.

Members are rods of equal shape (the same N, base, mobility and frame; their parameters
and drives may differ) with their own initial state, noise key and step. They run in a
fixed number of slots, as one vmapped, compiled integrator; a slot whose member has
finished takes the next member from the queue, so a sweep of unequal runs keeps every
slot busy. Times in tau0.
"""

import dataclasses
from collections.abc import Callable, Sequence

import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import PRNGKeyArray

from ._analysis import first_crossing, running_mean
from ._exported import disk_cached
from ._observables import _INSTANTANEOUS, _instantaneous, Observables, rate
from ._rod import Rod
from ._solve import solve_thermal
from ._solvers import thermal_solver
from ._states import FOLD_EXTENSION


__all__ = ["Member", "MemberRun", "run_ensemble", "FoldStop"]


class Member(eqx.Module):
    """One run of an ensemble: `rod` (thermal), initial state `y0` at t = 0, noise `key`,
    step `dt` (tau0) and at most `steps` steps."""

    rod: Rod
    y0: jax.Array
    key: PRNGKeyArray
    dt: float = eqx.field(static=True)
    steps: int = eqx.field(static=True)


@dataclasses.dataclass(frozen=True)
class FoldStop:
    """End a member `after_steps` steps after it folds: the first saved frame at which
    its extension, averaged over the last `window` frames (`running_mean`), is below
    `FOLD_EXTENSION` (the free end behind the base plane)."""

    window: int = 20
    after_steps: int = 0

    def __post_init__(self):
        if int(self.window) != self.window or self.window < 1:
            raise ValueError(f"window must be an integer >= 1, got {self.window!r}.")
        if int(self.after_steps) != self.after_steps or self.after_steps < 0:
            raise ValueError(f"after_steps must be an integer >= 0, got {self.after_steps!r}.")

    def fold_frame(self, extension: np.ndarray) -> int | None:
        """Index of the frame at which the fold is detected, `None` if none."""
        return first_crossing(running_mean(extension, self.window), FOLD_EXTENSION)


@dataclasses.dataclass(frozen=True)
class MemberRun:
    """What one member produced: its saved `observables` (the frames after t = 0; the
    crankshaft frequency from the accumulated end azimuth), `state` (the last state;
    `None` if it failed),
    `steps` taken, `fold_frame` (index into the frames at which a `FoldStop` saw the
    fold, `None` if it did not or none was given) and `failed` (a non-finite state
    ended it; the frames before are kept)."""

    observables: Observables
    state: np.ndarray | None
    steps: int
    fold_frame: int | None
    failed: bool


@eqx.filter_jit
def _advance(rods, ys, t0s, dts, keys, azimuths, n_steps, save_every, solver):
    def one(rod, y, t0, dt, key, azimuth):
        sol = solve_thermal(rod, y, t0, n_steps, dt, key, save_every=save_every, solver=solver)
        frames = _instantaneous(rod, sol.ts, sol.ys)
        # The solve accumulates from atan2 of y's free end; continue `azimuth` instead.
        k = 3 * (rod.n_beads - 1)
        end_azimuth = sol.end_azimuth + (azimuth - jnp.arctan2(y[k + 2], y[k + 1]))
        return sol.ts, sol.ys[-1], end_azimuth, frames

    return eqx.filter_vmap(one)(rods, ys, t0s, dts, keys, azimuths)


def _advance_structure(*args, **kwargs):
    return jax.tree.structure((0, 0, 0, dict.fromkeys(_INSTANTANEOUS, 0)))


_advance_cached = disk_cached(_advance, _advance_structure)


def _stack(trees):
    return jax.tree.map(lambda *xs: jnp.stack(xs), *trees)


def _set(batch, i, tree):
    return jax.tree.map(lambda b, x: b.at[i].set(x), batch, tree)


def run_ensemble(
    members: Sequence[Member],
    *,
    chunk_steps: int,
    save_every: int,
    solver: dfx.AbstractSolver | None = None,
    slots: int | None = None,
    stop: FoldStop | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[MemberRun]:
    """Integrate every member, `slots` at a time (default: all), in compiled chunks of
    `chunk_steps` steps saving every `save_every` steps; returns one `MemberRun` per
    member, in the order given.

    Each member runs until it has taken `member.steps` steps (a multiple of
    `chunk_steps`), until `stop` says so, or until its state is no longer finite. The
    noise of a member depends only on its key and the step index, so its trajectory does
    not depend on the slot or on the other members. `solver` defaults to
    `LinearlyImplicitEulerMaruyama()`; all members use it with the same
    `chunk_steps`.
    """
    if not members:
        raise ValueError("members must not be empty.")
    if int(chunk_steps) != chunk_steps or chunk_steps < 1:
        raise ValueError(f"chunk_steps must be an integer >= 1, got {chunk_steps!r}.")
    if int(save_every) != save_every or save_every < 1 or chunk_steps % save_every:
        raise ValueError(
            f"save_every must be an integer >= 1 dividing chunk_steps ({chunk_steps}), "
            f"got {save_every!r}."
        )
    for i, m in enumerate(members):
        if float(m.rod.temperature) <= 0:
            raise ValueError(f"member {i}: the rod must be thermal (temperature > 0).")
        if m.steps < chunk_steps or m.steps % chunk_steps:
            raise ValueError(
                f"member {i}: steps ({m.steps}) must be a positive multiple of chunk_steps "
                f"({chunk_steps})."
            )
    solver = thermal_solver("implicit") if solver is None else solver
    slots = len(members) if slots is None else min(int(slots), len(members))
    if slots < 1:
        raise ValueError(f"slots must be >= 1, got {slots!r}.")
    queue = list(range(len(members)))
    # Longest first, so that the slots empty together.
    queue.sort(key=lambda i: -members[i].steps)
    k = 3 * (members[0].rod.n_beads - 1)

    def start(i):
        m = members[i]
        y = jnp.asarray(m.y0, dtype=float)
        return m.rod, y, 0.0, m.dt, m.key, float(jnp.arctan2(y[k + 2], y[k + 1]))

    running = [queue.pop(0) for _ in range(slots)]
    first = [start(i) for i in running]
    rods = _stack([f[0] for f in first])
    ys = jnp.stack([f[1] for f in first])
    t0s = jnp.asarray([f[2] for f in first], dtype=float)
    dts = jnp.asarray([f[3] for f in first], dtype=float)
    keys = jnp.stack([f[4] for f in first])
    azimuths = jnp.asarray([f[5] for f in first], dtype=float)
    parts = {i: [] for i in range(len(members))}
    steps = dict.fromkeys(range(len(members)), 0)
    folds = dict.fromkeys(range(len(members)))
    failed = dict.fromkeys(range(len(members)), False)
    fold_steps = {}
    last = {}
    chunk = 0
    while any(i is not None for i in running):
        ts, ylast, az, frames = _advance_cached(
            rods, ys, t0s, dts, keys, azimuths, chunk_steps, save_every, solver
        )
        ts, az, ylast_host = np.asarray(ts), np.asarray(az), np.asarray(ylast)
        frames = {name: np.asarray(v) for name, v in frames.items()}
        ys, t0s, azimuths = ylast, jnp.asarray(ts[:, -1]), jnp.asarray(az[:, -1])
        chunk += 1
        for slot, i in enumerate(running):
            if i is None:
                continue
            member_frames = {name: v[slot] for name, v in frames.items()}
            keep = (
                np.isfinite(ts[slot]) & np.isfinite(az[slot]) & np.isfinite(ylast_host[slot]).all()
            )
            for v in member_frames.values():
                keep &= np.all(np.isfinite(v.reshape(len(ts[slot]), -1)), axis=1)
            if not keep.all():
                keep[np.argmin(keep) :] = False
                failed[i] = True
            parts[i].append(
                (ts[slot][keep], az[slot][keep], {n: v[keep] for n, v in member_frames.items()})
            )
            steps[i] += chunk_steps
            last[i] = None if failed[i] else ylast_host[slot]
            finished = failed[i] or steps[i] >= members[i].steps
            if stop is not None and not finished:
                if folds[i] is None:
                    ext = np.concatenate([p[2]["extension"] for p in parts[i]])
                    folds[i] = stop.fold_frame(ext)
                    if folds[i] is not None:
                        fold_steps[i] = steps[i]  # seen at the end of this chunk
                if folds[i] is not None and steps[i] >= fold_steps[i] + stop.after_steps:
                    finished = True
            if not finished:
                continue
            if progress is not None:
                progress(
                    f"chunk {chunk}: member {i} done after {steps[i]} steps"
                    + (" (failed)" if failed[i] else "")
                    + ("" if folds[i] is None else ", folded")
                )
            running[slot] = None
            if queue:
                j = queue.pop(0)
                rod, y, t0, dt, key, phi = start(j)
                rods = _set(rods, slot, rod)
                ys = ys.at[slot].set(y)
                t0s = t0s.at[slot].set(t0)
                dts = dts.at[slot].set(dt)
                keys = keys.at[slot].set(key)
                azimuths = azimuths.at[slot].set(phi)
                running[slot] = j
    out = []
    for i in range(len(members)):
        ts = np.concatenate([p[0] for p in parts[i]])
        az = np.concatenate([p[1] for p in parts[i]])
        frames = {n: np.concatenate([p[2][n] for p in parts[i]]) for n in parts[i][0][2]}
        obs = Observables(time=ts, end_azimuth=az, chi=rate(ts, az), **frames)
        state = last.get(i)
        out.append(
            MemberRun(
                observables=obs,
                state=state,
                steps=steps[i],
                fold_frame=folds[i],
                failed=failed[i],
            )
        )
    return out
