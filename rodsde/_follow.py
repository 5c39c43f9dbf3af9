"""Chunked runs that follow the rotation: measure chi, turn the frame once the rod is
bent, recentre a sliding base, stop when the outcome is certain.

Times in tau0. At zero temperature each chunk is an adaptive solve in a frame turning
about x at the crankshaft frequency of the chunk's initial state, where a whirling rod
is nearly at rest (an overwhirled chunk takes ~18 Kvaerno5 steps per tau0 there against
~200 in the lab). A thermal chunk is a fixed-step solve in the lab. Because every
choice a chunk makes (its frame, its first step) is a function of its initial state and
the previous chunk's step size, a run resumed from a saved chunk is the run that would
have happened.
"""

import dataclasses
import math
from collections.abc import Iterator

import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, PRNGKeyArray

from ._exported import disk_cached
from ._observables import crankshaft_frequency, Observables, observables, rate
from ._rod import Rod
from ._solve import solve_deterministic, solve_thermal, turning_frame_refusal
from ._states import FOLD_EXTENSION, is_straight


__all__ = ["StopRule", "Chunk", "follow", "frame_rate", "Trajectory", "collect"]

# r_max/L above which a zero-temperature chunk turns with the rod, r_max the largest
# distance of a bead from the axis
TURN_WHEN = 0.05


@dataclasses.dataclass(frozen=True)
class StopRule:
    """When a followed run may stop before its duration is up; every rule is optional
    and is checked on the last frame of each chunk.

    - `straightened`: R/L < `straightened` and extension > 1 - `straightened` (the rod
      has returned to twirling).
    - `folded_chunks`: the free end has been behind the base plane (extension < 0) at
      the end of this many consecutive chunks (the rod is overwhirled).
    - `steady`: the chunk means of chi and of the base torque M changed by less than
      this fraction between two consecutive folded chunks (a steady overwhirled state).
    """

    straightened: float | None = None
    folded_chunks: int | None = None
    steady: float | None = None

    def __post_init__(self):
        if self.straightened is not None and not 0 < self.straightened < 1:
            raise ValueError(f"straightened must be in (0, 1), got {self.straightened!r}.")
        if self.folded_chunks is not None and (
            int(self.folded_chunks) != self.folded_chunks or self.folded_chunks < 1
        ):
            raise ValueError(f"folded_chunks must be an integer >= 1, got {self.folded_chunks!r}.")
        if self.steady is not None and not self.steady > 0:
            raise ValueError(f"steady must be > 0, got {self.steady!r}.")


class Chunk(eqx.Module):
    """One integrated chunk of a followed run.

    - `index`: chunk number, from 0.
    - `ts`, `ys`: save times (tau0) and lab-frame states `(times, state)`. The first
      chunk of a zero-temperature run starts with the initial frame; every other chunk
      holds only frames after its start.
    - `observables`: `Observables` at `ts`.
    - `frame_rotation`: rate of the frame the chunk was solved in (rad/tau0); 0 in the
      lab.
    - `base_offset`: x of the base bead at the chunk's start (a); the solve ran with the
      rod shifted back by it, and `ys` has it added back.
    - `num_steps`: solver steps. `dt_next`: the step to start the next chunk with (tau0).
    - `result`: the solver's `diffrax.RESULTS`; `ts`, `ys` hold only the frames before
      a failure.
    - `stop`: why the run ends after this chunk, `None` if it goes on: `"straightened"`,
      `"folded"`, `"steady"` (see `StopRule`), `"duration"` or `"failed"`.
    """

    index: int
    ts: np.ndarray
    ys: np.ndarray
    observables: Observables | None
    frame_rotation: float
    base_offset: float
    num_steps: int
    dt_next: float
    result: dfx.RESULTS
    stop: str | None

    @property
    def failed(self) -> bool:
        return self.stop == "failed"


def frame_rate(rod: Rod, t: float, y: Float[Array, " state"], turn_when: float | None) -> float:
    """Rotation rate of the frame a zero-temperature chunk starting at (t, y) is solved in:
    the instantaneous crankshaft frequency once the rod is bent, its farthest bead more
    than `turn_when` L from the axis, else 0 (the lab); 0 for
    a rod with intrinsic curvature, whose dynamics is not invariant under rotations about
    x, or for a rod whose reference frame does not turn with it (`LabFrame`)."""
    if turn_when is None or turning_frame_refusal(rod) is not None:
        return 0.0
    t, y = jnp.asarray(t, dtype=float), jnp.asarray(y, dtype=float)
    radius, chi = _radius_and_chi_cached(rod, t, y)
    if float(radius) / rod.n_bonds <= turn_when:
        return 0.0
    chi = float(chi)
    return chi if math.isfinite(chi) else 0.0


