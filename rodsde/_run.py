"""Chunked, resumable simulations that stream into a results file."""

import dataclasses
import json
import math
import os
import time
from collections.abc import Callable

import diffrax as dfx
import jax
import jax.numpy as jnp
import numpy as np
import xarray as xr

from ._io import open_results, ResultsFile
from ._observables import observables
from ._rod import Rod
from ._solve import max_stable_step, solve_deterministic, solve_thermal


__all__ = ["RunConfig", "simulate", "ChunkReport"]


@dataclasses.dataclass(frozen=True)
class RunConfig:
    """How to integrate (times in tau0).

    - `t_end`: final time, > 0.
    - `chunks`: the run is split into this many chunks, each appended to the file.
    - `saves_per_chunk`: frames saved per chunk.
    - `dt`: thermal step; `None` picks `dt_safety` x the largest stable explicit step.
    - `dt_safety`: fraction of the stability limit used when `dt` is `None`.
    - `seed`: random seed of the thermal noise.
    - `rtol`, `atol`: zero-temperature step tolerances.
    """

    t_end: float
    chunks: int = 10
    saves_per_chunk: int = 20
    dt: float | None = None
    dt_safety: float = 0.5
    seed: int = 0
    rtol: float = 1e-6
    atol: float = 1e-6

    def __post_init__(self):
        if not (math.isfinite(self.t_end) and self.t_end > 0):
            raise ValueError(f"t_end must be finite and > 0 (tau0), got {self.t_end!r}.")
        if int(self.chunks) != self.chunks or self.chunks < 1:
            raise ValueError(f"chunks must be an integer >= 1, got {self.chunks!r}.")
        if int(self.saves_per_chunk) != self.saves_per_chunk or self.saves_per_chunk < 1:
            raise ValueError(
                f"saves_per_chunk must be an integer >= 1, got {self.saves_per_chunk!r}."
            )
        if self.dt is not None and not (math.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"dt must be finite and > 0 (tau0), got {self.dt!r}.")
        if not 0 < self.dt_safety <= 1:
            raise ValueError(f"dt_safety must be in (0, 1], got {self.dt_safety!r}.")
        for name in ("rtol", "atol"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}.")


@dataclasses.dataclass(frozen=True)
class ChunkReport:
    """Progress of one finished chunk, passed to the `progress` callback."""

    chunk: int
    chunks: int
    t: float
    end_radius: float
    chi: float
    base_torque: float
    wall: float
    steps: int


def _thermal_step(rod: Rod, y0, config: RunConfig) -> tuple[float, float]:
    limit = max_stable_step(rod, y0)
    if config.dt is None:
        return config.dt_safety * limit, limit
    if config.dt > limit:
        raise ValueError(
            f"dt = {config.dt:.3g} tau0 is above the explicit stability limit for these "
            f"parameters; the largest stable step is {limit:.3g} tau0."
        )
    return config.dt, limit


