"""Chunked, resumable simulations that stream into a results file."""

import dataclasses
import json
import math
import os
import time
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np
import xarray as xr

from ._esdirk import ChordKvaerno5
from ._follow import follow, StopRule, TURN_WHEN
from ._io import open_results, ResultsFile
from ._memory import check_memory, forms_dense_matrices
from ._rod import Rod
from ._shapes import twirling_state
from ._solve import default_ode_solver, jacobian_interval, max_stable_step
from ._solvers import (
    check_thermal_scheme,
    GeometricEulerMaruyama,
    LinearlyImplicitEulerMaruyama,
    thermal_solver,
)
from ._units import critical_frequency_theory


__all__ = [
    "RunConfig",
    "simulate",
    "ChunkReport",
    "choose_thermal_step",
    "ThermalStep",
    "thermal_displacement",
    "displacement_substeps",
    "twist_step_limit",
    "step_report",
    "SCHEMES",
]

SCHEMES = {
    "explicit": GeometricEulerMaruyama,
    "implicit": LinearlyImplicitEulerMaruyama,
}


@dataclasses.dataclass(frozen=True)
class RunConfig:
    """How to integrate (times in tau0).

    - `t_end`: final time, > 0.
    - `chunks`: the run is split into this many chunks, each appended to the file.
    - `saves_per_chunk`: frames saved per chunk.
    - `scheme`: thermal scheme, `"explicit"` (`GeometricEulerMaruyama`) or
      `"implicit"` (`LinearlyImplicitEulerMaruyama`).
    - `dt`: thermal step; `None` chooses it (see `choose_thermal_step`), and the choice is
      recorded in the results file.
    - `dt_safety`: fraction of the step limit used when `dt` is `None`.
    - `jacobian_every`: steps the implicit scheme keeps its Jacobian for (turned with the
      rod in between; see `LinearlyImplicitEulerMaruyama`), an integer >= 1; `None`
      means 1 (`rodsde.jacobian_interval`). The value used is recorded.
    - `linear_solver`: how the implicit solvers solve their linear systems, `"lu"`
      (dense) or `"gmres"` (matrix-free, for long rods): the zero-temperature
      `ChordKvaerno5`, and the implicit thermal scheme (with `jacobian_every` 1).
    - `seed`: random seed of the thermal noise.
    - `rtol`, `atol`: zero-temperature step tolerances.
    - `turn_when`: at zero temperature, a chunk that starts with a bead farther than
      this times L from the axis is solved in the frame turning at the rod's crankshaft
      frequency (see `rodsde.follow`); `None` stays in the lab frame.
    - `stop`: a `StopRule` to end the run early (straightened, folded, steady).
    """

    t_end: float
    chunks: int = 10
    saves_per_chunk: int = 20
    scheme: str = "explicit"
    dt: float | None = None
    dt_safety: float = 0.5
    jacobian_every: int | None = None
    linear_solver: str = "lu"
    seed: int = 0
    rtol: float = 1e-6
    atol: float = 1e-6
    turn_when: float | None = TURN_WHEN
    stop: StopRule | None = None

    def __post_init__(self):
        if not (math.isfinite(self.t_end) and self.t_end > 0):
            raise ValueError(f"t_end must be finite and > 0 (tau0), got {self.t_end!r}.")
        if int(self.chunks) != self.chunks or self.chunks < 1:
            raise ValueError(f"chunks must be an integer >= 1, got {self.chunks!r}.")
        if int(self.saves_per_chunk) != self.saves_per_chunk or self.saves_per_chunk < 1:
            raise ValueError(
                f"saves_per_chunk must be an integer >= 1, got {self.saves_per_chunk!r}."
            )
        if self.scheme not in SCHEMES:
            raise ValueError(f"scheme must be one of {tuple(SCHEMES)}, got {self.scheme!r}.")
        if self.dt is not None and not (math.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"dt must be finite and > 0 (tau0), got {self.dt!r}.")
        check_thermal_scheme(self.scheme, self.jacobian_every, self.linear_solver)
        if not 0 < self.dt_safety <= 1:
            raise ValueError(f"dt_safety must be in (0, 1], got {self.dt_safety!r}.")
        for name in ("rtol", "atol"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}.")
        if self.turn_when is not None and not (
            math.isfinite(self.turn_when) and self.turn_when >= 0
        ):
            raise ValueError(
                f"turn_when must be finite and >= 0 (r_max/L) or None, got {self.turn_when!r}."
            )
        if self.seed < 0 or int(self.seed) != self.seed:
            raise ValueError(f"seed must be an integer >= 0, got {self.seed!r}.")