@eqx.filter_jit
def _radius_and_chi(rod, t, y):
    # The farthest bead, not the end: the hook of a rod overwhirled well above omega_c
    # holds its end within 0.02 L of the axis while its middle is far from it.
    r, _ = rod.unpack(y)
    return jnp.max(jnp.hypot(r[:, 1], r[:, 2])), crankshaft_frequency(rod, t, y)


_radius_and_chi_cached = disk_cached(
    _radius_and_chi, lambda *args, **kwargs: jax.tree.structure((0, 0))
)


def _slides_along_x(rod: Rod) -> bool:
    return 0 not in rod.layout.held


def _shift_x(rod: Rod, ys, dx: float):
    n3 = 3 * rod.n_beads
    return ys.at[..., 0:n3:3].add(dx)


def follow(
    rod: Rod,
    y0: Float[Array, " state"],
    *,
    duration: float,
    chunk_time: float,
    saves_per_chunk: int = 1,
    t0: float = 0.0,
    first_chunk: int = 0,
    stop: StopRule | None = None,
    end_azimuth: float | None = None,
    turn_when: float | None = TURN_WHEN,
    rtol: float = 1e-6,
    atol: float = 1e-6,
    dt0: float | None = None,
    max_steps: int = 200_000,
    dt: float | None = None,
    key: PRNGKeyArray | None = None,
    solver: dfx.AbstractSolver | None = None,
) -> Iterator[Chunk]:
    """Integrate `rod` from `y0` at `t0` in chunks of `chunk_time`, yielding each `Chunk`
    as it finishes, for at most `duration` (all in tau0).

    Zero temperature (`rod.temperature == 0`): adaptive Kvaerno5 solves at `rtol`,
    `atol`, each in the frame `frame_rate` gives for its initial state (`turn_when=None`
    stays in the lab), with `solver` (default: `ChordKvaerno5`). Thermal:
    `round(chunk_time / dt)` fixed steps of `dt` with `solver` (default
    `GeometricEulerMaruyama`) and the noise keyed on `key` and the
    step index, a multiple of `saves_per_chunk`. Either way an axially sliding or free
    base is shifted back to x = 0 before each chunk (the dynamics is invariant along x),
    and the accumulated end azimuth continues from `end_azimuth` (default: that of
    `y0`) across chunks.

    `first_chunk` numbers the first chunk (to resume a run at chunk k from its saved
    state at t0 = k chunk_time). A chunk whose solve fails is yielded with the frames it
    reached and `stop="failed"`, and the run ends.
    """
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be finite and > 0 (tau0), got {duration!r}.")
    if not (math.isfinite(chunk_time) and chunk_time > 0):
        raise ValueError(f"chunk_time must be finite and > 0 (tau0), got {chunk_time!r}.")
    if int(saves_per_chunk) != saves_per_chunk or saves_per_chunk < 1:
        raise ValueError(f"saves_per_chunk must be an integer >= 1, got {saves_per_chunk!r}.")
    if turn_when is not None and not turn_when >= 0:
        raise ValueError(f"turn_when must be >= 0 (r_max/L) or None, got {turn_when!r}.")
    y = jnp.asarray(y0, dtype=float)
    if y.shape != (rod.state_size,):
        raise ValueError(f"y0 must have shape ({rod.state_size},), got {y.shape}.")
    thermal = float(rod.temperature) > 0
    if thermal:
        if dt is None or key is None:
            raise ValueError("a thermal rod needs the step dt (tau0) and a PRNG key.")
        n_steps = round(chunk_time / dt)
        if n_steps < 1 or abs(n_steps * dt - chunk_time) > 1e-9 * chunk_time:
            raise ValueError(
                f"chunk_time ({chunk_time!r}) must be a whole number of steps dt ({dt!r})."
            )
        if n_steps % saves_per_chunk:
            raise ValueError(
                f"the {n_steps} steps of a chunk must be a multiple of saves_per_chunk "
                f"({saves_per_chunk})."
            )
    stop = StopRule() if stop is None else stop
    n_chunks = max(1, round(duration / chunk_time))
    slides = _slides_along_x(rod)
    k = 3 * (rod.n_beads - 1)
    # Host copies for the bookkeeping: indexing a device array compiles a program.
    host = np.asarray(y)
    phi = float(np.arctan2(host[k + 2], host[k + 1])) if end_azimuth is None else end_azimuth
    folded, previous_means = 0, None
    for i in range(n_chunks):
        index = first_chunk + i
        start = t0 + i * chunk_time
        host = np.asarray(y)
        offset = float(host[0]) if slides else 0.0
        shifted = _shift_x(rod, y, -offset) if offset else y
        if thermal:
            frame = 0.0
            sol = solve_thermal(
                rod,
                shifted,
                jnp.asarray(start, dtype=float),
                n_steps,
                jnp.asarray(dt, dtype=float),
                key,
                save_every=n_steps // saves_per_chunk,
                solver=solver,
            )
        else:
            frame = frame_rate(rod, start, y, turn_when)
            ts = jnp.linspace(start, start + chunk_time, saves_per_chunk + 1)
            sol = solve_deterministic(
                rod,
                shifted,
                ts,
                rtol=rtol,
                atol=atol,
                # Always an array, so that every chunk reuses one compilation.
                dt0=jnp.asarray(1e-4 * chunk_time if dt0 is None else dt0, dtype=float),
                max_steps=max_steps,
                solver=solver,
                frame_rotation=frame,
            )
        ts_, ys_ = np.asarray(sol.ts), np.asarray(sol.ys)
        azimuth = np.asarray(sol.end_azimuth)
        keep = np.all(np.isfinite(ys_), axis=1) & np.isfinite(ts_) & np.isfinite(azimuth)
        failed = bool(sol.result != dfx.RESULTS.successful) or not keep.all()
        # Continue the accumulated azimuth of the previous chunk.
        start_azimuth = np.arctan2(host[k + 2], host[k + 1])  # a shift along x keeps it
        azimuth = azimuth + (float(phi) - float(start_azimuth))
        ys_ = np.asarray(_shift_x(rod, jnp.asarray(ys_), offset)) if offset else ys_
        if keep.any():
            # Observables on every frame (one compilation for every chunk), then the start
            # frame is dropped where it repeats the previous chunk's last.
            obs = observables(
                rod, ts_, np.where(keep[:, None], ys_, 0.0), np.where(keep, azimuth, 0.0)
            )
            obs = jax.tree.map(lambda x: x[keep], obs)
            obs = eqx.tree_at(lambda o: o.chi, obs, rate(ts_[keep], azimuth[keep]))
        ts_, ys_, azimuth = ts_[keep], ys_[keep], azimuth[keep]
        if not thermal and index > 0 and keep[0]:
            ts_, ys_, azimuth = ts_[1:], ys_[1:], azimuth[1:]
            obs = obs[1:]
        reason = None
        if failed:
            reason = "failed"
        elif len(ts_):
            ext = float(obs.extension[-1])
            radius = float(obs.end_radius[-1]) / rod.n_bonds
            folded = folded + 1 if ext < FOLD_EXTENSION else 0
            means = (float(np.mean(obs.chi)), float(np.mean(obs.base_torque)))
            if stop.straightened is not None and is_straight(ext, radius, stop.straightened):
                reason = "straightened"
            elif stop.folded_chunks is not None and folded >= stop.folded_chunks:
                reason = "folded"
            elif (
                stop.steady is not None
                and folded >= 2
                and previous_means is not None
                and all(
                    abs(a - b) <= stop.steady * max(abs(a), 1e-12)
                    for a, b in zip(means, previous_means)
                )
            ):
                reason = "steady"
            previous_means = means if folded else None
            if reason is None and i == n_chunks - 1:
                reason = "duration"
        if not len(ts_):
            obs = None
        if reason is None:
            # The next chunk's start, on the device before this chunk is handed out, so
            # that whatever the caller times or counts for it includes the transfer.
            y, phi = jnp.asarray(ys_[-1]), float(azimuth[-1])
            dt0 = float(sol.mean_step)
        yield Chunk(
            index=index,
            ts=ts_,
            ys=ys_,
            observables=obs,
            frame_rotation=frame,
            base_offset=offset,
            num_steps=int(sol.num_steps),
            dt_next=float(sol.mean_step),
            result=sol.result,
            stop=reason,
        )
        if reason is not None:
            return