def simulate(
    rod: Rod,
    y0,
    config: RunConfig,
    path: str | os.PathLike,
    *,
    attrs: dict | None = None,
    resume: bool = False,
    progress: Callable[[ChunkReport], None] | None = None,
) -> xr.Dataset:
    """Run `rod` from `y0` (at t = 0) to `config.t_end`, appending each chunk to the
    results file at `path`, and return the file's contents as an `xarray.Dataset`.

    Zero temperature (`rod.temperature == 0`) uses the adaptive implicit solver, a
    thermal rod the fixed-step `GeometricEulerMaruyama` with noise keyed on the step
    index. With `resume=True` an existing file for the same parameters is continued
    from its last completed chunk; the continuation is the trajectory an uninterrupted
    run would have produced. If a chunk fails, the frames it reached are kept and a
    `RuntimeError` says where it stopped.
    """
    thermal = float(rod.temperature) > 0
    y0 = jnp.asarray(y0, dtype=float)
    if y0.shape != (rod.state_size,):
        raise ValueError(f"y0 must have shape ({rod.state_size},), got {y0.shape}.")
    attrs = dict(attrs or {})
    results = ResultsFile(path)
    chunk_time = config.t_end / config.chunks
    meta = dict(
        attrs,
        run=dataclasses.asdict(config),
        thermal=thermal,
        base=rod.base,
        mobility=type(rod.mobility).__name__,
        frame=type(rod.frame).__name__,
    )
    if thermal:
        dt, limit = _thermal_step(rod, y0, config)
        # Whole steps per chunk, a multiple of the save interval, never above dt.
        steps_per_chunk = max(1, math.ceil(chunk_time / dt))
        save_every = max(1, steps_per_chunk // config.saves_per_chunk)
        steps_per_chunk = save_every * math.ceil(steps_per_chunk / save_every)
        dt = chunk_time / steps_per_chunk
        meta.update(
            solver="GeometricEulerMaruyama",
            dt=dt,
            dt_stability_limit=limit,
            save_every=save_every,
            seed=config.seed,
        )
    else:
        meta.update(solver="Kvaerno5 + PIDController", rtol=config.rtol, atol=config.atol)

    start, y, dt_last = 0, y0, None
    if resume and os.path.exists(path):
        old = results.attributes()
        if json_equal(old, meta):
            done, dt_prev = results.progress()
            if done >= 0:
                _, positions, psi = results.last_frame()
                y = rod.pack(jnp.asarray(positions), jnp.asarray(psi))
                start = done + 1
                dt_last = None if math.isnan(dt_prev) else dt_prev
        else:
            raise ValueError(
                f"cannot resume {os.fspath(path)}: it was written with other parameters."
            )
    if start == 0:
        results.create(rod.n_bonds, meta)
    key = jax.random.PRNGKey(config.seed)

    for chunk in range(start, config.chunks):
        wall = time.perf_counter()
        t0 = chunk * chunk_time
        if thermal:
            sol = solve_thermal(
                rod,
                y,
                jnp.asarray(t0),
                steps_per_chunk,
                jnp.asarray(dt),
                key,
                save_every=save_every,
            )
        else:
            ts = jnp.linspace(t0, t0 + chunk_time, config.saves_per_chunk + 1)
            sol = solve_deterministic(
                rod,
                y,
                ts,
                rtol=config.rtol,
                atol=config.atol,
                # Always an array, so that every chunk reuses one compilation.
                dt0=jnp.asarray(1e-4 * chunk_time if dt_last is None else dt_last),
            )
        ts, ys = np.asarray(sol.ts), np.asarray(sol.ys)
        keep = np.all(np.isfinite(ys), axis=1) & np.isfinite(ts)
        failed = bool(sol.result != dfx.RESULTS.successful) or not keep.all()
        if not thermal and chunk > 0:
            keep[0] = False  # the chunk's first frame is the previous chunk's last
        ts, ys = ts[keep], ys[keep]
        if len(ts):
            obs = observables(rod, ts, ys)
            positions = ys[:, : 3 * rod.n_beads].reshape(len(ts), rod.n_beads, 3)
            results.append(chunk, ts, positions, ys[:, 3 * rod.n_beads :], obs, float(sol.dt_last))
            y = jnp.asarray(ys[-1])
        if failed:
            reached = float(ts[-1]) if len(ts) else t0
            raise RuntimeError(
                f"chunk {chunk} stopped at t = {reached:.6g} tau0 "
                f"(solver result: {sol.result}); "
                f"frames up to there are saved in {os.fspath(path)}."
            )
        dt_last = float(sol.dt_last)
        if progress is not None:
            progress(
                ChunkReport(
                    chunk=chunk,
                    chunks=config.chunks,
                    t=float(ts[-1]),
                    end_radius=float(obs["end_radius"][-1]),
                    chi=float(obs["chi"][-1]),
                    base_torque=float(obs["base_torque"][-1]),
                    wall=time.perf_counter() - wall,
                    steps=int(sol.num_steps),
                )
            )
    return open_results(path)


def json_equal(a: dict, b: dict) -> bool:
    return json.loads(json.dumps(a, sort_keys=True, default=str)) == json.loads(
        json.dumps(b, sort_keys=True, default=str)
    )