@dataclasses.dataclass(frozen=True)
class ChunkReport:
    """Progress of one finished chunk, passed to the `progress` callback."""

    chunk: int
    chunks: int
    t: float
    end_radius: float
    chi: float  # mean over the chunk, from the accumulated end azimuth
    base_torque: float
    wall: float
    steps: int
    frame_rotation: float = 0.0
    stop: str | None = None


MAX_THERMAL_DISPLACEMENT = 0.1  # largest thermal displacement of a bead per implicit step (a)


@dataclasses.dataclass(frozen=True)
class ThermalStep:
    """A thermal step and why it was chosen (times in tau0): `dt`, the explicit scheme's
    stability limit `dt_stability_limit` (`rodsde.max_stable_step`), their ratio
    `dt_over_limit` and the `rule` that set `dt`."""

    dt: float
    dt_stability_limit: float
    dt_over_limit: float
    rule: str


def choose_thermal_step(
    rod: Rod, y0, scheme: str = "explicit", dt: float | None = None, safety: float = 0.5
) -> ThermalStep:
    """Step size for a thermal run, and why (times in tau0).

    - explicit: `safety` x the stability limit 2 / (spectral radius of the drift
      Jacobian), `rodsde.max_stable_step`; a requested `dt` above the limit is refused.
    - implicit: stable at any step, so the step is set by what must be resolved:
      2 `safety` / max(|omega|, omega_c), at most one radian of drive rotation per step
      with the default safety (the whirling rates chi and the growth rates are
      1e-3 ... 1e-1 of omega_c), and at most `MAX_THERMAL_DISPLACEMENT`^2 / (2 mu0 k_BT),
      so that the thermal displacement of a bead per step, sqrt(2 mu0 k_BT dt), stays
      below `MAX_THERMAL_DISPLACEMENT` = 0.1 bond lengths (larger displacements stretch
      the bonds, see `LinearlyImplicitEulerMaruyama`); never below the explicit limit.
      The displacement bound is the tighter one for L_p/L below about 200 (at N = 30).

    Returns a `ThermalStep`.
    """
    limit = max_stable_step(rod, y0)
    if scheme == "explicit":
        if dt is not None and dt > limit:
            raise ValueError(
                f"dt = {dt:.3g} tau0 is above the explicit stability limit for these "
                f"parameters; the largest stable step is {limit:.3g} tau0 (or use "
                f"scheme='implicit')."
            )
        rule = "given" if dt is not None else f"{safety:g} x explicit stability limit"
        dt = safety * limit if dt is None else dt
    elif scheme == "implicit":
        if dt is None:
            bend = float(rod.bend_modulus)
            omega_c = critical_frequency_theory(
                rod.n_bonds, bend / rod.n_bonds, float(rod.rotational_mobility)
            )
            scale = max(float(rod.drive.peak()), omega_c)
            drive_bound = 2 * safety / scale
            temperature = float(rod.temperature)
            displacement_bound = (
                MAX_THERMAL_DISPLACEMENT**2 / (2 * temperature) if temperature > 0 else np.inf
            )
            if drive_bound <= displacement_bound:
                dt, rule = drive_bound, f"{2 * safety:g} / max(|omega|, omega_c)"
            else:
                dt, rule = (
                    displacement_bound,
                    f"thermal displacement sqrt(2 mu0 k_BT dt) = {MAX_THERMAL_DISPLACEMENT:g} a",
                )
            if dt < limit:
                dt, rule = limit, "explicit stability limit"
        else:
            rule = "given"
    else:
        raise ValueError(f"scheme must be one of {tuple(SCHEMES)}, got {scheme!r}.")
    return ThermalStep(dt=dt, dt_stability_limit=limit, dt_over_limit=dt / limit, rule=rule)