class Trajectory(eqx.Module):
    """Chunks of a followed run joined: `ts` (tau0), `ys` (times, state), `observables`,
    `stop` (why it ended), `num_steps` (all chunks) and `chunks` (how many)."""

    ts: np.ndarray
    ys: np.ndarray
    observables: Observables
    stop: str | None
    num_steps: int
    chunks: int

    @property
    def state(self) -> Array:
        """The last saved state."""
        return jnp.asarray(self.ys[-1])


def collect(chunks) -> Trajectory:
    """Run a `follow` generator to its end and join its chunks into one `Trajectory`.
    Raises `RuntimeError` if a chunk failed (saying where)."""
    parts = list(chunks)
    done = [c for c in parts if len(c.ts)]
    if parts and parts[-1].failed:
        reached = float(done[-1].ts[-1]) if done else float("nan")
        raise RuntimeError(
            f"chunk {parts[-1].index} failed at t = {reached:.6g} tau0 "
            f"(solver result: {parts[-1].result})."
        )
    if not done:
        raise ValueError("the run produced no frames.")
    return Trajectory(
        ts=np.concatenate([c.ts for c in done]),
        ys=np.concatenate([c.ys for c in done]),
        observables=jax.tree.map(lambda *x: np.concatenate(x), *[c.observables for c in done]),
        stop=parts[-1].stop,
        num_steps=sum(c.num_steps for c in parts),
        chunks=len(parts),
    )