def thermal_displacement(dt: float, temperature: float = 1.0) -> float:
    """sqrt(2 mu0 k_BT dt) (a): the thermal displacement of a free bead along one axis in a
    step `dt` (tau0) at `temperature` k_BT, in reduced units (mu0 = 1)."""
    return math.sqrt(2 * temperature * dt)


def displacement_substeps(dt: float, max_displacement: float, temperature: float = 1.0) -> int:
    """The fewest substeps m >= 1 for which a step dt / m moves a free bead by at most
    `max_displacement` (a), `thermal_displacement(dt / m, temperature)`."""
    if not (math.isfinite(max_displacement) and max_displacement > 0):
        raise ValueError(f"max_displacement must be finite and > 0 (a), got {max_displacement!r}.")
    return max(1, math.ceil(2 * temperature * dt / max_displacement**2 - 1e-9))


def twist_step_limit(rod: Rod) -> float:
    """An estimate of the explicit scheme's largest stable step (tau0) that compiles
    nothing: 2 / (4 mu_r C), from the fastest relaxation rate of the twist alone
    (`max_stable_step` is the limit itself; see docs/solvers.md)."""
    return 1.0 / (2 * float(rod.rotational_mobility) * float(rod.twist_modulus))


def step_report(
    rod: Rod, dt: float, y0=None, *, estimate: bool = False, explicit: bool = False
) -> dict:
    """What a thermal step `dt` (tau0) is for `rod` at `y0` (default: its twirling state),
    JSON-ready: `dt`, `displacement` (`thermal_displacement`, a), `max_stable_step`
    (the explicit scheme's limit `rodsde.max_stable_step`, or with `estimate` its
    estimate `twist_step_limit`), `dt_over_limit` and `how` ("max_stable_step" or
    "estimate"). With `explicit` (the step is for `GeometricEulerMaruyama`) a step above
    the limit is refused."""
    if estimate:
        limit, how = twist_step_limit(rod), "estimate"
    else:
        y0 = twirling_state(rod) if y0 is None else y0
        limit, how = max_stable_step(rod, y0), "max_stable_step"
    if explicit and dt > limit:
        raise ValueError(
            f"dt = {dt:.3g} tau0 is above the explicit stability limit {limit:.3g} tau0."
        )
    return dict(
        dt=dt,
        displacement=thermal_displacement(dt, float(rod.temperature)),
        max_stable_step=limit,
        dt_over_limit=dt / limit,
        how=how,
    )


def _zero_temperature_solver(config: RunConfig) -> ChordKvaerno5 | None:
    if config.linear_solver == "lu":
        return None  # `follow`'s default, the same solver
    # tolerances as arrays, so that other values reuse the compiled solve
    rtol, atol = jnp.asarray(config.rtol), jnp.asarray(config.atol)
    return default_ode_solver(rtol, atol, config.linear_solver)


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
    thermal rod the fixed-step scheme `config.scheme` with noise keyed on the step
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
    dense = forms_dense_matrices(thermal, config.scheme, rod.noise, config.linear_solver)
    check_memory(rod.n_bonds, dense=dense)
    results = ResultsFile(path)
    chunk_time = config.t_end / config.chunks
    meta = dict(
        attrs,
        run=dataclasses.asdict(config),
        thermal=thermal,
        base=rod.base,
        mobility=type(rod.mobility).__name__,
        frame=type(rod.frame).__name__,
        noise=rod.noise.settings(),
    )
    if thermal:
        step = choose_thermal_step(rod, y0, config.scheme, config.dt, config.dt_safety)
        dt = step.dt
        # Whole steps per chunk, a multiple of the save interval, never above dt.
        steps_per_chunk = max(1, math.ceil(chunk_time / dt))
        save_every = max(1, steps_per_chunk // config.saves_per_chunk)
        steps_per_chunk = save_every * math.ceil(steps_per_chunk / save_every)
        dt = chunk_time / steps_per_chunk
        jacobian_every = jacobian_interval(rod, config.jacobian_every, dt)
        meta.update(
            solver=SCHEMES[config.scheme].__name__,
            jacobian_every=jacobian_every if config.scheme == "implicit" else None,
            linear_solver=config.linear_solver if config.scheme == "implicit" else None,
            dt=dt,
            dt_stability_limit=step.dt_stability_limit,
            dt_over_limit=dt / step.dt_stability_limit,
            dt_rule=step.rule,
            save_every=save_every,
            seed=config.seed,
        )
    else:
        meta.update(
            solver="ChordKvaerno5 + PIDController",
            linear_solver=config.linear_solver,
            rtol=config.rtol,
            atol=config.atol,
        )

    start, y, dt_last, azimuth = 0, y0, None, None
    if resume and os.path.exists(path):
        old = results.attributes()
        if not json_equal(old, meta):
            raise ValueError(
                f"cannot resume {os.fspath(path)}: it was written with other parameters."
            )
        done, dt_prev = results.progress()
        if done >= 0:
            if results.stopped() is not None or done + 1 >= config.chunks:
                return open_results(path)
            _, positions, psi = results.last_frame()
            y = rod.pack(jnp.asarray(positions), jnp.asarray(psi))
            azimuth = results.last_value("end_azimuth")
            start = done + 1
            dt_last = None if math.isnan(dt_prev) else dt_prev
    if start == 0:
        results.create(rod.n_bonds, meta)
    chunks = follow(
        rod,
        y,
        duration=(config.chunks - start) * chunk_time,
        chunk_time=chunk_time,
        saves_per_chunk=steps_per_chunk // save_every if thermal else config.saves_per_chunk,
        t0=start * chunk_time,
        first_chunk=start,
        stop=config.stop,
        end_azimuth=azimuth,
        turn_when=config.turn_when,
        rtol=config.rtol,
        atol=config.atol,
        dt0=dt_last,
        dt=dt if thermal else None,
        key=jax.random.PRNGKey(config.seed) if thermal else None,
        solver=thermal_solver(config.scheme, jacobian_every, config.linear_solver)
        if thermal
        else _zero_temperature_solver(config),
    )
    wall = time.perf_counter()
    for chunk in chunks:
        if len(chunk.ts):
            positions = chunk.ys[:, : 3 * rod.n_beads].reshape(len(chunk.ts), rod.n_beads, 3)
            obs = chunk.observables.as_dict()
            obs["frame_rotation"] = np.full(len(chunk.ts), chunk.frame_rotation)
            results.append(
                chunk.index,
                chunk.ts,
                positions,
                chunk.ys[:, 3 * rod.n_beads :],
                obs,
                chunk.dt_next,
                stopped=chunk.stop if chunk.stop not in (None, "duration", "failed") else None,
            )
        if chunk.failed:
            reached = float(chunk.ts[-1]) if len(chunk.ts) else chunk.index * chunk_time
            raise RuntimeError(
                f"chunk {chunk.index} stopped at t = {reached:.6g} tau0 "
                f"(solver result: {chunk.result}); "
                f"frames up to there are saved in {os.fspath(path)}."
            )
        if progress is not None:
            progress(
                ChunkReport(
                    chunk=chunk.index,
                    chunks=config.chunks,
                    t=float(chunk.ts[-1]),
                    end_radius=float(chunk.observables.end_radius[-1]),
                    chi=float(np.mean(chunk.observables.chi)),
                    base_torque=float(chunk.observables.base_torque[-1]),
                    wall=time.perf_counter() - wall,
                    steps=chunk.num_steps,
                    frame_rotation=chunk.frame_rotation,
                    stop=chunk.stop,
                )
            )
        wall = time.perf_counter()
    return open_results(path)


def json_equal(a: dict, b: dict) -> bool:
    return json.loads(json.dumps(a, sort_keys=True, default=str)) == json.loads(
        json.dumps(b, sort_keys=True, default=str)
    )
